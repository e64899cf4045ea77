"""Exact Bingham normaliser on S^3, its derivatives, and maximum-likelihood concentrations.

The Bingham density on unit quaternions is ``exp(qᵀ M diag(Z) Mᵀ q) / F(Z)`` with the
normaliser ``F`` integrated over the whole sphere S^3, so ``F(0) = 2 pi**2`` (the density
w.r.t. the volume-``pi**2`` rotation measure is ``2 exp(...) / F(Z)``).

Method
------
Sort ``z1 >= z2 >= z3 >= z4`` and pair ``(z1, z2)``, ``(z3, z4)``. In Hopf coordinates
``q = (cosθ cosφ1, cosθ sinφ1, sinθ cosφ2, sinθ sinφ2)`` both circle integrals are Bessel
functions and, with ``v = sin²θ``, ``a = (z1 - z2)/2``, ``c = (z3 - z4)/2``,
``d = z1 - z3 >= 0``::

    F(Z) = 2 pi² e^{z1} ∫_0^1 e^{-v d} i0e((1 - v) a) i0e(v c) dv,

with ``i0e(x) = e^{-x} I0(x)``, so every factor is at most 1 and nothing overflows.
The integral is taken in ``θ`` (``dv = 2 sinθ cosθ dθ``, which removes the
square-root behaviour of ``i0e`` at both ends), truncated where ``e^{-v d} < e^{-36}``, and
mapped by ``θ = Θ sinh(μ s) / sinh(μ)`` whose scale ``μ`` follows the width
``~1/sqrt(c)`` of the peak of ``i0e(v c)`` at ``v = 0``; a fixed 48-point Gauss–Legendre rule
in ``s`` then gives ``log F`` to about 1e-14 relative accuracy for any concentrations up to at
least 1e6 in magnitude. Derivatives come from differentiating under the integral
(``I0' = I1``). Everything is vectorised over the batch; a call with a single ``Z`` of shape
(4,) takes a small-array path (scalar set-up, quadrature rules cached per bucket of ``Z``
with 24 / 32 / 48 nodes by the spread ``z1 - z4``, both Hopf circles' factors in one array,
every integral as one small matrix product) that is as accurate as the batch path (the two
agree to about 1e-14), and the fit of one row of moments runs its Newton iteration with
scalar control flow on that path, from the tabulated start of
:mod:`~orienttrack.distributions.moment_inverse_table`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.special import i0e, i1e, ive

from .moment_inverse_table import initial_concentrations as initial_concentrations_from_table
from .moment_inverse_table import initial_concentrations_one as initial_concentrations_one_from_table

__all__ = [
    "MAX_CONCENTRATION",
    "bingham_log_normalizer",
    "bingham_moments",
    "bingham_moment_hessian",
    "fit_bingham_concentrations",
    "isotropic_bingham_log_normalizer",
    "isotropic_bingham_moment",
    "fit_isotropic_concentration",
]

#: Largest magnitude of a fitted concentration (``Z >= -MAX_CONCENTRATION`` after fitting).
#: A target moment below about ``1 / (2 * MAX_CONCENTRATION)`` is clipped to it.
MAX_CONCENTRATION = 1e6

_LOG_2PI2 = math.log(2.0 * math.pi**2)
_N_NODES = 48
_SCALE = 2.5  # sinh-map scale, in units of the peak width 1/sqrt(c)
_TRUNC = 36.0  # integrate only where e^{-v d} >= e^{-36}
_MU_MIN = 0.05
_CONTRACTION_SAFETY = 10.0  # one-row fit: margin on the observed Newton contraction constant
_CHUNK = 2048
_ASYMPTOTIC_FROM = 200.0  # above it Bessel differences use their asymptotic series


# --------------------------------------------------------------------------- helpers
@lru_cache(maxsize=None)
def _gauss_legendre_01(n: int = _N_NODES):
    """Gauss–Legendre nodes and weights on [0, 1] (read-only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    s = 0.5 * (x + 1.0)
    w = 0.5 * w
    s.flags.writeable = False
    w.flags.writeable = False
    return s, w


@lru_cache(maxsize=None)
def asymptotic_coefficients(nu_weights: tuple, n_terms: int = 12) -> np.ndarray:
    """Coefficients ``b_k`` with ``Σ_ν c_ν e^{-x} I_ν(x) ~ (2 pi x)^{-1/2} Σ_k b_k x^{-k}``."""
    b = np.zeros(n_terms)
    for nu, weight in nu_weights:
        a = 1.0
        b[0] += weight
        for k in range(1, n_terms):
            a *= -(4.0 * nu * nu - (2 * k - 1) ** 2) / (k * 8.0)
            b[k] += weight * a
    return b


def _asymptotic(x: np.ndarray, nu_weights: tuple, n_terms: int = 12) -> np.ndarray:
    b = asymptotic_coefficients(nu_weights, n_terms)
    inv = 1.0 / x
    acc = np.full_like(x, b[-1])
    for coef in b[-2::-1]:
        acc = acc * inv + coef
    return acc / np.sqrt(2.0 * math.pi * x)


def _i0e_minus_i1e(x: np.ndarray, A0=None, A1=None) -> np.ndarray:
    """``e^{-x} (I0(x) - I1(x))`` for ``x >= 0`` without cancellation at large ``x``.

    ``A0 = i0e(x)`` and ``A1 = i1e(x)`` may be passed when already computed.
    """
    x = np.asarray(x, dtype=float)
    out = (i0e(x) if A0 is None else A0) - (i1e(x) if A1 is None else A1)
    big = x > _ASYMPTOTIC_FROM
    if np.any(big):
        out[big] = _asymptotic(x[big], ((0, 1.0), (1, -1.0)))
    return out


def _i1e_over_x(x: np.ndarray, A1=None) -> np.ndarray:
    """``e^{-x} I1(x) / x`` for ``x >= 0`` (``1/2`` at ``x = 0``)."""
    x = np.asarray(x, dtype=float)
    small = x < 1e-6
    safe = np.where(small, 1.0, x)
    A1 = i1e(safe) if A1 is None else A1
    return np.where(small, 0.5 - 0.5 * x, A1 / safe)


def _fourth_minor(x: np.ndarray, Am: np.ndarray, ax: np.ndarray) -> np.ndarray:
    """``e^{-x} (2 I0 - 2 I1 - I1/x)(x)`` for ``x >= 0``, stable at large ``x`` (``~ 3/(4x²)``).

    ``Am = e^{-x}(I0 - I1)`` and ``ax = e^{-x} I1 / x`` as computed by the helpers above.
    """
    out = 2.0 * Am - ax
    big = x > 30.0
    if np.any(big):
        out[big] = _asymptotic(x[big], ((0, 1.5), (1, -2.0), (2, 0.5)), 24)
    return out


def _as_concentrations(Z, name: str = "Z") -> np.ndarray:
    try:
        Z = np.asarray(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array of shape (..., 4)") from exc
    if Z.ndim == 0 or Z.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got shape {Z.shape}")
    if not np.all(np.isfinite(Z)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return Z


def _sorted(Z: np.ndarray):
    """Flatten to (N, 4), sort each row descending; return (sorted, order)."""
    flat = Z.reshape(-1, 4)
    order = np.argsort(-flat, axis=-1, kind="stable")
    return np.take_along_axis(flat, order, axis=-1), order


def _nodes(zs: np.ndarray):
    """Quadrature nodes for sorted rows ``zs`` (B, 4): returns (a, c, d, u, v, base)."""
    s, w = _gauss_legendre_01()
    z1, z2, z3, z4 = zs[:, 0], zs[:, 1], zs[:, 2], zs[:, 3]
    a = 0.5 * (z1 - z2)
    c = 0.5 * (z3 - z4)
    d = z1 - z3
    theta_max = np.arcsin(np.sqrt(_TRUNC / np.maximum(d, _TRUNC)))
    mu = np.maximum(np.arcsinh(theta_max * np.sqrt(c) / _SCALE), _MU_MIN)
    sinh_mu = np.sinh(mu)
    sh = np.sinh(mu[:, None] * s)
    theta = (theta_max / sinh_mu)[:, None] * sh
    dtheta = (theta_max * mu / sinh_mu)[:, None] * np.sqrt(1.0 + sh * sh)
    st = np.sin(theta)
    ct = np.cos(theta)
    v = st * st
    u = ct * ct
    base = (2.0 * w) * st * ct * dtheta * np.exp(-v * d[:, None])
    return a[:, None], c[:, None], u, v, base


def _log_normalizer_sorted(zs: np.ndarray) -> np.ndarray:
    """``log F`` for sorted rows ``zs`` (B, 4): the quadrature of :func:`_nodes`."""
    a, c, u, v, base = _nodes(zs)
    J = np.einsum("bn,bn->b", base * i0e(u * a), i0e(v * c))
    return _LOG_2PI2 + zs[:, 0] + np.log(J)


def _moment_sums(zs: np.ndarray, hessian: bool):
    """Integrals for sorted rows: J, first moments (B, 4) and optionally E[q_i² q_j²] (B, 4, 4)."""
    a, c, u, v, base = _nodes(zs)
    x = u * a
    y = v * c
    A0 = i0e(x)
    A1 = i1e(x)
    Am = _i0e_minus_i1e(x, A0, A1)
    C0 = i0e(y)
    C1 = i1e(y)
    Cm = _i0e_minus_i1e(y, C0, C1)
    P0 = base * A0
    P1 = base * (0.5 * u) * (A0 + A1)
    P2 = base * (0.5 * u) * Am
    Q3 = (0.5 * v) * (C0 + C1)
    Q4 = (0.5 * v) * Cm
    J = np.einsum("bn,bn->b", P0, C0)
    m = np.stack(
        [
            np.einsum("bn,bn->b", P1, C0),
            np.einsum("bn,bn->b", P2, C0),
            np.einsum("bn,bn->b", P0, Q3),
            np.einsum("bn,bn->b", P0, Q4),
        ],
        axis=-1,
    ) / J[:, None]
    if not hessian:
        return J, m, None
    ax = _i1e_over_x(x, A1)
    cy = _i1e_over_x(y, C1)
    uu = 0.25 * u * u * base * C0
    vv = 0.25 * v * v * base * A0
    S = np.empty((zs.shape[0], 4, 4))
    S[:, 0, 0] = np.einsum("bn,bn->b", uu, 2.0 * (A0 + A1) - ax)
    S[:, 1, 1] = np.einsum("bn,bn->b", uu, _fourth_minor(x, Am, ax))
    S[:, 0, 1] = S[:, 1, 0] = np.einsum("bn,bn->b", uu, ax)
    S[:, 2, 2] = np.einsum("bn,bn->b", vv, 2.0 * (C0 + C1) - cy)
    S[:, 3, 3] = np.einsum("bn,bn->b", vv, _fourth_minor(y, Cm, cy))
    S[:, 2, 3] = S[:, 3, 2] = np.einsum("bn,bn->b", vv, cy)
    S[:, 0, 2] = S[:, 2, 0] = np.einsum("bn,bn->b", P1, Q3)
    S[:, 0, 3] = S[:, 3, 0] = np.einsum("bn,bn->b", P1, Q4)
    S[:, 1, 2] = S[:, 2, 1] = np.einsum("bn,bn->b", P2, Q3)
    S[:, 1, 3] = S[:, 3, 1] = np.einsum("bn,bn->b", P2, Q4)
    S /= J[:, None, None]
    return J, m, S


# ------------------------------------------------------------- one Z at a time
# The same quadrature as ``_nodes`` / ``_moment_sums`` for a single sorted row, written for
# the per-call cost of small arrays: scalar set-up in ``math``, the integrand's factors as
# rows of one (k, 48) array each for the two Hopf circles, and every integral of ``J``, the
# moments and the fourth moments as one (k1, 48) @ (48, k2) product. Used whenever a call
# has exactly one ``Z`` (the common case inside fits, compositions and constructors).


# Quadrature rules of the one-Z path are cached: ``sin²Θ = 36/d`` is rounded up to a power
# of ``2^(1/8)`` (a wider truncation is as exact) and the sinh-map scale ``μ`` to a multiple
# of ``_MU_STEP``; the node count follows the spread ``z1 - z4`` (fewer nodes where the
# integrand is smooth). Within a bucket every ``Z`` shares one rule, so a call costs a
# cache look-up plus the ``Z``-dependent factors; the rounding moves the rule, not its
# accuracy (the one-Z and batch paths agree to about 1e-14, both ~1e-13 from a 160-node rule).
_TAU_PER_OCTAVE = 8
_MU_STEP = 0.05  # the smallest scale, one step, is _MU_MIN
_NODES_BY_SPREAD = ((10.0, 24), (300.0, 32))  # spread <= bound -> nodes; otherwise _N_NODES


class _Rule(NamedTuple):
    """A cached one-Z quadrature rule (all arrays read-only); see :func:`_one_rule`."""

    r: np.ndarray  # (2, n): u = cos²θ and v = sin²θ at the nodes
    base0: np.ndarray  # (n,): weights with the Jacobian, 2 w sinθ cosθ dθ/ds
    half: np.ndarray  # (2, n): r / 2
    quarter: np.ndarray  # (2, n): r² / 4
    r_min: tuple  # the two rows' smallest values
    scales: tuple  # per-node scales of _one_circle_rows' rows: (3, 2, n) and (6, 2, n)
    r3: np.ndarray  # (3, n): the rows (u, v, v), for _one_log_normalizer


def _theta_max(k_tau: int) -> float:
    """``Θ`` of the truncation bucket ``k_tau``: ``sin²Θ = 2^(-k_tau/8)``."""
    return math.asin(math.sqrt(2.0 ** (-k_tau / _TAU_PER_OCTAVE)))


_N_THETA_MAX = 256
_THETA_MAX = tuple(_theta_max(k) for k in range(_N_THETA_MAX))


@lru_cache(maxsize=1024)
def _one_rule(k_tau: int, j_mu: int, n: int) -> _Rule:
    """The cached rule of bucket ``(k_tau, j_mu, n)``: truncation ``sin²Θ = 2^(-k_tau/8)``,
    sinh-map scale ``μ = j_mu * _MU_STEP``, ``n`` Gauss–Legendre nodes in ``s``; with it
    ``J = Σ base0 e^{-v d} i0e(u a) i0e(v c)``.
    """
    s, w = _gauss_legendre_01(n)
    theta_max = _theta_max(k_tau)
    mu = j_mu * _MU_STEP
    sinh_mu = math.sinh(mu)
    theta = np.sinh(mu * s) * (theta_max / sinh_mu)
    st = np.sin(theta)
    ct = np.cos(theta)
    r = np.stack([ct * ct, st * st])
    base0 = (2.0 * theta_max * mu / sinh_mu) * w * np.cosh(mu * s) * st * ct
    half = 0.5 * r
    quarter = half * half
    moment_scales = np.stack([np.ones_like(r), half, half])
    scales = (moment_scales, np.concatenate([moment_scales, np.stack([quarter] * 3)]))
    r3 = np.stack([r[0], r[1], r[1]])
    for arr in (r, base0, half, quarter, r3, *scales):
        arr.flags.writeable = False
    return _Rule(r, base0, half, quarter, (float(r[0].min()), float(r[1].min())), scales, r3)


def _one_bucket(z1: float, z2: float, z3: float, z4: float):
    """``(a, c, d, rule)`` of one sorted row: the circles' concentrations, ``d = z1 - z3`` and
    the bucket's cached rule (:func:`_one_rule`)."""
    a = 0.5 * (z1 - z2)
    c = 0.5 * (z3 - z4)
    d = z1 - z3
    k_tau = int(_TAU_PER_OCTAVE * math.log2(d / _TRUNC)) if d > _TRUNC else 0
    theta_max = _THETA_MAX[k_tau] if k_tau < _N_THETA_MAX else _theta_max(k_tau)
    j_mu = round(math.asinh(theta_max * math.sqrt(c) / _SCALE) / _MU_STEP)
    spread = z1 - z4
    n = _N_NODES
    for bound, count in _NODES_BY_SPREAD:
        if spread <= bound:
            n = count
            break
    return a, c, d, _one_rule(k_tau, j_mu if j_mu > 1 else 1, n)


def _one_nodes(z1: float, z2: float, z3: float, z4: float):
    """Nodes of one sorted row: ``(a, c, rule, base)``.

    ``rule`` is the bucket's cached rule (:func:`_one_rule`, whose ``r`` (2, n) holds
    ``u = cos²θ`` and ``v = sin²θ`` at the nodes) and ``J = Σ base i0e(u a) i0e(v c)``.
    """
    a, c, d, rule = _one_bucket(z1, z2, z3, z4)
    base = rule.r[1] * -d
    np.exp(base, out=base)
    base *= rule.base0
    return a, c, rule, base


def _one_log_normalizer(z1: float, z2: float, z3: float, z4: float) -> float:
    """``log F`` of one sorted row (``z1 >= z2 >= z3 >= z4``).

    The Bessel arguments ``u a``, ``v c`` and the exponent ``-v d`` come from one product
    with the rule's rows ``(u, v, v)``."""
    a, c, d, rule = _one_bucket(z1, z2, z3, z4)
    x = rule.r3 * np.array((a, c, -d)).reshape(3, 1)
    bessel = x[:2]
    i0e(bessel, out=bessel)
    e = x[2]
    np.exp(e, out=e)
    e *= rule.base0
    e *= x[0]
    return _LOG_2PI2 + z1 + math.log(float(e @ x[1]))


# Factor rows of a circle as combinations of the basis (e^{-x} I0, e^{-x} I1, e^{-x} I1 / x),
# scaled per node by (1, r/2, r/2, r²/4, r²/4, r²/4) (see _one_circle_rows).
_ROW_COMBINATIONS = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0],
                              [2.0, 2.0, -1.0], [2.0, -2.0, -1.0], [0.0, 0.0, 1.0]])
_ROW_COMBINATIONS_MOMENTS = np.ascontiguousarray(_ROW_COMBINATIONS[:3, :2])


def _one_circle_rows(rule: _Rule, a: float, c: float, hessian: bool) -> np.ndarray:
    """Integrand factors of the two Hopf circles of one row, shape (rows, 2, n).

    ``rule`` is the cached rule of :func:`_one_rule`, whose ``r`` (2, n) holds the radii²
    (``u = cos²θ``, ``v = sin²θ``), and ``a, c >= 0`` are the circles' concentrations. With
    ``x = r (a, c)``, rows: ``e^{-x} I0``, ``r/2 e^{-x}(I0 + I1)``, ``r/2 e^{-x}(I0 - I1)``
    (each circle's two second moments) and, with ``hessian``, ``r²/4`` times the
    fourth-moment factors ``2(I0 + I1) - I1/x``, ``2(I0 - I1) - I1/x``, ``I1/x`` (all scaled
    by ``e^{-x}``): one small matrix product of the Bessel basis, then the rule's cached
    per-node scales. ``r <= 1``, so ``x <= max(a, c)`` decides once whether the asymptotic
    forms of the differences (helpers above) replace the direct ones.
    """
    r, _, half, quarter, (u_min, v_min), scales, _ = rule  # a _Rule
    x = r * np.array(((a,), (c,)))
    kmax = max(a, c)
    basis = np.empty((3 if hessian else 2,) + x.shape)
    A0 = i0e(x, out=basis[0])
    A1 = i1e(x, out=basis[1])
    if hessian:
        if a * u_min >= 1e-6 and c * v_min >= 1e-6:
            ax = np.divide(A1, x, out=basis[2])
        else:
            basis[2] = ax = _i1e_over_x(x, A1)
        combos = _ROW_COMBINATIONS
    else:
        combos = _ROW_COMBINATIONS_MOMENTS
    k = basis.shape[0]
    out = (combos @ basis.reshape(k, -1)).reshape((combos.shape[0],) + x.shape)
    out *= scales[hessian]
    if kmax > 30.0 and (hessian or kmax > _ASYMPTOTIC_FROM):
        Am = _i0e_minus_i1e(x, A0, A1) if kmax > _ASYMPTOTIC_FROM else A0 - A1
        if kmax > _ASYMPTOTIC_FROM:
            np.multiply(Am, half, out=out[2])
        if hessian:
            np.multiply(_fourth_minor(x, Am, ax), quarter, out=out[4])
    return out


def _one_gram(z1: float, z2: float, z3: float, z4: float, hessian: bool):
    """``(log F, G)`` of one sorted row: ``G[i, j] = ∫ P_i Q_j / J``, the products of the two
    circles' factor rows (:func:`_one_circle_rows`) integrated, (6, 6) or (3, 3).

    ``G[1, 0], G[2, 0], G[0, 1], G[0, 2]`` are the moments ``E[q_1²] ... E[q_4²]``; with
    ``hessian`` the fourth moments are ``E[q_1⁴] = G[3, 0]``, ``E[q_2⁴] = G[4, 0]``,
    ``E[q_1² q_2²] = G[5, 0]``, ``E[q_3⁴] = G[0, 3]``, ``E[q_4⁴] = G[0, 4]``,
    ``E[q_3² q_4²] = G[0, 5]`` and ``E[q_i² q_j²] = G[i, j - 2]`` across the circles.
    """
    a, c, rule, base = _one_nodes(z1, z2, z3, z4)
    rows = _one_circle_rows(rule, a, c, hessian)
    P = rows[:, 0]
    P *= base
    G = P @ rows[:, 1].T
    J = float(G[0, 0])
    G /= J
    return _LOG_2PI2 + z1 + math.log(J), G


# flat indices of G (6, 6) holding the moments and the fourth moments, see _one_gram
_MOMENT_INDEX = np.array([6, 12, 1, 2])
_FOURTH_INDEX = np.array([[18, 30, 7, 8], [30, 24, 13, 14], [7, 13, 3, 5], [8, 14, 5, 4]])


def _one_moment_sums(z1: float, z2: float, z3: float, z4: float, hessian: bool):
    """``(log F, m, S)`` of one sorted row; ``S`` (4, 4) the fourth moments or ``None``."""
    log_F, G = _one_gram(z1, z2, z3, z4, hessian)
    if not hessian:
        return log_F, G.ravel()[[3, 6, 1, 2]], None
    flat = G.ravel()
    return log_F, flat[_MOMENT_INDEX], flat[_FOURTH_INDEX]


def _hessian_from_fourth(S: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Sorted-order Hessian (4, 4) from fourth moments ``S`` and moments ``m`` of one row.

    The row and column of the largest concentration come from ``Σ_j H_ij = 0``, as in
    :func:`bingham_moment_hessian`.
    """
    H = S - np.multiply.outer(m, m)
    sub = H[1:, 1:]
    col = sub.sum(axis=0)
    H[0, 1:] = H[1:, 0] = -col
    H[0, 0] = col.sum()
    return H


def _one_row(Z, order: bool = True):
    """``(sorted values, order)`` of a single finite ``Z`` of shape (4,), or ``None``.

    With ``order=False`` only the descending values are returned (``order`` is ``None``).
    """
    if not (isinstance(Z, np.ndarray) and Z.shape == (4,) and Z.dtype == np.float64):
        return None
    zl = Z.tolist()
    if not math.isfinite(zl[0] + zl[1] + zl[2] + zl[3]) and not all(map(math.isfinite, zl)):
        raise ValueError("Z must be finite (found NaN or inf)")
    if not order:
        zl.sort(reverse=True)
        return zl, None
    idx = sorted(range(4), key=zl.__getitem__, reverse=True)
    return [zl[i] for i in idx], idx


def _chunked(fn, zs: np.ndarray, n_out: int):
    if zs.shape[0] <= _CHUNK:
        return fn(zs)
    parts = [fn(zs[i : i + _CHUNK]) for i in range(0, zs.shape[0], _CHUNK)]
    if n_out == 1:
        return np.concatenate(parts)
    return tuple(
        None if parts[0][k] is None else np.concatenate([p[k] for p in parts]) for k in range(n_out)
    )


def _unsort(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    out = np.empty_like(values)
    np.put_along_axis(out, order, values, axis=-1)
    return out


# ------------------------------------------------------------------------ public API
def bingham_log_normalizer(Z) -> np.ndarray:
    """Logarithm of the Bingham normaliser ``F(Z)`` on S^3.

    ``F(Z) = ∫_{S^3} exp(Σ_i z_i q_i²) dq`` over the whole 3-sphere, so ``F(0) = 2 pi**2``
    and ``F(Z + c) = e^c F(Z)``; the order of the ``z_i`` does not matter.

    Parameters
    ----------
    Z : array_like of shape (..., 4)
        Concentrations (any finite real values, any order; no ``max(Z) == 0`` needed).

    Returns
    -------
    numpy.ndarray of shape (...)
        ``log F(Z)``, accurate to about 1e-14 relative (see the module notes).

    Raises
    ------
    ValueError
        If ``Z`` does not have last dimension 4 or is not finite.
    """
    one = _one_row(Z, order=False)
    if one is not None:
        return np.array(_one_log_normalizer(*one[0]))
    Z = _as_concentrations(Z)
    zs, _ = _sorted(Z)
    return _chunked(_log_normalizer_sorted, zs, 1).reshape(Z.shape[:-1])


def bingham_moments(Z):
    """``log F(Z)`` and the second moments ``E[q_i²] = ∂ log F / ∂ z_i``.

    The moments are those of the Bingham ``∝ exp(Σ_i z_i q_i²)`` in its principal frame, i.e.
    ``E[(M_iᵀ q)²]`` for the density ``exp(qᵀ M diag(Z) Mᵀ q)``.

    Parameters
    ----------
    Z : array_like of shape (..., 4)
        Concentrations (any finite real values, any order).

    Returns
    -------
    log_F : numpy.ndarray of shape (...)
    moments : numpy.ndarray of shape (..., 4)
        Non-negative, summing to 1, in the order of ``Z``.
    """
    one = _one_row(Z)
    if one is not None:
        zs, order = one
        log_F, m, _ = _one_moment_sums(*zs, False)
        out = np.empty(4)
        out[order] = m
        return np.array(log_F), out
    Z = _as_concentrations(Z)
    zs, order = _sorted(Z)
    J, m, _ = _chunked(lambda b: _moment_sums(b, False), zs, 3)
    log_F = _LOG_2PI2 + zs[:, 0] + np.log(J)
    return log_F.reshape(Z.shape[:-1]), _unsort(m, order).reshape(Z.shape)


def bingham_moment_hessian(Z):
    """``log F``, its gradient and its Hessian ``∂² log F / ∂z_i ∂z_j = Cov(q_i², q_j²)``.

    Fourth moments come from the same quadrature: within one Hopf circle of radius² ``r``
    and Bessel argument ``x``, ``E[q_1⁴] = r²/4 (2 + 2ρ - ρ/x)``, ``E[q_1² q_2²] = r²/4 ρ/x``,
    ``E[q_2⁴] = r²/4 (2 - 2ρ - ρ/x)`` with ``ρ = I1(x)/I0(x)``. The row of the largest
    concentration is filled from the identity ``Σ_j H_ij = 0`` (shift invariance), which
    avoids cancellation when the distribution is concentrated.

    Parameters
    ----------
    Z : array_like of shape (..., 4)

    Returns
    -------
    log_F : numpy.ndarray of shape (...)
    moments : numpy.ndarray of shape (..., 4)
    hessian : numpy.ndarray of shape (..., 4, 4)
        Symmetric positive semi-definite, rows summing to 0, in the order of ``Z``.
    """
    one = _one_row(Z)
    if one is not None:
        zs, order = one
        log_F, m, S = _one_moment_sums(*zs, True)
        H = _hessian_from_fourth(S, m)
        out_m = np.empty(4)
        out_m[order] = m
        out_H = np.empty((4, 4))
        out_H[np.ix_(order, order)] = H
        return np.array(log_F), out_m, out_H
    Z = _as_concentrations(Z)
    zs, order = _sorted(Z)
    J, m, S = _chunked(lambda b: _moment_sums(b, True), zs, 3)
    log_F = _LOG_2PI2 + zs[:, 0] + np.log(J)
    H = S - m[:, :, None] * m[:, None, :]
    sub = H[:, 1:, 1:]
    H[:, 0, 1:] = H[:, 1:, 0] = -sub.sum(axis=1)
    H[:, 0, 0] = sub.sum(axis=(1, 2))
    # back to the caller's order: H_orig[order[i], order[j]] = H_sorted[i, j]
    inv = np.argsort(order, axis=-1)
    H = np.take_along_axis(H, inv[:, :, None], axis=1)
    H = np.take_along_axis(H, inv[:, None, :], axis=2)
    return (
        log_F.reshape(Z.shape[:-1]),
        _unsort(m, order).reshape(Z.shape),
        H.reshape(Z.shape + (4,)),
    )


# ------------------------------------------------------------------------ MLE fit
def _as_moments(moments) -> np.ndarray:
    s = _as_concentrations(moments, "moments")
    if np.any(s < -1e-12):
        raise ValueError("moments must be non-negative (eigenvalues of a scatter matrix)")
    total = s.sum(axis=-1)
    if np.any(np.abs(total - 1.0) > 1e-8):
        raise ValueError("moments must sum to 1 along the last axis (within 1e-8)")
    s = np.clip(s, 0.0, None)
    return s / s.sum(axis=-1, keepdims=True)


def fit_bingham_concentrations(moments, *, max_concentration: float = MAX_CONCENTRATION,
                               tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
    """Maximum-likelihood Bingham concentrations for given second moments.

    Solves ``∂ log F / ∂ z_i (Z) = s_i`` with ``max(Z) = 0`` by damped Newton on the convex
    function ``log F(Z) - s·Z`` (backtracking line search, Hessian from
    :func:`bingham_moment_hessian`), vectorised over the batch.

    Parameters
    ----------
    moments : array_like of shape (..., 4)
        Target ``s_i = E[q_i²]``: the eigenvalues of a scatter matrix, non-negative and
        summing to 1 (within 1e-8; they are then renormalised to sum exactly to 1), any order.
    max_concentration : float
        Bound on ``-z_i``: a moment below about ``1 / (2 max_concentration)`` (in particular
        0) gives ``z_i = -max_concentration``.
    tol : float
        Convergence tolerance on ``|E[q_i²] - s_i|`` relative to ``s_i`` (plus ``1e-15``).
    max_iter : int
        Newton iterations at most.

    Returns
    -------
    numpy.ndarray of shape (..., 4)
        ``Z`` in the order of ``moments``, ``max(Z) == 0``; equal moments give exactly equal
        concentrations (e.g. ``s = (a, b, b, b)`` gives ``Z = (0, k, k, k)``), the uniform
        ``s = (1/4, ...)`` gives ``Z = 0``.

    Raises
    ------
    ValueError
        If ``moments`` has the wrong shape, is not finite, is negative or does not sum to 1.
    """
    one = _moments_one(moments)
    if one is not None:
        return _fit_one(one, -float(max_concentration), tol, max_iter)
    s_all = _as_moments(moments)
    shape = s_all.shape
    flat = s_all.reshape(-1, 4)
    order = np.argsort(-flat, axis=-1, kind="stable")
    s = np.take_along_axis(flat, order, axis=-1)  # descending
    lo = -float(max_concentration)
    Z_sorted = _fit_rows(s, lo, tol, max_iter, _initial_concentrations(s, lo))
    return _unsort(Z_sorted, order).reshape(shape)


def _fit_rows(s: np.ndarray, lo: float, tol: float, max_iter: int, y: np.ndarray) -> np.ndarray:
    """Batch damped Newton of :func:`fit_bingham_concentrations` for descending rows ``s``
    (B, 4) from the first iterate ``y`` (B, 3); returns the descending ``Z`` (B, 4), ``Z[:, 0] = 0``."""
    n = s.shape[0]
    y = np.array(y, dtype=float)
    target = s[:, 1:]

    def objective(yv, tv):
        Zf = np.concatenate([np.zeros((yv.shape[0], 1)), yv], axis=1)
        return _chunked(_log_normalizer_sorted_any, Zf, 1) - np.einsum("bi,bi->b", tv, yv)

    def evaluate(yv, tv):
        """Objective, gradient and Hessian (free block) from one quadrature pass."""
        Zf = np.concatenate([np.zeros((yv.shape[0], 1)), yv], axis=1)
        logF, m, H = bingham_moment_hessian(Zf)
        return logF - np.einsum("bi,bi->b", tv, yv), m[:, 1:] - tv, H[:, 1:, 1:]

    # cached objective, gradient and Hessian at the current iterate of every point
    f_cur, g_cur, H_cur = evaluate(y, target)
    active = np.ones(n, dtype=bool)
    for _ in range(max_iter):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        yi, g, Hk, ti = y[idx], g_cur[idx], H_cur[idx], target[idx]
        at_bound = (yi <= lo) & (g > 0)
        conv = np.all((np.abs(g) <= tol * ti + 1e-15) | at_bound, axis=1)
        active[idx[conv]] = False
        keep = ~conv
        if not np.any(keep):
            break
        idx, yi, g, Hk, at_bound, ti = idx[keep], yi[keep], g[keep], Hk[keep], at_bound[keep], ti[keep]
        # Newton direction on the free variables (bound-active ones are held fixed).
        free = ~at_bound
        g_free = np.where(free, g, 0.0)
        Hf = np.where(free[:, :, None] & free[:, None, :], Hk, 0.0)
        Hf = Hf + np.where(free, 0.0, 1.0)[:, :, None] * np.eye(3)
        scale = 1.0 / np.sqrt(np.maximum(np.einsum("bii->bi", Hf), 1e-300))
        Hs = Hf * scale[:, :, None] * scale[:, None, :]
        step = -scale * np.linalg.solve(Hs, (scale * g_free)[..., None])[..., 0]
        step = np.where(free, step, 0.0)
        f0 = f_cur[idx]
        slope = np.einsum("bi,bi->b", g_free, step)

        def armijo(f1, t, sel):
            return f1 <= f0[sel] + 1e-4 * t * slope[sel] + 1e-13 * np.abs(f0[sel])

        # full step first, evaluated with its gradient and Hessian (reused when accepted)
        trial = np.clip(yi + step, lo, None)
        f1, g1, H1 = evaluate(trial, ti)
        ok = armijo(f1, 1.0, slice(None))
        y[idx[ok]] = trial[ok]
        f_cur[idx[ok]], g_cur[idx[ok]], H_cur[idx[ok]] = f1[ok], g1[ok], H1[ok]
        # backtracking (cheap objective only) for the rest; re-evaluate where it lands
        back = np.nonzero(~ok)[0]
        if back.size:
            t = np.full(back.size, 0.5)
            y_new = yi[back].copy()
            accepted = np.zeros(back.size, dtype=bool)
            for _ls in range(30):
                pending = np.nonzero(~accepted)[0]
                if pending.size == 0:
                    break
                sel = back[pending]
                cand = np.clip(yi[sel] + t[pending, None] * step[sel], lo, None)
                good = armijo(objective(cand, ti[sel]), t[pending], sel)
                y_new[pending[good]] = cand[good]
                accepted[pending[good]] = True
                t[pending[~good]] *= 0.5
            rows = idx[back]
            y[rows] = y_new
            f_cur[rows], g_cur[rows], H_cur[rows] = evaluate(y_new, ti[back])
    y = np.clip(y, lo, None)

    Z_sorted = np.concatenate([np.zeros((n, 1)), y], axis=1)
    # exactly equal targets -> exactly equal concentrations
    for i in range(3):
        for j in range(i + 1, 4):
            tie = s[:, i] == s[:, j]
            if np.any(tie):
                mean = 0.5 * (Z_sorted[tie, i] + Z_sorted[tie, j])
                Z_sorted[tie, i] = mean
                Z_sorted[tie, j] = mean
    Z_sorted -= Z_sorted.max(axis=1, keepdims=True)
    return np.maximum(Z_sorted, lo)


def _initial_concentrations(s: np.ndarray, lo: float) -> np.ndarray:
    """Starting point of the fit for descending moments ``s`` (B, 4): ``z_2..z_4`` (B, 3).

    The tabulated inverse of the moment map
    (:mod:`~orienttrack.distributions.moment_inverse_table`, about 1e-3 relative), or the
    analytic limits of :func:`_analytic_start` where the table is not available.
    """
    z = initial_concentrations_from_table(s, lo)
    return _analytic_start(s, lo) if z is None else z


def _analytic_start(s: np.ndarray, lo: float) -> np.ndarray:
    """Analytic starting point for descending moments ``s`` (B, 4): ``z_2..z_4`` (B, 3).

    Near the mode of a concentrated Bingham ``q ≈ (sqrt(1 - |x|²), x)`` and the sphere's
    measure is ``dx / sqrt(1 - |x|²) ≈ e^{|x|²/2} dx``, so each axis is Gaussian with
    ``s_i ≈ -1 / (2 z_i + 1)``, i.e. ``z_i ≈ -1/(2 s_i) - 1/2``. Near the uniform the
    linearisation ``z_i - z_j ≈ 12 (s_i - s_j)`` (Hessian ``(I - 11ᵀ/4)/12`` at ``Z = 0``)
    is used instead (for ``s_i > 0.2``).
    """
    with np.errstate(divide="ignore"):
        gauss = -0.5 / s[:, 1:] - 0.5
    lin = 12.0 * (s[:, 1:] - s[:, :1])
    return np.clip(np.where(s[:, 1:] > 0.2, lin, np.minimum(gauss, 0.0)), lo, 0.0)


def _fit_one(s_in: list, lo: float, tol: float, max_iter: int) -> np.ndarray:
    """:func:`fit_bingham_concentrations` for one row of moments (four floats, validated):
    :func:`fit_descending_one` on the sorted row, returned in the row's order."""
    order = sorted(range(4), key=s_in.__getitem__, reverse=True)  # stable, descending
    Z = fit_descending_one([s_in[i] for i in order], lo, tol, max_iter)
    out = [0.0] * 4
    for i, z in zip(order, Z):
        out[i] = z
    return np.array(out)


def fit_descending_one(s: list, lo: float = -MAX_CONCENTRATION, tol: float = 1e-12,
                       max_iter: int = 100) -> list:
    """Concentrations (four floats, descending, ``Z[0] == 0``) for one descending row of
    moments ``s`` (four non-negative floats summing to 1; not checked): the damped Newton
    iteration of :func:`fit_bingham_concentrations` with scalar control flow and the one-row
    quadrature.

    Three equal smallest moments are an isotropic Bingham ``Z = (0, -k, -k, -k)``. Equal to
    1e-13 relative, ``k`` is solved in closed form (:func:`_fit_isotropic_small_one`, accurate
    relative to the small moments, so no 4-D quadrature is needed); equal only to 1e-14
    absolute, the Newton iteration starts from the 1-D solution of the largest moment.
    """
    start = None
    Z = None
    if s[1] - s[3] <= 1e-14 and s[0] > s[1]:
        if s[1] - s[3] <= 1e-13 * s[3]:
            k = _fit_isotropic_small_one((s[1] + s[2] + s[3]) / 3.0, -lo, 0.5 * tol)
            if k is not None:
                Z = [0.0, -k, -k, -k]
        if Z is None:
            start = [-_fit_isotropic_one(s[0], False, -lo)] * 3
    if Z is None:
        Z = [0.0, *_newton_one(s, lo, tol, max_iter, start)]
    for i in range(3):  # exactly equal targets -> exactly equal concentrations
        for j in range(i + 1, 4):
            if s[i] == s[j]:
                Z[i] = Z[j] = 0.5 * (Z[i] + Z[j])
    top = max(Z)
    return [z - top if z - top > lo else lo for z in Z]


def _moments_one(moments):
    """Four validated, renormalised floats for one row of moments (4,), or ``None``."""
    if not (isinstance(moments, np.ndarray) and moments.shape == (4,) and moments.dtype == np.float64):
        return None
    m = moments.tolist()
    if not all(map(math.isfinite, m)):
        raise ValueError("moments must be finite (found NaN or inf)")
    if min(m) < -1e-12:
        raise ValueError("moments must be non-negative (eigenvalues of a scatter matrix)")
    if abs(m[0] + m[1] + m[2] + m[3] - 1.0) > 1e-8:
        raise ValueError("moments must sum to 1 along the last axis (within 1e-8)")
    m0, m1, m2, m3 = (v if v > 0.0 else 0.0 for v in m)
    total = m0 + m1 + m2 + m3
    return [m0 / total, m1 / total, m2 / total, m3 / total]


def _newton_one(s: list, lo: float, tol: float, max_iter: int, start=None) -> list:
    """Damped Newton for one descending row ``s`` (four floats): ``z_2..z_4`` with ``z_1 = 0``.

    ``start`` (three floats) replaces the tabulated start (:func:`_initial_concentrations`) as
    the first iterate.

    After two consecutive full Newton steps ``δ_{k-1}``, ``δ_k`` with ``|δ_k| <= |δ_{k-1}|/10``
    (max-norms), the step after ``δ_k`` is predicted from the observed contraction
    ``K = |δ_k| / |δ_{k-1}|²`` as at most ``10 K |δ_k|²``; when that residual, mapped to the
    moments through the current Hessian, is within ``tol``, ``δ_k`` is taken without
    evaluating its end point (quadratic convergence; the tests check the moments reached).

    The iterates stay in descending order for descending targets in practice; each is then
    evaluated by the one-row quadrature directly (the general path otherwise).
    """
    tl = list(s[1:])
    thresh = [tol * ti + 1e-15 for ti in tl]
    if start is None:
        start = initial_concentrations_one_from_table(s, lo)
    if start is None:
        start = _analytic_start(np.array(s)[None], lo)[0].tolist()
    y = [lo if v < lo else (0.0 if v > 0.0 else v) for v in start]

    def evaluate(yv):
        """Objective, gradient (3 floats) and Hessian (3 x 3 nested lists) at ``yv``."""
        if 0.0 >= yv[0] >= yv[1] >= yv[2]:
            log_F, G = _one_gram(0.0, yv[0], yv[1], yv[2], True)
            G = G.tolist()
            m1, m2, m3 = G[2][0], G[0][1], G[0][2]
            H = [[G[4][0] - m1 * m1, G[2][1] - m1 * m2, G[2][2] - m1 * m3],
                 [G[2][1] - m1 * m2, G[0][3] - m2 * m2, G[0][5] - m2 * m3],
                 [G[2][2] - m1 * m3, G[0][5] - m2 * m3, G[0][4] - m3 * m3]]
            g = [m1 - tl[0], m2 - tl[1], m3 - tl[2]]
        else:
            log_F, m, Hs = bingham_moment_hessian(np.array([0.0, *yv]))
            g = (m[1:] - np.array(tl)).tolist()
            H = Hs[1:, 1:].tolist()
        return float(log_F) - (tl[0] * yv[0] + tl[1] * yv[1] + tl[2] * yv[2]), g, H

    def objective(yv):
        return float(bingham_log_normalizer(np.array([0.0, *yv]))) - (tl[0] * yv[0] + tl[1] * yv[1] + tl[2] * yv[2])

    f, g, H = evaluate(y)
    last = None  # max-norm of the last step, if it was a full Newton step
    for _ in range(max_iter):
        if y[0] > lo and y[1] > lo and y[2] > lo:  # no bound active
            free = _ALL_FREE
            if abs(g[0]) <= thresh[0] and abs(g[1]) <= thresh[1] and abs(g[2]) <= thresh[2]:
                break
        else:
            free = [not (y[i] <= lo and g[i] > 0) for i in range(3)]
            if all(abs(g[i]) <= thresh[i] or not free[i] for i in range(3)):
                break
        step = _newton_step(H, g, free)
        trial = [v if v > lo else lo for v in (y[0] + step[0], y[1] + step[1], y[2] + step[2])]
        size = abs(step[0])
        for v in (abs(step[1]), abs(step[2])):
            size = v if v > size else size
        if last is not None and size <= 0.1 * last:
            # predicted next step (quadratic convergence, observed constant with a margin)
            nxt = _CONTRACTION_SAFETY * size * size * size / (last * last)
            (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H
            rows = (abs(h00) + abs(h01) + abs(h02), abs(h10) + abs(h11) + abs(h12),
                    abs(h20) + abs(h21) + abs(h22))
            if all(nxt * rows[i] <= thresh[i] for i in range(3) if free[i]):
                y = trial
                break
        slope = g[0] * step[0] + g[1] * step[1] + g[2] * step[2]  # held variables have step 0
        accept = f + 1e-13 * abs(f)
        f1, g1, H1 = evaluate(trial)
        if f1 <= accept + 1e-4 * slope:
            y, f, g, H = trial, f1, g1, H1
            last = size
            continue
        last = None
        step_len = 0.5
        for _ls in range(30):  # backtracking on the objective alone
            trial = [max(y[i] + step_len * step[i], lo) for i in range(3)]
            if objective(trial) <= accept + 1e-4 * step_len * slope:
                break
            step_len *= 0.5
        y = trial
        f, g, H = evaluate(y)
    return [v if v > lo else lo for v in y]


_ALL_FREE = (True, True, True)


def _newton_step(H: list, g: list, free) -> list:
    """Newton direction ``-H⁻¹ g`` on the free variables (3 at most), others held at 0.

    ``H`` (3 x 3 nested lists of floats). Diagonally scaled Cholesky of the free block in
    Python floats (``H`` is positive definite there); a least-squares solve if it is not
    numerically.
    """
    if free[0] and free[1] and free[2]:  # the usual case, unrolled
        (h00, h01, h02), (_, h11, h12), (_, _, h22) = H
        s0 = 1.0 / math.sqrt(h00 if h00 > 1e-300 else 1e-300)
        s1 = 1.0 / math.sqrt(h11 if h11 > 1e-300 else 1e-300)
        s2 = 1.0 / math.sqrt(h22 if h22 > 1e-300 else 1e-300)
        A = ((h00 * s0 * s0, h01 * s0 * s1, h02 * s0 * s2), (None, h11 * s1 * s1, h12 * s1 * s2),
             (None, None, h22 * s2 * s2))
        x = _cholesky_solve(A, (-g[0] * s0, -g[1] * s1, -g[2] * s2))
        if x is not None:
            return [x[0] * s0, x[1] * s1, x[2] * s2]
    idx = [i for i in range(3) if free[i]]
    Hl = H
    k = len(idx)
    sc = [1.0 / math.sqrt(max(Hl[i][i], 1e-300)) for i in idx]
    A = [[Hl[idx[r]][idx[c]] * sc[r] * sc[c] for c in range(k)] for r in range(k)]
    b = [-g[idx[r]] * sc[r] for r in range(k)]
    x = _cholesky_solve(A, b) if k == 3 else None
    if x is None:
        x = np.linalg.lstsq(np.array(A).reshape(k, k), np.array(b), rcond=None)[0].tolist() if k else []
    step = [0.0, 0.0, 0.0]
    for r in range(k):
        step[idx[r]] = x[r] * sc[r]
    return step


def _cholesky_solve(A: list, b: list):
    """Solve the 3 x 3 system ``A x = b`` by an unrolled Cholesky factorisation; ``None``
    if ``A`` is not numerically positive definite."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = A
    if not a00 > 0.0:
        return None
    l00 = math.sqrt(a00)
    l10 = a01 / l00
    l20 = a02 / l00
    d1 = a11 - l10 * l10
    if not d1 > 0.0:
        return None
    l11 = math.sqrt(d1)
    l21 = (a12 - l20 * l10) / l11
    d2 = a22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return None
    l22 = math.sqrt(d2)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return [x0, x1, x2]


def _log_normalizer_sorted_any(Z: np.ndarray) -> np.ndarray:
    zs, _ = _sorted(Z)
    return _log_normalizer_sorted(zs)


# ---------------------------------------------------------------- isotropic Bingham
def _iso_parts(kappa: np.ndarray):
    """Scaled closed forms for ``G(x) = ∫_0^1 e^{ux} I0(ux) du = e^x (I0(x) - I1(x))``, ``x = kappa/2``.

    Returns ``(y, G, G', G'')`` with the common factor ``e^{x + |x|}`` removed, ``y = |x|``.
    """
    x = 0.5 * kappa
    y = np.abs(x)
    pos = x >= 0
    G = np.where(pos, _i0e_minus_i1e(y), i0e(y) + i1e(y))
    G1 = _i1e_over_x(y)
    small = y < 1e-4
    safe = np.where(small, 1.0, y)
    i2_over_x = np.where(small, y / 8.0, ive(2, safe) / safe)
    G2 = G1 + np.where(pos, 1.0, -1.0) * i2_over_x
    return x, y, G, G1, G2


def isotropic_bingham_log_normalizer(kappa) -> np.ndarray:
    """Closed-form ``log F`` of the isotropic Bingham ``exp(kappa (mu·q)²)``, i.e. ``Z = (kappa, 0, 0, 0)``.

    ``F(kappa) = 2 pi² e^{kappa/2} (I0(kappa/2) - I1(kappa/2)) = 2 pi² ₁F₁(1/2; 2; kappa)``,
    valid for any real ``kappa`` (negative values give a girdle-like distribution).

    Parameters
    ----------
    kappa : array_like of shape (...)
        Concentration(s), any finite real values.

    Returns
    -------
    numpy.ndarray of shape (...)
    """
    k = np.asarray(kappa, dtype=np.float64)
    if not np.all(np.isfinite(k)):
        raise ValueError("kappa must be finite (found NaN or inf)")
    x, y, G, _, _ = _iso_parts(np.atleast_1d(k))
    return (_LOG_2PI2 + x + y + np.log(G)).reshape(k.shape)


def isotropic_bingham_moment(kappa):
    """``m(kappa) = E[(mu·q)²]`` and its derivative ``Var((mu·q)²)`` for ``exp(kappa (mu·q)²)``.

    ``m = I1(x) / (2 x (I0(x) - I1(x)))`` with ``x = kappa / 2``; ``m(0) = 1/4``.

    Parameters
    ----------
    kappa : array_like of shape (...)

    Returns
    -------
    m, dm_dkappa : numpy.ndarray of shape (...)
    """
    k = np.asarray(kappa, dtype=np.float64)
    if not np.all(np.isfinite(k)):
        raise ValueError("kappa must be finite (found NaN or inf)")
    _, _, G, G1, G2 = _iso_parts(np.atleast_1d(k))
    r1 = G1 / G
    m = 0.5 * r1
    var = 0.25 * (G2 / G - r1 * r1)
    return m.reshape(k.shape), np.maximum(var, 0.0).reshape(k.shape)


def fit_isotropic_concentration(m, *, allow_negative: bool = False,
                                max_concentration: float = MAX_CONCENTRATION) -> np.ndarray:
    """Maximum-likelihood ``kappa`` of the isotropic Bingham ``exp(kappa (mu·q)²)`` given ``m``.

    Solves ``E[(mu·q)²](kappa) = m`` (safeguarded Newton with bisection, vectorised).

    Parameters
    ----------
    m : array_like of shape (...)
        Target ``E[(mu·q)²]`` in ``[0, 1]``.
    allow_negative : bool
        ``m < 1/4`` needs a negative ``kappa`` (mass pushed away from ``mu``). By default such
        targets are clipped to ``kappa = 0`` (the uniform distribution, the best
        ``kappa >= 0``); with ``allow_negative=True`` the negative solution is returned.
    max_concentration : float
        ``|kappa|`` is clipped to this bound (``m = 1`` gives ``kappa = max_concentration``).

    Returns
    -------
    numpy.ndarray of shape (...)

    Raises
    ------
    ValueError
        If ``m`` is not finite or outside ``[0, 1]``.
    """
    m_arr = np.asarray(m, dtype=np.float64)
    if not np.all(np.isfinite(m_arr)):
        raise ValueError("m must be finite (found NaN or inf)")
    if np.any((m_arr < 0.0) | (m_arr > 1.0)):
        raise ValueError("m must lie in [0, 1] (it is E[(mu·q)^2])")
    K = float(max_concentration)
    if m_arr.ndim == 0:
        return np.array(_fit_isotropic_one(float(m_arr), allow_negative, K))
    target = np.atleast_1d(m_arr).astype(float).ravel()
    if not allow_negative:
        target = np.maximum(target, 0.25)
    lo = np.full(target.shape, -K if allow_negative else 0.0)
    hi = np.full(target.shape, K)
    m_hi, _ = isotropic_bingham_moment(hi)
    m_lo, _ = isotropic_bingham_moment(lo)
    # initial guess from the concentrated / near-uniform / girdle limits
    with np.errstate(divide="ignore"):
        k = np.where(target > 0.5, 1.5 / (1.0 - target), 16.0 * (target - 0.25))
        k = np.where(target < 0.15, -0.5 / target, k)
    k = np.clip(k, lo, hi)
    for _ in range(200):
        mk, dm = isotropic_bingham_moment(k)
        r = mk - target
        lo = np.where(r < 0, k, lo)
        hi = np.where(r > 0, k, hi)
        done = np.abs(r) <= 1e-14 + 1e-13 * target
        if np.all(done | (hi - lo <= 1e-15 * np.maximum(1.0, np.abs(k)))):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = k - r / dm
        inside = np.isfinite(newton) & (newton > lo) & (newton < hi)
        k = np.where(done, k, np.where(inside, newton, 0.5 * (lo + hi)))
    k = np.where(target >= m_hi, K, k)
    if allow_negative:
        k = np.where(target <= m_lo, -K, k)
    else:
        k = np.where(target <= 0.25, 0.0, k)
    return k.reshape(m_arr.shape)


def _isotropic_moment_one(kappa: float):
    """:func:`isotropic_bingham_moment` for one float: ``(m, dm/dkappa)`` as floats."""
    x = 0.5 * kappa
    y = abs(x)
    if y > _ASYMPTOTIC_FROM or y < 1e-4:  # asymptotic or series branches: the array code
        m, dm = isotropic_bingham_moment(kappa)
        return float(m), float(dm)
    a0, a1, a2 = float(i0e(y)), float(i1e(y)), float(ive(2, y))
    G = a0 - a1 if x >= 0 else a0 + a1
    G1 = a1 / y
    G2 = G1 + (a2 / y if x >= 0 else -a2 / y)
    r1 = G1 / G
    return 0.5 * r1, max(0.25 * (G2 / G - r1 * r1), 0.0)


def _asymptotic_one(x: float, nu_weights: tuple, n_terms: int) -> float:
    """:func:`_asymptotic` for one float."""
    acc = 0.0
    inv = 1.0 / x
    for coef in asymptotic_coefficients(nu_weights, n_terms).tolist()[::-1]:
        acc = acc * inv + coef
    return acc / math.sqrt(2.0 * math.pi * x)


def _isotropic_small_moment_one(kappa: float) -> float:
    """``t = E[(e·q)²]`` for a unit ``e ⟂ mean`` under ``exp(kappa (mean·q)²)``, ``kappa >= 0``.

    ``t = (1 - m) / 3 = e^{-x}(2 I0 - 2 I1 - I1/x) / (6 e^{-x}(I0 - I1))`` at ``x = kappa/2``,
    with both differences in stable forms (direct below ``x = 20``, asymptotic series above),
    so ``t`` keeps its relative accuracy (better than 3e-13) however small.
    """
    x = 0.5 * kappa
    if x < 1e-6:
        return 0.25 - kappa / 48.0  # dt/dkappa = -Var/3 = -1/48 at kappa = 0
    a0, a1 = float(i0e(x)), float(i1e(x))
    am = a0 - a1 if x <= _ASYMPTOTIC_FROM else _asymptotic_one(x, ((0, 1.0), (1, -1.0)), 12)
    # the direct difference loses up to ~2e-13 (relative) near x = 20; the 40-term series is
    # accurate to 6e-16 from there on (both checked against mpmath in the tests)
    fm = 2.0 * am - a1 / x if x <= 20.0 else _asymptotic_one(x, ((0, 1.5), (1, -2.0), (2, 0.5)), 40)
    return fm / (6.0 * am)


def _fit_isotropic_small_one(t: float, K: float, rtol: float):
    """``kappa`` in ``[0, K]`` whose isotropic Bingham has small moments ``t`` (each of the three
    axes orthogonal to the mean), to ``rtol`` relative in ``t``; ``None`` if not reached.

    Starts from the 1-D solution for the largest moment ``1 - 3t``
    (:func:`_fit_isotropic_one`, accurate in absolute terms) and polishes it by Newton steps
    on :func:`_isotropic_small_moment_one` (slope ``-Var((mean·q)²) / 3``).
    """
    kappa = _fit_isotropic_one(1.0 - 3.0 * t, False, K)
    if kappa >= K or kappa <= 0.0:
        return kappa
    for _ in range(6):
        r = _isotropic_small_moment_one(kappa) - t
        if abs(r) <= rtol * t + 1e-300:
            return kappa
        var = _isotropic_moment_one(kappa)[1]
        if not var > 0.0:
            return None
        kappa = min(max(kappa + 3.0 * r / var, 0.0), K)
    return None


@lru_cache(maxsize=64)
def _isotropic_moment_at(kappa: float) -> float:
    """``m(kappa)`` at a bound of the fit (cached: the bounds rarely change)."""
    return _isotropic_moment_one(kappa)[0]


def _fit_isotropic_one(m: float, allow_negative: bool, K: float) -> float:
    """:func:`fit_isotropic_concentration` for one float (the same safeguarded Newton)."""
    target = m if allow_negative else max(m, 0.25)
    if not allow_negative and target <= 0.25:
        return 0.0
    lo, hi = (-K if allow_negative else 0.0), K
    if target >= _isotropic_moment_at(hi):
        return K
    if allow_negative and target <= _isotropic_moment_at(lo):
        return -K
    if target < 0.15:
        k = -0.5 / target
    elif target > 0.5:
        k = 1.5 / (1.0 - target)
    else:
        k = 16.0 * (target - 0.25)
    k = min(max(k, lo), hi)
    for _ in range(200):
        mk, dm = _isotropic_moment_one(k)
        r = mk - target
        if r < 0:
            lo = k
        elif r > 0:
            hi = k
        if abs(r) <= 1e-14 + 1e-13 * target or hi - lo <= 1e-15 * max(1.0, abs(k)):
            break
        newton = k - r / dm if dm > 0 else math.nan
        k = newton if (math.isfinite(newton) and lo < newton < hi) else 0.5 * (lo + hi)
    return k
