"""Tests of the maximum-likelihood concentration fits (moment matching)."""

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack.distributions.concentration_fit import (
    MAX_CONCENTRATION,
    fit_bingham_concentrations,
    fit_isotropic_concentration,
    isotropic_concentration_from_small_moment,
)
from orienttrack.distributions.normalizer import bingham_moments, isotropic_bingham_moment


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
    # one row and a batch run the same row kernel: identical answers, reproducing the moments
    rng = np.random.default_rng(seed)
    Z = np.zeros((120, 4))
    Z[:, 1:] = -(10.0 ** rng.uniform(-2, 5, size=(120, 3)))
    Z[::4, 2] = Z[::4, 3]  # two equal
    Z[1::4, 1:] = Z[1::4, 1:2]  # isotropic
    Z = rng.permuted(Z, axis=1)
    _, S = bingham_moments(Z)
    batch = fit_bingham_concentrations(S)
    np.testing.assert_array_equal(np.stack([fit_bingham_concentrations(S[i]) for i in range(len(S))]), batch)
    np.testing.assert_array_equal(fit_bingham_concentrations(S[:10]), batch[:10])
    assert np.all(batch.max(axis=1) == 0.0)
    np.testing.assert_allclose(bingham_moments(batch)[1], S, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(batch, Z - Z.max(axis=1, keepdims=True), rtol=1e-7, atol=1e-7)
    # exact ties give exactly equal concentrations; a zero moment hits the bound
    assert float(np.ptp(fit_bingham_concentrations(np.array([0.1, 0.7, 0.1, 0.1]))[[0, 2, 3]])) == 0.0
    np.testing.assert_array_equal(fit_bingham_concentrations(np.array([0.0, 0.5, 0.5, 0.0])),
                                  [-MAX_CONCENTRATION, 0, 0, -MAX_CONCENTRATION])
    np.testing.assert_array_equal(fit_bingham_concentrations(np.full(4, 0.25)), 0.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 4.0), min_size=3, max_size=3), st.permutations(range(4)))
def test_fit_one_row_reaches_the_tolerance(log_lams, perm):
    # the moments reached are within the fit's tolerance (1e-12 relative, plus the
    # quadrature's own accuracy) for distinct targets from weak to concentrated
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
    # the fitted Z must reproduce each of three equal small moments to the fit's relative
    # tolerance (1e-12)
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
    # a scalar and an array run the same kernel: identical answers
    rng = np.random.default_rng(4)
    m = np.concatenate([rng.uniform(0.0, 1.0, 200), [0.0, 0.25, 1.0, 0.2499999, 1.0 - 1e-7, 1e-9, 0.5]])
    for neg in (False, True):
        vec = fit_isotropic_concentration(m, allow_negative=neg)
        one = np.array([fit_isotropic_concentration(x, allow_negative=neg) for x in m])
        assert all(np.ndim(fit_isotropic_concentration(x, allow_negative=neg)) == 0 for x in m[:3])
        np.testing.assert_array_equal(one, vec)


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




@pytest.mark.parametrize("kappa", [0.0, 3.0, 4e4, 1e8, 1e20, 1e150, 1e300])
def test_isotropic_fit_from_small_moment_is_exact(kappa):
    # relative accuracy in t = (1 - m)/3 however concentrated (kappa ~ 1/(2t))
    # Gaussian limit t = 1 / (2 kappa - 1) (relative error O(kappa^-2)) beyond mpmath's reach
    t = float(_mp_isotropic_small_moment(kappa)) if 0 < kappa < 1e6 else (0.25 if kappa == 0 else 1 / (2 * kappa - 1))
    got = float(isotropic_concentration_from_small_moment(t, 1e300))
    assert got == pytest.approx(kappa, rel=1e-9, abs=1e-9)


def test_fit_rejects_bad_bounds():
    for bad in (0.0, -1.0, 1e301, np.nan):
        with pytest.raises(ValueError, match="max_concentration"):
            fit_bingham_concentrations(np.full(4, 0.25), max_concentration=bad)
