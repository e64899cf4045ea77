"""Exact Bingham normaliser on S^3 and its derivatives: the validated facade over the kernels.

The Bingham density on unit quaternions is ``exp(qᵀ M diag(Z) Mᵀ q) / F(Z)`` with the
normaliser ``F`` integrated over the whole sphere S^3, so ``F(0) = 2 pi**2`` (the density
w.r.t. the volume-``pi**2`` rotation measure is ``2 exp(...) / F(Z)``).

``log F``, the moments ``E[q_i²] = ∂ log F/∂z_i`` and the Hessian ``Cov(q_i², q_j²)`` come from
one 48-node quadrature of the exact 1-D Hopf formula per row, compiled in
:mod:`orienttrack._kernels.bingham` (method and accuracy there: about 1e-14 relative for any
concentrations up to ``MAX_SPREAD``). A single ``Z`` and a batch run the same row kernel.
:mod:`~orienttrack.distributions.normalizer_reference` is the deliberately simple numpy
version the tests compare against. The fits of concentrations to moments are in
:mod:`~orienttrack.distributions.concentration_fit`.
"""

from __future__ import annotations

import numpy as np

from .._kernels import bingham as _kernel

__all__ = [
    "MAX_SPREAD",
    "bingham_log_normalizer",
    "bingham_moments",
    "bingham_moment_hessian",
    "isotropic_bingham_log_normalizer",
    "isotropic_bingham_moment",
    "concentration_rows",
]

#: Largest spread ``max(Z) - min(Z)`` (and largest ``|kappa|``) the normaliser accepts; it is
#: exact up to there.
MAX_SPREAD = 1e300


def concentration_rows(Z, name: str = "Z"):
    """Validated concentrations as C-contiguous float64 rows ``(n, 4)`` and the batch shape.

    Internal API shared by the normaliser and the fits.

    Parameters
    ----------
    Z : array_like of shape (..., 4)
        Finite real values.
    name : str
        The argument's name in error messages.

    Returns
    -------
    rows : numpy.ndarray of shape (n, 4)
    batch_shape : tuple
        ``Z.shape[:-1]``.

    Raises
    ------
    TypeError
        If ``Z`` is not numeric.
    ValueError
        If the last dimension is not 4, a value is not finite, or a row's spread exceeds
        ``MAX_SPREAD``.
    """
    try:
        Z = np.asarray(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array of shape (..., 4)") from exc
    if Z.ndim == 0 or Z.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got shape {Z.shape}")
    rows = np.ascontiguousarray(Z.reshape(-1, 4))
    if not np.isfinite(rows).all():
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    if rows.size and float(np.max(rows.max(axis=1) - rows.min(axis=1))) > MAX_SPREAD:
        raise ValueError(f"{name} must have max({name}) - min({name}) <= {MAX_SPREAD:g} in every row")
    return rows, Z.shape[:-1]


def bingham_log_normalizer(Z) -> np.ndarray:
    """Logarithm of the Bingham normaliser ``F(Z)`` on S^3.

    ``F(Z) = ∫_{S^3} exp(Σ_i z_i q_i²) dq`` over the whole 3-sphere, so ``F(0) = 2 pi**2``
    and ``F(Z + c) = e^c F(Z)``; the order of the ``z_i`` does not matter.

    Parameters
    ----------
    Z : array_like of shape (..., 4)
        Concentrations (any finite real values, any order, spread at most ``MAX_SPREAD``;
        no ``max(Z) == 0`` needed).

    Returns
    -------
    numpy.ndarray of shape (...)
        ``log F(Z)``, accurate to about 1e-14 relative.

    Raises
    ------
    ValueError
        If ``Z`` does not have last dimension 4, is not finite, or spreads beyond ``MAX_SPREAD``.
    """
    rows, shape = concentration_rows(Z)
    return _kernel.log_normalizer(rows).reshape(shape)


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
        Non-negative, summing to 1, in the order of ``Z``; each accurate relative to itself
        (the small moments of a concentrated Bingham included).
    """
    rows, shape = concentration_rows(Z)
    log_F, m = _kernel.moments(rows)
    return log_F.reshape(shape), m.reshape(shape + (4,))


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
    rows, shape = concentration_rows(Z)
    log_F, m, H = _kernel.moment_hessian(rows)
    return log_F.reshape(shape), m.reshape(shape + (4,)), H.reshape(shape + (4, 4))


def _isotropic_rows(kappa) -> tuple:
    k = np.asarray(kappa, dtype=np.float64)
    if not np.isfinite(k).all():
        raise ValueError("kappa must be finite (found NaN or inf)")
    if k.size and float(np.abs(k).max()) > MAX_SPREAD:
        raise ValueError(f"kappa must satisfy |kappa| <= {MAX_SPREAD:g}")
    rows = np.zeros((k.size, 4))
    rows[:, 0] = k.ravel()
    return rows, k.shape


def isotropic_bingham_log_normalizer(kappa) -> np.ndarray:
    """``log F`` of the isotropic Bingham ``exp(kappa (mu·q)²)``, i.e. ``Z = (kappa, 0, 0, 0)``.

    Equal to ``log(2 pi² e^{kappa/2} (I0(kappa/2) - I1(kappa/2)))`` (``2 pi² ₁F₁(1/2; 2; kappa)``)
    for any real ``kappa``; negative values give a girdle-like distribution. Evaluated by the
    general normaliser (the closed form is a test reference).

    Parameters
    ----------
    kappa : array_like of shape (...)
        Concentration(s), finite, ``|kappa| <= MAX_SPREAD``.

    Returns
    -------
    numpy.ndarray of shape (...)
    """
    rows, shape = _isotropic_rows(kappa)
    return _kernel.log_normalizer(rows).reshape(shape)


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
    rows, shape = _isotropic_rows(kappa)
    _, m, H = _kernel.moment_hessian(rows)
    return m[:, 0].reshape(shape), np.maximum(H[:, 0, 0], 0.0).reshape(shape)
