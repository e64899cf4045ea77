"""Goodness-of-fit and interface tests of the exact (Kent–Ganeiber–Mardia) Bingham sampler.

Every statistical test uses a fixed seed, so it is deterministic; the thresholds are chosen
so that a correct sampler would fail with the stated false-alarm probability for a random
seed.
"""

import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.special import betainc, betaln, gammainc, gammaln, i0e
from scipy.spatial.transform import Rotation

from orienttrack.distributions.bingham_sampling import (
    kgm_acceptance_rate,
    kgm_envelope_parameter,
    sample_bingham,
)
from orienttrack.distributions.normalizer import bingham_moment_hessian

# 5-sigma two-sided CLT bound: false alarm 5.7e-7 per compared moment.
N_SIGMA = 5.0


def _random_orthogonal(seed):
    R = Rotation.random(random_state=seed).as_matrix()
    M = np.eye(4)
    M[1:, 1:] = R
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(4, 4)))
    return Q @ M


@pytest.mark.parametrize(
    "Z",
    [
        (0.0, 0.0, 0.0, 0.0),
        (0.0, -1.0, -1.0, -1.0),
        (3.0, -2.0, -10.0, 0.5),
        (0.0, -50.0, -400.0, -3000.0),
        (0.0, -1e5, -1e5, -1e5),
        (-1e5, -5e4, -1.0, 0.0),
    ],
)
def test_second_moments_match_normaliser_derivatives(Z):
    Z = np.array(Z)
    M = _random_orthogonal(3)
    n = 40000
    q = sample_bingham(M, Z, n, rng=123)
    proj2 = (q @ M) ** 2
    _, m, H = bingham_moment_hessian(Z)
    se = np.sqrt(np.clip(np.diag(H), 0, None) / n)
    assert np.all(np.abs(proj2.mean(axis=0) - m) <= N_SIGMA * se + 1e-15)
    # the off-diagonal second moments E[(M_i.q)(M_j.q)] vanish (sign symmetry)
    cross = (q @ M).T @ (q @ M) / n
    off = cross - np.diag(np.diag(cross))
    se_off = np.sqrt(np.outer(m, m) / n)  # Var((M_i.q)(M_j.q)) <= E[q_i^2 q_j^2] ~ m_i m_j
    assert np.all(np.abs(off) <= 2 * N_SIGMA * se_off + 1e-15)


# ------------------------------------------------------------- exact CDF of (mu.q)^2
def _iso_cdf(t, kappa):
    """Exact CDF of t = (mu.q)^2 under exp(kappa t): density ∝ t^{-1/2} (1-t)^{1/2} e^{kappa t}.

    Independent of the library's quadrature: a Beta law for kappa = 0, a series in
    incomplete Beta functions for moderate kappa, and for large kappa a series in
    incomplete Gamma functions in r = 1 - t (expanding (1-r)^{-1/2}).
    """
    t = np.asarray(t, float)
    if kappa == 0:
        return stats.beta(0.5, 1.5).cdf(t)
    if kappa <= 20:
        k = np.arange(200)
        logw = k * math.log(kappa) - gammaln(k + 1) + betaln(k + 0.5, 1.5)
        w = np.exp(logw - logw.max())
        return (w[None, :] * betainc(k[None, :] + 0.5, 1.5, t[:, None])).sum(1) / w.sum()
    r = 1.0 - t
    k = np.arange(60)
    logc = gammaln(2 * k + 1) - 2 * gammaln(k + 1) - k * math.log(4.0)  # (1-r)^{-1/2} coefficients
    logw = logc + gammaln(k + 1.5) - (k + 1.5) * math.log(kappa)
    w = np.exp(logw - logw.max())
    surv = (w[None, :] * gammainc(k[None, :] + 1.5, kappa * r[:, None])).sum(1) / w.sum()
    return 1.0 - surv


@pytest.mark.parametrize("kappa", [0.0, 1.0, 100.0, 1e4])
def test_isotropic_projection_ks(kappa):
    mean = np.array([0.5, 0.5, -0.5, 0.5])
    M = np.linalg.qr(np.column_stack([mean, np.random.default_rng(0).normal(size=(4, 3))]))[0]
    q = sample_bingham(M, np.array([kappa, 0.0, 0.0, 0.0]), 20000, rng=7)
    t = (q @ mean) ** 2
    res = stats.kstest(t, lambda x: _iso_cdf(x, kappa))
    assert res.pvalue > 1e-3  # false alarm 0.1%


@pytest.mark.parametrize("kappa", [0.5, 5.0, 100.0, 1e4])
def test_isotropic_projection_ks(kappa):
    # (mode.q)^2 against the exact CDF, and the direction of the remaining coordinates uniform
    # on S^2 (z-component uniform on [-1, 1], Archimedes) in each half of r, so it is also
    # independent of r
    # (in the principal frame, M = I; the canonical sign flips whole draws, which keeps both laws)
    q = sample_bingham(np.eye(4), np.array([kappa, 0.0, 0.0, 0.0]), 20000, rng=17)
    t = q[:, 0] ** 2
    assert stats.kstest(t, lambda x: _iso_cdf(x, kappa)).pvalue > 1e-3  # false alarm 0.1%
    rest = q[:, 1:] / np.linalg.norm(q[:, 1:], axis=1, keepdims=True)
    small = t > np.median(t)
    for part in (rest[small, 2], rest[~small, 2]):
        assert stats.kstest(part, stats.uniform(-1, 2).cdf).pvalue > 1e-3  # false alarm 0.1% each


def test_iso_cdf_reference_is_a_cdf():
    # sanity of the test's own reference: matches numerical integration of the density
    for kappa in (1.0, 100.0):
        # with s = w^2 the density s^{-1/2} (1-s)^{1/2} e^{kappa s} ds becomes smooth in w
        dens = lambda w: 2 * (1 - w * w) ** 0.5 * math.exp(kappa * (w * w - 1))  # noqa: E731
        total = integrate.quad(dens, 0, 1, epsabs=0, epsrel=1e-13, limit=200)[0]
        for x in (0.3, 0.9, 0.99):
            part = integrate.quad(dens, 0, math.sqrt(x), epsabs=0, epsrel=1e-13, limit=200)[0]
            assert _iso_cdf(np.array([x]), kappa)[0] == pytest.approx(part / total, abs=1e-9)


def test_anisotropic_hopf_coordinate_chi_square():
    # u = q1^2 + q2^2 in the principal frame has density ∝ the Hopf integrand on [0, 1]
    Z = np.array([2.0, -3.0, -6.0, -25.0])
    M = _random_orthogonal(11)
    n = 30000
    q = sample_bingham(M, Z, n, rng=99)
    p = q @ M
    u = p[:, 0] ** 2 + p[:, 1] ** 2

    def g(x):
        a, c = (Z[0] - Z[1]) / 2, (Z[2] - Z[3]) / 2
        return (math.exp(x * (Z[0] + Z[1]) / 2 + (1 - x) * (Z[2] + Z[3]) / 2 + x * abs(a) + (1 - x) * abs(c))
                * i0e(x * a) * i0e((1 - x) * c))

    total = integrate.quad(g, 0, 1, epsabs=0, epsrel=1e-12)[0]
    edges = np.quantile(u, np.linspace(0, 1, 21))
    edges[0], edges[-1] = 0.0, 1.0
    probs = np.array([integrate.quad(g, lo, hi, epsabs=0, epsrel=1e-12)[0] for lo, hi in zip(edges[:-1], edges[1:])])
    probs /= total
    counts = np.histogram(u, edges)[0]
    chi2 = np.sum((counts - n * probs) ** 2 / (n * probs))
    assert stats.chi2(19).sf(chi2) > 1e-3  # false alarm 0.1%


@pytest.mark.parametrize("kappa", [0.0, 0.1, 1.0, 3.0, 10.0, 100.0, 1e3, 1e4, 1e5])
def test_acceptance_rate_above_40_percent(kappa):
    Z = np.array([0.0, -kappa, -kappa, -kappa])
    assert kgm_acceptance_rate(Z) > 0.4


@pytest.mark.parametrize(
    "Z", [(0.0, -1.0, -30.0, -1e4), (0.0, 0.0, -1e3, -1e5), (0.0, -2.0, -2.0, -5.0), (0.0, -1e3, -1e3, -1e3)]
)
def test_acceptance_rate_anisotropic(Z):
    # (the sampler kernel's empirical acceptance is compared with this rate in
    # tests/_kernels/test_bingham_sampler_kernel.py)
    rate = kgm_acceptance_rate(np.array(Z))
    assert 0.4 < rate <= 1.0


def test_envelope_parameter():
    assert kgm_envelope_parameter(np.zeros(4)) == 4.0
    for Z in ([0.0, -1.0, -5.0, -100.0], [3.0, 3.0, -1e5, 2.0]):
        lam = max(Z) - np.array(Z)
        b = kgm_envelope_parameter(Z)
        assert 1.0 <= b <= 4.0
        assert np.sum(1 / (b + 2 * lam)) == pytest.approx(1.0, abs=1e-13)


def test_output_properties():
    M = _random_orthogonal(1)
    Z = np.array([0.0, -3.0, -9.0, -40.0])
    q = sample_bingham(M, Z, (3, 5), rng=np.random.default_rng(2))
    assert q.shape == (3, 5, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    assert np.all(q[..., 0] >= 0)
    assert sample_bingham(M, Z, 0).shape == (0, 4)
    np.testing.assert_array_equal(sample_bingham(M, Z, 500, rng=4), sample_bingham(M, Z, 500, rng=4))
    assert not np.array_equal(sample_bingham(M, Z, 50, rng=4), sample_bingham(M, Z, 50, rng=5))
    # Z + c is the same distribution, and the sampler gives the same draws
    np.testing.assert_array_equal(sample_bingham(M, Z + 17.0, 100, rng=8), sample_bingham(M, Z, 100, rng=8))


def test_mode_direction():
    M = _random_orthogonal(9)
    q = sample_bingham(M, np.array([0.0, -1e4, -1e4, -1e4]), 200, rng=0)
    # all draws within a few standard deviations (sqrt(2/kappa) rad per axis) of the mode
    mode = M[:, 0]
    angles = 2 * np.arccos(np.clip(np.abs(q @ mode), 0, 1))
    assert angles.max() < 8 * math.sqrt(2 / 1e4) * math.sqrt(3)


@pytest.mark.parametrize(
    "M, Z, n, exc, match",
    [
        (np.ones((4, 4)), np.zeros(4), 3, ValueError, "M must be orthogonal"),
        (np.eye(3), np.zeros(4), 3, ValueError, r"M must have shape \(4, 4\)"),
        (np.eye(4), np.zeros(3), 3, ValueError, r"Z must have shape \(4,\)"),
        (np.eye(4), np.array([0, np.nan, 0, 0]), 3, ValueError, "Z must be finite"),
        (np.eye(4), np.zeros(4), -1, ValueError, "non-negative"),
        (np.eye(4), np.zeros(4), 2.5, TypeError, "int"),
        (np.eye(4), np.zeros(4), True, TypeError, "bool"),
    ],
)
def test_rejects_bad_input(M, Z, n, exc, match):
    with pytest.raises(exc, match=match):
        sample_bingham(M, Z, n)


def test_rejects_bad_rng():
    with pytest.raises(TypeError, match="rng"):
        sample_bingham(np.eye(4), np.zeros(4), 3, rng="seed")
