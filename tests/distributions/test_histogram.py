"""GridHistogram and diffusion_kernel: density, normalisation, sampling, transforms, conversion."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats
from scipy.stats import qmc

from orienttrack import quaternion as Q
from orienttrack.distributions.base import from_dict, load
from orienttrack.distributions.bingham import Bingham, IsotropicBingham, compose_scatter
from orienttrack.distributions.diffusion_kernel import clear_diffusion_kernel_cache, diffusion_kernel
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.uniform import Uniform
from orienttrack.grids import Grid, healpix_so3_grid, so3_grid

PI2 = math.pi**2


def sobol_rotations(m, seed=0):
    """``2**m`` scrambled-Sobol rotations, uniform (Shoemake's measure-preserving map)."""
    u = qmc.Sobol(3, scramble=True, seed=seed).random_base2(m)
    a, b = np.sqrt(1.0 - u[:, 0]), np.sqrt(u[:, 0])
    t1, t2 = 2 * np.pi * u[:, 1], 2 * np.pi * u[:, 2]
    return np.stack([a * np.sin(t1), a * np.cos(t1), b * np.sin(t2), b * np.cos(t2)], axis=-1)


def qmc_integral(dist, m=18, seed=0):
    return PI2 * float(np.mean(dist.prob(sobol_rotations(m, seed))))


def brute_density(vertices, values_norm, q, k):
    """Inverse-distance interpolation by brute force over all vertices."""
    q = np.atleast_2d(q)
    ang = 2.0 * np.arccos(np.minimum(np.abs(q @ vertices.T), 1.0))
    order = np.argsort(ang, axis=1, kind="stable")[:, :k]
    d = np.take_along_axis(ang, order, axis=1)
    w = 1.0 / d
    return np.sum(w * values_norm[order], axis=1) / np.sum(w, axis=1)


unit_quat = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
).map(lambda v: np.asarray(v) / np.linalg.norm(v))


@pytest.fixture(scope="module")
def g1():
    return so3_grid(1)


@pytest.fixture(scope="module")
def g2():
    return so3_grid(2)


@pytest.fixture(scope="module")
def bingham():
    M = Q.left_matrix(Q.from_rotvec([0.3, -0.5, 0.9]))
    return Bingham(M, [-12.0, -6.0, -3.0, 0.0])


@pytest.fixture(scope="module")
def hist(g2, bingham):
    return GridHistogram.from_distribution(bingham, g2)


# ----------------------------------------------------------------- construction
def test_values_and_probabilities_normalised(g1):
    f = np.random.default_rng(0).random(len(g1))
    h = GridHistogram(g1, f)
    np.testing.assert_allclose(h.probabilities, f / f.sum(), rtol=1e-14)
    np.testing.assert_allclose(h.values, len(g1) * f / (PI2 * f.sum()), rtol=1e-14)
    assert h.probabilities.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.mean(h.values) * PI2 == pytest.approx(1.0, abs=1e-13)
    assert h.k == 4 and h.grid is g1 and len(h) == len(g1)
    assert not h.values.flags.writeable


@pytest.mark.parametrize(
    "values, err, match",
    [
        (np.ones(5), ValueError, r"values must have shape \(420,\)"),
        (-np.ones(420), ValueError, "non-negative"),
        (np.zeros(420), ValueError, "positive sum"),
        (np.r_[np.nan, np.ones(419)], ValueError, "finite"),
        ("abc", TypeError, "numeric"),
    ],
)
def test_bad_values_raise(g1, values, err, match):
    with pytest.raises(err, match=match):
        GridHistogram(g1, values)


def test_bad_grid_and_k_raise(g1):
    with pytest.raises(TypeError, match="grid must be an orienttrack.grids.Grid"):
        GridHistogram(np.eye(4), np.ones(4))
    with pytest.raises(ValueError, match="k must be between 1"):
        GridHistogram(g1, np.ones(420), k=0)
    with pytest.raises(TypeError, match="k must be an integer"):
        GridHistogram(g1, np.ones(420), k=2.5)


# --------------------------------------------------------------------- density
@pytest.mark.parametrize("k", [1, 2, 4, 7])
def test_density_matches_brute_force_idw(g1, k):
    rng = np.random.default_rng(1)
    f = rng.random(len(g1)) ** 3
    h = GridHistogram(g1, f, k=k)
    q = Q.random(300, rng=2)
    expected = brute_density(g1.vertices, h.values, q, k)
    np.testing.assert_allclose(h.prob(q), expected, rtol=1e-10)
    with np.errstate(divide="ignore"):
        np.testing.assert_allclose(h.log_prob(q), np.log(expected), rtol=1e-10)


@pytest.mark.parametrize("k", [1, 4, 8])
def test_density_next_to_vertices_matches_chord_brute_force(k):
    # random queries and queries 1e-13 to 1e-3 rad from vertices (exact hits included)
    grid = so3_grid(2)
    f = np.random.default_rng(40 + k).random(len(grid)) ** 2
    h = GridHistogram(grid, f, k=k)
    n = 4000
    rng = np.random.default_rng(41 + k)
    q = Q.random(n, rng=rng)
    near = grid.vertices[rng.integers(0, len(grid), n // 4)]
    near = near + rng.normal(size=near.shape) * 10.0 ** rng.uniform(-13, -3, size=(n // 4, 1))
    q[: n // 4] = near / np.linalg.norm(near, axis=1, keepdims=True)
    q[:50] = grid.vertices[:50]  # exact hits
    q[n // 4 : n // 2] *= -1.0
    dens = h.prob(q)
    assert np.array_equal(h.prob(-q), dens)
    assert np.array_equal(h.prob(q.reshape(2, -1, 4)), dens.reshape(2, -1))
    np.testing.assert_array_equal(dens[:50], h.values[:50])
    x = Q.as_quaternion(q)
    dot = x @ grid.vertices.T
    chord = np.linalg.norm(x[:, None, :] - np.sign(dot)[..., None] * grid.vertices[None], axis=-1)
    ang = 4.0 * np.arcsin(np.minimum(chord / 2.0, 1.0))
    order = np.argsort(ang, axis=1, kind="stable")[:, :k]
    d = np.take_along_axis(ang, order, axis=1)
    hit = d[:, 0] <= 1e-12
    w = 1.0 / np.where(hit[:, None], 1.0, d)
    expected = np.sum(w * h.values[order], axis=1) / np.sum(w, axis=1)
    expected[hit] = h.values[order[hit, 0]]
    if k == 1:
        expected = h.values[order[:, 0]]
    np.testing.assert_allclose(dens, expected, rtol=1e-8 if k > 1 else 0)


def test_density_is_the_same_whatever_came_before():
    # issue 12: after many large batches the old grid switched to a cell table whose ties
    # broke differently; now every answer is a function of the query alone
    def fresh():
        grid = Grid(so3_grid(3).vertices, "so3", 3)
        return GridHistogram(grid, np.random.default_rng(3).random(len(grid)), k=4)

    h = fresh()
    first = h.prob(so3_grid(3))  # queries exactly at vertices and the grid's own ties
    for _ in range(12):
        h.prob(Q.random(200_000, rng=9))
    np.testing.assert_array_equal(h.prob(so3_grid(3).vertices), first)
    np.testing.assert_array_equal(fresh().prob(so3_grid(3).vertices), first)
    mids = Q.normalize(so3_grid(3).vertices[:2000] + so3_grid(3).vertices[1:2001])
    np.testing.assert_array_equal(h.prob(mids), fresh().prob(mids[::-1])[::-1])


def test_exact_vertex_hit_returns_vertex_value(g1):
    f = np.random.default_rng(3).random(len(g1))
    h = GridHistogram(g1, f, k=4)
    np.testing.assert_allclose(h.prob(g1.vertices[:50]), h.values[:50], rtol=1e-12)
    np.testing.assert_allclose(h.prob(-g1.vertices[:50]), h.values[:50], rtol=1e-12)


def test_batch_shape_and_sign_invariance(hist):
    q = Q.random((3, 5, 7), rng=4)
    p = hist.prob(q)
    assert p.shape == (3, 5, 7)
    np.testing.assert_array_equal(hist.prob(-q), p)


@settings(max_examples=30, deadline=None)
@given(unit_quat)
def test_density_sign_invariant_property(q):
    h = GridHistogram(so3_grid(1), np.arange(1.0, 421.0), k=4)
    assert h.prob(q) == pytest.approx(h.prob(-q), rel=1e-12)


def test_bad_query_raises(hist):
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\)"):
        hist.prob(np.ones(3))
    with pytest.raises(ValueError, match="unit quaternions"):
        hist.log_prob([1.0, 1.0, 0.0, 0.0])


# --------------------------------------------------------------- normalisation
def test_uniform_histogram_is_uniform(g2):
    h = GridHistogram(g2, np.ones(len(g2)))
    np.testing.assert_allclose(h.prob(Q.random(100, rng=5)), 1.0 / PI2, rtol=1e-13)


@pytest.mark.parametrize("kappa", [2.0, 10.0])
def test_integral_k1_level2_within_1e3(g2, kappa):
    # Scrambled Sobol, 2^18 points; the nearest-neighbour histogram's integral is
    # Σ_i vol_i p_i, exactly 1 only for equal-area cells. Measured: 3e-7 (kappa 2), 2e-5 (kappa 10).
    d = IsotropicBingham(Q.from_rotvec([0.4, 1.0, -0.2]), kappa)
    h = GridHistogram.from_distribution(d, g2, k=1)
    assert abs(qmc_integral(h) - 1.0) < 1e-3


@pytest.mark.parametrize("kappa, bound", [(2.0, 1e-4), (10.0, 1.5e-3)])
def test_integral_k4_level2_report_and_bound(g2, kappa, bound):
    # Measured on 2^18 scrambled Sobol points: 6e-6 (kappa 2), -5e-4 (kappa 10); about -6e-3 at
    # kappa 30, where the density is no longer resolved by the 13-degree grid.
    d = IsotropicBingham(Q.from_rotvec([0.4, 1.0, -0.2]), kappa)
    h = GridHistogram.from_distribution(d, g2, k=4)
    assert abs(qmc_integral(h) - 1.0) < bound


def test_integral_rough_values_k1(g2):
    f = np.random.default_rng(6).random(len(g2))
    h = GridHistogram(g2, f, k=1)
    assert abs(qmc_integral(h) - 1.0) < 1e-3


# -------------------------------------------------------------------- sampling
def test_sample_cell_frequencies_chi_square(g1, bingham):
    # Every sample lies in its cell's Voronoi region, so the nearest-vertex counts are
    # multinomial(n, probabilities). Fixed seed; false-alarm rate of the test 1e-3.
    h = GridHistogram.from_distribution(Bingham(bingham.M, bingham.Z / 4), g1)
    n = 100_000
    s = h.sample(n, rng=7)
    assert s.shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0, atol=1e-12)
    assert np.all(s[:, 0] >= 0)
    near, _ = g1.nearest(s, k=1)
    counts = np.bincount(near[:, 0], minlength=len(g1))
    expected = n * h.probabilities
    big = expected > 5
    obs = np.r_[counts[big], counts[~big].sum()]
    exp = np.r_[expected[big], expected[~big].sum()]
    keep = exp > 0
    chi2 = np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep])
    assert stats.chi2.sf(chi2, keep.sum() - 1) > 1e-3


def test_sample_uniform_within_voronoi_cell(g1):
    # One-hot histogram: samples must be Haar-uniform within the cell. Reference: uniform
    # rotations kept when that vertex is the nearest (brute-force rejection). Two-sample KS
    # on the angle to the vertex and on one coordinate; each false alarm rate 1e-3.
    i = 17
    f = np.zeros(len(g1))
    f[i] = 1.0
    h = GridHistogram(g1, f)
    s = h.sample(20_000, rng=8)
    ref = Q.random(1_000_000, rng=9)
    near, _ = g1.nearest(ref, k=1)
    ref = ref[near[:, 0] == i]
    assert len(ref) > 1500
    v = g1.vertices[i]
    for stat_s, stat_r in [
        (Q.angle(s, v), Q.angle(ref, v)),
        (Q.to_rotvec(Q.multiply(Q.conjugate(v), s))[:, 0], Q.to_rotvec(Q.multiply(Q.conjugate(v), ref))[:, 0]),
    ]:
        assert stats.ks_2samp(stat_s, stat_r).pvalue > 1e-3
    near_s, _ = g1.nearest(s, k=1)
    assert np.all(near_s[:, 0] == i)


def test_sample_reproducible_and_rotated(hist):
    a = hist.sample(50, rng=10)
    np.testing.assert_array_equal(a, hist.sample(50, rng=10))
    L, R = Q.from_rotvec([0.1, 0.2, 0.3]), Q.from_rotvec([-1.0, 0.5, 2.0])
    b = hist.rotate(L, R).sample(50, rng=10)
    np.testing.assert_allclose(b, Q.canonical(Q.multiply(Q.multiply(L, a), R)), atol=1e-12)


def test_sample_zero_and_bad_n(hist):
    assert hist.sample(0, rng=1).shape == (0, 4)
    with pytest.raises(ValueError, match="n must be an integer >= 0"):
        hist.sample(-1)


# ------------------------------------------------------------------------ mode
def test_mode_is_largest_vertex_and_maximises_density(hist, bingham):
    m = hist.mode(refine=False)
    np.testing.assert_array_equal(m, hist.vertices[np.argmax(hist.values)])
    assert np.max(hist.prob(Q.random(20_000, rng=11))) <= hist.prob(m) * (1 + 1e-12)
    assert np.degrees(Q.angle(m, bingham.mode())) < 13.0


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([20.0, 60.0, 200.0]))
def test_refined_mode_recovers_an_off_grid_peak(seed, kappa):
    # the vertex mode is off by up to the 13-degree covering radius of the level-2 grid; the
    # quadratic fit of the log values is exact to second order for an isotropic Bingham
    mean = Q.random(rng=seed)
    h = GridHistogram.from_distribution(IsotropicBingham(mean, kappa), so3_grid(2))
    assert np.degrees(Q.angle(h.mode(), mean)) < 0.5
    assert np.degrees(Q.angle(h.mode(refine=False), mean)) < 13.0


def test_refined_mode_of_an_anisotropic_bingham():
    b = Bingham(Q.left_matrix(Q.from_rotvec([0.4, -1.1, 0.3])), [0.0, -40.0, -90.0, -150.0])
    h = GridHistogram.from_distribution(b, so3_grid(2))
    assert np.degrees(Q.angle(h.mode(), b.mode())) < 1.0


def test_refined_mode_falls_back_to_the_vertex():
    g = so3_grid(1)
    flat = GridHistogram(g, np.ones(len(g)))  # no curvature: the first vertex
    np.testing.assert_array_equal(flat.mode(), flat.mode(refine=False))
    spike = np.full(len(g), 1e-12)
    spike[7] = 1.0  # a peak narrower than the grid
    np.testing.assert_array_equal(GridHistogram(g, spike).mode(), g.vertices[7])


def test_refined_mode_commutes_with_rotate():
    h = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.2, 0.5, -0.3]), 50.0), so3_grid(2))
    L, R = Q.from_rotvec([0.3, 0.0, -0.4]), Q.from_rotvec([0.0, 1.2, 0.1])
    np.testing.assert_allclose(h.rotate(L, R).mode(), Q.canonical(Q.multiply(Q.multiply(L, h.mode()), R)),
                               atol=1e-12)


# ------------------------------------------------------------------- transforms
@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rotate_is_exact_pushforward(seed):
    # random (not hand-picked) rotations: at symmetric points the k-th neighbour can tie,
    # and rounding in the pull-back may then break the tie differently
    left, right, q = Q.random(3, rng=seed)
    h = GridHistogram(so3_grid(1), np.random.default_rng(0).random(420) ** 2)
    r = h.rotate(left=left, right=right)
    assert r.prob(Q.multiply(Q.multiply(left, q), right)) == pytest.approx(h.prob(q), rel=1e-9)


def test_rotate_vertices_mode_and_composition(hist):
    L, R = Q.from_rotvec([0.3, 0.0, -0.4]), Q.from_rotvec([0.0, 1.2, 0.1])
    r = hist.rotate(L, R)
    np.testing.assert_allclose(r.vertices, Q.canonical(Q.multiply(Q.multiply(L, hist.vertices), R)), atol=1e-13)
    np.testing.assert_array_equal(r.values, hist.values)
    np.testing.assert_allclose(r.prob(r.vertices[:20]), hist.values[:20], rtol=1e-10)
    np.testing.assert_allclose(r.mode(), Q.canonical(Q.multiply(Q.multiply(L, hist.mode()), R)), atol=1e-13)
    # rotating twice equals rotating by the product; inverse rotation restores the density
    L2 = Q.from_rotvec([1.0, 1.0, 0.0])
    q = Q.random(30, rng=12)
    np.testing.assert_allclose(r.rotate(L2).prob(q), hist.rotate(Q.multiply(L2, L), R).prob(q), rtol=1e-10)
    back = r.rotate(Q.conjugate(L), Q.conjugate(R))
    np.testing.assert_allclose(back.prob(q), hist.prob(q), rtol=1e-9)


def test_rotate_accepts_scipy_and_rejects_bad(hist):
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_rotvec([0.2, 0.0, 0.0])
    q = Q.random(5, rng=13)
    np.testing.assert_allclose(hist.rotate(left=rot).prob(q), hist.rotate(left=Q.from_scipy(rot)).prob(q))
    with pytest.raises(ValueError, match="left must be a single rotation"):
        hist.rotate(left=Q.random(2, rng=0))


def test_on_grid_exact_for_grid_symmetry(g1):
    # A rotation of the binary icosahedral group maps the 600-cell grid onto itself, so the
    # re-tabulated histogram is exact at the vertices.
    f = np.random.default_rng(14).random(len(g1))
    h = GridHistogram(g1, f)
    g = so3_grid(0).vertices[7]
    r = h.rotate(left=g).on_grid()
    assert r.grid is g1
    np.testing.assert_allclose(r.prob(g1.vertices), h.rotate(left=g).prob(g1.vertices), rtol=1e-9)


# --------------------------------------------------------------------- products
def test_multiply_uniform_is_identity(hist):
    assert hist.multiply(Uniform()) is hist
    assert Uniform().multiply(hist) is hist


def test_multiply_pointwise_on_grid(hist, g2):
    other = IsotropicBingham(Q.from_rotvec([0.2, -0.1, 0.5]), 4.0)
    prod = hist.multiply(other)
    expected = hist.values * other.prob(g2.vertices)
    np.testing.assert_allclose(prod.probabilities, expected / expected.sum(), rtol=1e-12)
    # Bingham.multiply(histogram) is routed to the histogram
    routed = other.multiply(hist)
    assert isinstance(routed, GridHistogram)
    np.testing.assert_allclose(routed.probabilities, prod.probabilities, rtol=1e-12)


def test_multiply_histogram_on_other_grid(hist, g1):
    other = GridHistogram(g1, np.random.default_rng(15).random(len(g1)))
    prod = hist.multiply(other)
    expected = hist.values * other.prob(hist.vertices)
    np.testing.assert_allclose(prod.probabilities, expected / expected.sum(), rtol=1e-12)


def test_multiply_histogram_same_grid(g1):
    rng = np.random.default_rng(21)
    a, b = GridHistogram(g1, rng.random(len(g1))), GridHistogram(g1, rng.random(len(g1)))
    prod = a.multiply(b)
    expected = a.values * b.prob(g1.vertices)  # the interpolant at its own vertices
    np.testing.assert_allclose(prod.probabilities, expected / expected.sum(), rtol=1e-10)
    L = Q.from_rotvec([0.3, 0.2, 0.1])
    rot = a.rotate(L).multiply(b.rotate(L))
    np.testing.assert_allclose(rot.probabilities, prod.probabilities, rtol=1e-12)
    mixed = a.rotate(L).multiply(b)  # different supports: evaluated through b's interpolant
    expected = a.values * b.prob(a.rotate(L).vertices)
    np.testing.assert_allclose(mixed.probabilities, expected / expected.sum(), rtol=1e-12)


def test_multiply_zero_everywhere_raises(g1):
    f1, f2 = np.zeros(len(g1)), np.zeros(len(g1))
    f1[:10], f2[100:110] = 1.0, 1.0
    with pytest.raises(ValueError, match="zero at every grid vertex"):
        GridHistogram(g1, f1, k=1).multiply(GridHistogram(g1, f2, k=1))
    with pytest.raises(TypeError, match="other must be a Distribution"):
        GridHistogram(g1, f1).multiply(3.0)


def test_multiply_underflow_handled_in_log_space(g2):
    a = IsotropicBingham(Q.identity(), 50.0)
    b = IsotropicBingham(Q.from_rotvec([0.0, 0.0, 1.5]), 50.0)
    prod = GridHistogram.from_distribution(a, g2).multiply(b)
    assert np.all(np.isfinite(prod.values))
    assert np.degrees(Q.angle(prod.mode(), Q.from_rotvec([0.0, 0.0, 0.75]))) < 13.0  # covering radius


# ---------------------------------------------------------- composition, kernel
def test_kernel_columns_stochastic_and_cached(g2):
    clear_diffusion_kernel_cache()
    noise = IsotropicBingham(Q.identity(), 200.0)
    T = diffusion_kernel(g2, noise)
    assert isinstance(T, sp.csr_matrix) and T.shape == (3240, 3240)
    np.testing.assert_allclose(np.asarray(T.sum(axis=0)).ravel(), 1.0, rtol=1e-12)
    assert T.nnz < 0.2 * 3240**2
    assert diffusion_kernel(g2, IsotropicBingham(Q.identity(), 200.0)) is T
    # identity-mean isotropic noise is conjugation invariant: left and right kernels coincide
    assert diffusion_kernel(g2, noise, side="left") is T


def test_kernel_sparse_search_matches_dense(g1):
    # a mixture of the noise with a Uniform has a density proportional to the noise plus a
    # constant; with weight 0 on the uniform it is the noise itself, evaluated densely
    noise = IsotropicBingham(Q.from_rotvec([0.3, -0.2, 0.1]), 60.0)
    for side in ("right", "left"):
        sparse = diffusion_kernel(g1, noise, side=side, tol=1e-6)
        dense = diffusion_kernel(g1, Mixture([noise, Uniform()], [1.0, 0.0]), side=side, tol=1e-6)
        assert abs(sparse - dense).max() < 1e-13
        assert sparse.nnz == dense.nnz


def test_kernel_of_bingham_mixture_is_weighted_sum(g1):
    a = IsotropicBingham(Q.identity(), 80.0)
    b = IsotropicBingham(Q.from_rotvec([0.0, 0.0, 0.5]), 30.0)
    T = diffusion_kernel(g1, Mixture([a, b], [0.25, 0.75]))
    ref = 0.25 * diffusion_kernel(g1, a) + 0.75 * diffusion_kernel(g1, b)
    assert abs(T - ref).max() < 1e-15
    np.testing.assert_allclose(np.asarray(T.sum(axis=0)).ravel(), 1.0, rtol=1e-12)


def test_kernel_entries_are_noise_density(g1):
    noise = Bingham(Q.left_matrix(Q.from_rotvec([0.5, 0.5, 0.0])), [-40.0, -30.0, -20.0, 0.0])
    T = diffusion_kernel(g1, noise, side="right", tol=1e-10).toarray()
    V = g1.vertices
    ref = noise.prob(Q.multiply(Q.conjugate(V)[None, :, :], V[:, None, :]))  # [i, j] = p(v_j* v_i)
    ref = np.where(ref >= ref.max(axis=0, keepdims=True) * 1e-10, ref, 0.0)
    ref /= ref.sum(axis=0, keepdims=True)
    np.testing.assert_allclose(T, ref, atol=1e-14)


def test_compose_matches_exact_scatter(hist):
    # The scatter of q_a ⊗ q_b is bilinear in the two scatters (exact identity).
    noise = IsotropicBingham(Q.from_rotvec([0.1, 0.0, 0.2]), 80.0)
    out = hist.compose(noise)
    assert isinstance(out, GridHistogram) and out.grid is hist.grid
    np.testing.assert_allclose(out.scatter(), compose_scatter(hist.scatter(), noise.scatter()), atol=2e-3)
    left = noise.compose(hist)  # the histogram rule, world-frame side
    assert isinstance(left, GridHistogram)
    np.testing.assert_allclose(left.scatter(), compose_scatter(noise.scatter(), hist.scatter()), atol=2e-3)


def test_compose_rotated_histogram_is_consistent(hist):
    # (L X R) ⊗ w = L (X ⊗ R w R*) R
    L, R = Q.from_rotvec([0.5, 0.1, -0.3]), Q.from_rotvec([0.0, -0.7, 0.4])
    noise = IsotropicBingham(Q.from_rotvec([0.2, 0.1, 0.0]), 100.0)
    a = hist.rotate(L, R).compose(noise)
    b = hist.compose(noise.rotate(left=R, right=Q.conjugate(R))).rotate(L, R)
    q = Q.random(50, rng=16)
    np.testing.assert_allclose(a.prob(q), b.prob(q), rtol=1e-10)
    # w ⊗ (L X R) = L (L* w L ⊗ X) R
    c = noise.compose(hist.rotate(L, R))
    d = noise.rotate(left=Q.conjugate(L), right=L).compose(hist).rotate(L, R)
    np.testing.assert_allclose(c.prob(q), d.prob(q), rtol=1e-10)


def test_compose_with_grid_matched_noise_commutes_with_rotation():
    # issue 13: a rotated histogram's compose discarded the grid-matched noise
    grid = so3_grid(2)
    h = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.3, 0.1, 0.0]), 20.0), grid)
    w = IsotropicBingham(Q.identity(), 400.0)  # narrower than the grid: it gets matched
    R = Q.from_rotvec([0.2, -0.4, 0.9])
    a = h.compose(w).rotate(right=R)
    b = h.rotate(right=R).compose(w)
    q = Q.random(2000, rng=3)
    np.testing.assert_allclose(b.prob(q), a.prob(q), rtol=1e-10)
    unmatched = h.rotate(right=R).compose(w, match_noise=False)
    gap = np.max(np.abs(unmatched.probabilities - b.probabilities))
    assert gap > 0.05 * b.probabilities.max()  # the old code returned this one
    L = Q.from_rotvec([-0.5, 0.3, 0.2])
    c = w.compose(h.rotate(left=L))
    d = w.compose(h).rotate(left=L)
    np.testing.assert_allclose(c.prob(q), d.prob(q), rtol=1e-10)


def test_transition_matrix_is_what_compose_applies(hist):
    noise = IsotropicBingham(Q.identity(), 150.0)
    R = Q.from_rotvec([0.1, 0.5, -0.2])
    h = hist.rotate(right=R)
    K = h.transition_matrix(noise)
    np.testing.assert_allclose(h.compose(noise).probabilities, K @ h.probabilities / (K @ h.probabilities).sum(),
                               rtol=1e-14)
    with pytest.raises(ValueError, match="side must be"):
        h.transition_matrix(noise, side="up")


def test_transition_matrix_of_a_rotated_histogram_conjugates_the_noise(hist):
    # (X R) ⊗ w = (X ⊗ R w R*) R: the kernel on the base grid is that of the conjugated
    # noise; an isotropic noise about the identity is its own conjugate (same cached kernel)
    R = Q.from_rotvec([0.4, -0.2, 0.7])
    h = hist.rotate(right=R)
    off = IsotropicBingham(Q.from_rotvec([0.2, 0.1, 0.0]), 60.0)
    K = h.transition_matrix(off, tol=1e-6)
    ref = diffusion_kernel(hist.grid, off.rotate(left=R, right=Q.conjugate(R)), tol=1e-6)
    np.testing.assert_allclose(K.toarray(), ref.toarray(), rtol=1e-12, atol=1e-15)
    centred = IsotropicBingham(Q.identity(), 60.0)
    assert h.transition_matrix(centred, tol=1e-6) is hist.transition_matrix(centred, tol=1e-6)
    np.testing.assert_allclose(
        h.transition_matrix(centred, tol=1e-6).toarray(),
        diffusion_kernel(hist.grid, centred.rotate(left=R, right=Q.conjugate(R)), tol=1e-6).toarray(),
        rtol=1e-12, atol=1e-15)
    for bad, err in ((0.0, ValueError), (1.5, ValueError), ("1e-6", TypeError), (True, TypeError)):
        with pytest.raises(err, match="tol must"):
            h.transition_matrix(centred, tol=bad)


def test_assemble_is_the_validated_construction_without_the_checks(hist):
    L, R = Q.canonical(Q.from_rotvec([0.3, 0.0, -0.4])), Q.canonical(Q.from_rotvec([0.0, 1.2, 0.1]))
    p = np.array(hist.probabilities)
    a = GridHistogram.assemble(hist.grid, p, hist.k, L, R)
    b = GridHistogram(hist.grid, p, k=hist.k).rotate(left=L, right=R)
    np.testing.assert_array_equal(a.probabilities, b.probabilities)
    np.testing.assert_array_equal(a.left, b.left)
    np.testing.assert_array_equal(a.right, b.right)
    q = Q.random(200, rng=21)
    np.testing.assert_array_equal(a.prob(q), b.prob(q))
    assert not a.probabilities.flags.writeable
    plain = GridHistogram.assemble(hist.grid, p, hist.k, Q.identity(), Q.identity())
    np.testing.assert_array_equal(plain.vertices, hist.vertices)


def test_compose_with_uniform_and_bad(hist):
    assert isinstance(hist.compose(Uniform()), Uniform)
    with pytest.raises(TypeError, match="other must be a Distribution"):
        hist.compose("noise")


def test_compose_very_narrow_noise_moves_to_nearest_vertex(g1):
    f = np.random.default_rng(17).random(len(g1))
    h = GridHistogram(g1, f)
    noise = IsotropicBingham(Q.identity(), 1e7)
    out = h.compose(noise, match_noise=False)  # the point-sampled kernel: the identity
    np.testing.assert_allclose(out.probabilities, h.probabilities, rtol=1e-12)
    # the grid-matched kernel moves just enough mass for the noise's E[theta^2] (~6e-7 rad^2)
    matched = h.compose(noise)
    assert np.abs(matched.probabilities - h.probabilities).sum() < 1e-5


def test_compose_matches_the_spread_of_a_noise_the_grid_does_not_resolve(g2):
    # a point mass diffused by a narrow noise: the histogram's mean squared angle from the
    # mass's vertex is the noise's E[theta^2] with matching, far less without
    from orienttrack.distributions.grid_noise import mean_squared_angle

    src = 100
    values = np.full(len(g2), 1e-300)
    values[src] = 1.0
    h = GridHistogram(g2, values)
    noise = IsotropicBingham(Q.identity(), 400.0)  # E[theta^2] = 49 deg^2, level-2 spacing ~13 deg
    theta2 = Q.angle(g2.vertices, g2.vertices[src]) ** 2
    spread = {m: float(np.sum(h.compose(noise, match_noise=m).probabilities * theta2)) for m in (True, False)}
    assert spread[True] == pytest.approx(mean_squared_angle(400.0), rel=0.1)
    assert spread[False] < 0.1 * mean_squared_angle(400.0)
    with pytest.raises(TypeError, match="match_noise must be a bool"):
        h.compose(noise, match_noise=1)


def test_kernel_bad_arguments(g1):
    noise = IsotropicBingham(Q.identity(), 10.0)
    with pytest.raises(ValueError, match="side must be 'right' or 'left'"):
        diffusion_kernel(g1, noise, side="up")
    with pytest.raises(ValueError, match=r"tol must lie in \(0, 1\)"):
        diffusion_kernel(g1, noise, tol=0.0)
    with pytest.raises(TypeError, match="noise must be a Distribution"):
        diffusion_kernel(g1, 3.0)
    with pytest.raises(TypeError, match="grid must be"):
        diffusion_kernel(np.eye(4), noise)


# ------------------------------------------------------------------ conversions
def test_bingham_histogram_bingham_round_trip(g2, bingham):
    fit = GridHistogram.from_distribution(bingham, g2).to_bingham()
    assert np.degrees(Q.angle(fit.mode(), bingham.mode())) < 1.0
    np.testing.assert_allclose(fit.Z, bingham.Z, rtol=0.05, atol=0.2)


def test_isotropic_round_trip_kappa(g2):
    d = IsotropicBingham(Q.from_rotvec([1.0, 0.2, 0.3]), 20.0)
    fit = GridHistogram.from_distribution(d, g2).to_bingham()
    np.testing.assert_allclose(fit.Z[:3], -20.0, rtol=0.05)
    assert np.degrees(Q.angle(fit.mode(), d.mode())) < 1.0


def test_to_histogram_from_base_class(g1, bingham):
    h = bingham.to_histogram(g1, k=2)
    assert isinstance(h, GridHistogram) and h.k == 2
    np.testing.assert_allclose(h.probabilities, bingham.prob(g1.vertices) / bingham.prob(g1.vertices).sum(), rtol=1e-12)


def test_from_distribution_very_concentrated(g1):
    mean = Q.from_rotvec([0.3, 0.2, -0.1])
    h = GridHistogram.from_distribution(IsotropicBingham(mean, 1e6), g1)
    assert np.all(np.isfinite(h.values))
    near, _ = g1.nearest(mean, k=1)
    np.testing.assert_array_equal(h.mode(), g1.vertices[near[0]])


def test_from_distribution_bad(g1):
    with pytest.raises(TypeError, match="dist must be a Distribution"):
        GridHistogram.from_distribution(np.ones(3), g1)


# ---------------------------------------------------------------- serialisation
def _same(a, b):
    q = Q.random(40, rng=18)
    np.testing.assert_allclose(a.prob(q), b.prob(q), rtol=1e-13)
    assert a.k == b.k and a.grid == b.grid
    np.testing.assert_allclose(a.probabilities, b.probabilities, rtol=1e-14)


def test_dict_round_trip_library_grid(hist):
    d = hist.to_dict()
    assert "vertices" not in d["state"]["grid"]
    _same(from_dict(d), hist)
    r = hist.rotate(Q.from_rotvec([0.1, 0.2, 0.3]))
    _same(from_dict(r.to_dict()), r)


def test_save_load_round_trip_custom_grid(tmp_path):
    g = Grid(Q.random(500, rng=19), name="random", level=0)
    h = GridHistogram(g, np.random.default_rng(20).random(500), k=3)
    path = h.save(tmp_path / "hist.npz")
    back = load(path)
    np.testing.assert_allclose(back.grid.vertices, g.vertices, rtol=0, atol=1e-15)
    _same(back, h)


def test_healpix_histogram_round_trip(tmp_path):
    g = healpix_so3_grid(0)
    h = GridHistogram(g, np.arange(1.0, 73.0), k=1)
    d = h.to_dict()
    assert "vertices" not in d["state"]["grid"]
    _same(load(h.save(tmp_path / "h")), h)


@pytest.mark.parametrize("k", [1, 4])
def test_log_prob_unit_is_log_prob_without_the_checks(k):
    base = GridHistogram.from_distribution(IsotropicBingham(Q.from_rotvec([0.3, -0.2, 0.1]), 30.0), so3_grid(1))
    h = GridHistogram(base.grid, base.probabilities, k=k).rotate(left=Q.from_rotvec([0.1, 0.0, 0.2]),
                                                                 right=Q.from_rotvec([0.0, -0.3, 0.1]))
    q = np.ascontiguousarray(Q.random(700, rng=5))
    np.testing.assert_array_equal(h.log_prob_unit(q), h.log_prob(q))
    np.testing.assert_allclose(np.exp(h.log_prob(q)), h.prob(q), rtol=1e-13)
    b = Bingham(Q.left_matrix(Q.random(rng=6)), [-40.0, -10.0, -3.0, 0.0])  # the default: log_prob itself
    np.testing.assert_array_equal(b.log_prob_unit(q), b.log_prob(q))
