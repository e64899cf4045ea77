"""Maximum-likelihood Bingham concentrations for given second moments (moment matching).

The MLE of a Bingham for a scatter matrix with eigenvalues ``s`` solves
``∂ log F/∂z_i (Z) = s_i`` with ``max Z = 0``: the gradient of the convex function
``log F(Z) - s·Z``. Each row is solved by damped Newton (Hessian from the same quadrature as
the normaliser, backtracking line search, bound ``z_i >= -max_concentration``) from the
analytic start (the Gaussian limit ``z_i ≈ -1/(2 s_i) - 1/2`` for concentrated axes, the
linearisation ``z_i - z_j ≈ 12 (s_i - s_j)`` near the uniform), compiled in
:mod:`orienttrack._kernels.bingham_fit`. The isotropic fit is the same solver on
``s = (m, t, t, t)``.
"""

from __future__ import annotations

import numpy as np

from .normalizer import MAX_SPREAD, concentration_rows, raise_for_status

__all__ = [
    "MAX_CONCENTRATION",
    "fit_bingham_concentrations",
    "fit_isotropic_concentration",
    "isotropic_concentration_from_small_moment",
]

#: Default bound on a fitted concentration (``Z >= -MAX_CONCENTRATION``): a target moment below
#: about ``1 / (2 MAX_CONCENTRATION)`` (in particular 0, a degenerate scatter) is clipped to
#: it. It keeps exponent matrices within 1e6 of each other, so that sums of them (products of
#: densities) keep the other concentrations to ~1e-10; ``max_concentration`` raises it up to
#: ``MAX_SPREAD``, where the normaliser and the fit stay exact.
MAX_CONCENTRATION = 1e6


def _bound(max_concentration) -> float:
    if max_concentration == MAX_CONCENTRATION:
        return MAX_CONCENTRATION
    K = float(max_concentration)
    if not 0.0 < K <= MAX_SPREAD:
        raise ValueError(f"max_concentration must lie in (0, {MAX_SPREAD:g}], got {max_concentration!r}")
    return K


def fit_bingham_concentrations(moments, *, max_concentration: float = MAX_CONCENTRATION,
                               tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
    """Maximum-likelihood Bingham concentrations for given second moments.

    Parameters
    ----------
    moments : array_like of shape (..., 4)
        Target ``s_i = E[q_i²]``: the eigenvalues of a scatter matrix, non-negative and
        summing to 1 (within 1e-8; they are then renormalised to sum exactly to 1), any order.
    max_concentration : float
        Bound on ``-z_i`` (at most ``MAX_SPREAD``): a moment below about
        ``1 / (2 max_concentration)`` (in particular 0) gives ``z_i = -max_concentration``.
    tol : float
        Convergence tolerance on ``|E[q_i²] - s_i|`` relative to ``s_i``.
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
        If ``moments`` has the wrong shape, is not finite, is negative or does not sum to 1, or
        ``max_concentration`` is out of range.
    """
    from .._kernels import bingham_fit as kernels  # numba loads on first use

    s, shape = concentration_rows(moments, "moments", copy=True)  # the kernel renormalises s
    status, Z = kernels.fit_rows(s, -_bound(max_concentration), float(tol), int(max_iter))
    raise_for_status(status, "moments")
    return Z.reshape(shape + (4,))


def isotropic_concentration_from_small_moment(t, max_concentration: float = MAX_CONCENTRATION) -> np.ndarray:
    """``kappa >= 0`` of the isotropic Bingham ``exp(kappa (mean·q)²)`` whose three moments
    orthogonal to the mean are ``t = E[(e·q)²] = (1 - E[(mean·q)²]) / 3``.

    Internal API: fitting ``t`` rather than ``m = 1 - 3 t`` keeps the relative accuracy of a
    concentrated fit (``kappa ≈ 1/(2 t)``), as needed when composing very concentrated
    isotropic Binghams.

    Parameters
    ----------
    t : array_like of shape (...)
        In ``[0, 1/4]``; ``1/4`` (or more, clipped) gives ``kappa = 0``.
    max_concentration : float
        Upper bound on ``kappa`` (at most ``MAX_SPREAD``).

    Returns
    -------
    numpy.ndarray of shape (...)
    """
    from .._kernels import bingham_fit as kernels  # numba loads on first use

    t_arr = np.minimum(np.asarray(t, dtype=np.float64), 0.25)
    if not np.isfinite(t_arr).all() or np.any(t_arr < 0.0):
        raise ValueError("t must be finite and non-negative")
    rows = np.empty((t_arr.size, 4))
    rows[:, 1:] = t_arr.reshape(-1, 1)
    rows[:, 0] = 1.0 - 3.0 * t_arr.ravel()
    Z = kernels.fit_rows(rows, -_bound(max_concentration), 1e-13, 100)[1]
    return (Z[:, 0] - Z[:, 1]).reshape(t_arr.shape)


def fit_isotropic_concentration(m, *, allow_negative: bool = False,
                                max_concentration: float = MAX_CONCENTRATION) -> np.ndarray:
    """Maximum-likelihood ``kappa`` of the isotropic Bingham ``exp(kappa (mu·q)²)`` given ``m``.

    Solves ``E[(mu·q)²](kappa) = m``: the general fit on the moments ``(m, t, t, t)``,
    ``t = (1 - m)/3``, whose equal targets give exactly equal concentrations.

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
    from .._kernels import bingham_fit as kernels  # numba loads on first use

    m_arr = np.asarray(m, dtype=np.float64)
    if not np.isfinite(m_arr).all():
        raise ValueError("m must be finite (found NaN or inf)")
    if np.any((m_arr < 0.0) | (m_arr > 1.0)):
        raise ValueError("m must lie in [0, 1] (it is E[(mu·q)^2])")
    target = m_arr.ravel() if allow_negative else np.maximum(m_arr.ravel(), 0.25)
    rows = np.empty((target.size, 4))
    rows[:, 0] = target
    rows[:, 1:] = ((1.0 - target) / 3.0)[:, None]
    Z = kernels.fit_rows(rows, -_bound(max_concentration), 1e-13, 100)[1]
    # Z = (0, -k, -k, -k) for m >= 1/4, (-k, 0, 0, 0) for m < 1/4: kappa = z_0 - z_1 either way
    return (Z[:, 0] - Z[:, 1]).reshape(m_arr.shape)
