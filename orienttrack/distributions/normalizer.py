"""Exact Bingham normaliser on S^3 and its derivatives: the validated facade over the kernels.

The Bingham density on unit quaternions is ``exp(qᵀ M diag(Z) Mᵀ q) / F(Z)`` with the
normaliser ``F`` integrated over the whole sphere S^3, so ``F(0) = 2 pi**2`` (the density
w.r.t. the volume-``pi**2`` rotation measure is ``2 exp(...) / F(Z)``).

``log F``, the moments ``E[q_i²] = ∂ log F/∂z_i`` and the Hessian ``Cov(q_i², q_j²)`` come from
one Gauss-Legendre quadrature (24 to 48 nodes by the row's concentrations) of the exact
1-D Hopf formula per row, compiled in
:mod:`orienttrack._kernels.bingham_normaliser` (method and accuracy there: about 1e-14 relative for any
concentrations up to ``MAX_SPREAD``). A single ``Z`` and a batch run the same row kernel.
:mod:`~orienttrack.distributions.normalizer_reference` is the deliberately simple numpy
version the tests compare against. The fits of concentrations to moments are in
:mod:`~orienttrack.distributions.concentration_fit`.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MAX_SPREAD",
    "bingham_log_normalizer",
    "bingham_moments",
    "bingham_moment_hessian",
    "isotropic_bingham_log_normalizer",
    "isotropic_bingham_moment",
    "concentration_rows",
    "raise_for_status",
]

#: Largest spread ``max(Z) - min(Z)`` (and largest ``|kappa|``) the normaliser accepts; it is
#: exact up to there.
MAX_SPREAD = 1e300


def concentration_rows(Z, name: str = "Z", copy: bool = False):
    """``Z`` as C-contiguous float64 rows ``(n, 4)`` and the batch shape ``Z.shape[:-1]``.

    Internal API shared by the normaliser and the fits; the values are checked by the
    kernels (:func:`raise_for_status`).

    Raises
    ------
    TypeError
        If ``Z`` is not numeric.
    ValueError
        If the last dimension is not 4.
    """
    try:
        Z = np.array(Z, dtype=np.float64) if copy else np.asarray(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array of shape (..., 4)") from exc
    if Z.ndim == 0 or Z.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got shape {Z.shape}")
    rows = Z.reshape(-1, 4)
    return (rows if rows.flags.c_contiguous else np.ascontiguousarray(rows)), Z.shape[:-1]


def raise_for_status(status: int, name: str = "Z") -> None:
    """Raise the ``ValueError`` of a kernel status code (:mod:`orienttrack._kernels.bingham_normaliser`);
    internal API."""
    from .._kernels import bingham_normaliser as kernels  # numba loads on first use

    if status == kernels.OK:
        return
    raise ValueError({
        kernels.NOT_FINITE: f"{name} must be finite (found NaN or inf)",
        kernels.TOO_SPREAD: f"{name} must have max({name}) - min({name}) <= {MAX_SPREAD:g} in every row",
        kernels.NEGATIVE: f"{name} must be non-negative (eigenvalues of a scatter matrix)",
        kernels.NOT_NORMALISED: f"{name} must sum to 1 along the last axis (within 1e-8)",
    }[status])


def _evaluate(Z, level, name="Z"):
    from .._kernels import bingham_normaliser as kernels  # numba loads on first use

    rows, shape = concentration_rows(Z, name)
    status, log_F, m, H = kernels.normalizer_rows(rows, level, MAX_SPREAD)
    raise_for_status(status, name)
    return shape, log_F, m, H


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
    shape, log_F, _, _ = _evaluate(Z, 0)
    return log_F.reshape(shape)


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
    shape, log_F, m, _ = _evaluate(Z, 1)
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
    shape, log_F, m, H = _evaluate(Z, 2)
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
    from .._kernels import bingham_normaliser as kernels  # numba loads on first use

    rows, shape = _isotropic_rows(kappa)
    return kernels.normalizer_rows(rows, 0)[1].reshape(shape)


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
    from .._kernels import bingham_normaliser as kernels  # numba loads on first use

    rows, shape = _isotropic_rows(kappa)
    _, _, m, H = kernels.normalizer_rows(rows, 2)
    return m[:, 0].reshape(shape), np.maximum(H[:, 0, 0], 0.0).reshape(shape)
