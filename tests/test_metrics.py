"""Tests of orienttrack.metrics against closed forms, quadrature and brute force."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, optimize, special, stats

from orienttrack import hdr, plot
from orienttrack import metrics as M
from orienttrack import quaternion as quat
from orienttrack import symmetry as sym
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.particles import Particles
from orienttrack.distributions.uniform import Uniform
from orienttrack.filters import evaluation as fev
from orienttrack.grids import so3_grid

# ---------------------------------------------------------------- references


def iso_log_normalizer(kappa):
    """log F for Z = (kappa, 0, 0, 0) by the Hopf-coordinate integral (DESIGN.md).

    F = 2 pi^2 int_0^1 e^{u kappa / 2} I0(u kappa / 2) du, with e^{x} I0(x) = e^{2x} i0e(x).
    """
    val, _ = integrate.quad(lambda u: np.exp(kappa * (u - 1.0)) * special.i0e(u * kappa / 2),
                            0.0, 1.0, epsabs=0, epsrel=1e-12, limit=200)
    return math.log(2 * math.pi**2) + kappa + math.log(val)


def iso_angle_pdf(theta, kappa):
    """Unnormalised density of the rotation angle under exp(kappa cos^2(theta/2)) (Haar: 1 - cos)."""
    return np.exp(kappa * (np.cos(theta / 2) ** 2 - 1.0)) * (1.0 - np.cos(theta))


def iso_angle_cdf(theta, kappa):
    z, _ = integrate.quad(iso_angle_pdf, 0, math.pi, args=(kappa,), epsrel=1e-12, limit=200)
    v, _ = integrate.quad(iso_angle_pdf, 0, theta, args=(kappa,), epsrel=1e-12, limit=200)
    return v / z


def iso_angle_quantile(a, kappa):
    from scipy.optimize import brentq

    return brentq(lambda t: iso_angle_cdf(t, kappa) - a, 0.0, math.pi, xtol=1e-12)


class FakeObject:
    """Anything with .symmetry and .model_points (like data.objects.SyntheticObject)."""

    def __init__(self, symmetry, points):
        self.symmetry = symmetry
        self.model_points = points


quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: np.asarray(v) / np.linalg.norm(v))


# ---------------------------------------------------------------- log likelihood


def test_uniform_log_likelihood_is_minus_log_pi_squared():
    q = quat.random(50, rng=0)
    ll = M.log_likelihood(Uniform(), q)
    assert ll.shape == (50,)
    np.testing.assert_allclose(ll, -2 * math.log(math.pi), rtol=0, atol=1e-12)
    assert M.LOG_UNIFORM_DENSITY == pytest.approx(-2.2894597, abs=1e-7)
    assert M.UNIFORM_DENSITY == pytest.approx(0.1013, abs=1e-4)


def test_isotropic_bingham_log_likelihood_matches_quadrature_normaliser():
    kappa = 30.0
    mean = quat.normalize(np.array([0.3, -0.5, 0.7, 0.2]))
    d = IsotropicBingham(mean, kappa)
    q = quat.random(20, rng=1)
    expected = math.log(2.0) + kappa * (q @ mean) ** 2 - iso_log_normalizer(kappa)
    got = M.log_likelihood(d, q, clip=None)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8)


def test_log_likelihood_clips_at_paper_density():
    d = IsotropicBingham(quat.identity(), 500.0)
    far = quat.from_axis_angle(np.array([1.0, 0, 0]), math.pi)
    assert d.log_prob(far) < math.log(1e-6) - 10
    assert M.log_likelihood(d, far) == pytest.approx(math.log(1e-6))
    assert M.log_likelihood(d, far, clip=1e-3) == pytest.approx(math.log(1e-3))
    near = quat.identity()
    assert M.log_likelihood(d, near) == pytest.approx(float(d.log_prob(near)))


def test_log_likelihood_sequence_matches_elementwise():
    rng = np.random.default_rng(2)
    means = quat.random(6, rng=rng)
    dists = [IsotropicBingham(m, k) for m, k in zip(means, rng.uniform(1, 50, 6))]
    truth = quat.random(6, rng=rng)
    got = M.log_likelihood(dists, truth)
    expected = [max(float(d.log_prob(t)), math.log(1e-6)) for d, t in zip(dists, truth)]
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # sign of the truth does not matter
    np.testing.assert_allclose(M.log_likelihood(dists, -truth), got, rtol=1e-12)


def test_log_likelihood_bad_input():
    dists = [Uniform(), Uniform()]
    with pytest.raises(ValueError, match="2 entries but truth has 3 rows"):
        M.log_likelihood(dists, quat.random(3, rng=0))
    with pytest.raises(TypeError, match=r"distributions\[1\] must be a Distribution"):
        M.log_likelihood([Uniform(), 3.0], quat.random(2, rng=0))
    with pytest.raises(TypeError, match="distributions must be a Distribution"):
        M.log_likelihood(5, quat.random(2, rng=0))
    with pytest.raises(ValueError, match="clip must be a positive"):
        M.log_likelihood(Uniform(), quat.random(2, rng=0), clip=0.0)
    with pytest.raises(ValueError, match="truth"):
        M.log_likelihood(Uniform(), np.zeros((2, 3)))


# ---------------------------------------------------------------- angular errors


def test_mode_error_of_isotropic_binghams_is_angle_of_means():
    rng = np.random.default_rng(3)
    means = quat.random(8, rng=rng)
    truth = quat.random(8, rng=rng)
    dists = [IsotropicBingham(m, 10.0) for m in means]
    np.testing.assert_allclose(M.modes(dists), quat.canonical(means), atol=1e-12)
    np.testing.assert_allclose(M.mode_error(dists, truth), quat.angle(means, truth), atol=1e-10)


def test_symmetric_error_uses_the_group_and_accepts_objects():
    g = sym.cyclic(4)
    truth = quat.random(10, rng=4)
    # estimate = truth rotated by a group element and a small 5-degree extra rotation
    extra = quat.from_axis_angle(np.array([1.0, 0, 0]), np.radians(5.0))
    est = quat.multiply(quat.multiply(truth, g.elements[2]), extra)
    e = M.symmetric_angular_error(est, truth, g)
    np.testing.assert_allclose(np.degrees(e), 5.0, atol=1e-8)
    obj = FakeObject(g, np.zeros((1, 3)))
    np.testing.assert_allclose(M.symmetric_angular_error(est, truth, obj), e)
    # without the symmetry the error is large
    assert np.all(np.degrees(M.angular_error(est, truth)) > 80)
    with pytest.raises(TypeError, match="symmetry must be"):
        M.symmetric_angular_error(est, truth, "C4")


def test_continuous_symmetric_error_ignores_rotation_about_axis():
    s = sym.ContinuousSymmetry((0, 0, 1), flip=False)
    truth = quat.random(5, rng=5)
    spin = quat.from_axis_angle(np.array([0, 0, 1.0]), np.array([0.3, 1.0, 2.0, 2.5, 3.0]))
    tilt = quat.from_axis_angle(np.array([0, 1.0, 0]), np.radians(12.0))
    est = quat.multiply(quat.multiply(truth, spin), tilt)
    np.testing.assert_allclose(np.degrees(M.symmetric_angular_error(est, truth, s)), 12.0, atol=1e-8)


# ---------------------------------------------------------------- ADD / ADD-S


def test_add_of_rotation_about_z_on_a_circle_is_chord_length():
    phi = np.linspace(0, 2 * np.pi, 37)[:-1]
    pts = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1) * 0.05
    theta = np.array([0.0, 0.2, 1.0, np.pi])
    est = quat.from_axis_angle(np.array([0, 0, 1.0]), theta)
    truth = quat.identity(theta.shape)
    np.testing.assert_allclose(M.add(est, truth, pts), 0.05 * 2 * np.sin(theta / 2), atol=1e-14)
    # rotating by a multiple of the 10-degree sampling maps the set onto itself: ADD-S = 0
    est10 = quat.from_axis_angle(np.array([0, 0, 1.0]), np.radians([10.0, 50.0]))
    np.testing.assert_allclose(M.add_s(est10, quat.identity((2,)), pts), 0.0, atol=1e-12)
    assert np.all(M.add(est10, quat.identity((2,)), pts) > 0.008)


def test_add_with_translation_only_is_offset_norm():
    pts = np.random.default_rng(6).normal(size=(50, 3))
    q = quat.random(3, rng=7)
    d = np.array([[0.01, 0.0, 0.0], [0.0, 0.03, 0.04], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(M.add(q, q, pts, translation_estimate=d), np.linalg.norm(d, axis=1),
                               atol=1e-14)


def test_add_and_add_s_match_brute_force():
    rng = np.random.default_rng(8)
    pts = rng.normal(size=(60, 3)) * 0.03
    est = quat.random(7, rng=rng)
    truth = quat.random(7, rng=rng)
    te = rng.normal(size=(7, 3)) * 0.01
    tt = rng.normal(size=(7, 3)) * 0.01
    Re, Rt = quat.to_matrix(est), quat.to_matrix(truth)
    a = np.einsum("nij,pj->npi", Re, pts) + te[:, None]
    b = np.einsum("nij,pj->npi", Rt, pts) + tt[:, None]
    add_ref = np.linalg.norm(a - b, axis=-1).mean(axis=1)
    adds_ref = np.linalg.norm(a[:, :, None] - b[:, None, :], axis=-1).min(axis=2).mean(axis=1)
    kw = dict(translation_estimate=te, translation_truth=tt)
    np.testing.assert_allclose(M.add(est, truth, pts, **kw), add_ref, rtol=1e-12)
    np.testing.assert_allclose(M.add_s(est, truth, pts, **kw), adds_ref, rtol=1e-12)
    obj = FakeObject(None, pts)
    np.testing.assert_allclose(M.add(est, truth, obj), M.add(est, truth, pts))


@settings(max_examples=40, deadline=None)
@given(quats, quats, quats)
def test_add_properties(e, t, a):
    pts = np.random.default_rng(9).normal(size=(40, 3))
    base = M.add(e, t, pts)
    # sign-invariant, invariant to a common change of camera, and ADD-S <= ADD
    assert M.add(-e, t, pts) == pytest.approx(base, abs=1e-12)
    assert M.add(quat.multiply(a, e), quat.multiply(a, t), pts) == pytest.approx(base, abs=1e-10)
    assert M.add_s(e, t, pts) <= base + 1e-12


def test_add_bad_input():
    q = quat.random(2, rng=0)
    with pytest.raises(ValueError, match=r"points must have shape \(\.\.\., 3\)"):
        M.add(q, q, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="points must have shape"):
        M.add_s(q, q, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="do not broadcast"):
        M.add(quat.random(2, rng=0), quat.random(3, rng=0), np.zeros((4, 3)))


# ---------------------------------------------------------------- AUC


def test_auc_of_step_function_closed_form():
    # all errors equal c: accuracy is a step at c, area = (M - c) / M
    for c in (0.0, 0.02, 0.05, 0.1, 0.3):
        e = np.full(10, c)
        assert M.auc(e, 0.1) == pytest.approx(max(0.0, 1 - c / 0.1), abs=1e-15)
    # the PoseCNN toolbox rule adds c / (n M) for errors below the maximum
    e = np.full(10, 0.02)
    assert M.auc(e, 0.1, method="voc") == pytest.approx(1 - 0.2 + 0.02 / (10 * 0.1), abs=1e-14)
    assert M.auc(np.full(4, np.inf), 0.1, method="voc") == 0.0


def test_auc_matches_numerical_integral_of_accuracy_curve():
    e = np.random.default_rng(10).exponential(0.03, size=200)
    t = np.linspace(0, 0.1, 200_001)
    ref = integrate.trapezoid(M.accuracy_curve(e, t), t) / 0.1
    assert M.add_auc(e) == pytest.approx(ref, abs=1e-5)
    assert abs(M.add_auc(e, method="voc") - M.add_auc(e)) <= 1 / e.size + 1e-12
    # uniform errors on [0, pi]: area 1/2
    u = np.linspace(0, np.pi, 100_001)
    assert M.angular_auc(u) == pytest.approx(0.5, abs=1e-5)


def test_auc_of_uniform_random_rotations_closed_form():
    # rotation angle of a uniform rotation has density (1 - cos t) / pi on [0, pi]:
    # AUC over 0..pi = 1 - E[t] / pi = 1 - (pi/2 + 2/pi) / pi
    t = quat.angle(quat.random(200_000, rng=11), quat.identity())
    assert M.angular_auc(t) == pytest.approx(1 - (np.pi / 2 + 2 / np.pi) / np.pi, abs=3e-3)


def test_auc_bad_input():
    with pytest.raises(ValueError, match="non-negative"):
        M.auc([0.1, -0.2], 0.1)
    with pytest.raises(ValueError, match="NaN"):
        M.auc([np.nan], 0.1)
    with pytest.raises(ValueError, match="max_threshold must be a positive"):
        M.auc([0.1], 0.0)
    with pytest.raises(ValueError, match="method must be"):
        M.auc([0.1], 0.1, method="trapz")
    with pytest.raises(ValueError, match="empty"):
        M.auc([], 0.1)


# ---------------------------------------------------------------- confidence filtering


def test_confidence_filtering_by_hand():
    u = M.UNIFORM_DENSITY
    dens = np.array([0.5, 2.0, 20.0, 200.0]) * u
    err = np.array([40.0, 30.0, 20.0, 10.0])
    add_err = np.array([0.04, 0.03, 0.02, 0.01])
    rows = M.confidence_filtering(np.log(dens), {"angle_deg": err, "add": add_err},
                                  multiples=(None, 1, 10, 100, 1000))
    assert [r.kept for r in rows] == [4, 3, 2, 1, 0]
    np.testing.assert_allclose([r.rejection for r in rows], [0, 0.25, 0.5, 0.75, 1.0])
    assert rows[0].errors["angle_deg"] == pytest.approx(25.0)
    assert rows[1].errors["angle_deg"] == pytest.approx(20.0)
    assert rows[2].errors["add"] == pytest.approx(0.015)
    assert rows[3].threshold == pytest.approx(100 * u)
    assert math.isnan(rows[4].errors["angle_deg"])
    # a density exactly at the threshold is kept
    at = M.confidence_filtering(np.log([u]), [1.0], multiples=(1.0,))
    assert at[0].kept == 1 and at[0].errors == {"error": 1.0}


def test_confidence_filtering_bad_input():
    with pytest.raises(ValueError, match=r"errors\['e'\] must have shape \(2,\)"):
        M.confidence_filtering([0.0, 1.0], {"e": [1.0]})
    with pytest.raises(ValueError, match="multiples entry must be a positive"):
        M.confidence_filtering([0.0], [1.0], multiples=(-1,))
    with pytest.raises(ValueError, match="log_density must have shape"):
        M.confidence_filtering([[0.0]], [1.0])


# ---------------------------------------------------------------- HDR calibration


@pytest.mark.parametrize("kappa", [5.0, 50.0])
def test_hdr_thresholds_of_isotropic_bingham_match_exact_angle_quantiles(kappa):
    d = IsotropicBingham(quat.normalize(np.array([1.0, 2.0, -1.0, 0.5])), kappa)
    levels = (0.5, 0.9)
    thr = M.hdr_log_thresholds(d, levels, n_samples=20_000, rng=12)
    log_f = iso_log_normalizer(kappa)
    for a, t in zip(levels, thr):
        # density is 2 exp(kappa cos^2(theta/2)) / F: invert for the boundary angle
        c2 = (t - math.log(2.0) + log_f) / kappa
        theta = 2 * math.acos(math.sqrt(min(max(c2, 0.0), 1.0)))
        # the mass inside the estimated boundary is the level, up to Monte Carlo error
        assert iso_angle_cdf(theta, kappa) == pytest.approx(a, abs=0.015)
        assert theta == pytest.approx(iso_angle_quantile(a, kappa), rel=0.05)


def test_hdr_coverage_calibrated_and_overconfident():
    mean = quat.identity()
    narrow = IsotropicBingham(mean, 60.0)
    wide = IsotropicBingham(mean, 15.0)
    truth_calibrated = narrow.sample(3000, rng=13)
    cov = M.hdr_coverage(narrow, truth_calibrated, n_samples=5000, rng=14)
    np.testing.assert_allclose(cov.coverage, [0.5, 0.9], atol=0.035)
    assert cov.ranks.shape == (3000,)
    assert cov.as_dict().keys() == {"50%", "90%"}
    # truths from a wider law: exact coverage = P_wide(theta < theta_a(narrow))
    truth_wide = wide.sample(3000, rng=15)
    cov_w = M.hdr_coverage(narrow, truth_wide, n_samples=5000, rng=16)
    exact = [iso_angle_cdf(iso_angle_quantile(a, 60.0), 15.0) for a in (0.5, 0.9)]
    np.testing.assert_allclose(cov_w.coverage, exact, atol=0.035)
    assert np.all(cov_w.coverage < [0.5, 0.9])


def test_hdr_coverage_of_uniform_splits_ties():
    cov = M.hdr_coverage(Uniform(), quat.random(4000, rng=17), n_samples=100, rng=18)
    np.testing.assert_allclose(cov.coverage, [0.5, 0.9], atol=0.03)


def test_hdr_coverage_per_frame_distributions():
    rng = np.random.default_rng(19)
    means = quat.random(300, rng=rng)
    dists = [IsotropicBingham(m, 25.0) for m in means]
    truth = np.concatenate([d.sample(1, rng=rng) for d in dists])
    cov = M.hdr_coverage(dists, truth, n_samples=400, rng=rng)
    np.testing.assert_allclose(cov.coverage, [0.5, 0.9], atol=0.09)


def test_hdr_bad_input():
    with pytest.raises(ValueError, match="levels must be probabilities"):
        M.hdr_coverage(Uniform(), quat.random(2, rng=0), levels=(0.5, 1.0))
    with pytest.raises(ValueError, match="n_samples must be a positive"):
        M.hdr_log_thresholds(Uniform(), n_samples=0)
    with pytest.raises(TypeError, match="distribution must be a Distribution"):
        M.hdr_log_thresholds("uniform")


# ---------------------------------------------------------------- the HDR mechanism (orienttrack.hdr)

#: False-alarm rate of each Kolmogorov-Smirnov uniformity check below (fixed seeds make the
#: outcome deterministic; this is the chance a seed would have failed a correct implementation).
KS_FALSE_ALARM = 1e-3


def _brute_force_cell_threshold(densities, masses, a):
    """Largest cell density t whose super-level set {cells with density >= t} holds >= a."""
    masses = masses / masses.sum()
    held = {t: sum(m for d, m in zip(densities, masses) if d >= t) for t in set(densities.tolist())}
    return max(t for t, h in held.items() if h >= a - 1e-12)


def _tied_histogram(level=1, k=4, seed=30):
    """A histogram on a library grid whose cell values repeat (ties) and include empty cells."""
    grid = so3_grid(level)
    values = np.random.default_rng(seed).integers(0, 12, size=len(grid)).astype(float)
    return GridHistogram(grid, values, k=k)


@pytest.mark.parametrize("levels", [(0.05, 0.5, 0.9, 0.99), (0.3, 0.7)])
def test_histogram_hdr_threshold_is_the_brute_force_cell_threshold(levels):
    h = _tied_histogram()
    got = hdr.log_thresholds(h, levels, method="exact")
    want = [math.log(_brute_force_cell_threshold(h.values, h.probabilities, a)) for a in levels]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # the metrics wrapper gives the same, exactly
    np.testing.assert_array_equal(M.hdr_log_thresholds(h, levels), got)


def test_histogram_hdr_ranks_bracket_the_brute_force_denser_mass():
    h = _tied_histogram().rotate(left=quat.from_rotvec([0.3, -0.2, 0.5]), right=quat.from_rotvec([0.0, 0.4, 0.1]))
    cells = np.arange(len(h))
    r = hdr.ranks(h, h.vertices, rng=31)
    for c in cells:  # brute force over all cells
        denser = h.probabilities[h.values > h.values[c]].sum()
        tied = h.probabilities[h.values == h.values[c]].sum()
        assert denser - 1e-12 <= r[c] <= denser + tied + 1e-12
    # away from the support points the rank is the rank of the nearest one's cell
    off = quat.multiply(h.vertices, quat.from_rotvec(np.full((len(h), 3), 1e-3)))
    lo = np.array([h.probabilities[h.values > h.values[c]].sum() for c in cells])
    hi = lo + np.array([h.probabilities[h.values == h.values[c]].sum() for c in cells])
    r_off = hdr.ranks(h, off, rng=32)
    assert np.all((lo - 1e-12 <= r_off) & (r_off <= hi + 1e-12))


def test_histogram_exact_ranks_match_monte_carlo_for_the_nearest_neighbour_histogram():
    # sampling follows the k=1 cell density, so the two must agree; no ties (they would be
    # split independently by each), cells of mass about 1/420
    grid = so3_grid(1)
    h = GridHistogram(grid, np.random.default_rng(33).gamma(2.0, size=len(grid)), k=1)
    truth = quat.random(300, rng=34)
    exact = hdr.ranks(h, truth, rng=35)
    mc = hdr.ranks(h, truth, n_samples=40_000, rng=36, method="monte_carlo")
    assert np.max(np.abs(exact - mc)) < 0.02  # Monte Carlo sd <= 0.0025, plus one cell's mass


@pytest.mark.parametrize("kappa", [0.5, 5.0, 60.0, 2000.0])
def test_isotropic_bingham_hdr_threshold_and_ranks_match_angle_quadrature(kappa):
    d = IsotropicBingham(quat.normalize(np.array([0.3, -1.0, 0.2, 0.6])), kappa)
    split = (min(math.pi, 10 / math.sqrt(kappa)),)

    def angle_mass(theta):  # p(theta) ∝ sin^2(theta/2) exp(kappa cos^2(theta/2)), shifted exponent
        return math.sin(theta / 2) ** 2 * math.exp(-kappa * math.sin(theta / 2) ** 2)

    total = integrate.quad(angle_mass, 0, math.pi, points=split, epsabs=0, epsrel=1e-12, limit=400)[0]

    def cdf(theta):
        pts = split if split[0] < theta else None
        return integrate.quad(angle_mass, 0, theta, points=pts, epsabs=0, epsrel=1e-12, limit=400)[0] / total

    # the volume-pi^2 measure is pi (1 - cos theta) d theta = 2 pi sin^2(theta/2) d theta
    log_norm = math.log(2 * math.pi * total)
    levels = (0.1, 0.5, 0.9, 0.99)
    for a, got in zip(levels, hdr.log_thresholds(d, levels, method="exact")):
        edge = optimize.brentq(lambda t, a=a: cdf(t) - a, 0.0, math.pi, xtol=1e-14)
        want = -kappa * math.sin(edge / 2) ** 2 - log_norm
        assert got == pytest.approx(want, abs=1e-8)
    thetas = np.array([1e-3, 0.05, 0.2, 0.7, 1.5, 2.5, math.pi - 1e-3])
    q = quat.multiply(d.mean(), quat.from_axis_angle(np.tile([0.6, 0.0, 0.8], (len(thetas), 1)), thetas))
    np.testing.assert_allclose(hdr.ranks(d, q, method="exact"), [cdf(t) for t in thetas], rtol=0, atol=1e-10)
    # Monte Carlo agrees within its error
    mc = hdr.log_thresholds(d, levels, n_samples=40_000, rng=36, method="monte_carlo")
    for a, t_mc in zip(levels, mc):
        c2 = 1.0 - (-(t_mc + log_norm)) / kappa  # cos^2(theta/2) at the Monte Carlo boundary
        theta = 2 * math.acos(math.sqrt(min(max(c2, 0.0), 1.0)))
        assert cdf(theta) == pytest.approx(a, abs=0.015)


def test_uniform_hdr_is_the_whole_space():
    np.testing.assert_array_equal(hdr.log_thresholds(Uniform(), (0.1, 0.5, 0.9)), [M.LOG_UNIFORM_DENSITY] * 3)
    np.testing.assert_array_equal(hdr.log_thresholds(IsotropicBingham(quat.identity(), 0.0), 0.5),
                                  [M.LOG_UNIFORM_DENSITY])


def _self_draws(dist, n, seed):
    if isinstance(dist, Particles):
        return dist.sample(n, rng=seed, smooth=True)  # the kernel density estimate is its density
    return dist.sample(n, rng=seed)


def _ks_cases():
    mean = quat.normalize(np.array([1.0, 0.2, -0.3, 0.4]))
    spread = quat.multiply(mean, quat.from_rotvec(np.random.default_rng(40).normal(scale=0.3, size=(200, 3))))
    return {
        "histogram_k4": _tied_histogram(level=1, k=4),
        "histogram_peaked": GridHistogram.from_distribution(IsotropicBingham(mean, 40.0), so3_grid(1)),
        "uniform": Uniform(),
        "isotropic_bingham": IsotropicBingham(mean, 30.0),
        "bingham": Bingham(np.linalg.qr(np.random.default_rng(41).normal(size=(4, 4)))[0], [-40.0, -10.0, -2.0, 0.0]),
        "mixture": Mixture([IsotropicBingham(mean, 50.0), IsotropicBingham(quat.random(rng=42), 8.0)], [0.7, 0.3]),
        "particles": Particles(spread),
    }


@pytest.mark.parametrize("name", list(_ks_cases()))
def test_ranks_of_self_drawn_truths_are_uniform(name):
    dist = _ks_cases()[name]
    truth = _self_draws(dist, 1500, seed=43)
    r = hdr.ranks(dist, truth, n_samples=2000, rng=44)
    assert r.shape == (1500,) and np.all((r >= 0) & (r <= 1))
    assert stats.kstest(r, "uniform").pvalue > KS_FALSE_ALARM


def test_per_frame_ranks_of_self_drawn_truths_are_uniform():
    rng = np.random.default_rng(45)
    grid = so3_grid(1)
    dists, truth = [], []
    for i in range(600):
        centre = quat.random(rng=rng)
        d = IsotropicBingham(centre, rng.uniform(2, 300)) if i % 2 else \
            GridHistogram.from_distribution(IsotropicBingham(centre, rng.uniform(2, 50)), grid)
        dists.append(d)
        truth.append(d.sample(1, rng=rng)[0])
    r = hdr.ranks(dists, np.array(truth), rng=46)
    assert stats.kstest(r, "uniform").pvalue > KS_FALSE_ALARM
    np.testing.assert_allclose(hdr.coverage(r, (0.5, 0.9)), [np.mean(r < 0.5), np.mean(r < 0.9)])


def test_hdr_wrappers_delegate_to_one_mechanism():
    rng = np.random.default_rng(47)
    dists = [IsotropicBingham(quat.random(rng=rng), 20.0), _tied_histogram(), Uniform(),
             Bingham(np.linalg.qr(rng.normal(size=(4, 4)))[0], [-20.0, -5.0, -1.0, 0.0])]
    truth = quat.random(4, rng=rng)
    r = hdr.ranks(dists, truth, n_samples=500, rng=48)
    np.testing.assert_array_equal(M.hdr_ranks(dists, truth, n_samples=500, rng=48), r)
    cov = M.hdr_coverage(dists, truth, levels=(0.5, 0.9), n_samples=500, rng=48)
    np.testing.assert_array_equal(cov.ranks, r)
    np.testing.assert_array_equal(cov.coverage, hdr.coverage(r, (0.5, 0.9)))
    np.testing.assert_array_equal(fev.hdr_coverage(dists, truth, levels=(0.5, 0.9), n_samples=500, rng=48),
                                  cov.coverage)
    # the plotting threshold on a histogram's own cells is the histogram's exact threshold
    h = _tied_histogram(k=1)
    for a in (0.2, 0.6, 0.95):
        got = plot.hdr_threshold(h.values, a, source="grid")
        assert math.log(got) == hdr.log_thresholds(h, a)[0]


def test_weighted_point_ranks_and_thresholds_by_brute_force():
    rng = np.random.default_rng(49)
    values = rng.integers(0, 6, size=50).astype(float)  # many ties
    masses = rng.uniform(size=50)
    at = np.r_[values[:30], [-1.0, 2.5, 9.0]]
    u = rng.uniform(size=at.size)
    w = masses / masses.sum()
    want = [w[values > x].sum() + ui * w[values == x].sum() for x, ui in zip(at, u)]
    # few queries (direct comparison) and many (sorted) take different paths
    np.testing.assert_allclose(hdr.ranks_from_masses(values, masses, at, u), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hdr.ranks_from_masses(values, masses, np.tile(at, 3), np.tile(u, 3)),
                               np.tile(want, 3), rtol=0, atol=1e-12)
    levels = np.array([0.01, 0.3, 0.5, 0.77, 1.0])
    np.testing.assert_array_equal(hdr.threshold_from_masses(values, masses, levels),
                                  [_brute_force_cell_threshold(values, masses, a) for a in levels])


def test_hdr_mechanism_bad_input():
    h = _tied_histogram()
    for bad in [(0.5, 1.0), 0.0, -0.1, (), float("nan"), "half"]:
        with pytest.raises(ValueError, match="levels must be probabilities"):
            hdr.log_thresholds(h, bad)
    with pytest.raises(ValueError, match="levels must be probabilities"):
        hdr.coverage([0.1, 0.2], (0.5, 1.5))
    with pytest.raises(ValueError, match="truth"):
        hdr.ranks(h, np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"truth must have shape \(2, 4\)"):
        hdr.ranks([h, Uniform()], quat.random(3, rng=0))
    with pytest.raises(ValueError, match=r"truth must have shape \(2, 4\)"):
        M.hdr_ranks([h, Uniform()], quat.random(2, rng=0)[0])
    with pytest.raises(TypeError, match=r"distributions\[1\] must be a Distribution"):
        hdr.ranks([h, "uniform"], quat.random(2, rng=0))
    with pytest.raises(ValueError, match="method must be one of"):
        hdr.log_thresholds(h, 0.5, method="quadrature")
    with pytest.raises(ValueError, match="no exact HDR for a Bingham"):
        hdr.log_thresholds(Bingham(np.eye(4), [-3.0, -2.0, -1.0, 0.0]), 0.5, method="exact")
    with pytest.raises(ValueError, match="n_samples must be a positive"):
        hdr.ranks(h, quat.random(2, rng=0), n_samples=0)


# ---------------------------------------------------------------- evaluate


def test_evaluate_collects_everything():
    rng = np.random.default_rng(20)
    truth = quat.random(20, rng=rng)
    noise = quat.from_rotvec(rng.normal(scale=0.1, size=(20, 3)))
    point = quat.multiply(truth, noise)
    dists = [IsotropicBingham(p, 50.0) for p in point]
    pts = rng.normal(size=(30, 3)) * 0.05
    obj = FakeObject(sym.cyclic(2), pts)
    ev = M.evaluate(dists, truth, symmetry=obj, point=point, hdr_samples=200, rng=rng)
    assert len(ev) == 20 and ev.symmetric
    np.testing.assert_allclose(ev.log_likelihood, M.log_likelihood(dists, truth))
    np.testing.assert_allclose(ev.mode_error, M.symmetric_angular_error(point, truth, obj.symmetry), atol=1e-10)
    np.testing.assert_allclose(ev.add, M.add(point, truth, pts), atol=1e-12)
    np.testing.assert_allclose(ev.point_log_density, [d.log_prob(p) for d, p in zip(dists, point)])
    s = ev.summary()
    assert s["distance_auc"] == s["add_s_auc"]
    assert 0 <= s["angular_auc"] <= 100 and {"hdr_50", "hdr_90"} <= s.keys()
    ev0 = M.evaluate(Uniform(), truth)
    assert ev0.add is None and not ev0.symmetric
    assert ev0.summary()["mean_log_likelihood"] == pytest.approx(M.LOG_UNIFORM_DENSITY)
    with pytest.raises(ValueError, match="point must have shape"):
        M.evaluate(dists, truth, point=point[:3])


def test_evaluate_accepts_precomputed_modes_and_objects_without_symmetry():
    truth = quat.random(5, rng=21)
    dists = [IsotropicBingham(t, 20.0) for t in truth]
    given = quat.random(5, rng=22)
    ev = M.evaluate(dists, truth, symmetry=FakeObject(None, np.ones((3, 3))), mode=given)
    np.testing.assert_allclose(ev.mode_error, quat.angle(given, truth), atol=1e-10)
    assert not ev.symmetric and ev.add is not None
    with pytest.raises(ValueError, match=r"mode must have shape \(5, 4\)"):
        M.evaluate(dists, truth, mode=given[:2])
