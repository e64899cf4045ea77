"""Row kernels of the Bingham normaliser on S^3: ``log F``, its moments and Hessian.

One implementation, compiled with numba (``njit(cache=True)``). A kernel works on rows: ``Z``
is a C-contiguous float64 array of shape (n, 4), validated by the caller
(:mod:`orienttrack.distributions.normalizer`). A single ``Z`` is a batch of one row and runs
the same per-row code (:func:`row`); batches of at least ``PARALLEL_FROM`` rows are spread over
threads with ``prange``, each row computed alone, so no result depends on the batch, the call
history or the thread count. The moment fit (:mod:`orienttrack._kernels.bingham_fit`) calls
:func:`row` and :func:`sort_descending`; the sampler is :mod:`orienttrack._kernels.bingham_sampler`.

Normaliser
----------
Sort ``z1 >= z2 >= z3 >= z4`` and pair ``(z1, z2)``, ``(z3, z4)``. In Hopf coordinates the
two circle integrals are Bessel functions and, with ``w = sinθ``, ``v = w²``, ``u = 1 - v``,
``a = (z1 - z2)/2``, ``c = (z3 - z4)/2``, ``d = z1 - z3 >= 0``::

    F(Z) = 2 pi² e^{z1} ∫_0^1 2w e^{-v d} i0e(u a) i0e(v c) dw,      i0e(x) = e^{-x} I0(x)

(DESIGN.md's formula in ``w``). The integrand is analytic in ``w``; it is truncated where
``e^{-v d} < e^{-36}`` (``w <= W = sqrt(36/d)``), and ``w = W sinh(μ s)/sinh(μ)`` with
``μ = asinh(W sqrt(c) / 2.5)`` puts the nodes of a Gauss–Legendre rule in ``s`` on the
peak of ``i0e(v c)`` (width ``~1/sqrt(c)``) at ``w = 0``; the rule has 24 to 48 nodes, chosen
by ``μ`` alone (``_N_NODES``, ``_MU_BELOW``), so every level of a row (``log F``, moments,
Hessian) uses the same nodes. ``μ`` is rounded to the nearest multiple of 1/8 up to 16 (beyond,
concentration ratios over about 1e11, it is used as it is), whose mapped nodes and weights are
tabulated once, so a node costs one exponential and the two Bessel factors. ``W²`` and the integrand's scale
``1/sqrt(a c)`` are taken out of the sum as logarithms (and ``v/W²`` used in the moments), so
neither ``log F`` nor the smallest moments underflow up to concentrations of 1e300. Derivatives come from
differentiating under the integral (``I0' = I1``): the moments ``E[q_i²]`` and, with the
fourth moments, the Hessian ``Cov(q_i², q_j²)`` (its row of the largest ``z`` from
``Σ_j H_ij = 0``).

Bessel functions
----------------
``e^{-x} I0``, ``e^{-x} I1``, their difference and ``2(I0 - I1) - I1/x`` (the fourth-moment
factor) are evaluated below ``x = 25`` from their Taylor series in ``x²/4`` (positive terms,
Horner, degree growing with ``x``) with ``e^{-x}`` folded into the node's single exponential,
and above from their asymptotic series in ``1/x`` (6 to 27 terms; the differences from their own
series, which start at ``1/x`` and ``1/x²``, so they keep full relative accuracy). Both are
within a few 1e-16 of mpmath (tested). The number of Taylor terms is tabulated in steps of
``x`` of 1/8 (the fewest whose tail is under 1e-17 of the sum). The series and the row
kernel are compiled with ``fastmath={"contract"}`` only: ``a*b + c`` may become one fused
multiply-add (one rounding instead of two); nothing is reassociated, so every sum keeps its
order and a row's result is the same in any batch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = [
    "PARALLEL_FROM", "OK", "NOT_FINITE", "TOO_SPREAD", "NEGATIVE", "NOT_NORMALISED",
    "asymptotic_coefficients", "normalizer_rows", "log_normalizer", "moments", "moment_hessian",
    "bessel_factors", "row", "sort_descending",
]

#: Rows from which a batch is spread over threads (smaller ones run on the calling thread).
PARALLEL_FROM = 64

_LOG_2PI2 = math.log(2.0 * math.pi**2)
#: Gauss-Legendre rules by the sinh-map parameter ``mu`` of the row: ``_N_NODES[i]`` nodes
#: while ``mu < _MU_BELOW[i]`` (the last rule for every larger ``mu``). The quadrature error
#: is governed by ``mu`` (how far the map stretches the peak at ``w = 0``), not by the other
#: concentrations. Measured against a 300-node rule over 1.2e5 random rows, each rule reaches
#: the accuracy of 48 nodes (rounding: about 1e-14 relative) up to ``mu`` 0.125-0.25 above
#: its bound; over another 4e5 rows ``log F``, the moments and the Hessian are as accurate
#: as with 48 nodes everywhere. A concentrated row of the Bingham filter (``mu`` near 0.05)
#: takes 24 nodes, the hardest rows (``c`` large against ``d``) 48.
_N_NODES = (24, 28, 32, 40, 48)
_MU_BELOW = (1.375, 1.875, 2.25, 3.375, math.inf)
_SCALE = 2.5  # sinh-map scale in units of the peak width 1/sqrt(c)
_TRUNC = 36.0  # integrate only where e^{-v d} >= e^{-36}
_MU_MIN = 0.05
_X_SWITCH = 25.0  # Taylor series below, asymptotic series above
_N_ASYMPTOTIC = 27  # terms at most


def asymptotic_coefficients(nu_weights, n_terms: int = _N_ASYMPTOTIC) -> np.ndarray:
    """Coefficients ``b_k`` with ``Σ_ν c_ν e^{-x} I_ν(x) ~ (2 pi x)^{-1/2} Σ_k b_k x^{-k}``.

    Parameters
    ----------
    nu_weights : sequence of (nu, c_nu) pairs
        The combination, e.g. ``((0, 1.0), (1, -1.0))`` for ``I0 - I1``.
    n_terms : int
        Number of coefficients.

    Returns
    -------
    numpy.ndarray of shape (n_terms,)
    """
    b = np.zeros(n_terms)
    for nu, weight in nu_weights:
        term = 1.0
        b[0] += weight
        for k in range(1, n_terms):
            term *= -(4.0 * nu * nu - (2 * k - 1) ** 2) / (k * 8.0)
            b[k] += weight * term
    return b


def _taylor_coefficients(shift: int, n: int = 41) -> np.ndarray:
    """``1 / (k! (k + shift)!)``, ``k < n``: ``I_shift(x) = (x/2)^shift Σ_k c_k (x²/4)^k``."""
    return np.array([1.0 / (math.factorial(k) * math.factorial(k + shift)) for k in range(n)])


_T0 = _taylor_coefficients(0, 42)
_T1 = _taylor_coefficients(1, 42)
_A0 = asymptotic_coefficients(((0, 1.0),))
_A1 = asymptotic_coefficients(((1, 1.0),))
_AM = asymptotic_coefficients(((0, 1.0), (1, -1.0)))
# 2 I0 - 2 I1 - I1/x = 1.5 I0 - 2 I1 + 0.5 I2 (I2 = I0 - 2 I1 / x)
_AF = asymptotic_coefficients(((0, 1.5), (1, -2.0), (2, 0.5)))


def _gauss_legendre_rules():
    """Nodes and weights on [0, 1] of every rule of ``_N_NODES``, one row each (zero-padded)."""
    S = np.zeros((len(_N_NODES), max(_N_NODES)))
    W = np.zeros_like(S)
    for i, n in enumerate(_N_NODES):
        x, w = np.polynomial.legendre.leggauss(n)
        S[i, :n], W[i, :n] = 0.5 * (x + 1.0), 0.5 * w
    return S, W


_GL_S, _GL_W = _gauss_legendre_rules()
_GL_N = np.array(_N_NODES, dtype=np.int64)
_GL_MU = np.array(_MU_BELOW)

#: The map is tabulated at ``mu = j * _MU_STEP`` (``j < _N_MU``) and a row uses the nearest
#: tabulated ``mu`` (at most ``_MU_STEP / 2`` from its own: each rule keeps its accuracy that far
#: beyond its bound); a larger ``mu`` (concentration ratios over about 1e11) maps its nodes itself.
_MU_STEP = 0.125
_N_MU = 129


def _map_tables():
    """``(w/W, weight · 2 (w/W) dw/ds / W)`` at the nodes of rule ``rule(j)`` for ``mu = j · _MU_STEP``
    (zero-padded); ``mu = 0`` is the identity map's limit (``mu = _MU_MIN`` is used instead)."""
    wn = np.zeros((_N_MU, _GL_S.shape[1]))
    base = np.zeros_like(wn)
    for j in range(_N_MU):
        mu = max(j * _MU_STEP, _MU_MIN)
        wn[j], base[j] = _map_nodes(mu, np.searchsorted(_GL_MU, mu, side="right"))
    return wn, base


def _map_nodes(mu, rule):
    s, weights = _GL_S[rule], _GL_W[rule]
    wn = np.sinh(mu * s) / math.sinh(mu)
    return wn, weights * 2.0 * wn * mu * np.cosh(mu * s) / math.sinh(mu)


_MAP_WN, _MAP_BASE = _map_tables()


#: Bins per unit of ``x`` of the Taylor-term table.
_TAYLOR_BINS = 8


def _taylor_terms() -> np.ndarray:
    """Terms of the series of ``I0`` needed below ``x = (i + 1) / _TAYLOR_BINS``, ``x <= 25``:
    the fewest ``n`` whose tail ``Σ_{k>=n} t^k/(k!)²`` (``t = x²/4``) is under 1e-17 of the
    sum (positive terms, so summed accurately in float64). The series of ``I1`` has the
    relatively smaller tail (its terms carry an extra ``1/(k+1)``)."""
    x = np.arange(1, int(_X_SWITCH * _TAYLOR_BINS) + 1) / _TAYLOR_BINS
    k = np.arange(80)
    log_terms = 2 * k[None, :] * np.log(x[:, None] / 2) - 2 * np.array([math.lgamma(j + 1) for j in k])
    terms = np.exp(log_terms - log_terms.max(axis=1, keepdims=True))
    tails = np.cumsum(terms[:, ::-1], axis=1)[:, ::-1]  # tails[:, n] = Σ_{k>=n}
    n = np.argmax(tails < 1e-17 * tails[:, :1], axis=1)
    return np.minimum(n, len(_T0)).astype(np.int64)


_TAYLOR_TERMS = _taylor_terms()


@njit(cache=True, fastmath={"contract"})
def _horner(c, y, n):
    """``Σ_{k<n} c_k y^k``."""
    acc = c[n - 1]
    for k in range(n - 2, -1, -1):
        acc = acc * y + c[k]
    return acc


@njit(cache=True)
def _asymptotic_terms(x, differences):
    """Terms of the asymptotic series at ``x >= 25`` for a relative error under 2e-16 (from
    mpmath): of ``I0`` alone, or of the differences (which start at ``1/x`` and ``1/x²``)."""
    if x < 30.0:
        return 27 if differences else 17
    if x < 60.0:
        return 22 if differences else 15
    if x < 200.0:
        return 15 if differences else 10
    if x < 1000.0:
        return 11 if differences else 7
    return 8 if differences else 6


@njit(cache=True, fastmath={"contract"})
def _circle(x, level):
    """Bessel factors of one Hopf circle at ``x >= 0``: ``(shift, g, i0, i1, dm, f4, r)``.

    With ``G = exp(shift) g`` (the factor kept apart so that ``dm ~ 1/x`` and ``f4 ~ 1/x²``
    stay normal numbers up to ``x = 1e300``): ``G i0 = e^{-x} I0(x)``, ``G i1 = e^{-x} I1``, ``G dm = e^{-x}(I0 - I1)``,
    ``G f4 = e^{-x}(2 I0 - 2 I1 - I1/x)``, ``G r = e^{-x} I1/x``. ``level`` 0 computes ``i0``
    only, 1 adds ``i1`` and ``dm``, 2 adds ``f4`` and ``r``.
    """
    if x < _X_SWITCH:
        t = 0.25 * x * x
        n = _TAYLOR_TERMS[int(x * _TAYLOR_BINS)]
        p = _horner(_T0, t, n)
        if level == 0:
            return -x, 1.0, p, 0.0, 0.0, 0.0, 0.0
        r = 0.5 * _horner(_T1, t, n)
        i1 = x * r
        dm = p - i1
        return -x, 1.0, p, i1, dm, 2.0 * dm - r, r
    y = 1.0 / x
    scale = 1.0 / math.sqrt(2.0 * math.pi * x)
    if level == 0:
        return 0.0, scale, _horner(_A0, y, _asymptotic_terms(x, False)), 0.0, 0.0, 0.0, 0.0
    n = _asymptotic_terms(x, True)
    p = _horner(_A0, y, n)
    i1 = _horner(_A1, y, n)
    dm = _horner(_AM, y, n)
    f4 = _horner(_AF, y, n) if level == 2 else 0.0
    return 0.0, scale, p, i1, dm, f4, i1 * y


@njit(cache=True)
def sort_descending(z, order):
    """Stable descending order of the 4 values ``z`` into ``order``; returns the sorted values."""
    for i in range(4):
        order[i] = i
    for i in range(1, 4):
        j = i
        while j > 0 and z[order[j - 1]] < z[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    return z[order[0]], z[order[1]], z[order[2]], z[order[3]]


@njit(cache=True, fastmath={"contract"})
def row(z, level, m, H):
    """``log F`` of one row ``z`` (4,), any order; ``level >= 1`` writes the moments into ``m``
    (4,), ``level == 2`` the Hessian into ``H`` (4, 4), both in the order of ``z``.

    Internal API of the kernels (the per-row code of :func:`normalizer_rows` and of the fit);
    ``z`` must be finite with a spread of at most 1e300."""
    order = np.empty(4, np.int64)
    z1, z2, z3, z4 = sort_descending(z, order)
    a = 0.5 * (z1 - z2)
    c = 0.5 * (z3 - z4)
    d = z1 - z3
    W2 = _TRUNC / d if d > _TRUNC else 1.0
    W = math.sqrt(W2)
    mu = max(math.asinh(W * math.sqrt(c) / _SCALE), _MU_MIN)
    j = int(mu / _MU_STEP + 0.5)
    tabulated = j < _N_MU
    if tabulated:  # the nearest tabulated map: its rule, nodes and weights
        mu = max(j * _MU_STEP, _MU_MIN)
    wns, bases = _MAP_WN[min(j, _N_MU - 1)], _MAP_BASE[min(j, _N_MU - 1)]
    rule = 0
    while mu >= _GL_MU[rule]:
        rule += 1
    inv_sinh = 1.0 / math.sinh(mu)
    nodes, weights = _GL_S[rule], _GL_W[rule]
    # the integrand is ~ 1/sqrt(a c) at high concentration: scale it to ~1 (and moments
    # ~ 1/z to normal numbers) by R = sqrt(max(a, 1) max(c, 1)), taken out of log F
    ra = math.sqrt(max(a, 1.0))
    rc = math.sqrt(max(c, 1.0))
    J = s1 = s2 = s3 = s4 = 0.0
    S11 = S22 = S33 = S23 = S12 = S13 = 0.0  # fourth moments (sorted order) but of z1's row
    for k in range(_GL_N[rule]):
        if tabulated:
            wn = wns[k]  # w / W
            base = bases[k]  # weight · 2 w dw / W²
        else:
            e = math.exp(mu * nodes[k])
            wn = 0.5 * (e - 1.0 / e) * inv_sinh
            base = weights[k] * 2.0 * wn * (0.5 * mu * (e + 1.0 / e) * inv_sinh)
        base *= ra * rc  # the integrand's scale R
        w = W * wn
        v = w * w
        u = (1.0 - w) * (1.0 + w)
        sx, gx, A0, A1, Am, Af, Ar = _circle(u * a, level)
        sy, gy, C0, C1, Cm, Cf, Cr = _circle(v * c, level)
        f = base * gx * gy * math.exp(sx + sy - v * d)
        J += f * A0 * C0
        if level >= 1:
            P1 = 0.5 * u * (A0 + A1)
            P2 = 0.5 * u * Am
            vn = wn * wn  # v / W², so that nothing underflows when W is tiny
            Q3 = 0.5 * vn * (C0 + C1)
            Q4 = 0.5 * vn * Cm
            s1 += f * P1 * C0
            s2 += f * P2 * C0
            s3 += f * A0 * Q3
            s4 += f * A0 * Q4
            if level == 2:
                uu = 0.25 * u * u * f * C0
                vv = 0.25 * vn * vn * f * A0
                S11 += uu * Af
                S22 += vv * (2.0 * (C0 + C1) - Cr)
                S33 += vv * Cf
                S23 += vv * Cr
                S12 += f * P2 * Q3
                S13 += f * P2 * Q4
    log_F = _LOG_2PI2 + z1 + math.log(W2) + math.log(J) - math.log(ra) - math.log(rc)
    if level == 0:
        return log_F
    inv = 1.0 / J
    ms = (s1 * inv, s2 * inv, W2 * s3 * inv, W2 * s4 * inv)
    for i in range(4):
        m[order[i]] = ms[i]
    if level == 2:
        S = np.empty((4, 4))
        inv2 = W2 * inv
        inv4 = W2 * inv2
        S[1, 1], S[2, 2], S[3, 3] = S11 * inv, S22 * inv4, S33 * inv4
        S[1, 2] = S[2, 1] = S12 * inv2
        S[1, 3] = S[3, 1] = S13 * inv2
        S[2, 3] = S[3, 2] = S23 * inv4
        total = 0.0
        for j in range(1, 4):
            col = 0.0
            for i in range(1, 4):
                hij = S[i, j] - ms[i] * ms[j]
                H[order[i], order[j]] = hij
                col += hij
            H[order[0], order[j]] = H[order[j], order[0]] = -col
            total += col
        H[order[0], order[0]] = total
    return log_F


#: Status codes of the drivers (the facades turn them into ValueErrors).
OK, NOT_FINITE, TOO_SPREAD, NEGATIVE, NOT_NORMALISED = 0, 1, 2, 3, 4


@njit(cache=True)
def _check_rows(Z, max_spread):
    """``OK``, or ``NOT_FINITE`` / ``TOO_SPREAD`` for the first row with a non-finite value
    or with ``max - min > max_spread``."""
    for i in range(Z.shape[0]):
        lo = hi = Z[i, 0]
        for j in range(4):
            x = Z[i, j]
            if not math.isfinite(x):
                return NOT_FINITE
            lo = min(lo, x)
            hi = max(hi, x)
        if hi - lo > max_spread:
            return TOO_SPREAD
    return OK


@njit(cache=True)
def _outputs(n, level):
    k = 4 if level >= 1 else 0
    h = 4 if level == 2 else 0
    return np.empty(n), np.empty((n, k)), np.empty((n, h, h))


@njit(cache=True)
def _rows_serial(Z, level, max_spread):
    log_F, m, H = _outputs(Z.shape[0], level)
    status = _check_rows(Z, max_spread)
    if status == OK:
        for i in range(Z.shape[0]):
            log_F[i] = row(Z[i], level, m[i], H[i])
    return status, log_F, m, H


@njit(cache=True, parallel=True)
def _rows_parallel(Z, level, max_spread):
    log_F, m, H = _outputs(Z.shape[0], level)
    status = _check_rows(Z, max_spread)
    if status == OK:
        for i in prange(Z.shape[0]):
            log_F[i] = row(Z[i], level, m[i], H[i])
    return status, log_F, m, H


def normalizer_rows(Z: np.ndarray, level: int, max_spread: float = 1e300):
    """``(status, log F (n,), moments (n, 4), Hessian (n, 4, 4))`` of the rows ``Z`` (n, 4)
    (C-contiguous float64): ``level`` 0 computes ``log F`` only (moments and Hessian then have
    shape (n, 0) and (n, 0, 0)), 1 adds the moments, 2 the Hessian, all in the rows' order.
    ``status`` is ``OK`` or the first problem found (``NOT_FINITE``, ``TOO_SPREAD``), in which
    case nothing is computed."""
    return (_rows_parallel if Z.shape[0] >= PARALLEL_FROM else _rows_serial)(Z, level, max_spread)


def log_normalizer(Z: np.ndarray) -> np.ndarray:
    """``log F`` of each row of valid ``Z`` (n, 4); returns (n,)."""
    return normalizer_rows(Z, 0)[1]


def moments(Z: np.ndarray):
    """``(log F (n,), E[q_i²] (n, 4))`` of each row of valid ``Z`` (n, 4), in the rows' order."""
    return normalizer_rows(Z, 1)[1:3]


def moment_hessian(Z: np.ndarray):
    """``(log F (n,), moments (n, 4), Hessian (n, 4, 4))`` of each row of valid ``Z`` (n, 4)."""
    return normalizer_rows(Z, 2)[1:]


@njit(cache=True)
def _bessel_factors(x, level):
    out = np.empty((x.shape[0], 5))
    for i in range(x.shape[0]):
        shift, g, i0, i1, dm, f4, r = _circle(x[i], level)
        g *= math.exp(shift)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = g * i0, g * i1, g * dm, g * f4, g * r
    return out


def bessel_factors(x: np.ndarray) -> np.ndarray:
    """``e^{-x}`` times ``(I0, I1, I0 - I1, 2 I0 - 2 I1 - I1/x, I1/x)`` at ``x >= 0`` (n,): (n, 5).

    The kernels' Bessel evaluation, exposed for the tests (against mpmath)."""
    return _bessel_factors(np.ascontiguousarray(x, dtype=np.float64), 2)

