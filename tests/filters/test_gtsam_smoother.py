import subprocess
import sys

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.filters import BinghamFilter, evaluation as ev

gtsam = pytest.importorskip("gtsam")

from orienttrack.filters import GtsamSmoother  # noqa: E402
from orienttrack.filters.gtsam_smoother import bingham_tangent_covariance, covariance_to_bingham  # noqa: E402

from .conftest import with_outlier  # noqa: E402


def test_import_filters_does_not_import_gtsam():
    code = "import sys, orienttrack, orienttrack.filters; print('gtsam' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_isotropic_tangent_variance_is_two_over_kappa():
    mu, cov = bingham_tangent_covariance(IsotropicBingham(Q.from_rotvec([0.1, 0.2, 0.3]), 250.0))
    assert np.allclose(cov, np.eye(3) * 2 / 250.0)


def test_full_bingham_tangent_covariance_against_monte_carlo():
    rng = np.random.default_rng(0)
    mode = Q.random(rng=rng)
    R = Q.to_matrix(Q.random(rng=rng))
    B = np.zeros((4, 4))
    B[1:, 1:] = -R @ np.diag([2000.0, 800.0, 300.0]) @ R.T
    A = Q.left_matrix(mode) @ B @ Q.left_matrix(mode).T
    Z, M = np.linalg.eigh(A)
    dist = Bingham(M, Z)
    mu, cov = bingham_tangent_covariance(dist)
    x = dist.sample(40000, rng=1)
    v = Q.to_rotvec(Q.multiply(Q.conjugate(mu), x))  # body-frame tangent vectors, x = mu ⊗ Exp(v)
    emp = v.T @ v / len(v)
    assert np.allclose(cov, emp, rtol=0.05, atol=2e-5)
    # and back: the full Bingham from that covariance is the same distribution
    back = covariance_to_bingham(mu, cov, full=True)
    assert np.allclose(back.Z, dist.Z, rtol=1e-8) and np.degrees(Q.angle(back.mode(), dist.mode())) < 1e-8


def test_prior_factor_error_is_the_body_frame_tangent_vector():
    mu = Q.random(rng=2)
    v = np.array([0.02, -0.01, 0.03])
    x = Q.multiply(mu, Q.from_rotvec(v))
    f = gtsam.PriorFactorRot3(0, Q.to_gtsam(mu), gtsam.noiseModel.Unit.Create(3))
    vals = gtsam.Values()
    vals.insert(0, Q.to_gtsam(x))
    assert np.allclose(f.unwhitenedError(vals), v, atol=1e-12)


def test_smoother_beats_the_forward_filter(seq_clean):
    seq = seq_clean
    forward = BinghamFilter(noise=seq.motion_noise).run(seq.measurements, seq.deltas)
    sm = GtsamSmoother(noise=seq.motion_noise)
    smoothed = sm.smooth(seq.measurements, seq.deltas)
    assert sm.estimates.shape == (len(seq), 4) and sm.covariances.shape == (len(seq), 3, 3)
    e_f = ev.mean_angular_error(forward, seq.truth)
    e_s = ev.mean_angular_error(smoothed, seq.truth)
    assert e_s < e_f < 0.7 * ev.mean_angular_error(seq.measurements, seq.truth)
    assert ev.mean_log_likelihood(smoothed, seq.truth) > ev.mean_log_likelihood(forward, seq.truth)
    cov = ev.hdr_coverage(smoothed, seq.truth, levels=(0.5, 0.9), n_samples=1000, rng=0)
    assert np.all(np.abs(cov - [0.5, 0.9]) <= 0.1)
    for b in smoothed:
        assert isinstance(b, IsotropicBingham) and np.isfinite(b.kappa) and b.kappa > 0


def test_robust_smoother_with_outliers(seq_robust):
    seq = seq_robust
    robust = GtsamSmoother(noise=seq.motion_noise, robust="cauchy").smooth(seq.measurements, seq.deltas)
    plain = GtsamSmoother(noise=seq.motion_noise).smooth(seq.measurements, seq.deltas)
    e_r = ev.mean_angular_error(robust, seq.truth)
    assert e_r < 0.7 * ev.mean_angular_error(seq.measurements, seq.truth)
    assert e_r < ev.mean_angular_error(plain, seq.truth)
    # a lone outlier (against the frame missing) barely moves the robust estimate
    t = 40
    missing = list(seq.measurements)
    missing[t] = None
    base = GtsamSmoother(noise=seq.motion_noise, robust="cauchy").smooth(missing, seq.deltas)
    hit = GtsamSmoother(noise=seq.motion_noise, robust="cauchy").smooth(with_outlier(seq, t), seq.deltas)
    assert np.degrees(Q.angle(base[t].mode(), hit[t].mode())) < 5.0


def test_missing_frames_and_full_beliefs():
    noise = IsotropicBingham(Q.identity(), 400.0)
    q0 = Q.random(rng=3)
    d = Q.from_rotvec([0.05, 0.0, 0.0])
    ms = [IsotropicBingham(q0, 100.0), None, None]
    sm = GtsamSmoother(noise=noise, full=True)
    out = sm.smooth(ms, [d, d])
    # with no measurements after frame 0 the smoother dead-reckons and the variance grows
    assert np.degrees(Q.angle(sm.estimates[2], Q.multiply(Q.multiply(q0, d), d))) < 1e-6
    tr = np.trace(sm.covariances, axis1=1, axis2=2)
    assert np.allclose(tr, 3 * (2 / 100.0 + 2 / 400.0 * np.arange(3)), rtol=1e-6)
    assert all(isinstance(b, Bingham) for b in out)


def test_bad_input():
    with pytest.raises(ValueError, match="robust must be None, 'huber' or 'cauchy'"):
        GtsamSmoother(robust="tukey")
    with pytest.raises(TypeError, match="noise must be a Distribution or None"):
        GtsamSmoother(noise=3.0)
    from orienttrack.distributions.uniform import Uniform

    with pytest.raises(TypeError, match=r"noise must be a Bingham \(or None\)"):
        GtsamSmoother(noise=Uniform())
    sm = GtsamSmoother()
    with pytest.raises(ValueError, match="measurements must not be empty"):
        sm.smooth([])
    with pytest.raises(ValueError, match="at least one frame needs a measurement"):
        sm.smooth([None, None])
    with pytest.raises(ValueError, match=r"initial must have shape \(1, 4\)"):
        sm.smooth([IsotropicBingham(Q.identity(), 1.0)], initial=np.tile(Q.identity(), (2, 1)))
    with pytest.raises(TypeError, match=r"measurements\[0\] \(str\)|measurements\[0\] must be a Distribution"):
        sm.smooth(["z"])


def test_no_noise_and_a_missing_frame_gives_a_clear_error():
    ib = IsotropicBingham(Q.identity(), 100.0)
    with pytest.raises(ValueError, match="numerically indeterminate: noise=None"):
        GtsamSmoother().smooth([ib, None, ib])
    # with a motion noise the same gap is bridged
    out = GtsamSmoother(noise=IsotropicBingham(Q.identity(), 1e4)).smooth([ib, None, ib])
    assert len(out) == 3


@pytest.mark.parametrize("kwargs, err, match", [
    ({"robust_scale": np.inf}, ValueError, "robust_scale must be a finite number"),
    ({"robust_scale": -1.0}, ValueError, "robust_scale must be > 0"),
    ({"robust_scale": "2"}, TypeError, "robust_scale must be a real number"),
    ({"robust_scale": True}, TypeError, "robust_scale must be a real number"),
    ({"max_iterations": 2.5}, TypeError, "max_iterations must be a positive integer"),
    ({"full": "yes"}, TypeError, "full must be a bool"),
])
def test_bad_settings(kwargs, err, match):
    with pytest.raises(err, match=match):
        GtsamSmoother(**kwargs)
