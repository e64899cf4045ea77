"""Refining a grid's best vertex off the grid: the peak of a local quadratic fit.

:func:`refined_peak` is what :meth:`GridHistogram.mode
<orienttrack.distributions.GridHistogram.mode>` uses to place the mode below the grid's
resolution. Scalar-first ``(w, x, y, z)`` Hamilton quaternions.
"""

from __future__ import annotations

import numpy as np

from .. import quaternion as Q

__all__ = ["refined_peak"]


def refined_peak(centre, points, values, max_step: float) -> np.ndarray:
    """Maximum of a local quadratic fit of ``log values`` around ``centre`` (internal API).

    The body-frame rotation vectors ``e_i = log(centre⁻¹ ⊗ points_i)`` and the log values
    ``l_i = log(values_i / max(values))`` are fitted by weighted least squares (weights
    ``values_i / max(values)``, so the peak counts most) with
    ``l ≈ c + gᵀe - eᵀ H e / 2``; the maximum ``e* = H⁻¹ g`` gives
    ``centre ⊗ Exp(e*)``. For the values of a Bingham or isotropic Bingham density the fit is
    exact to second order about its mode.

    Parameters
    ----------
    centre : array_like of shape (4,)
        The vertex of largest value.
    points : array_like of shape (n, 4)
        Neighbouring vertices (``centre`` may be among them).
    values : array_like of shape (n,)
        Non-negative density values at ``points``.
    max_step : float
        Largest accepted distance (radians) of the refined peak from ``centre``.

    Returns
    -------
    numpy.ndarray of shape (4,)
        The refined peak, or ``centre`` itself when fewer than 10 points carry at least
        ``1e-6`` of the largest value, the fitted ``H`` is not positive definite or
        ``|e*| > max_step``.
    """
    c = np.asarray(centre, dtype=float)
    v = np.asarray(values, dtype=float)
    rel = v / v.max()
    use = rel >= 1e-6
    if int(use.sum()) < 10:
        return c.copy()
    d = Q.canonical(Q.hamilton_product(np.array([c[0], -c[1], -c[2], -c[3]]), np.asarray(points, float)[use]))
    e = Q.to_rotvec(d)
    l = np.log(rel[use])
    w = np.sqrt(rel[use])
    x, y, z = e[:, 0], e[:, 1], e[:, 2]
    # columns: 1, e (3), then the six entries of -H/2 (xx, yy, zz, xy, xz, yz)
    A = np.stack([np.ones_like(x), x, y, z, x * x, y * y, z * z, x * y, x * z, y * z], axis=1)
    coef, *_ = np.linalg.lstsq(A * w[:, None], l * w, rcond=None)
    g = coef[1:4]
    a = coef[4:]
    H = -np.array([[2 * a[0], a[3], a[4]], [a[3], 2 * a[1], a[5]], [a[4], a[5], 2 * a[2]]])
    evals = np.linalg.eigvalsh(H)
    if not evals[0] > 0:
        return c.copy()
    step = np.linalg.solve(H, g)
    if not np.linalg.norm(step) <= max_step:
        return c.copy()
    return Q.hamilton_product(c, Q.from_rotvec(step))
