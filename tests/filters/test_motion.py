"""Motion models, the step estimator and the motion particle filter."""

import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions import IsotropicBingham
from orienttrack.filters import (ParticleFilter, BinghamFilter, ConstantVelocity, Gyro, RandomWalk,
                                 StepEstimator, run_with_steps)
from orienttrack.filters.motion import sigma_to_kappa
from orienttrack.trajectory import integrate_angular_velocities


def _steps(q0, q1):
    return Q.to_rotvec(Q.canonical(Q.multiply(Q.conjugate(q0), q1)))


def test_random_walk_step_has_the_stated_spread():
    q = Q.random(20_000, rng=1)
    q1, s = RandomWalk(0.05).propagate(q, np.zeros((20_000, 3)), rng=2)
    v = _steps(q, q1)
    np.testing.assert_allclose(v.std(axis=0), 0.05, rtol=0.03)
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=3e-3)
    np.testing.assert_array_equal(s, 0.0)


def test_constant_velocity_without_noise_integrates_its_state():
    q = Q.random(5, rng=3)
    w = np.random.default_rng(4).normal(0, 0.1, (5, 3))
    q1, w1 = ConstantVelocity(0.0).propagate(q, w, rng=0)
    np.testing.assert_allclose(w1, w)
    np.testing.assert_allclose(Q.canonical(q1), Q.canonical(Q.multiply(q, Q.from_rotvec(w))), atol=1e-12)
    # the velocity performs a random walk of the stated step
    _, w2 = ConstantVelocity(0.02, damping=0.5).propagate(Q.random(20_000, rng=5), np.ones((20_000, 3)), rng=6)
    np.testing.assert_allclose(w2.mean(axis=0), 0.5, atol=1e-3)
    np.testing.assert_allclose(w2.std(axis=0), 0.02, rtol=0.03)


def test_gyro_subtracts_the_bias_state():
    q = Q.random(4, rng=7)
    b = np.tile([0.01, -0.02, 0.005], (4, 1))
    rate = np.array([0.1, 0.0, -0.05])
    q1, b1 = Gyro(0.0).propagate(q, b, rng=0, rate=rate)
    np.testing.assert_allclose(Q.canonical(q1), Q.canonical(Q.multiply(q, Q.from_rotvec(rate - b[0]))), atol=1e-12)
    np.testing.assert_array_equal(b1, b)
    with pytest.raises(ValueError, match="needs the measured rate"):
        Gyro(0.01).propagate(q, b)
    with pytest.raises(ValueError, match="rate must have shape"):
        Gyro(0.01).propagate(q, b, rate=[1.0, 2.0])


@pytest.mark.parametrize("make, match", [
    (lambda: RandomWalk(-1.0), "sigma must be a finite number >= 0"),
    (lambda: ConstantVelocity(0.1, damping=1.5), "damping must lie in"),
    (lambda: Gyro(float("nan")), "noise_sigma must be a finite number"),
    (lambda: StepEstimator(RandomWalk(0.1), gain=2.0), "gain must lie in"),
    (lambda: ParticleFilter(motion=RandomWalk(0.1), n_particles=0), "n_particles"),
    (lambda: ParticleFilter(motion=RandomWalk(0.1), noise=IsotropicBingham(Q.identity(), 10.0)), "not both"),
])
def test_bad_parameters_are_named(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_types_are_named():
    with pytest.raises(TypeError, match="sigma must be a real number"):
        RandomWalk("0.1")
    with pytest.raises(TypeError, match="model must be a MotionModel"):
        StepEstimator(0.1)
    with pytest.raises(TypeError, match="motion must be a MotionModel or None"):
        ParticleFilter(motion=0.1)


def test_motion_particle_filter_refuses_the_other_motion_inputs():
    pf = ParticleFilter(n_particles=50, motion=ConstantVelocity(0.01), rng=0)
    with pytest.raises(ValueError, match="pass rate=, not delta"):
        pf.predict(delta=Q.identity())
    with pytest.raises(ValueError, match="pass rates=, not deltas"):
        pf.run([None, None], deltas=np.tile(Q.identity(), (1, 1)))
    plain = ParticleFilter(n_particles=50, rng=0)
    assert plain.states is None and plain.state_mean is None
    with pytest.raises(ValueError, match="has no motion model"):
        plain.predict(rate=[0.0, 0.0, 0.1])
    with pytest.raises(ValueError, match="has no motion model"):
        plain.run([None, None], rates=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="Gyro needs the measured rate"):
        ParticleFilter(n_particles=50, motion=Gyro(0.01), rng=0).predict()


def test_sigma_to_kappa_matches_the_isotropic_bingham_tangent_variance():
    kappa = sigma_to_kappa(0.05)
    v = Q.to_rotvec(IsotropicBingham(Q.identity(), kappa).sample(40_000, rng=1))
    np.testing.assert_allclose(v.std(axis=0), 0.05, rtol=0.03)


def _spin(n=60, rate=(0.06, -0.03, 0.02), seed=0):
    omega = np.tile(rate, (n - 1, 1))
    q, _ = integrate_angular_velocities(Q.random(rng=seed), omega)
    return q, omega


def _noisy_measurements(q, sigma_deg, seed):
    gen = np.random.default_rng(seed)
    sigma = math.radians(sigma_deg)
    z = Q.multiply(q, Q.from_rotvec(sigma * gen.standard_normal((len(q), 3))))
    return [IsotropicBingham(m, sigma_to_kappa(sigma)) for m in z]


def test_step_estimator_learns_a_constant_spin():
    q, omega = _spin()
    zs = _noisy_measurements(q, 5.0, 1)
    est = StepEstimator(ConstantVelocity(0.005), gain=0.3, state_sigma=0.01)
    beliefs = run_with_steps(BinghamFilter(noise=IsotropicBingham(Q.identity(), 1e4)), zs, est)
    np.testing.assert_allclose(est.state, omega[0], atol=0.01)
    tracked = np.degrees(Q.angle(np.stack([b.mode() for b in beliefs[30:]]), q[30:])).mean()
    walk = StepEstimator(RandomWalk(0.06))
    rw = run_with_steps(BinghamFilter(noise=IsotropicBingham(Q.identity(), 1e4)), zs, walk)
    untracked = np.degrees(Q.angle(np.stack([b.mode() for b in rw[30:]]), q[30:])).mean()
    per_frame = np.degrees(Q.angle(np.stack([z.mode() for z in zs[30:]]), q[30:])).mean()
    assert tracked < 0.6 * per_frame and tracked < untracked


def test_step_estimator_learns_a_gyro_bias():
    q, omega = _spin(80)
    bias = np.array([0.01, -0.01, 0.01])
    zs = _noisy_measurements(q, 5.0, 2)
    est = StepEstimator(Gyro(0.002), gain=0.2, state_sigma=0.005)
    run_with_steps(BinghamFilter(), zs, est, rates=omega + bias)
    np.testing.assert_allclose(est.state, bias, atol=0.006)
    with pytest.raises(ValueError, match=r"rates must have shape \(79, 3\)"):
        run_with_steps(BinghamFilter(), zs, est, rates=omega[:10])


def test_motion_particle_filter_learns_the_velocity():
    q, omega = _spin(50)
    zs = _noisy_measurements(q, 5.0, 3)
    pf = ParticleFilter(n_particles=3000, motion=ConstantVelocity(0.004, initial_sigma=0.06), rng=4)
    beliefs = pf.run(zs)
    np.testing.assert_allclose(pf.state_mean, omega[0], atol=0.012)
    err = np.degrees(Q.angle(np.stack([Q.average(b.quats, b.weights) for b in beliefs[25:]]), q[25:])).mean()
    per_frame = np.degrees(Q.angle(np.stack([z.mode() for z in zs[25:]]), q[25:])).mean()
    assert err < 0.6 * per_frame
    assert len(beliefs) == 50 and pf.states.shape == (3000, 3)


def test_motion_particle_filter_with_a_biased_gyro():
    q, omega = _spin(80)
    bias = np.array([0.02, 0.0, -0.02])
    zs = _noisy_measurements(q, 5.0, 5)
    pf = ParticleFilter(n_particles=3000, motion=Gyro(0.002, bias_sigma=0.03, bias_walk=0.002), rng=6)
    pf.run(zs, rates=omega + bias)
    np.testing.assert_allclose(pf.state_mean, bias, atol=0.01)
    with pytest.raises(ValueError, match="rates must have shape"):
        pf.run(zs)
