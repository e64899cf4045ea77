"""Particles: kernel density estimate, normalisation, sampling, Bayes reweighting, transforms."""

import math

import numpy as np
from scipy.special import logsumexp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from quadrature import integrate
from scipy import stats

from orienttrack import quaternion as Q
from orienttrack.distributions.base import from_dict, load
from orienttrack.distributions.bingham import Bingham, IsotropicBingham, compose_scatter
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.particles import Particles, rule_of_thumb_bandwidth
from orienttrack.distributions.uniform import Uniform
from orienttrack.grids import so3_grid



def brute_kde(quats, weights, kappa, q):
    """Σ_i w_i IsotropicBingham(q_i, kappa).prob(q), one component at a time."""
    return sum(w * IsotropicBingham(p, kappa).prob(q) for p, w in zip(quats, weights))


@pytest.fixture(scope="module")
def source():
    M = Q.left_matrix(Q.from_rotvec([0.3, -0.5, 0.9]))
    return Bingham(M, [-40.0, -25.0, -10.0, 0.0])


@pytest.fixture(scope="module")
def cloud(source):
    q = source.sample(400, rng=0)
    w = np.random.default_rng(1).random(400)
    return Particles(q, w)


# ----------------------------------------------------------------- construction
def test_weights_normalised_and_signs_canonical():
    q = Q.random(10, rng=2)
    q[::2] *= -1
    p = Particles(q, np.arange(1.0, 11.0))
    np.testing.assert_allclose(p.weights, np.arange(1.0, 11.0) / 55.0, rtol=1e-14)
    np.testing.assert_allclose(p.quats, Q.canonical(q))
    assert len(p) == 10 and not p.weights.flags.writeable
    np.testing.assert_allclose(Particles(q).weights, 0.1)


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        ({"quats": np.ones((3, 3))}, ValueError, r"quats must have shape \(\.\.\., 4\)"),
        ({"quats": np.ones((3, 4))}, ValueError, "unit quaternions"),
        ({"quats": np.zeros((0, 4))}, ValueError, "n >= 1"),
        ({"weights": np.ones(4)}, ValueError, r"weights must have shape \(5,\)"),
        ({"weights": -np.ones(5)}, ValueError, "non-negative"),
        ({"weights": np.zeros(5)}, ValueError, "positive sum"),
        ({"weights": np.r_[np.inf, np.ones(4)]}, ValueError, "finite"),
        ({"bandwidth": -1.0}, ValueError, "bandwidth must be > 0"),
        ({"bandwidth": "wide"}, TypeError, "bandwidth must be a real number"),
    ],
)
def test_bad_input_raises(kwargs, err, match):
    args = {"quats": Q.random(5, rng=3)}
    args.update(kwargs)
    with pytest.raises(err, match=match):
        Particles(**args)


# --------------------------------------------------------------------- density
def test_kde_matches_brute_force(cloud):
    q = np.concatenate([Q.random(50, rng=4), cloud.quats[:20]])
    expected = brute_kde(cloud.quats, cloud.weights, cloud.bandwidth, q)
    np.testing.assert_allclose(cloud.prob(q), expected, rtol=1e-10)
    np.testing.assert_allclose(cloud.prob(-q), expected, rtol=1e-10)


def test_sparse_path_matches_dense_and_far_queries_finite():
    # many particles and a narrow kernel: the per-query range search is taken; queries far
    # from every particle still get their exact (tiny) density
    p = Particles(Q.random(6000, rng=5), np.random.default_rng(5).random(6000), bandwidth=5000.0)
    near = Q.multiply(p.quats[:500], Q.from_rotvec(0.02 * np.random.default_rng(6).standard_normal((500, 3))))
    q = np.concatenate([near, Q.random(500, rng=7)])
    lp = p.log_prob(q)
    assert np.all(np.isfinite(lp))
    # every (query, particle) term summed in log space, from the public parameters only
    c = q @ p.quats.T
    log_kernel_peak = math.log(2.0) - IsotropicBingham(Q.identity(), p.bandwidth).log_normalizer
    dense = logsumexp(np.log(p.weights) + p.bandwidth * (c * c - 1.0), axis=1) + log_kernel_peak
    np.testing.assert_allclose(lp, dense, rtol=1e-12, atol=1e-9)
    expected = brute_kde(p.quats[:40], p.weights[:40], 5000.0, q[:40])  # sanity of the dense sum
    # the kernel sum works from kappa((p·q)^2 - 1), exact to about kappa * 1e-16 relative
    assert np.all(np.exp(dense[:40]) >= expected * (1 - 1e-10))


def test_log_prob_batch_shape(cloud):
    q = Q.random((2, 3, 5), rng=8)
    assert cloud.log_prob(q).shape == (2, 3, 5)
    with pytest.raises(ValueError, match="unit quaternions"):
        cloud.prob([1.0, 1.0, 0.0, 0.0])


@pytest.mark.parametrize("kappa", [20.0, 200.0])
def test_kde_integrates_to_one(cloud, kappa):
    # tensor Gauss-Legendre quadrature in exponential coordinates around the mean, radial
    # nodes split at 1 rad; the kernels themselves are normalised by bingham_log_normalizer
    p = Particles(cloud.quats, cloud.weights, bandwidth=kappa)
    total = integrate(p, centre=p.mean(), r_split=1.0, n_radial=60, n_polar=40, n_azimuth=80)
    assert total == pytest.approx(1.0, rel=1e-3)


# ------------------------------------------------------------------- bandwidth
def test_rule_of_thumb_formula(cloud):
    q, w = cloud.quats, cloud.weights
    mean = Q.average(q, w)
    sigma2 = np.sum(w * np.sum(Q.to_rotvec(Q.multiply(Q.conjugate(mean), q)) ** 2, axis=1)) / 3
    n_eff = 1 / np.sum(w**2)
    h = math.sqrt(sigma2) * (4 / (5 * n_eff)) ** (1 / 7)
    assert cloud.bandwidth == pytest.approx(2 / h**2, rel=1e-12)
    assert rule_of_thumb_bandwidth(q, w) == pytest.approx(cloud.bandwidth, rel=1e-12)
    assert Particles(q, w, bandwidth=33.0).bandwidth == 33.0


def test_identical_particles_have_finite_bandwidth():
    p = Particles(np.tile(Q.from_rotvec([0.1, 0.2, 0.3]), (5, 1)))
    assert math.isfinite(p.bandwidth) and p.bandwidth > 0
    assert np.isfinite(p.log_prob(p.quats[0]))


# -------------------------------------------------------------------- sampling
def test_resampling_frequencies_chi_square():
    # fixed seed; false-alarm rate of the test 1e-3
    w = np.arange(1.0, 11.0)
    q = Q.random(10, rng=9)
    p = Particles(q, w)
    s = p.sample(50_000, rng=10)
    idx = np.argmax(np.abs(s @ p.quats.T), axis=1)
    counts = np.bincount(idx, minlength=10)
    assert stats.chisquare(counts, 50_000 * p.weights).pvalue > 1e-3


def test_smooth_sampling_follows_kernel():
    # one particle: smoothed draws are the isotropic Bingham kernel itself. Two-sample KS on
    # the rotation angle against the Bingham sampler (false-alarm rate 1e-3) and a kappa fit.
    mean = Q.from_rotvec([0.5, -0.2, 0.1])
    p = Particles(mean[None, :], bandwidth=50.0)
    s = p.sample(20_000, rng=11, smooth=True)
    ref = IsotropicBingham(mean, 50.0).sample(20_000, rng=12)
    assert stats.ks_2samp(Q.angle(s, mean), Q.angle(ref, mean)).pvalue > 1e-3
    assert IsotropicBingham.fit(s, mode=mean).kappa == pytest.approx(50.0, rel=0.05)


def test_sample_reproducible_and_resample(cloud):
    np.testing.assert_array_equal(cloud.sample(20, rng=13), cloud.sample(20, rng=13))
    r = cloud.resample(rng=14)
    assert len(r) == len(cloud)
    np.testing.assert_allclose(r.weights, 1 / len(cloud))
    with pytest.raises(ValueError, match="n must be an integer >= 0"):
        cloud.sample(-1)


# ---------------------------------------------------------------- summaries
def test_effective_sample_size_mean_and_fit(source):
    q = source.sample(20_000, rng=15)
    p = Particles(q)
    assert p.effective_sample_size() == pytest.approx(20_000)
    w = np.zeros(20_000)
    w[:4] = 1.0
    assert Particles(q, w).effective_sample_size() == pytest.approx(4.0)
    assert np.degrees(Q.angle(p.mean(), source.mode())) < 1.0
    fit = p.to_bingham()
    assert np.degrees(Q.angle(fit.mode(), source.mode())) < 1.0
    np.testing.assert_allclose(fit.Z, source.Z, rtol=0.05, atol=0.5)


def test_mode_near_source_mode(source):
    p = Particles(source.sample(3000, rng=16))
    assert np.degrees(Q.angle(p.mode(), source.mode())) < 8.0
    m = p.mode(candidates=10)
    assert any(np.allclose(m, x) for x in p.quats)


# ------------------------------------------------------------------- transforms
@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rotate_is_exact_pushforward(seed):
    left, right, q = Q.random(3, rng=seed)
    p = Particles(Q.random(30, rng=0), np.arange(1.0, 31.0))
    r = p.rotate(left=left, right=right)
    assert r.bandwidth == pytest.approx(p.bandwidth, rel=1e-9)
    assert r.prob(Q.multiply(Q.multiply(left, q), right)) == pytest.approx(p.prob(q), rel=1e-9)


def test_compose_right_and_left(cloud):
    noise = IsotropicBingham(Q.from_rotvec([0.1, 0.0, 0.2]), 30.0)
    big = Particles(cloud.sample(40_000, rng=17))
    right = big.compose(noise, rng=18)
    np.testing.assert_allclose(right.weights, big.weights)
    S = compose_scatter(_scatter(big), noise.scatter())
    np.testing.assert_allclose(_scatter(right), S, atol=1e-2)
    left = noise.compose(big)  # the particles rule, world-frame side
    assert isinstance(left, Particles)
    np.testing.assert_allclose(_scatter(left), compose_scatter(noise.scatter(), _scatter(big)), atol=1e-2)
    # same seed, same draws
    np.testing.assert_array_equal(big.compose(noise, rng=3).quats, big.compose(noise, rng=3).quats)
    assert isinstance(big.compose(Uniform()), Uniform)
    with pytest.raises(TypeError, match="other must be a Distribution"):
        big.compose(np.eye(4))


def _scatter(p):
    return np.einsum("n,ni,nj->ij", p.weights, p.quats, p.quats)


def test_multiply_is_bayes_reweighting(cloud):
    lik = IsotropicBingham(Q.from_rotvec([0.2, 0.1, -0.3]), 5.0)
    post = cloud.multiply(lik)
    w = cloud.weights * lik.prob(cloud.quats)
    np.testing.assert_allclose(post.weights, w / w.sum(), rtol=1e-12)
    assert cloud.multiply(Uniform()) is cloud
    routed = lik.multiply(cloud)
    assert isinstance(routed, Particles)
    np.testing.assert_allclose(routed.weights, post.weights, rtol=1e-12)


def test_multiply_by_histogram_and_zero_weights_raise():
    g = so3_grid(1)
    f = np.zeros(len(g))
    f[0] = 1.0
    h = GridHistogram(g, f, k=1)
    near_vertex = Q.multiply(g.vertices[0], Q.from_rotvec([0.01, 0.0, 0.0]))
    far = Q.multiply(g.vertices[0], Q.from_rotvec([0.0, 2.0, 0.0]))
    p = Particles(np.stack([near_vertex, far]))
    post = p.multiply(h)
    np.testing.assert_allclose(post.weights, [1.0, 0.0])
    with pytest.raises(ValueError, match="every particle zero weight"):
        Particles(far[None, :]).multiply(h)


# ---------------------------------------------------------------- serialisation
@pytest.mark.parametrize("bandwidth", [None, 42.0])
def test_round_trips(cloud, tmp_path, bandwidth):
    p = Particles(cloud.quats, cloud.weights, bandwidth=bandwidth)
    q = Q.random(20, rng=19)
    for back in (from_dict(p.to_dict()), load(p.save(tmp_path / "p.npz"))):
        assert isinstance(back, Particles)
        np.testing.assert_array_equal(back.quats, p.quats)
        np.testing.assert_allclose(back.weights, p.weights, rtol=1e-15)
        assert back.bandwidth == pytest.approx(p.bandwidth, rel=1e-14)
        np.testing.assert_allclose(back.prob(q), p.prob(q), rtol=1e-12)
