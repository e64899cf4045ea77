"""The compiled Bingham row kernels (normaliser, moment fit, sampler envelope) against independent
references and their own invariants."""

import json
import os
import subprocess
import sys
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack._kernels import bingham_fit as fit
from orienttrack._kernels import bingham_normaliser as K
from orienttrack._kernels import bingham_sampler as sampler
from orienttrack.distributions.normalizer_reference import log_normalizer_reference, moments_reference

ROOT = Path(__file__).resolve().parents[2]


def _mp_factors(x):
    """e^{-x} (I0, I1, I0 - I1, 2 I0 - 2 I1 - I1/x, I1/x) at 40 digits."""
    with mp.workdps(40):
        x = mp.mpf(x)
        i0, i1 = mp.besseli(0, x), mp.besseli(1, x)
        r = i1 / x if x else mp.mpf(0.5)
        e = mp.exp(-x)
        return [float(e * v) for v in (i0, i1, i0 - i1, 2 * i0 - 2 * i1 - r, r)]


#: Relative tolerance of the Bessel factors against mpmath: the series are summed with fused
#: multiply-adds where the CPU has them and with separate roundings where it has not, so the
#: bound leaves room over the measured worst case (1.4e-15, about 13 ulp, with FMA).
FACTOR_RTOL = 1e-14

X = [0.0, 1e-9, 0.3, 1.0, 4.999, 9.5, 15.0, 19.999, 20.0, 24.999, 25.0, 25.001, 29.9, 55.0, 199.0, 999.0, 1e3, 3e4, 1e7]


def test_bessel_factors_match_mpmath():
    got = K.bessel_factors(np.array(X))
    ref = np.array([_mp_factors(x) for x in X])
    np.testing.assert_allclose(got[:, [0, 1, 4]], ref[:, [0, 1, 4]], rtol=FACTOR_RTOL, atol=1e-300)
    # the differences: direct below x = 25 (losing up to log10(2x) digits), their own
    # asymptotic series above (full relative accuracy)
    small = np.array(X) < 25.0
    np.testing.assert_allclose(got[small, 2], ref[small, 2], rtol=5e-14)
    np.testing.assert_allclose(got[small, 3], ref[small, 3], rtol=2e-12)
    np.testing.assert_allclose(got[~small, 2:4], ref[~small, 2:4], rtol=FACTOR_RTOL)


def test_bessel_factors_at_the_top_of_every_taylor_term_bin():
    # the Taylor term count is tabulated in bins of x of 1/8: the hardest x of a bin is its top
    x = np.arange(1, 201) / 8.0 - 1e-9
    got = K.bessel_factors(x)
    ref = np.array([_mp_factors(v) for v in x])
    np.testing.assert_allclose(got[:, [0, 1, 4]], ref[:, [0, 1, 4]], rtol=FACTOR_RTOL, atol=1e-300)


def _random_rows(n, seed):
    rng = np.random.default_rng(seed)
    Z = np.zeros((n, 4))
    Z[:, 1:] = -(10.0 ** rng.uniform(-2, 5, size=(n, 3)))
    Z[::5] = rng.normal(scale=40, size=Z[::5].shape)  # positive entries and small spreads
    Z[1::7, 2] = Z[1::7, 3]  # ties
    return np.ascontiguousarray(rng.permuted(Z, axis=1))


def test_kernel_matches_the_numpy_reference():
    Z = _random_rows(3000, 0)
    ref = log_normalizer_reference(Z)
    np.testing.assert_allclose(K.log_normalizer(Z), ref, rtol=3e-14, atol=3e-14)
    # moments: the reference's direct Bessel differences lose digits when concentrated, so
    # compare where every concentration is moderate
    moderate = np.abs(Z).max(axis=1) <= 100.0
    np.testing.assert_allclose(K.moments(Z[moderate])[1], moments_reference(Z[moderate]), rtol=1e-12, atol=1e-15)


def _rows_at_mu(mu, rng, n=200):
    """Rows whose sinh-map parameter is ``mu`` (``asinh(W sqrt(c) / 2.5)``), with a spread of
    the other concentrations; ``W = 1`` for ``d <= 36``, ``sqrt(36 / d)`` above."""
    d = 10.0 ** rng.uniform(-2, 4, n)
    W = np.sqrt(36.0 / np.maximum(d, 36.0))
    c = (2.5 * np.sinh(mu) / W) ** 2
    a = 0.5 * d * rng.uniform(0, 1, n)  # z2 between z1 = 0 and z3 = -d
    return np.ascontiguousarray(np.stack([np.zeros(n), -2.0 * a, -d, -d - 2.0 * c], axis=1))


#: Sinh-map parameters just below every multiple of 1/8 up to 6. Each row's Gauss-Legendre
#: rule is chosen by mu and the hardest rows of a rule sit just below its bound: the rules'
#: bounds lie on this grid, and beyond 6 only the last (48-node) rule applies.
MU_SWEEP = [k / 8 * (1.0 - 1e-9) for k in range(1, 49)]


@pytest.mark.parametrize("mu", MU_SWEEP)
def test_every_node_rule_keeps_the_48_node_accuracy(mu):
    rng = np.random.default_rng(round(8 * mu))
    Z = _rows_at_mu(mu, rng, n=100)
    np.testing.assert_allclose(K.log_normalizer(Z), log_normalizer_reference(Z), rtol=3e-14, atol=3e-14)
    moderate = np.abs(Z).max(axis=1) < 300
    if moderate.any():
        np.testing.assert_allclose(K.moments(Z[moderate])[1], moments_reference(Z[moderate]), rtol=1e-12, atol=1e-15)
    if round(8 * mu) % 3 == 0:  # and against mpmath, at 16 of the parameters
        z = Z[0]
        assert float(K.log_normalizer(z[None])[0]) == pytest.approx(_mp_log_normalizer(z), rel=1e-13, abs=1e-13)


def _mp_log_normalizer(z):
    """``log F`` at 30 digits: mpmath quadrature of the Hopf formula in ``u`` split at the peaks."""
    with mp.workdps(30):
        z1, z2, z3, z4 = sorted((mp.mpf(float(x)) for x in z), reverse=True)
        a, c = (z1 - z2) / 2, (z3 - z4) / 2
        f = lambda u: (mp.exp(u * (z1 + z2) / 2 + (1 - u) * (z3 + z4) / 2 - z1)  # noqa: E731
                       * mp.besseli(0, u * a) * mp.besseli(0, (1 - u) * c))
        pts = sorted({mp.mpf(0), mp.mpf(1)} | {1 - mp.mpf(k) / max(c, 1) for k in (1, 10, 100) if k < max(c, 1)}
                     | {mp.mpf(k) / max(a, 1) for k in (1, 10, 100) if k < max(a, 1)})
        return float(mp.log(2 * mp.pi**2 * mp.quad(f, pts)) + z1)


def test_hessian_matches_finite_differences_of_moments():
    Z = _random_rows(40, 1)
    _, m, H = K.moment_hessian(Z)
    for j in range(4):
        h = (1e-6 * np.maximum(1.0, np.abs(Z[:, j])))[:, None]
        e = np.zeros(4)
        e[j] = 1.0
        fd = (K.moments(np.ascontiguousarray(Z + h * e))[1] - K.moments(np.ascontiguousarray(Z - h * e))[1]) / (2 * h)
        # the moment of the largest z is ~1 when concentrated, so its difference loses digits:
        # compare the others (its column follows from the zero row sums)
        top = np.argmax(Z, axis=1)
        scale = np.abs(H).max(axis=(1, 2))[:, None]
        err = np.abs(H[:, :, j] - fd)
        err[np.arange(len(Z)), top] = 0.0
        assert np.all(err <= 1e-4 * scale + 1e-13)
    np.testing.assert_allclose(H.sum(axis=2), 0.0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=4, max_size=4), st.floats(-1e4, 1e4))
def test_shift_identity_and_moments_sum(z, c):
    Z = np.array([z])
    L = K.log_normalizer(Z)[0]
    tol = 5e-14 * (abs(L) + abs(c) + np.abs(Z).max())
    assert abs(K.log_normalizer(Z + c)[0] - (L + c)) <= tol  # F(Z + c) = e^c F(Z)
    _, m, H = K.moment_hessian(Z)
    assert abs(m.sum() - 1.0) < 1e-13 and np.all(m >= 0)
    np.testing.assert_array_equal(H[0], H[0].T)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3.0, 5.0), min_size=3, max_size=3), st.permutations(range(4)))
def test_fit_round_trip(log_lams, perm):
    Z = np.r_[0.0, -(10.0 ** np.array(log_lams))][list(perm)][None]
    _, s = K.moments(Z)
    Zf = fit.fit_rows(s, -1e6, 1e-12, 100)[1]
    np.testing.assert_allclose(K.moments(Zf)[1], s, rtol=5e-12, atol=0)
    np.testing.assert_allclose(Zf, Z, rtol=1e-7, atol=1e-8)


def test_single_rows_and_batches_are_identical():
    Z = _random_rows(300, 2)
    batch = (K.log_normalizer(Z), *K.moment_hessian(Z), fit.fit_rows(K.moments(Z)[1], -1e6, 1e-12, 100)[1])
    for i in (0, 1, 150, 299):
        row = Z[i : i + 1]
        one = (K.log_normalizer(row), *K.moment_hessian(row), fit.fit_rows(K.moments(row)[1], -1e6, 1e-12, 100)[1])
        for a, b in zip(one, batch):
            np.testing.assert_array_equal(a[0], b[i])


_THREADS_SCRIPT = """
import json, hashlib, numpy as np
from orienttrack._kernels import bingham_fit as fit
from orienttrack._kernels import bingham_normaliser as K
from orienttrack._kernels import bingham_sampler as sampler
rng = np.random.default_rng(5)
Z = np.ascontiguousarray(-(10.0 ** rng.uniform(-2, 5, size=(2000, 4))))
out = [K.log_normalizer(Z), *K.moment_hessian(Z), fit.fit_rows(K.moments(Z)[1], -1e6, 1e-12, 100)[1]]
x = np.empty((500, 4))
sampler.sample_acg(np.array([0.0, 3.0, 30.0, 300.0]), 2.0, 500, np.random.default_rng(1), x)
out.append(x)
print(json.dumps([hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest() for a in out]))
"""


def _run(code, **env):
    full = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip().splitlines()[-1]


def test_results_do_not_depend_on_the_thread_count():
    one = _run(_THREADS_SCRIPT, NUMBA_NUM_THREADS="1")
    two = _run(_THREADS_SCRIPT, NUMBA_NUM_THREADS="2")
    assert json.loads(one) == json.loads(two)


def test_import_compiles_nothing():
    code = """
import sys, numba
import orienttrack, orienttrack.distributions, orienttrack.filters
compiled = [f"{m}.{k}" for m, mod in list(sys.modules.items()) if m.startswith("orienttrack")
            for k, v in vars(mod).items() if isinstance(v, numba.core.registry.CPUDispatcher) and v.signatures]
print(len(compiled), compiled)
"""
    assert _run(code).startswith("0 ")


def test_envelope_parameter_solves_its_equation():
    for lam in ([0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 5.0, 100.0], [0.0, 0.0, 1e5, 1e5], [0.0, 1e300, 1e300, 1e300]):
        lam = np.array(lam)
        b = sampler.envelope_parameter(lam)
        assert 1.0 <= b <= 4.0
        if b < 4.0:
            assert np.sum(1 / (b + 2 * lam)) == pytest.approx(1.0, abs=1e-14)


def test_scatter_fit_is_the_eigendecomposition_and_the_row_fit():
    rng = np.random.default_rng(3)
    M = np.linalg.qr(rng.standard_normal((4, 4)))[0]
    for s in ([0.7, 0.2, 0.07, 0.03], [0.4, 0.2, 0.2, 0.2], [0.5, 0.3, 0.2, 0.0]):
        S = (M * np.array(s)) @ M.T
        status, V, Z = fit.scatter_fit(S, -1e6, 1e-12, 100)
        assert status == K.OK and Z[3] == 0.0 and np.all(np.diff(Z) >= 0)
        np.testing.assert_allclose(V.T @ V, np.eye(4), atol=1e-14)
        expected = np.sort(fit.fit_rows(np.array([s]), -1e6, 1e-12, 100)[1][0])
        np.testing.assert_allclose(Z, expected, rtol=1e-10, atol=1e-10)
        # the Bingham (V, Z) has the scatter S (a zero moment is matched to 1/(2e6): the bound)
        np.testing.assert_allclose((V * K.moments(Z[None])[1][0]) @ V.T, S, atol=1e-12 if min(s) > 0 else 1e-6)
    assert fit.scatter_fit(np.diag([1.2, 0.0, 0.0, -0.2]), -1e6, 1e-12, 100)[0] == K.NEGATIVE
