"""Exact i.i.d. sampling of the Bingham distribution on unit quaternions.

Kent, Ganeiber and Mardia (2013), "A new method to simulate the Bingham and related
distributions in directional data analysis with applications", rejection from an angular
central Gaussian (ACG) envelope. Write the density on S^3 as ``exp(-xᵀ A x)`` with
``A = -M diag(Z - max Z) Mᵀ`` positive semi-definite (eigenvalues ``λ_i = max Z - z_i >= 0``),
propose ``x = y / |y|`` with ``y ~ N(0, Ω⁻¹)``, ``Ω = I + 2A/b``, where ``b`` solves
``Σ_i 1/(b + 2λ_i) = 1`` (``b`` in ``[1, 4]``, ``b = 4`` when ``A = 0``), and accept with
probability ``exp(-xᵀAx) (xᵀΩx)² e^{(4-b)/2} (b/4)²`` (at most 1 for any ``b`` in
``(0, 4]``, so the sampler is exact whatever the precision of ``b``). The acceptance rate is
above 44% for all concentrations (:func:`kgm_acceptance_rate`). The proposal loop is the
compiled kernel :func:`orienttrack._kernels.bingham_sampler.sample_acg`, drawing from the caller's
:class:`numpy.random.Generator` (same seed, same samples).
"""

from __future__ import annotations

import math
import numpy as np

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
    from .._kernels import bingham_sampler as kernels  # numba loads on first use

    lam = _check_Z(Z)
    return float(kernels.envelope_parameter(lam.max() - lam))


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
    """``total`` exact draws rotated by ``M``; returns (samples (total, 4), proposed).

    The samples have the canonical sign (first non-zero component positive)."""
    from .._kernels import bingham_sampler as kernels  # numba loads on first use

    lam = Z.max() - Z
    x = np.empty((total, 4))
    proposed = kernels.sample_acg(lam, kernels.envelope_parameter(lam), total, rng, x)
    q = x if np.array_equal(M, np.eye(4)) else x @ M.T
    lead = q[:, 0].copy()
    zero = np.flatnonzero(lead == 0.0)
    if len(zero):
        sub = q[zero]
        lead[zero] = sub[np.arange(len(zero)), np.argmax(sub != 0.0, axis=1)]
    q *= np.copysign(1.0, lead)[:, None]
    return q, proposed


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
    q, _ = _kgm(M, Z, total, rng)
    return q.reshape(shape + (4,))
