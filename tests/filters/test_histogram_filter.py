import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham, compose_scatter
from orienttrack.distributions.diffusion_kernel import diffusion_kernel
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.uniform import Uniform
from orienttrack.filters import HistogramFilter, ParticleFilter, evaluation as ev
from orienttrack.filters.simulate import simulate_sequence
from orienttrack.grids import so3_grid

from .conftest import with_outlier


@pytest.fixture(scope="module")
def grid2():
    return so3_grid(2)


@pytest.fixture(scope="module")
def broad_runs(seq_broad, grid2):
    seq = seq_broad
    hf = HistogramFilter(grid=grid2, noise=seq.motion_noise)
    smoothed, filtered = hf.smooth(seq.measurements, seq.deltas, return_filtered=True)
    return filtered, smoothed


def test_predict_delta_is_exact_rotation(grid2):
    prior = IsotropicBingham(Q.from_rotvec([0.2, 0.1, 0.0]), 30.0)
    d = Q.from_rotvec([0.0, 0.4, -0.3])
    for frame, ref in (("body", prior.rotate(right=d)), ("world", prior.rotate(left=d))):
        hf = HistogramFilter(prior, grid=grid2)
        before = hf.belief
        hf.predict(d, frame=frame)
        after = hf.belief
        q = Q.random(50, rng=0)
        pulled = Q.multiply(q, Q.conjugate(d)) if frame == "body" else Q.multiply(Q.conjugate(d), q)
        assert np.allclose(after.log_prob(q), before.log_prob(pulled), atol=1e-9)
        # the masses are untouched: only the frame moved
        assert np.allclose(after.probabilities, before.probabilities)
        # and the interpolated belief follows the exact pushforward of the prior
        assert np.corrcoef(after.log_prob(q), ref.log_prob(q))[0, 1] > 0.99


@pytest.mark.parametrize("frame", ["body", "world"])
def test_predict_noise_matches_scatter_composition(grid2, frame):
    prior = IsotropicBingham(Q.from_rotvec([0.3, 0.0, 0.1]), 15.0)
    noise = IsotropicBingham(Q.identity(), 40.0)
    d = Q.from_rotvec([0.5, -0.2, 0.3])
    hf = HistogramFilter(prior, grid=grid2, noise=noise)
    S0 = hf.belief.scatter()
    hf.predict(d, frame=frame)
    T = Q.right_matrix(d) if frame == "body" else Q.left_matrix(d)
    S_rot = T @ S0 @ T.T
    ref = compose_scatter(S_rot, noise.scatter()) if frame == "body" else compose_scatter(noise.scatter(), S_rot)
    assert np.abs(hf.belief.scatter() - ref).max() < 5e-3


def test_predict_anisotropic_noise_in_a_rotated_frame(grid2):
    prior = IsotropicBingham(Q.identity(), 15.0)
    noise = Bingham(np.eye(4)[:, [1, 2, 3, 0]], [-120.0, -70.0, -40.0, 0.0])
    d = Q.from_rotvec([0.0, 0.0, 1.2])
    for frame in ("body", "world"):
        hf = HistogramFilter(prior, grid=grid2, noise=noise, tol=1e-3)
        S0 = hf.belief.scatter()
        hf.predict(d, frame=frame)
        T = Q.right_matrix(d) if frame == "body" else Q.left_matrix(d)
        S_rot = T @ S0 @ T.T
        ref = compose_scatter(S_rot, noise.scatter()) if frame == "body" else compose_scatter(noise.scatter(), S_rot)
        assert np.abs(hf.belief.scatter() - ref).max() < 1e-2


def test_update_is_pointwise_product(grid2):
    prior = IsotropicBingham(Q.identity(), 10.0)
    z = IsotropicBingham(Q.from_rotvec([0.2, 0.0, 0.0]), 30.0)
    hf = HistogramFilter(prior, grid=grid2)
    hf.update(z)
    ref = GridHistogram.from_distribution(prior, grid2).multiply(z)
    assert np.allclose(hf.belief.probabilities, ref.probabilities, rtol=1e-10, atol=1e-15)
    # with an outlier weight the likelihood is mixed with the uniform density
    hf = HistogramFilter(prior, grid=grid2)
    hf.update(z, outlier_weight=0.2)
    V = grid2.vertices
    like = 0.8 * z.prob(V) + 0.2 / np.pi**2
    expect = prior.prob(V) * like
    assert np.allclose(hf.probabilities, expect / expect.sum(), rtol=1e-9)


def test_missing_frame_is_a_pure_predict(grid2):
    noise = IsotropicBingham(Q.identity(), 60.0)
    prior = IsotropicBingham(Q.identity(), 20.0)
    d = Q.from_rotvec([0.1, 0.2, 0.0])
    a = HistogramFilter(prior, grid=grid2, noise=noise)
    out = a.run([None, None], deltas=[d])
    b = HistogramFilter(prior, grid=grid2, noise=noise)
    b.predict(d)
    assert np.allclose(out[1].probabilities, b.probabilities)
    assert np.allclose(out[1].vertices, b.belief.vertices)


def _dense_forward_backward(prior, K, L):
    """Textbook forward-backward with dense matrices (independent reference)."""
    T = len(L)
    alpha = []
    a = prior * L[0]
    alpha.append(a / a.sum())
    for t in range(1, T):
        a = (K @ alpha[-1]) * L[t]
        alpha.append(a / a.sum())
    beta = [np.ones_like(prior)]
    for t in range(T - 2, -1, -1):
        b = K.T @ (L[t + 1] * beta[0])
        beta.insert(0, b / b.sum())
    post = [a * b for a, b in zip(alpha, beta)]
    return [p / p.sum() for p in post]


def _dense_viterbi(prior, K, L):
    T = len(L)
    with np.errstate(divide="ignore"):
        logK = np.log(K)
        d = np.log(prior) + np.log(L[0])
        back = []
        for t in range(1, T):
            cand = logK + d[None, :]
            back.append(np.argmax(cand, axis=1))
            d = cand.max(axis=1) + np.log(L[t])
    path = [int(np.argmax(d))]
    for t in range(T - 1, 0, -1):
        path.insert(0, int(back[t - 1][path[0]]))
    return np.array(path)


def test_smoother_and_viterbi_against_dense_references():
    grid = so3_grid(1)
    noise = IsotropicBingham(Q.identity(), 8.0)
    rng = np.random.default_rng(0)
    truth = Q.random(rng=rng)
    ms = [IsotropicBingham(Q.multiply(truth, Q.from_rotvec(rng.normal(size=3) * 0.3)), 6.0) for _ in range(5)]
    ms[2] = None
    hf = HistogramFilter(grid=grid, noise=noise)
    smoothed = hf.smooth(ms, None)
    K = diffusion_kernel(grid, noise, tol=1e-6).toarray()
    V = grid.vertices
    L = [np.ones(len(grid)) if m is None else m.prob(V) for m in ms]
    ref = _dense_forward_backward(np.full(len(grid), 1 / len(grid)), K, L)
    for s, r in zip(smoothed, ref):
        assert np.allclose(s.probabilities, r, rtol=1e-8, atol=1e-14)
    path = HistogramFilter(grid=grid, noise=noise).map_path(ms, None)
    ref_path = _dense_viterbi(np.full(len(grid), 1 / len(grid)), K, L)
    assert np.allclose(np.abs(np.sum(path * V[ref_path], axis=1)), 1.0)


def test_smoother_with_deltas_matches_dense_reference_in_the_moving_frame():
    grid = so3_grid(1)
    noise = IsotropicBingham(Q.identity(), 8.0)
    rng = np.random.default_rng(1)
    deltas = Q.from_rotvec(rng.normal(size=(3, 3)) * 0.3)
    ms = [IsotropicBingham(Q.random(rng=rng), 3.0) for _ in range(4)]
    hf = HistogramFilter(grid=grid, noise=noise)
    smoothed = hf.smooth(ms, deltas)
    K = diffusion_kernel(grid, noise, tol=1e-6).toarray()
    right = [Q.identity()]
    for d in deltas:
        right.append(Q.multiply(right[-1], d))
    L = [m.prob(Q.multiply(grid.vertices, r)) for m, r in zip(ms, right)]
    ref = _dense_forward_backward(np.full(len(grid), 1 / len(grid)), K, L)
    for s, r, R in zip(smoothed, ref, right):
        assert np.allclose(s.probabilities, r, rtol=1e-8, atol=1e-14)
        assert np.allclose(np.abs(np.sum(s.vertices * Q.canonical(Q.multiply(grid.vertices, R)), axis=1)), 1.0)


def test_sequence_properties(seq_broad, broad_runs):
    seq = seq_broad
    filtered, smoothed = broad_runs
    per_frame = ev.mean_angular_error(seq.measurements, seq.truth)
    e_f = ev.mean_angular_error(filtered, seq.truth)
    e_s = ev.mean_angular_error(smoothed, seq.truth)
    assert e_f < 0.7 * per_frame
    assert e_s < e_f
    ll_pf = ev.mean_log_likelihood(seq.measurements, seq.truth)
    assert ev.mean_log_likelihood(filtered, seq.truth) > ll_pf
    assert ev.mean_log_likelihood(smoothed, seq.truth) > ev.mean_log_likelihood(filtered, seq.truth)
    for b in filtered + smoothed:
        p = b.probabilities
        assert np.all(np.isfinite(p)) and np.all(p >= 0) and abs(p.sum() - 1) < 1e-12


def test_calibration_on_a_grid_that_resolves_the_likelihoods():
    # Coverage of the 50% / 90% regions, pooled over three seeded 80-frame sequences (240
    # correlated frames; one sequence alone scatters by about 0.06). Level 3 resolves the
    # likelihoods (kappa <= 60, std >= 10 degrees; mean vertex distance 3.9 degrees); on
    # level 2 (7.8 degrees) the same runs are overconfident, about 0.40 / 0.82.
    grid = so3_grid(3)
    beliefs, truths = [], []
    for seed in (0, 1, 2):
        seq = simulate_sequence(80, rng=seed, kappa_range=(10.0, 60.0), motion_kappa=150.0,
                                missing_rate=0.05, outlier_rate=0.0)
        beliefs += HistogramFilter(grid=grid, noise=seq.motion_noise).run(seq.measurements, seq.deltas)
        truths.append(seq.truth)
    cov = ev.hdr_coverage(beliefs, np.concatenate(truths), levels=(0.5, 0.9))
    assert np.all(np.abs(cov - [0.5, 0.9]) <= 0.1), cov


def test_grid_matched_noise_keeps_the_spread_over_many_steps(grid2):
    # A belief started on one cell and diffused 12 times by kappa-400 noise (narrower than
    # the level-2 spacing) spreads like the true random walk: E[theta^2] adds per step.
    from orienttrack.distributions.grid_noise import mean_squared_angle

    noise = IsotropicBingham(Q.identity(), 400.0)
    start = np.zeros(len(grid2))
    start[100] = 1.0
    spread = {}
    for match in (True, False):
        hf = HistogramFilter(GridHistogram(grid2, start), noise=noise, match_noise=match)
        for _ in range(12):
            hf.predict()
        ang = Q.angle(grid2.vertices, grid2.vertices[100])
        spread[match] = float(np.sum(hf.probabilities * ang**2))
    expected = 12 * mean_squared_angle(400.0)
    assert abs(spread[True] / expected - 1.0) < 0.1
    assert spread[False] < 0.05 * expected  # the point-sampled kernel barely moves any mass


def test_map_path_error_is_close_to_the_smoother(seq_broad, grid2, broad_runs):
    seq = seq_broad
    path = HistogramFilter(grid=grid2, noise=seq.motion_noise).map_path(seq.measurements, seq.deltas)
    e_map = float(np.mean(Q.angle(path, seq.truth)))
    assert e_map < 0.7 * ev.mean_angular_error(seq.measurements, seq.truth)


def test_lone_outlier_moves_robust_estimate_less_than_5_degrees(seq_broad, grid2):
    seq = seq_broad
    t = 30
    missing = list(seq.measurements)
    missing[t] = None
    base = HistogramFilter(grid=grid2, noise=seq.motion_noise, outlier_weight=0.05).run(missing, seq.deltas)
    hit = HistogramFilter(grid=grid2, noise=seq.motion_noise, outlier_weight=0.05).run(with_outlier(seq, t), seq.deltas)
    for k in (t, t + 1, t + 5):
        assert np.degrees(Q.angle(base[k].mean(), hit[k].mean())) < 5.0


def test_histogram_filter_agrees_with_particle_filter(seq_broad, broad_runs):
    seq = seq_broad
    filtered, _ = broad_runs
    pf = ParticleFilter(n_particles=4000, noise=seq.motion_noise, rng=0)
    particles = pf.run(seq.measurements, seq.deltas)
    gap = np.degrees(Q.angle(ev.point_estimates(filtered), ev.point_estimates(particles)))
    err = np.degrees(ev.angular_errors(filtered, seq.truth))
    assert np.median(gap) < 0.5 * np.median(err)
    # and the spreads agree: concentrations of Bingham fits within 35 % for most frames
    k_h = np.array([-np.mean(h.to_bingham().Z[:3]) for h in filtered[10:]])
    k_p = np.array([-np.mean(p.to_bingham().Z[:3]) for p in particles[10:]])
    assert np.median(np.abs(np.log(k_h / k_p))) < 0.3


def test_uniform_prior_and_histogram_prior(grid2):
    hf = HistogramFilter(grid=grid2)
    assert np.allclose(hf.probabilities, 1 / len(grid2))
    h = GridHistogram(grid2, np.arange(len(grid2)) + 1.0)
    hf = HistogramFilter(h)
    assert hf.grid == grid2 and np.allclose(hf.probabilities, h.probabilities)
    hf.predict(noise=Uniform())
    assert np.allclose(hf.probabilities, 1 / len(grid2))


def test_bad_input(grid2):
    with pytest.raises(ValueError, match="grid is required"):
        HistogramFilter(IsotropicBingham(Q.identity(), 1.0))
    with pytest.raises(TypeError, match="grid must be an orienttrack.grids.Grid"):
        HistogramFilter(grid="so3")
    with pytest.raises(TypeError, match="prior must be a Distribution"):
        HistogramFilter(prior=np.ones(3), grid=grid2)
    with pytest.raises(ValueError, match="tol must be a float"):
        HistogramFilter(grid=grid2, tol=2.0)
    hf = HistogramFilter(grid=grid2)
    with pytest.raises(TypeError, match="measurement must be a Distribution or None"):
        hf.update(np.ones(4))
    with pytest.raises(ValueError, match=r"delta must have shape \(4,\)"):
        hf.predict(np.ones((2, 4)) / 2)
    with pytest.raises(ValueError, match="frame must be 'body' or 'world'"):
        hf.predict(frame="camera")


def test_prior_on_another_grid_raises_naming_both_grids():
    from orienttrack.grids import Grid

    a = Grid(Q.random(500, rng=1), "custom", 0)
    b = Grid(Q.random(500, rng=2), "custom", 0)  # same name, level and size
    prior = GridHistogram(a, np.random.default_rng(0).random(500))
    with pytest.raises(ValueError, match=f"{a.fingerprint[:12]}.*{b.fingerprint[:12]}"):
        HistogramFilter(prior=prior, grid=b)
    f = HistogramFilter(prior=prior.on_grid(b), grid=b)
    assert f.grid == b
    same = HistogramFilter(prior=prior, grid=Grid(a.vertices, "renamed", 3))  # same content
    np.testing.assert_array_equal(same.probabilities, prior.probabilities)


@pytest.mark.parametrize("frame", ["body", "world"])
def test_predict_is_the_belief_composed_with_the_noise(grid2, frame):
    noise = IsotropicBingham(Q.identity(), 400.0)  # matched to the grid
    prior = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.2, 0.1, -0.3]), 30.0), grid2)
    f = HistogramFilter(prior=prior, noise=noise, frame=frame)
    delta = Q.from_rotvec([0.3, -0.6, 0.2])
    f.predict(delta)  # moves the frame, then diffuses
    moved = prior.rotate(right=delta) if frame == "body" else prior.rotate(left=delta)
    expected = moved.compose(noise, tol=f.tol) if frame == "body" else noise.compose(moved, tol=f.tol)
    q = Q.random(500, rng=4)
    np.testing.assert_allclose(f.belief.prob(q), expected.prob(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f.probabilities, expected.probabilities, rtol=1e-12, atol=1e-300)
    if frame == "world":
        K = moved.transition_matrix(noise, side="left", tol=f.tol)
        p = K @ moved.probabilities
        np.testing.assert_allclose(f.probabilities, p / p.sum(), rtol=1e-12)
    # and again from the moved frame (the kernels come from the content-keyed cache)
    f.predict(delta)
    twice = expected.rotate(right=delta) if frame == "body" else expected.rotate(left=delta)
    again = twice.compose(noise, tol=f.tol) if frame == "body" else noise.compose(twice, tol=f.tol)
    np.testing.assert_allclose(f.probabilities, again.probabilities, rtol=1e-12, atol=1e-300)
