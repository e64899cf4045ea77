import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.distributions.particles import Particles
from orienttrack.filters import ParticleFilter, evaluation as ev
from orienttrack.filters import particle_filter as pfm

from .conftest import with_outlier

weights_strategy = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=60).filter(lambda w: sum(w) > 1e-6)


@settings(max_examples=60, deadline=None)
@given(weights_strategy, st.integers(0, 2**31 - 1))
def test_systematic_and_stratified_counts_are_within_one_of_n_w(w, seed):
    w = np.asarray(w) / np.sum(w)
    n = len(w)
    for name in ("systematic", "residual"):
        idx = pfm.RESAMPLERS[name](w, rng=seed)
        counts = np.bincount(idx, minlength=n)
        assert idx.shape == (n,) and counts.sum() == n
        assert np.all(counts >= np.floor(n * w) - (name == "systematic"))
        if name == "systematic":
            assert np.all(counts <= np.ceil(n * w) + 1e-9)
    for name in ("stratified", "multinomial"):
        idx = pfm.RESAMPLERS[name](w, rng=seed)
        assert idx.shape == (n,) and np.all(w[idx] > 0)


def test_systematic_matches_filterpy_for_the_same_offset():
    filterpy_mc = pytest.importorskip("filterpy.monte_carlo")
    w = np.random.default_rng(0).random(500)
    w /= w.sum()
    np.random.seed(3)
    state = np.random.get_state(legacy=False)
    theirs = filterpy_mc.systematic_resample(w)
    same = np.random.MT19937()
    same.state = state  # a Generator whose first uniform is filterpy's offset
    ours = pfm.systematic_resample(w, rng=np.random.Generator(same))
    assert np.array_equal(theirs, ours)


def test_multinomial_frequencies_follow_the_weights():
    w = np.array([0.1, 0.2, 0.3, 0.4])
    idx = np.concatenate([pfm.multinomial_resample(w, rng=s) for s in range(4000)])
    freq = np.bincount(idx, minlength=4) / idx.size
    assert np.allclose(freq, w, atol=0.01)


def test_resamplers_are_reproducible_and_reject_bad_weights():
    w = np.random.default_rng(1).random(100)
    for f in pfm.RESAMPLERS.values():
        assert np.array_equal(f(w, rng=5), f(w, rng=5))
    with pytest.raises(ValueError, match="weights must be non-negative with a positive sum"):
        pfm.systematic_resample([0.0, 0.0])
    with pytest.raises(ValueError, match="weights must be finite"):
        pfm.residual_resample([np.nan, 1.0])
    with pytest.raises(ValueError, match=r"weights must have shape \(n,\)"):
        pfm.stratified_resample(np.ones((2, 2)))


def test_predict_moves_every_particle_by_the_motion_model():
    prior = IsotropicBingham(Q.identity(), 50.0)
    d = Q.from_rotvec([0.3, 0.0, -0.1])
    for frame in ("body", "world"):
        pf = ParticleFilter(prior, n_particles=50, rng=0)
        q0 = pf.quats
        pf.predict(d, frame=frame)
        expect = Q.multiply(q0, d) if frame == "body" else Q.multiply(d, q0)
        assert np.allclose(np.abs(np.sum(pf.quats * expect, axis=1)), 1.0)
    # with noise: the particles' scatter matches the exact composition (Monte Carlo)
    noise = IsotropicBingham(Q.identity(), 100.0)
    pf = ParticleFilter(prior, n_particles=20000, noise=noise, rng=1)
    pf.predict()
    ref = prior.compose(noise)
    fit = pf.to_bingham()
    assert abs(-np.mean(fit.Z[:3]) - ref.kappa) / ref.kappa < 0.05


def test_update_reweights_and_ess_triggers_resampling():
    prior = IsotropicBingham(Q.identity(), 5.0)
    z = IsotropicBingham(Q.from_rotvec([0.2, 0, 0]), 40.0)
    pf = ParticleFilter(prior, n_particles=2000, ess_threshold=0.0, rng=2)
    q = pf.quats
    pf.update(z)
    w = z.prob(q)
    assert np.allclose(pf.weights, w / w.sum()) and pf.n_resamples == 0
    pf = ParticleFilter(prior, n_particles=2000, ess_threshold=1.0, rng=2)
    pf.update(z)
    assert pf.n_resamples == 1 and np.allclose(pf.weights, 1 / 2000)


def test_roughening_spreads_duplicates():
    prior = IsotropicBingham(Q.identity(), 5.0)
    z = IsotropicBingham(Q.from_rotvec([0.2, 0, 0]), 200.0)
    plain = ParticleFilter(prior, n_particles=1000, ess_threshold=1.0, roughening=0.0, rng=3)
    rough = ParticleFilter(prior, n_particles=1000, ess_threshold=1.0, roughening=0.2, rng=3)
    plain.update(z)
    rough.update(z)
    assert len(np.unique(plain.quats.round(12), axis=0)) < 500
    assert len(np.unique(rough.quats.round(12), axis=0)) == 1000
    # roughening is small: the cloud's mean barely moves
    assert np.degrees(Q.angle(plain.mean(), rough.mean())) < 1.0


def test_belief_is_particles_and_prior_particles_are_taken_as_is():
    q = Q.random(30, rng=0)
    prior = Particles(q, np.arange(30) + 1.0)
    pf = ParticleFilter(prior, n_particles=30, rng=0)
    assert np.allclose(pf.weights, prior.weights) and np.allclose(np.abs(np.sum(pf.quats * prior.quats, 1)), 1)
    assert isinstance(pf.belief, Particles)


def test_sequence_properties(seq_robust):
    seq = seq_robust
    pf = ParticleFilter(n_particles=3000, noise=seq.motion_noise, outlier_weight=0.05, rng=0)
    beliefs = pf.run(seq.measurements, seq.deltas)
    assert ev.mean_angular_error(beliefs, seq.truth) < 0.7 * ev.mean_angular_error(seq.measurements, seq.truth)
    assert ev.mean_log_likelihood(beliefs, seq.truth) > ev.mean_log_likelihood(seq.measurements, seq.truth)
    for b in beliefs:
        assert np.all(np.isfinite(b.quats)) and abs(b.weights.sum() - 1) < 1e-12


def test_calibration(seq_clean):
    seq = seq_clean
    beliefs = ParticleFilter(n_particles=3000, noise=seq.motion_noise, rng=1).run(seq.measurements, seq.deltas)
    cov = ev.hdr_coverage(beliefs, seq.truth, levels=(0.5, 0.9), n_samples=500, rng=0)
    assert np.all(np.abs(cov - [0.5, 0.9]) <= 0.1)


def test_lone_outlier_moves_robust_estimate_less_than_5_degrees(seq_robust):
    seq = seq_robust
    t = 40
    missing = list(seq.measurements)
    missing[t] = None
    base = ParticleFilter(n_particles=3000, noise=seq.motion_noise, outlier_weight=0.05, rng=4).run(missing, seq.deltas)
    hit = ParticleFilter(n_particles=3000, noise=seq.motion_noise, outlier_weight=0.05, rng=4).run(with_outlier(seq, t), seq.deltas)
    for k in (t, t + 1):
        assert np.degrees(Q.angle(base[k].mean(), hit[k].mean())) < 5.0


def test_missing_frame_is_a_pure_predict():
    noise = IsotropicBingham(Q.identity(), 100.0)
    d = Q.from_rotvec([0.1, 0, 0])
    a = ParticleFilter(n_particles=100, noise=noise, rng=7)
    out = a.run([None, None], deltas=[d])
    b = ParticleFilter(n_particles=100, noise=noise, rng=7)
    b.predict(d)
    assert np.allclose(out[1].quats, Particles(b.quats).quats) and np.allclose(out[1].weights, b.weights)


def test_bad_input():
    with pytest.raises(ValueError, match="resampler must be one of"):
        ParticleFilter(resampler="best")
    with pytest.raises(ValueError, match="ess_threshold must be <= 1"):
        ParticleFilter(ess_threshold=2)
    with pytest.raises(ValueError, match="roughening must be >= 0"):
        ParticleFilter(roughening=-1)
    for bad, err in [(-1, ValueError), (0, ValueError), (np.nan, ValueError), (np.inf, ValueError),
                     ("5", TypeError), (True, TypeError), (1j, TypeError)]:
        with pytest.raises(err, match="bandwidth must be"):
            ParticleFilter(bandwidth=bad)
        with pytest.raises(err, match="roughening must be"):
            ParticleFilter(roughening=bad if bad not in (0,) else -1)
    with pytest.raises(TypeError, match="ess_threshold must be a real number"):
        ParticleFilter(ess_threshold=True)
    with pytest.raises(ValueError, match="n_particles must be a positive integer"):
        ParticleFilter(n_particles=0)
    with pytest.raises(TypeError, match="rng must be None"):
        ParticleFilter(rng="seed")
    pf = ParticleFilter(n_particles=10, rng=0)
    with pytest.raises(TypeError, match="measurement must be a Distribution or None"):
        pf.update([1, 0, 0, 0])


@pytest.mark.parametrize("kappa", [2.0, 400.0, 1e5])
def test_fast_isotropic_noise_sampler_matches_the_bingham_sampler(kappa):
    x = pfm.sample_isotropic_noise(kappa, 40000, rng=0)
    y = IsotropicBingham(Q.identity(), kappa).sample(40000, rng=1)
    assert np.allclose(np.linalg.norm(x, axis=1), 1.0)
    ax, ay = Q.angle(x, Q.identity()), Q.angle(y, Q.identity())
    qs = [0.1, 0.25, 0.5, 0.75, 0.9]
    assert np.allclose(np.quantile(ax, qs), np.quantile(ay, qs), rtol=0.03)
    # the axis is uniform: the mean axis-weighted vector vanishes and the scatter is isotropic
    S = x.T @ x / len(x)
    assert np.allclose(S[1:, 1:], np.eye(3) * S[1:, 1:].trace() / 3, atol=0.01)
    fit = IsotropicBingham.fit(x, mode=Q.identity())
    assert abs(np.log(max(fit.kappa, 1e-9) / kappa)) < 0.05 or kappa < 5


@pytest.mark.parametrize("kappa", [0.0, 5.0, 400.0, 1e4])
def test_noise_angles_follow_the_exact_angle_distribution(kappa):
    # Kolmogorov-Smirnov distance of the sampled angles from the exact CDF (quadrature)
    from scipy.integrate import quad

    x = pfm.sample_isotropic_noise(kappa, 40000, rng=3)
    ang = np.sort(Q.angle(x, Q.identity()))
    dens = lambda t: np.sin(t / 2) ** 2 * np.exp(-kappa * np.sin(t / 2) ** 2)  # noqa: E731
    top = min(np.pi, 40.0 / np.sqrt(max(kappa, 1e-9)))
    total = quad(dens, 0, np.pi, points=[top], limit=200)[0]
    probe = ang[:: 400]
    cdf = np.array([quad(dens, 0, t, limit=200)[0] / total for t in probe])
    empirical = (np.arange(0, len(ang), 400) + 0.5) / len(ang)
    assert np.max(np.abs(cdf - empirical)) < 0.01
    assert np.all(x[:, 0] >= 0)  # canonical sign


def test_filter_results_do_not_depend_on_the_thread_count():
    import numba

    from orienttrack.distributions.histogram import GridHistogram
    from orienttrack.grids import so3_grid

    noise = IsotropicBingham(Q.identity(), 300.0)
    like = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.2, 0.0, 0.1]), 80.0), so3_grid(1))

    def run():
        pf = ParticleFilter(IsotropicBingham(Q.from_rotvec([0.2, 0.0, 0.1]), 40.0), n_particles=20_000,
                            noise=noise, ess_threshold=0.9, rng=5)
        for t in range(4):
            pf.predict(Q.from_rotvec([0.02, -0.01, 0.03]), frame="body" if t % 2 else "world")
            pf.update(like, outlier_weight=0.05 * (t % 2))
        pf.resample()
        return pf.quats, pf.weights, pf.n_resamples

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run()
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = run()
    finally:
        numba.set_num_threads(before)
    assert one[2] == many[2] >= 2
    np.testing.assert_array_equal(one[0], many[0])
    np.testing.assert_array_equal(one[1], many[1])


def test_resamplers_match_numpy_searchsorted():
    w = np.random.default_rng(8).random(5000) ** 4
    w /= w.sum()
    for name, f in pfm.RESAMPLERS.items():
        idx = f(w, rng=1)
        assert idx.shape == (5000,) and np.all(np.diff(idx) >= 0), name
    u = np.random.default_rng(1).random()
    c = np.cumsum(w)
    c[-1] = 1.0
    ref = np.minimum(np.searchsorted(c, (u + np.arange(5000)) / 5000, side="right"), 4999)
    np.testing.assert_array_equal(pfm.systematic_resample(w, rng=1), ref)


@pytest.mark.parametrize("frame", ["body", "world"])
def test_predict_with_noise_composes_particle_increment_and_noise(frame):
    prior = IsotropicBingham(Q.identity(), 20.0)
    noise = IsotropicBingham(Q.identity(), 300.0)
    d = Q.from_rotvec([0.2, -0.1, 0.3])
    pf = ParticleFilter(prior, n_particles=5000, noise=noise, rng=7)
    q0 = pf.quats
    state = pf.rng.bit_generator.state
    w = pfm.sample_isotropic_noise(noise.kappa, 5000, rng=pf.rng)  # the draws predict makes
    pf.rng.bit_generator.state = state
    pf.predict(d, frame=frame)
    expect = Q.multiply(Q.multiply(q0, d), w) if frame == "body" else Q.multiply(Q.multiply(w, d), q0)
    np.testing.assert_allclose(np.abs(np.sum(pf.quats * expect, axis=1)), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(pf.quats, axis=1), 1.0, rtol=0, atol=1e-15)




def test_state_names_match_the_particles_distribution():
    pf = ParticleFilter(prior=IsotropicBingham(Q.random(rng=3), 20.0), n_particles=500, rng=2)
    pf.update(IsotropicBingham(Q.random(rng=4), 5.0))
    b = pf.belief
    np.testing.assert_array_equal(pf.quats, b.quats)
    np.testing.assert_allclose(pf.weights, b.weights, rtol=1e-12)
    assert pf.effective_sample_size() == pytest.approx(b.effective_sample_size(), rel=1e-12)
    assert 1.0 <= pf.effective_sample_size() < 500
    with pytest.warns(DeprecationWarning, match="use ParticleFilter.quats"):
        np.testing.assert_array_equal(pf.particles, pf.quats)


def test_filter_results_do_not_depend_on_call_history_or_two_threads():
    import numba

    from orienttrack.distributions.histogram import GridHistogram
    from orienttrack.grids import so3_grid

    grid = so3_grid(1)
    hist = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.2, 0.0, 0.1]), 60.0), grid)
    bing = IsotropicBingham(Q.from_rotvec([0.15, 0.05, 0.1]), 90.0)

    def run():
        pf = ParticleFilter(IsotropicBingham(Q.from_rotvec([0.2, 0.0, 0.1]), 40.0), n_particles=5000,
                            noise=IsotropicBingham(Q.identity(), 250.0), ess_threshold=0.9, rng=11)
        for t in range(4):
            pf.predict(Q.from_rotvec([0.01, 0.02, -0.01]), frame="world" if t % 2 else "body")
            pf.update(hist if t % 2 else bing, outlier_weight=0.02 * (t % 2))
        return pf.quats, pf.weights

    first = run()
    # a different history: other noise tables, other k, other grids, other filters, threads
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        other = ParticleFilter(n_particles=3000, noise=IsotropicBingham(Q.identity(), 3.0), rng=1)
        other.predict()
        other.update(GridHistogram(grid, hist.probabilities, k=1))
        other.resample()
        so3_grid(2).nearest(Q.random(1000, rng=2), k=3)
        bing.log_prob(Q.random((10, 7), rng=3))
        second = run()
        numba.set_num_threads(1)
        third = run()
    finally:
        numba.set_num_threads(before)
    for again in (second, third):
        np.testing.assert_array_equal(first[0], again[0])
        np.testing.assert_array_equal(first[1], again[1])


def test_roughening_moves_each_particle_by_a_standard_normal_rotation_vector():
    # the filter's resampling: equal weights, so the systematic resampler keeps every particle
    # in place, and each is moved by exp(scale e), e ~ N(0, I), scale = K sigma n^(-1/3)
    n, roughening = 60_000, 0.2
    rng = np.random.default_rng(2)
    q = Q.from_rotvec(0.05 * rng.standard_normal((n, 3)))
    pf = ParticleFilter(Particles(q), n_particles=n, roughening=roughening, resampler="systematic", rng=3)
    before = pf.quats.copy()
    top = np.linalg.eigvalsh((pf.weights[:, None] * before).T @ before)[-1]
    scale = roughening * np.sqrt(4.0 * (1.0 - top) / 3.0) * n ** (-1.0 / 3.0)
    pf.resample()
    out = pf.quats
    e = Q.to_rotvec(Q.multiply(Q.conjugate(before), out)) / scale
    np.testing.assert_allclose(e.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose(np.cov(e.T), np.eye(3), atol=0.03)
    assert stats.kstest(np.linalg.norm(e, axis=1), stats.chi(3).cdf).statistic < 0.01
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=0, atol=4e-16)
