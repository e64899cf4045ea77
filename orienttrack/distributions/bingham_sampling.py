"""Exact i.i.d. sampling of the Bingham distribution on unit quaternions.

Kent, Ganeiber and Mardia (2013), "A new method to simulate the Bingham and related
distributions in directional data analysis with applications", rejection from an angular
central Gaussian (ACG) envelope. Write the density on S^3 as ``exp(-xᵀ A x)`` with
``A = -M diag(Z - max Z) Mᵀ`` positive semi-definite (eigenvalues ``λ_i = max Z - z_i >= 0``),
propose ``x = y / |y|`` with ``y ~ N(0, Ω⁻¹)``, ``Ω = I + 2A/b``, where ``b`` solves
``Σ_i 1/(b + 2λ_i) = 1`` (``b`` in ``[1, 4]``, ``b = 4`` when ``A = 0``), and accept with
probability ``exp(-xᵀAx) (xᵀΩx)² e^{(4-b)/2} (b/4)²`` (at most 1 for any ``b`` in
``(0, 4]``, so the sampler is exact whatever the precision of ``b``). The acceptance rate is
above 44% for all concentrations (:func:`kgm_acceptance_rate`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .._validation import as_rng
from .normalizer import bingham_log_normalizer

__all__ = ["sample_bingham", "kgm_envelope_parameter", "kgm_acceptance_rate"]

_ORTHO_TOL = 1e-8
_LOG_2PI2 = math.log(2.0 * math.pi**2)


def _check_Z(Z) -> np.ndarray:
    try:
        Z = np.asarray(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError("Z must be a numeric array of shape (4,)") from exc
    if Z.shape != (4,):
        raise ValueError(f"Z must have shape (4,), got shape {Z.shape}")
    if not np.all(np.isfinite(Z)):
        raise ValueError("Z must be finite (found NaN or inf)")
    return Z


def _check_M(M) -> np.ndarray:
    try:
        M = np.asarray(M, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError("M must be a numeric (4, 4) array") from exc
    if M.shape != (4, 4):
        raise ValueError(f"M must have shape (4, 4), got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("M must be finite (found NaN or inf)")
    if np.max(np.abs(M.T @ M - np.eye(4))) > _ORTHO_TOL:
        raise ValueError("M must be orthogonal (M.T @ M = I within 1e-8)")
    return M


def _sample_count(n):
    if isinstance(n, (bool, np.bool_)):
        raise TypeError("n must be an int or a tuple of ints, not a bool")
    shape = (n,) if np.ndim(n) == 0 else tuple(n)
    out = []
    for k in shape:
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"n must be an int or a tuple of ints, got {n!r}")
        if k < 0:
            raise ValueError(f"n must be non-negative, got {n!r}")
        out.append(int(k))
    return tuple(out)


def kgm_envelope_parameter(Z) -> float:
    """The ACG envelope parameter ``b`` solving ``Σ_i 1/(b + 2λ_i) = 1``, ``λ_i = max Z - z_i``.

    Parameters
    ----------
    Z : array_like of shape (4,)
        Concentrations (any finite values; only differences matter).

    Returns
    -------
    float
        ``b`` in ``[1, 4]``; exactly 4 when all ``z_i`` are equal.
    """
    lam = _check_Z(Z)
    lam = lam.max() - lam

    def f(b):
        return float(np.sum(1.0 / (b + 2.0 * lam)) - 1.0)

    if f(4.0) >= 0.0:
        return 4.0
    return brentq(f, 1.0, 4.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)


def kgm_acceptance_rate(Z) -> float:
    """Exact acceptance probability of the Kent–Ganeiber–Mardia sampler for ``Z``.

    ``P(accept) = F(Z - max Z) sqrt(det Ω) e^{(4-b)/2} (b/4)² / (2 pi²)``: the ratio of the
    Bingham and envelope normalisers (the ACG normaliser on S^3 is ``2 pi² / sqrt(det Ω)``).

    Parameters
    ----------
    Z : array_like of shape (4,)

    Returns
    -------
    float in ``(0, 1]``
    """
    Z = _check_Z(Z)
    return _acceptance_rate(Z, kgm_envelope_parameter(Z))


def _acceptance_rate(Z: np.ndarray, b: float) -> float:
    lam = Z.max() - Z
    log_rate = (
        float(bingham_log_normalizer(-lam))
        + 0.5 * float(np.sum(np.log1p(2.0 * lam / b)))
        + 0.5 * (4.0 - b)
        + 2.0 * math.log(b / 4.0)
        - _LOG_2PI2
    )
    return min(math.exp(log_rate), 1.0)


def _kgm(M, Z, total, rng):
    """Draw ``total`` samples; returns (samples (total, 4), accepted, proposed).

    ``accepted`` counts every accepted proposal, including those beyond ``total`` in the
    last batch, so ``accepted / proposed`` estimates the acceptance rate without bias.
    """
    lam = Z.max() - Z
    b = kgm_envelope_parameter(Z)
    omega = 1.0 + 2.0 * lam / b
    inv_sd = 1.0 / np.sqrt(omega)
    log_const = 0.5 * (4.0 - b) + 2.0 * math.log(b / 4.0)
    out = np.empty((total, 4))
    filled = 0
    proposed = 0
    accepted_total = 0
    rate = max(_acceptance_rate(Z, b), 0.05)
    while filled < total:
        need = total - filled
        batch = int(min(max(need / rate * 1.1 + 16, 64), 4 * total + 1024))
        y = rng.standard_normal((batch, 4)) * inv_sd
        x = y / np.linalg.norm(y, axis=1, keepdims=True)
        t = (x * x) @ lam
        log_p = -t + 2.0 * np.log1p(2.0 * t / b) + log_const
        accept = np.log(rng.random(batch)) < log_p
        proposed += batch
        accepted_total += int(np.count_nonzero(accept))
        good = x[accept][:need]
        out[filled : filled + len(good)] = good
        filled += len(good)
    return out @ M.T, accepted_total, proposed


def sample_bingham(M, Z, n, rng=None) -> np.ndarray:
    """Exact i.i.d. samples of the Bingham distribution ``∝ exp(qᵀ M diag(Z) Mᵀ q)``.

    Parameters
    ----------
    M : array_like of shape (4, 4)
        Orthogonal matrix; column ``i`` is the principal axis of concentration ``Z[i]``.
    Z : array_like of shape (4,)
        Concentrations, any finite real values in any order (``Z + c`` is the same
        distribution).
    n : int or tuple of int
        Number of samples, or the batch shape of the output.
    rng : None, int or numpy.random.Generator
        Source of randomness; the same seed gives the same samples.

    Returns
    -------
    numpy.ndarray of shape (n, 4) or n + (4,)
        Scalar-first unit quaternions ``(w, x, y, z)`` with canonical sign (``w >= 0``; when
        ``w == 0`` the first non-zero component is positive).

    Raises
    ------
    ValueError
        If ``M`` is not a (4, 4) orthogonal matrix, ``Z`` is not a finite (4,) array, or ``n``
        is negative.
    TypeError
        If ``n`` is not an int or tuple of ints, or ``rng`` is not a valid generator/seed.
    """
    M = _check_M(M)
    Z = _check_Z(Z)
    shape = _sample_count(n)
    rng = as_rng(rng)
    total = int(np.prod(shape, dtype=np.int64))
    if total == 0:
        return np.empty(shape + (4,))
    q, _, _ = _kgm(M, Z, total, rng)
    nonzero = q != 0.0
    first = np.argmax(nonzero, axis=-1)
    lead = np.take_along_axis(q, first[:, None], axis=-1)
    q = np.where(lead < 0.0, -q, q)
    return q.reshape(shape + (4,))
