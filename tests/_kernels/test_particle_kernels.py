"""The particle-filter and density kernels against closed forms and independent samplers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from orienttrack import quaternion as Q
from orienttrack._kernels import density
from orienttrack._kernels import particles as K
from orienttrack.distributions.bingham import Bingham

def _table(cdf, values):
    """The kernels' inverse-CDF table ``(nodes, lookup)`` of ``values`` at ``cdf``."""
    return K.inverse_cdf_table(cdf, values)


def _chi3_table():
    """Inverse CDF of a chi-3 radius from scipy's CDF, 8,193 radii in [0, 12]."""
    r = np.linspace(0.0, 12.0, 8193)
    cdf = np.maximum.accumulate(stats.chi(3).cdf(r))
    return _table(cdf / cdf[-1], r)


def _axes(u, v):
    """The unit axes the predict kernel draws from uniforms ``u`` (z) and ``v`` (azimuth).

    A half-turn noise table (``t = sin^2(theta/2) = 1`` at every draw) about the identity makes
    the kernel's output ``(0, axis)``: its vector part is the axis."""
    n = len(v)
    uniforms = np.ascontiguousarray(np.stack([np.full(n, 0.5), np.broadcast_to(u, n), v], axis=1))
    out = np.empty((n, 4))
    half_turn = _table(np.array([0.0, 1.0]), np.array([1.0, 1.0]))
    K.predict_isotropic(np.tile(Q.identity(), (n, 1)), uniforms, *half_turn, Q.identity(), True, out)
    assert np.all(out[:, 0] == 0.0)
    return out[:, 1:]


def test_uniform_axis_matches_cos_and_sin_of_the_azimuth():
    v = np.concatenate([np.linspace(0.0, 1.0, 4001, endpoint=False), [0.125, 0.375, 0.5, 0.625, 0.875, 1 - 1e-16],
                        np.random.default_rng(0).random(2000)])
    got = _axes(0.5, v)  # u = 1/2: z = 0, r = 1
    # (the reference rounds 2 pi v to about 4e-16 itself)
    np.testing.assert_allclose(got[:, 0], np.cos(2 * np.pi * v), rtol=0, atol=1e-15)
    np.testing.assert_allclose(got[:, 1], np.sin(2 * np.pi * v), rtol=0, atol=1e-15)
    assert np.all(got[:, 2] == 0.0)
    # z = 2u - 1 and r = sqrt(1 - z^2) (z within the kernel's final normalisation, 1 ulp)
    for u in (0.0, 1e-12, 0.25, 0.7, 1 - 1e-12):
        x, y, z = _axes(u, np.array([0.3]))[0]
        assert abs(z - (2 * u - 1)) <= np.spacing(abs(2 * u - 1))
        assert np.hypot(np.hypot(x, y), z) == pytest.approx(1.0, abs=4e-16)


def test_roughening_steps_are_standard_normal_rotation_vectors():
    n, scale = 60_000, 1e-3
    idx = np.zeros(n, dtype=np.int64)
    out = np.empty((n, 4))
    K.roughen(Q.identity()[None], idx, np.random.default_rng(2).random((n, 3)), *_chi3_table(), scale, out, np.empty(n))
    e = Q.to_rotvec(out) / scale
    np.testing.assert_allclose(e.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose(np.cov(e.T), np.eye(3), atol=0.03)
    assert stats.kstest(np.linalg.norm(e, axis=1), stats.chi(3).cdf).statistic < 0.01
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=0, atol=4e-16)


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_roughening_with_large_steps_is_the_exponential_map(scale):
    # beyond a quarter turn of half angle the cosine comes from cos itself: compare to exp(v)
    rng = np.random.default_rng(4)
    q = Q.random(500, rng=rng)
    idx = rng.integers(0, 500, 500)
    uni = rng.random((500, 3))
    out = np.empty((500, 4))
    nodes, lookup = _chi3_table()
    K.roughen(q, idx, uni, nodes, lookup, scale, out, np.empty(500))
    radius = np.interp(uni[:, 0], nodes[:, 0], nodes[:, 1])
    phi = 2 * np.pi * uni[:, 2]
    z = 2 * uni[:, 1] - 1
    axis = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], axis=1)
    expect = Q.multiply(q[idx], Q.from_rotvec(scale * radius[:, None] * axis))
    np.testing.assert_allclose(np.abs(np.sum(out * expect, axis=1)), 1.0, rtol=0, atol=1e-12)


def test_bingham_log_density_counts_rows_off_the_unit_sphere():
    b = Bingham(Q.left_matrix(Q.random(rng=1)), [-30.0, -20.0, -5.0, 0.0])
    q = Q.random(1000, rng=2)
    q[3] *= 1.01
    q[7, 2] = np.nan
    q[9] = 1e-308  # |q|^2 underflows to 0: the row is NaN, not a ZeroDivisionError
    out = np.empty(1000)
    bad = density.bingham_log_density(q, b.M, b.Z, 0.25, 2e-6, out)
    assert bad == 3 and np.isnan(out[9])
    with pytest.raises(ValueError, match="must be unit quaternions"):
        b.log_prob(q[9])
    with np.errstate(divide="ignore", invalid="ignore"):  # rows 7 and 9 are not compared
        u = q / np.linalg.norm(q, axis=1, keepdims=True)
    ref = np.einsum("ij,jk,ik->i", u, b.exponent_matrix, u) + 0.25
    keep = (np.arange(1000) != 7) & (np.arange(1000) != 9)
    np.testing.assert_allclose(out[keep], ref[keep], rtol=1e-12, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3000), st.integers(0, 2**31), st.sampled_from([1, 4, 20]), st.floats(0.0, 0.9),
       st.sampled_from([None, 0.0, 0.5, 1 - 2**-53]))
def test_systematic_counts_are_the_merge_of_the_evenly_spaced_positions(n, seed, power, zeros, u):
    rng = np.random.default_rng(seed)
    w = rng.random(n) ** power
    w[rng.random(n) < zeros] = 0.0
    w[rng.integers(n)] += 1e-3
    w /= w.sum()
    u = rng.random() if u is None else u
    c = np.cumsum(w)
    c[-1] = 1.0
    ref = np.empty(n, dtype=np.int64)
    K.search_sorted(c, (u + np.arange(n)) / n, ref)
    out = np.empty(n, dtype=np.int64)
    K.systematic(w, u, out)
    np.testing.assert_array_equal(out, ref)
    if np.all(np.diff(c) >= 0):  # (rounding can put a running sum above the final 1)
        np.testing.assert_array_equal(out, np.minimum(np.searchsorted(c, (u + np.arange(n)) / n, side="right"), n - 1))



def _reweight_reference(w, ll, eps):
    """Normalised ``w l`` and the ESS in log space with numpy, ``l = (1 - eps) e^ll + eps / pi^2``."""
    with np.errstate(divide="ignore"):
        log_l = ll if eps == 0 else np.logaddexp(ll + np.log1p(-eps), np.log(eps) - np.log(np.pi**2))
        a = np.log(w) + log_l
    p = np.exp(a - a.max())
    p /= p.sum()
    return p, 1.0 / np.sum(p * p)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 500), st.integers(0, 2**31), st.sampled_from([0.0, 0.05, 0.5]), st.sampled_from([1.0, 30.0, 900.0]))
def test_reweight_matches_the_log_space_product(n, seed, eps, spread):
    rng = np.random.default_rng(seed)
    w = rng.random(n) ** 4
    w[rng.random(n) < 0.2] = 0.0
    w[rng.integers(n)] = 1.0
    w /= w.sum()
    ll = spread * rng.standard_normal(n)
    ll[rng.random(n) < 0.1] = -np.inf
    ll[np.argmax(w)] = 0.0
    keep, floor = (np.log1p(-eps), np.log(eps) - np.log(np.pi**2)) if eps > 0 else (0.0, -np.inf)
    out = np.empty(n)
    status, ess = K.reweight(w, ll, keep, floor, out)
    ref, ref_ess = _reweight_reference(w, ll, eps)
    assert status == 0
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-300)
    assert ess == pytest.approx(ref_ess, rel=1e-12)


def test_reweight_in_log_space_where_the_products_would_underflow():
    # the only particle with a likelihood has a weight of 1e-250: w l underflows for the others
    w = np.array([1e-250, 0.5, 0.5 - 1e-250])
    ll = np.array([0.0, -700.0, -800.0])
    out = np.empty(3)
    status, ess = K.reweight(w, ll, 0.0, -np.inf, out)
    ref, ref_ess = _reweight_reference(w, ll, 0.0)
    assert status == 0 and ess == pytest.approx(ref_ess, rel=1e-12)
    np.testing.assert_allclose(out, ref, rtol=1e-12)
    assert out[1] == pytest.approx(0.5 * np.exp(-700.0) / 1e-250, rel=1e-12)


def test_reweight_status_for_bad_and_zero_likelihoods():
    w = np.array([0.25, 0.25, 0.5, 0.0])
    out = np.empty(4)
    for bad in (np.nan, np.inf):
        assert K.reweight(w, np.array([0.0, bad, 0.0, 0.0]), 0.0, -np.inf, out)[0] == 1
    assert K.reweight(w, np.array([0.0, 0.0, 0.0, np.nan]), 0.0, -np.inf, out)[0] == 1  # even at weight 0
    # zero likelihood at every weighted particle (a zero-weight one does not count): status 2
    assert K.reweight(w, np.array([-np.inf, -np.inf, -np.inf, 5.0]), 0.0, -np.inf, out)[0] == 2
    assert K.reweight(w, np.full(4, -1e308), 0.0, -np.inf, out)[0] == 0
    # a zero weight stays zero however likely its particle (exp(ll - max) would overflow)
    status, ess = K.reweight(w, np.array([0.0, -1.0, -2.0, 1000.0]), 0.0, -np.inf, out)
    assert status == 0 and out[3] == 0.0
    np.testing.assert_allclose(out[:3], _reweight_reference(w[:3], np.array([0.0, -1.0, -2.0]), 0.0)[0], rtol=1e-14)
    # with an outlier floor every weighted particle keeps the floor: the weights stay
    status, ess = K.reweight(w, np.full(4, -np.inf), np.log1p(-0.1), np.log(0.1), out)
    assert status == 0 and ess == pytest.approx(1 / (2 * 0.25**2 + 0.5**2))
    np.testing.assert_allclose(out, w, rtol=1e-15)


def test_scatter_is_the_weighted_sum_of_outer_products():
    rng = np.random.default_rng(6)
    q, w = Q.random(1000, rng=rng), rng.random(1000)
    np.testing.assert_allclose(K.scatter(q, w), np.einsum("i,ia,ib->ab", w, q, q), rtol=0, atol=1e-11)


# Random123's published known answers for Philox4x32-10 (counter, key, result)
_PHILOX_KATS = [
    ([0, 0, 0, 0], [0, 0], [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8]),
    ([0xFFFFFFFF] * 4, [0xFFFFFFFF] * 2, [0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD]),
    ([0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344], [0xA4093822, 0x299F31D0],
     [0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1]),
]


@pytest.mark.parametrize("counter, key, expect", _PHILOX_KATS)
def test_philox_matches_the_published_known_answers(counter, key, expect):
    got = K.philox4x32(np.array(counter, dtype=np.uint64), np.array(key, dtype=np.uint64))
    assert [int(x) for x in got] == expect


def test_philox_uniforms_are_the_words_of_each_rows_counter():
    key = (0x9E3779B9, 12345)
    out = np.empty((300, 3))
    K.philox_uniforms(*key, out)
    for i in (0, 1, 2, 117, 299):
        w = [int(x) for x in K.philox4x32(np.array([i, 0, 0, 0], dtype=np.uint64), np.array(key, dtype=np.uint64))]
        assert out[i, 0] == ((w[0] << 21) + (w[3] >> 11)) / 2.0**53
        assert out[i, 1] == (w[1] + 0.5) / 2.0**32 and out[i, 2] == (w[2] + 0.5) / 2.0**32
    # the same row whatever the number of rows
    short = np.empty((118, 3))
    K.philox_uniforms(*key, short)
    np.testing.assert_array_equal(short, out[:118])


def test_philox_uniforms_are_independent_uniforms():
    n = 200_000
    a, b = np.empty((n, 3)), np.empty((n, 3))
    K.philox_uniforms(7, 0, a)
    K.philox_uniforms(8, 0, b)  # a neighbouring key
    assert a[:, 0].min() >= 0.0 and a.max() < 1.0 and a[:, 1:].min() > 0.0
    for x in (a[:, 0], a[:, 1], a[:, 2], b[:, 0]):
        assert stats.kstest(x, "uniform").pvalue > 1e-4
    # no correlation between columns, neighbouring rows or the two keys' streams
    pairs = [(a[:, 0], a[:, 1]), (a[:, 1], a[:, 2]), (a[:, 0], a[:, 2]), (a[:-1, 0], a[1:, 0]),
             (a[:-1, 2], a[1:, 1]), (a[:, 0], b[:, 0]), (a[:, 1], b[:, 1])]
    for x, y in pairs:
        assert abs(np.corrcoef(x, y)[0, 1]) < 4.5 / np.sqrt(n)
    # the axis pair is uniform on the square (chi-square over 32 x 32 cells)
    counts = np.histogram2d(a[:, 1], a[:, 2], bins=32, range=[[0, 1], [0, 1]])[0].ravel()
    assert stats.chisquare(counts).pvalue > 1e-4


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 400), st.integers(0, 2**31), st.sampled_from([16, 1 << 14]))
def test_table_lookup_is_numpy_interp(n, seed, buckets):
    # random non-decreasing cdf with zero-width steps, queried at random points and at the nodes
    rng = np.random.default_rng(seed)
    width = rng.random(n - 1) ** 3
    width[rng.random(n - 1) < 0.2] = 0.0
    width[0] += 1e-3
    cdf = np.concatenate([[0.0], np.cumsum(width)])
    cdf /= cdf[-1]
    values = np.cumsum(rng.random(n))
    nodes, lookup = K.inverse_cdf_table(cdf, values, buckets=buckets)
    u = np.concatenate([rng.random(3000), cdf[:-1], [0.0, 1 - 2**-53], np.arange(buckets) / buckets])
    out = np.empty(u.size)
    K.inverse_cdf(u, nodes, lookup, out)
    # the node sought is the last one with cdf <= u (numpy.interp takes the right-hand limit too)
    j = np.minimum(np.searchsorted(cdf, u, side="right") - 1, n - 2)
    expect = values[j] + np.where(cdf[j + 1] > cdf[j], (values[j + 1] - values[j]) / np.where(cdf[j + 1] > cdf[j], cdf[j + 1] - cdf[j], 1.0), 0.0) * (u - cdf[j])
    np.testing.assert_allclose(out, expect, rtol=1e-12, atol=1e-12)
    keep = np.diff(cdf, prepend=-1.0) > 0  # where numpy.interp is defined without ties
    if keep.all():
        np.testing.assert_allclose(out, np.interp(u, cdf, values), rtol=1e-12, atol=1e-12)


def test_exp_nonpositive_is_exp_within_an_ulp():
    rng = np.random.default_rng(9)
    x = np.concatenate([-rng.random(20_000) * s for s in (1e-3, 1.0, 30.0, 700.0, 760.0)]
                       + [[0.0, -0.0, -1e-300, -5e-324, -708.39, -708.4, -744.4, -745.1, -745.2, -746.0, -1e6, -np.inf]])
    out = np.empty(x.size)
    K.exp_nonpositive(x, out)
    ref = np.exp(x)
    normal = ref >= np.finfo(float).tiny
    np.testing.assert_allclose(out[normal], ref[normal], rtol=2.5e-16, atol=0)
    # subnormal results within one unit of the last place (2^-1074), zero beyond the range
    assert np.max(np.abs(out[~normal] - ref[~normal])) <= 5e-324
    assert out[-1] == 0.0 and out[-2] == 0.0 and out[-12] == 1.0 and out[-11] == 1.0
