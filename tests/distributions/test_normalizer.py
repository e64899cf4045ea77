"""Tests of the exact Bingham normaliser and its derivatives (public facade)."""

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack.distributions.normalizer import (
    MAX_SPREAD,
    bingham_log_normalizer,
    bingham_moment_hessian,
    bingham_moments,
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
    assert m[1] == pytest.approx(0.25, rel=1e-14) and var[1] == pytest.approx(1 / 16, rel=1e-12)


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
    # batched equals one-by-one, bit for bit (the same row kernel), serial and threaded drivers
    big = rng.normal(scale=50, size=(500, 4))
    for f in (bingham_log_normalizer, lambda z: bingham_moments(z)[1], lambda z: bingham_moment_hessian(z)[2]):
        batch = f(big)
        np.testing.assert_array_equal(np.stack([f(big[i]) for i in (0, 63, 64, 499)]), batch[[0, 63, 64, 499]])
        np.testing.assert_array_equal(f(big[:10]), batch[:10])


def test_single_z_rejects_bad_input():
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


def test_huge_concentrations_are_exact():
    # F of the isotropic Bingham exp(-kappa (1 - (mu·q)²)): closed form 2 pi² e^{-x}(I0 - I1)(x)
    # at x = kappa/2, whose asymptotic series ~ (2 pi x)^{-1/2} (1/(2x) + 3/(16x²)) is exact there
    for kappa in (1e6, 1e50, 1e150, 1e300):
        x = kappa / 2
        if kappa < 1e10:
            with mp.workdps(40):
                y = mp.mpf(x)
                ref = float(mp.log(2 * mp.pi**2 * mp.exp(-y) * (mp.besseli(0, y) - mp.besseli(1, y))))
        else:
            ref = LOG_2PI2 - 0.5 * math.log(2 * math.pi * x) + math.log(0.5 / x) + math.log1p(3 / (8 * x))
        got = float(bingham_log_normalizer(np.array([-kappa, -kappa, -kappa, 0.0])))
        assert got == pytest.approx(ref, rel=1e-14, abs=1e-12)
        _, m = bingham_moments(np.array([-kappa, -kappa, -kappa, 0.0]))
        np.testing.assert_allclose(m[:3], 1 / (2 * kappa - 1), rtol=1e-11)  # Gaussian limit
    with pytest.raises(ValueError, match="1e\\+300"):
        bingham_log_normalizer(np.array([-MAX_SPREAD * 1.5, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="kappa"):
        isotropic_bingham_log_normalizer(2e300)
