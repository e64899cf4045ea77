import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.filters import BinghamFilter, HistogramFilter, simulate_sequence, evaluation as ev
from orienttrack.filters.simulate import anisotropic_noise, likelihood_of
from orienttrack.grids import so3_grid
from orienttrack.symmetry import cyclic, symmetric_angle


def test_same_seed_same_sequence():
    a = simulate_sequence(20, rng=4)
    b = simulate_sequence(20, rng=4)
    assert np.array_equal(a.truth, b.truth) and np.array_equal(a.deltas, b.deltas)
    assert np.array_equal(a.missing, b.missing) and np.array_equal(a.kappas, b.kappas)
    assert all((x is None and y is None) or np.allclose(x.mean(), y.mean()) for x, y in zip(a.measurements, b.measurements))


def test_odometry_model_holds_exactly():
    seq = simulate_sequence(400, rng=1, motion_kappa=300.0, missing_rate=0.0, outlier_rate=0.0)
    # w_t = delta_t^-1 ⊗ q_t^-1 ⊗ q_{t+1} is distributed as IsotropicBingham(identity, 300)
    w = Q.multiply(Q.conjugate(seq.deltas), Q.multiply(Q.conjugate(seq.truth[:-1]), seq.truth[1:]))
    fit = IsotropicBingham.fit(w, mode=Q.identity())
    assert abs(fit.kappa - 300.0) / 300.0 < 0.15
    assert np.allclose(np.abs(np.sum(Q.multiply(seq.truth[:-1], seq.true_deltas) * seq.truth[1:], axis=1)), 1.0)


def test_rates_and_kappa_range():
    seq = simulate_sequence(1000, rng=2, kappa_range=(30.0, 90.0), missing_rate=0.1, outlier_rate=0.05)
    # Bernoulli rates over 1000 frames: 4-sigma bounds (false-alarm rate about 6e-5 each)
    n = seq.missing.size
    assert abs(seq.missing.mean() - 0.1) < 4.0 * np.sqrt(0.1 * 0.9 / n)
    assert abs(seq.outliers.mean() - 0.045) < 4.0 * np.sqrt(0.045 * 0.955 / n)
    assert not seq.missing[0] and not np.any(seq.missing & seq.outliers)
    assert np.all((seq.kappas >= 30.0) & (seq.kappas <= 90.0))
    assert all((m is None) == miss for m, miss in zip(seq.measurements, seq.missing))


def test_measurements_are_calibrated_per_frame():
    seq = simulate_sequence(300, rng=3, missing_rate=0.0, outlier_rate=0.0)
    cov = ev.hdr_coverage(seq.measurements, seq.truth, n_samples=500, rng=0)
    assert np.all(np.abs(cov - [0.5, 0.9]) < 0.07)


def test_symmetric_measurements_land_on_random_modes():
    sym = cyclic(4)
    seq = simulate_sequence(200, rng=5, kappa_range=(500.0, 1000.0), symmetry=sym, missing_rate=0.0, outlier_rate=0.0)
    assert len(np.unique(seq.modes)) == 4
    centres = Q.multiply(seq.truth, sym.elements[seq.modes])
    assert np.degrees(np.max(Q.angle(seq.estimates, centres))) < 15.0
    assert np.degrees(np.max(symmetric_angle(seq.estimates, seq.truth, sym))) < 15.0
    sm = seq.symmetrized_measurements()
    q = Q.random(5, rng=0)
    for g in sym.elements:
        assert np.allclose(sm[0].log_prob(q), sm[0].log_prob(Q.multiply(q, g)))


def test_anisotropic_likelihood_is_the_noise_density_of_the_relative_rotation():
    rng = np.random.default_rng(6)
    v = anisotropic_noise(80.0, rng)
    assert np.allclose(v.mode(), Q.identity()) or np.allclose(v.mode(), -Q.identity())
    z = Q.random(rng=rng)
    like = likelihood_of(z, v)
    q = Q.random(50, rng=rng)
    assert np.allclose(like.log_prob(q), v.log_prob(Q.multiply(Q.conjugate(q), z)))
    seq = simulate_sequence(10, rng=7, model="anisotropic")
    assert all(isinstance(m, Bingham) for m in seq.measurements if m is not None)


def test_symmetric_object_path_keeps_modes_and_scores_symmetry_aware():
    sym = cyclic(2)
    seq = simulate_sequence(60, rng=5, kappa_range=(10.0, 60.0), motion_kappa=60.0, outlier_rate=0.0, symmetry=sym)
    ms = seq.symmetrized_measurements()
    per_frame = ev.mean_angular_error(seq.measurements, seq.truth, symmetry=sym, estimate="mode")
    hist = HistogramFilter(grid=so3_grid(2), noise=seq.motion_noise).run(ms, seq.deltas)
    e_hist = ev.mean_angular_error(hist, seq.truth, symmetry=sym, estimate="mode")
    assert e_hist < 0.8 * per_frame
    assert ev.mean_log_likelihood(hist, seq.truth, symmetry=sym) > ev.mean_log_likelihood(seq.measurements, seq.truth, symmetry=sym)
    # ignoring the symmetry (the raw single-mode measurements) is worse than the per-frame estimates
    raw = BinghamFilter(noise=seq.motion_noise).run(seq.measurements, seq.deltas)
    assert ev.mean_angular_error(raw, seq.truth, symmetry=sym) > per_frame


def test_bad_input():
    with pytest.raises(ValueError, match="kappa_range must be"):
        simulate_sequence(5, kappa_range=(10.0, 1.0))
    with pytest.raises(ValueError, match="missing_rate must lie in"):
        simulate_sequence(5, missing_rate=1.5)
    with pytest.raises(ValueError, match="model must be one of"):
        simulate_sequence(5, model="gaussian")
    with pytest.raises(TypeError, match="symmetry must be a FiniteSymmetry"):
        simulate_sequence(5, symmetry="C2")
    with pytest.raises(ValueError, match="n_frames must be a positive integer"):
        simulate_sequence(0)
