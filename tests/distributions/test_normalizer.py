"""Tests of the exact Bingham normaliser, its derivatives and the concentration fits."""

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack.distributions.normalizer import (
    MAX_CONCENTRATION,
    bingham_log_normalizer,
    bingham_moment_hessian,
    bingham_moments,
    fit_bingham_concentrations,
    fit_isotropic_concentration,
    isotropic_bingham_log_normalizer,
    isotropic_bingham_moment,
)

LOG_2PI2 = math.log(2 * math.pi**2)


# ----------------------------------------------------------------------------- references
def _mp_reference(Z, weight=None, dps=30):
    """log F (and optionally E[q_i^2]) by mpmath quadrature of the 1-D Hopf formula.

    Pairs the sorted concentrations as (z1, z4), (z2, z3) — a different pairing from the
    library's — and splits the interval at the scales of the exponential and Bessel peaks.
    """
    with mp.workdps(dps):
        z = sorted((mp.mpf(float(x)) for x in Z), reverse=True)
        z1, z2, z3, z4 = z
        # pair (z1, z4) on the u-circle and (z2, z3) on the (1-u)-circle
        s1, a1 = (z1 + z4) / 2, (z1 - z4) / 2
        s2, a2 = (z2 + z3) / 2, (z2 - z3) / 2
        top = z1  # s1 + a1

        def g(u):
            return (mp.exp(u * (s1 + a1) + (1 - u) * (s2 + a2) - top)
                    * mp.besseli(0, u * a1) * mp.exp(-u * a1)
                    * mp.besseli(0, (1 - u) * a2) * mp.exp(-(1 - u) * a2))

        scales = [abs(z1 - z2), abs(a1), abs(a2)]
        pts = {mp.mpf(0), mp.mpf(1)}
        for sc in scales:
            for k in (0.1, 1, 10, 100):
                t = mp.mpf(k) / max(sc, 1e-30)
                if 0 < t < 1:
                    pts.add(t)
                    pts.add(1 - t)
        pts = sorted(pts)
        J = mp.quad(g, pts)
        logF = float(mp.log(2 * mp.pi**2) + top + mp.log(J))
        return logF


def _hopf_grid_log_normalizer(Z, n_theta=160, n_phi=64):
    """Independent 3-D quadrature of exp(sum z_i q_i^2) over S^3 without Bessel functions.

    Hopf angles: Gauss-Legendre in theta, trapezoidal (spectrally accurate) in both phis.
    """
    x, w = np.polynomial.legendre.leggauss(n_theta)
    th = (x + 1) * math.pi / 4
    wt = w * math.pi / 4
    ph = np.arange(n_phi) * 2 * math.pi / n_phi
    c1, s1 = np.cos(ph), np.sin(ph)
    ct, stt = np.cos(th), np.sin(th)
    z = np.asarray(Z, float)
    shift = z.max()
    # exponent = cos^2 th (z1 c1^2 + z2 s1^2) + sin^2 th (z3 c2^2 + z4 s2^2)
    e1 = z[0] * c1**2 + z[1] * s1**2 - shift
    e2 = z[2] * c1**2 + z[3] * s1**2 - shift
    E = np.exp(ct[:, None, None] ** 2 * e1[None, :, None] + stt[:, None, None] ** 2 * e2[None, None, :])
    inner = E.sum(axis=(1, 2)) * (2 * math.pi / n_phi) ** 2
    return math.log(np.sum(wt * ct * stt * inner)) + shift


REFERENCE_CASES = [
    (0.0, 0.0, 0.0, 0.0),
    (1.0, 1.0, 1.0, 1.0),
    (0.5, -0.3, 2.0, -1.0),
    (0.0, -1.0, -2.0, -3.0),
    (5.0, 3.0, -2.0, -7.0),
    (0.0, -1e-9, -2e-9, -1.0),  # near-equal pair
    (-3000.0, -2.0, -1.0, 0.0),
    (-1e5, -1e5, -1e5, 0.0),
    (-1e5, -5e4, -1.0, 0.0),
    (0.0, -1.0, -2.0, -1e5),
    (0.0, -35.0, -36.0, -1e5),
    (0.0, -1e3, -1e3, -1e5),
    (0.0, -20.0, -40.0, -60.0),
    (200.0, 150.0, -3.0, 1e3),  # positive
]


@pytest.mark.parametrize("Z", REFERENCE_CASES)
def test_log_normalizer_matches_mpmath(Z):
    ref = _mp_reference(Z)
    got = float(bingham_log_normalizer(np.array(Z)))
    assert abs(got - ref) <= 1e-13 * max(1.0, abs(ref))
    assert abs(got - ref) < 1e-10


@pytest.mark.parametrize("Z", [(0.5, -0.3, 2.0, -1.0), (0.0, -3.0, -8.0, -15.0), (-4.0, 1.0, 0.0, -0.5)])
def test_log_normalizer_matches_independent_3d_quadrature(Z):
    # checks the Hopf/Bessel reduction itself, not only its quadrature
    assert float(bingham_log_normalizer(Z)) == pytest.approx(_hopf_grid_log_normalizer(Z), abs=1e-11)


def test_uniform_value():
    assert float(bingham_log_normalizer(np.zeros(4))) == pytest.approx(math.log(2 * math.pi**2), abs=1e-14)
    assert float(bingham_log_normalizer(np.full(4, -7.5))) == pytest.approx(LOG_2PI2 - 7.5, abs=1e-14)


def test_isotropic_closed_form_matches_general_and_hypergeometric():
    kappa = np.array([-300.0, -5.0, -1e-6, 0.0, 1e-6, 0.7, 30.0, 250.0, 1e4, 1e5])
    Z = np.zeros((len(kappa), 4))
    Z[:, 0] = kappa
    iso = isotropic_bingham_log_normalizer(kappa)
    gen = bingham_log_normalizer(Z)
    np.testing.assert_allclose(iso, gen, rtol=1e-13, atol=1e-13)
    for k in (-5.0, 0.7, 30.0, 1e4):
        with mp.workdps(30):
            ref = float(mp.log(2 * mp.pi**2 * mp.hyp1f1(0.5, 2, k)))
        assert float(isotropic_bingham_log_normalizer(k)) == pytest.approx(ref, rel=1e-13, abs=1e-13)


def test_isotropic_moment_matches_general():
    kappa = np.array([-40.0, 0.0, 0.3, 12.0, 900.0, 5e4])
    Z = np.zeros((len(kappa), 4))
    Z[:, 0] = kappa
    m, var = isotropic_bingham_moment(kappa)
    _, mg, H = bingham_moment_hessian(Z)
    np.testing.assert_allclose(m, mg[:, 0], rtol=1e-12)
    np.testing.assert_allclose(var, H[:, 0, 0], rtol=1e-6, atol=1e-18)
    assert m[1] == 0.25 and var[1] == pytest.approx(1 / 16, rel=1e-12)


def test_batch_shapes_and_no_overflow():
    rng = np.random.default_rng(0)
    Z = rng.normal(scale=1e4, size=(3, 5, 4))
    L = bingham_log_normalizer(Z)
    assert L.shape == (3, 5) and np.all(np.isfinite(L))
    lf, m, H = bingham_moment_hessian(Z)
    assert m.shape == (3, 5, 4) and H.shape == (3, 5, 4, 4)
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(H))
    extreme = np.array([[1e6, -1e6, 0, 5e5], [-1e6, -1e6, -1e6, -1e6], [0, 0, 0, -1e7]])
    assert np.all(np.isfinite(bingham_log_normalizer(extreme)))
    # batched equals one-by-one (the single-Z path uses cached rules of its own: agreement
    # to the quadrature's accuracy), also across the internal chunk size
    big = rng.normal(scale=50, size=(5000, 4))
    np.testing.assert_allclose(bingham_log_normalizer(big)[[0, 4999, 2048, 2049]],
                               [bingham_log_normalizer(big[i]) for i in (0, 4999, 2048, 2049)],
                               rtol=1e-14, atol=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_z_path_matches_batch(seed):
    # one Z of shape (4,) takes a dedicated small-array path with cached quadrature rules
    # (truncation and map scale rounded to buckets, fewer nodes for a small spread); it must
    # agree with the batch to the accuracy of either (both ~1e-13 in log F against a
    # 160-node rule, 2e-12 relative in the smallest moments)
    rng = np.random.default_rng(seed)
    Z = -(10.0 ** rng.uniform(-3, 5, size=(200, 4)))
    Z[::5, 1] = Z[::5, 2]  # exact ties
    Z[::7] = rng.normal(scale=30, size=(Z[::7].shape[0], 4))  # positive entries too
    L, m, H = bingham_moment_hessian(Z)
    Lm, mm = bingham_moments(Z)
    for i in range(Z.shape[0]):
        Li, mi, Hi = bingham_moment_hessian(Z[i])
        assert Li.shape == () and mi.shape == (4,) and Hi.shape == (4, 4)
        np.testing.assert_allclose(Li, L[i], rtol=1e-14, atol=2e-13)
        np.testing.assert_allclose(bingham_log_normalizer(Z[i]), L[i], rtol=1e-14, atol=2e-13)
        np.testing.assert_allclose(mi, m[i], rtol=5e-12, atol=1e-300)
        np.testing.assert_allclose(bingham_moments(Z[i])[1], mm[i], rtol=5e-12, atol=1e-300)
        np.testing.assert_allclose(Hi, H[i], rtol=1e-10, atol=5e-14 * np.abs(H[i]).max())
        np.testing.assert_array_equal(Hi, Hi.T)


def test_single_z_path_rejects_bad_input():
    with pytest.raises(ValueError, match="finite"):
        bingham_log_normalizer(np.array([0.0, -1.0, np.nan, -2.0]))
    with pytest.raises(ValueError, match="finite"):
        bingham_moment_hessian(np.array([0.0, -np.inf, -1.0, -2.0]))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-2e4, 2e4, allow_nan=False), min_size=4, max_size=4),
    st.floats(-1e3, 1e3, allow_nan=False),
    st.permutations(range(4)),
)
def test_shift_and_permutation_invariance(z, c, perm):
    Z = np.array(z)
    L = float(bingham_log_normalizer(Z))
    tol = 1e-13 * max(1.0, abs(L), abs(c)) + 1e-13 * np.abs(Z).max()
    assert float(bingham_log_normalizer(Z + c)) == pytest.approx(L + c, abs=10 * tol)
    assert float(bingham_log_normalizer(Z[list(perm)])) == pytest.approx(L, abs=10 * tol)
    _, m = bingham_moments(Z)
    _, mp_ = bingham_moments(Z[list(perm)])
    np.testing.assert_allclose(mp_, m[list(perm)], rtol=1e-9, atol=1e-14)


MOMENT_CASES = [
    (0.0, 0.0, 0.0, 0.0),
    (0.3, -1.2, -5.0, 2.0),
    (0.0, -30.0, -200.0, -2000.0),
    (-3000.0, -2.0, -1.0, 0.0),
    (0.0, -1e4, -1e4, -5e4),
    (0.0, -0.5, -0.5, -0.5),
]


@pytest.mark.parametrize("Z", MOMENT_CASES)
def test_moments_are_gradient(Z):
    Z = np.array(Z)
    lf, m = bingham_moments(Z)
    assert float(lf) == pytest.approx(float(bingham_log_normalizer(Z)), abs=1e-15 * max(1, abs(lf)))
    assert m.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(m >= 0)
    h = 1e-4 * max(1.0, np.abs(Z).max() ** 0.5)
    fd = np.array([(bingham_log_normalizer(Z + h * e) - bingham_log_normalizer(Z - h * e)) / (2 * h)
                   for e in np.eye(4)])
    np.testing.assert_allclose(m, fd, atol=1e-8, rtol=1e-6)


@pytest.mark.parametrize("Z", MOMENT_CASES)
def test_hessian_is_moment_derivative(Z):
    Z = np.array(Z)
    _, m, H = bingham_moment_hessian(Z)
    np.testing.assert_allclose(H, H.T, atol=1e-18)
    np.testing.assert_allclose(H.sum(axis=1), 0.0, atol=1e-14)
    assert np.linalg.eigvalsh(H).min() > -1e-12
    h = 1e-4
    fd = np.array([(bingham_moments(Z + h * e)[1] - bingham_moments(Z - h * e)[1]) / (2 * h)
                   for e in np.eye(4)])
    # fd[j, i] = d m_i / d z_j; the moment of the largest z is close to 1 when concentrated,
    # so its finite difference loses digits: compare the others (its row follows from the
    # zero row sums checked above)
    rest = [i for i in range(4) if i != int(np.argmax(Z))]
    np.testing.assert_allclose(H[:, rest], fd[:, rest], atol=1e-7 * np.abs(H).max() + 1e-15, rtol=1e-5)


def _mp_moments(Z, dps=20):
    """E[q_i^2] by mpmath quadrature of the moment integrals (pairing (z1, z2), (z3, z4))."""
    with mp.workdps(dps):
        z1, z2, z3, z4 = (mp.mpf(float(x)) for x in Z)  # already sorted descending
        a, c, d = (z1 - z2) / 2, (z3 - z4) / 2, z1 - z3
        I = lambda n, x: mp.besseli(n, x) * mp.exp(-x)  # noqa: E731

        def weight(k):
            def f(v):
                u = 1 - v
                base = mp.exp(-v * d)
                if k == 0:
                    return base * I(0, u * a) * I(0, v * c)
                if k in (1, 2):
                    sgn = 1 if k == 1 else -1
                    return base * u / 2 * (I(0, u * a) + sgn * I(1, u * a)) * I(0, v * c)
                sgn = 1 if k == 3 else -1
                return base * v / 2 * I(0, u * a) * (I(0, v * c) + sgn * I(1, v * c))
            return f

        pts = sorted({mp.mpf(0), mp.mpf(1)} | {mp.mpf(t) / s for s in (float(d), float(c)) if s > 0
                                              for t in (0.1, 1, 3, 10, 30) if t / s < 1})
        J = mp.quad(weight(0), pts)
        return [float(mp.quad(weight(k), pts) / J) for k in (1, 2, 3, 4)]


def test_moments_match_mpmath_concentrated():
    Z = np.array([0.0, -7.0, -300.0, -2e4])
    _, m = bingham_moments(Z)
    np.testing.assert_allclose(m, _mp_moments(Z), rtol=1e-12)


def test_uniform_moments_and_hessian():
    _, m, H = bingham_moment_hessian(np.zeros(4))
    np.testing.assert_allclose(m, 0.25, atol=1e-15)
    expected = (np.eye(4) - 0.25) / 12.0  # Var(q_i^2) = 1/16, Cov = -1/48 on S^3
    np.testing.assert_allclose(H, expected, atol=1e-14)


def test_concentrated_moments_gaussian_limit():
    k = 1e5
    _, m = bingham_moments(np.array([0.0, -k, -2 * k, -4 * k]))
    np.testing.assert_allclose(m[1:], [1 / (2 * k), 1 / (4 * k), 1 / (8 * k)], rtol=2e-4)


# -------------------------------------------------------------------------------- fits
@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-5e4, 0.0, allow_nan=False), min_size=3, max_size=3), st.permutations(range(4)))
def test_fit_round_trip(z, perm):
    Z = np.array([0.0] + z)[list(perm)]
    _, s = bingham_moments(Z)
    Zf = fit_bingham_concentrations(s)
    assert Zf.max() == 0.0
    np.testing.assert_allclose(Zf, Z, rtol=1e-7, atol=1e-7)


def test_fit_batched_and_special_cases():
    s = np.array([
        [0.25, 0.25, 0.25, 0.25],
        [0.4, 0.2, 0.2, 0.2],
        [0.1, 0.1, 0.1, 0.7],
        [0.5, 0.5, 0.0, 0.0],
        [0.1, 0.2, 0.3, 0.4],
    ])
    Z = fit_bingham_concentrations(s)
    assert Z.shape == (5, 4)
    np.testing.assert_array_equal(Z[0], 0.0)
    assert Z[1, 1] == Z[1, 2] == Z[1, 3] < 0 and Z[1, 0] == 0
    assert Z[2, 0] == Z[2, 1] == Z[2, 2] < 0 and Z[2, 3] == 0
    np.testing.assert_array_equal(Z[3], [0, 0, -MAX_CONCENTRATION, -MAX_CONCENTRATION])
    np.testing.assert_allclose(bingham_moments(Z[[1, 2, 4]])[1], s[[1, 2, 4]], atol=1e-13)
    # isotropic pattern: the fitted Z reproduces the target (pyrecest's fsolve misses this)
    Zi = fit_bingham_concentrations(np.array([0.7, 0.1, 0.1, 0.1]))
    assert float(np.ptp(Zi[1:])) == 0.0
    kappa = fit_isotropic_concentration(0.7)
    assert -Zi[1] == pytest.approx(kappa, rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1])
def test_fit_single_row_matches_batch(seed):
    # one row of moments takes a scalar-control-flow Newton path; it must solve the same
    # equations as the batch (moments reproduced relative to each target) and agree with it
    rng = np.random.default_rng(seed)
    Z = np.zeros((120, 4))
    Z[:, 1:] = -(10.0 ** rng.uniform(-2, 5, size=(120, 3)))
    Z[::4, 2] = Z[::4, 3]  # two equal
    Z[1::4, 1:] = Z[1::4, 1:2]  # isotropic
    Z = rng.permuted(Z, axis=1)
    _, S = bingham_moments(Z)
    batch = fit_bingham_concentrations(S)
    for i in range(Z.shape[0]):
        zi = fit_bingham_concentrations(S[i])
        assert zi.shape == (4,) and zi.max() == 0.0
        _, mi = bingham_moments(zi)
        np.testing.assert_allclose(mi, S[i], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(zi, batch[i], rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(zi, Z[i] - Z[i].max(), rtol=1e-7, atol=1e-7)
    # exact ties give exactly equal concentrations; a zero moment hits the bound
    assert float(np.ptp(fit_bingham_concentrations(np.array([0.1, 0.7, 0.1, 0.1]))[[0, 2, 3]])) == 0.0
    np.testing.assert_array_equal(fit_bingham_concentrations(np.array([0.0, 0.5, 0.5, 0.0])),
                                  [-MAX_CONCENTRATION, 0, 0, -MAX_CONCENTRATION])
    np.testing.assert_array_equal(fit_bingham_concentrations(np.full(4, 0.25)), 0.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 4.0), min_size=3, max_size=3), st.permutations(range(4)))
def test_fit_one_row_reaches_the_tolerance(log_lams, perm):
    # the one-row Newton iteration may end on a predicted residual (quadratic convergence);
    # the moments it reaches must still be within the fit's tolerance (1e-12 relative, plus
    # the quadrature's own accuracy) for distinct targets from weak to concentrated
    Z = np.r_[0.0, -(10.0 ** np.array(log_lams))][list(perm)]
    _, s = bingham_moments(Z)
    if np.min(np.diff(np.sort(s))) < 1e-6 * s.min():
        return  # near-ties are covered elsewhere
    _, m = bingham_moments(fit_bingham_concentrations(s))
    np.testing.assert_allclose(m, s, rtol=3e-12, atol=0)


def test_fit_very_concentrated():
    Z = np.array([0.0, -1e5, -3e5, -9e5])
    _, s = bingham_moments(Z)
    np.testing.assert_allclose(fit_bingham_concentrations(s), Z, rtol=1e-8)


def _mp_isotropic_small_moment(kappa):
    """E[(e·q)²] for e ⟂ mean under exp(kappa (mean·q)²), by mpmath: (1 - m) / 3 with
    m = I1(x) / (2 x (I0(x) - I1(x))), x = kappa / 2, at 50 digits."""
    with mp.workdps(50):
        x = mp.mpf(kappa) / 2
        m = mp.besseli(1, x) / (2 * x * (mp.besseli(0, x) - mp.besseli(1, x)))
        return (1 - m) / 3


@pytest.mark.parametrize("kappa", [1e-3, 0.7, 5.0, 19.9, 39.9, 40.1, 59.8, 80.0, 399.0, 401.0,
                                   3e3, 4.7e4, 9e5])
def test_fit_isotropic_moments_exact_in_the_small_ones(kappa):
    # three equal small moments take a closed-form path with no 4-D quadrature; the fitted
    # Z must still reproduce each small moment to the fit's relative tolerance (1e-12)
    t = _mp_isotropic_small_moment(kappa)
    s = np.array([float(1 - 3 * t), float(t), float(t), float(t)])
    Z = fit_bingham_concentrations(s)
    assert Z[0] == 0.0 and Z[1] == Z[2] == Z[3]
    assert -Z[1] == pytest.approx(kappa, rel=1e-10)
    _, m = bingham_moments(Z)
    np.testing.assert_allclose(m[1:], s[1:], rtol=1e-12)
    # the same targets as eigenvalues of a rotated scatter (equal only to rounding)
    rng = np.random.default_rng(0)
    M = np.linalg.qr(rng.standard_normal((4, 4)))[0]
    ev = np.linalg.eigvalsh((M * s) @ M.T)
    Zr = fit_bingham_concentrations(ev / ev.sum())
    _, mr = bingham_moments(Zr)
    np.testing.assert_allclose(mr, ev / ev.sum(), rtol=1e-11, atol=1e-16)


@pytest.mark.parametrize(
    "bad, match",
    [
        ([0.5, 0.5, 0.5, -0.5], "non-negative"),
        ([0.3, 0.3, 0.3, 0.3], "sum to 1"),
        ([0.5, 0.5, 0.0], r"shape \(\.\.\., 4\)"),
        ([np.nan, 0.5, 0.25, 0.25], "finite"),
    ],
)
def test_fit_rejects_invalid_moments(bad, match):
    with pytest.raises(ValueError, match=match):
        fit_bingham_concentrations(bad)


@settings(max_examples=30, deadline=None)
@given(st.floats(-1e5, 1e5, allow_nan=False))
def test_fit_isotropic_round_trip(kappa):
    m, _ = isotropic_bingham_moment(kappa)
    got = fit_isotropic_concentration(m, allow_negative=True)
    assert float(got) == pytest.approx(kappa, rel=1e-8, abs=1e-8)


def test_fit_isotropic_scalar_matches_vectorised():
    # a scalar target takes a float-only Newton path; same answers as the array path
    rng = np.random.default_rng(4)
    m = np.concatenate([rng.uniform(0.0, 1.0, 200), [0.0, 0.25, 1.0, 0.2499999, 1.0 - 1e-7, 1e-9, 0.5]])
    for neg in (False, True):
        vec = fit_isotropic_concentration(m, allow_negative=neg)
        one = np.array([fit_isotropic_concentration(x, allow_negative=neg) for x in m])
        assert all(np.ndim(fit_isotropic_concentration(x, allow_negative=neg)) == 0 for x in m[:3])
        np.testing.assert_allclose(one, vec, rtol=1e-10, atol=1e-12)


def test_fit_isotropic_clipping_and_limits():
    assert float(fit_isotropic_concentration(0.25)) == 0.0
    assert float(fit_isotropic_concentration(0.1)) == 0.0  # clipped by default
    assert float(fit_isotropic_concentration(0.1, allow_negative=True)) < 0.0
    assert float(fit_isotropic_concentration(1.0)) == MAX_CONCENTRATION
    k = fit_isotropic_concentration(np.array([[0.3, 0.9], [0.999, 0.25]]))
    assert k.shape == (2, 2)
    # concentrated limit: 1 - m ~ 3 / (2 kappa)
    assert float(fit_isotropic_concentration(1 - 1.5e-5)) == pytest.approx(1e5, rel=1e-4)


@pytest.mark.parametrize("bad, match", [(1.5, r"\[0, 1\]"), (-0.1, r"\[0, 1\]"), (np.nan, "finite")])
def test_fit_isotropic_rejects(bad, match):
    with pytest.raises(ValueError, match=match):
        fit_isotropic_concentration(bad)


@pytest.mark.parametrize(
    "bad, exc, match",
    [
        (np.zeros(3), ValueError, r"Z must have shape \(\.\.\., 4\)"),
        (np.array([0, 0, np.inf, 0]), ValueError, "Z must be finite"),
        (np.array([0, 0, np.nan, 0]), ValueError, "Z must be finite"),
        (5.0, ValueError, r"shape \(\.\.\., 4\)"),
        ("abcd", TypeError, "numeric"),
    ],
)
def test_normalizer_rejects_bad_input(bad, exc, match):
    with pytest.raises(exc, match=match):
        bingham_log_normalizer(bad)
    with pytest.raises(exc, match=match):
        bingham_moments(bad)
