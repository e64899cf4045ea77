"""Row kernel of the Bingham moment fit: the concentrations whose moments are given.

:func:`fit_rows` solves ``∂ log F/∂z_i = s_i`` (``max Z = 0``) per row by damped Newton on the
convex ``log F(Z) - s·Z`` from the analytic start (Gaussian limit ``z_i ≈ -1/(2 s_i) - 1/2``
with its first correction, linear near the uniform), with ``log F``, the moments and the
Hessian from the normaliser's row kernel (:func:`orienttrack._kernels.bingham_normaliser.row`).
:func:`scatter_fit` is the eigendecomposition of a scatter matrix and the same row fit. Rows
are validated by the callers (:mod:`orienttrack.distributions.concentration_fit`,
:meth:`orienttrack.distributions.bingham.Bingham.from_scatter`); a single row and a batch run
the same code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .bingham_normaliser import NEGATIVE, NOT_FINITE, NOT_NORMALISED, OK, PARALLEL_FROM, row, sort_descending

__all__ = ["fit_rows", "scatter_fit"]

@njit(cache=True)
def _objective(y, t, level, z, m, H):
    """``log F(0, y) - t·y`` for the 3 free concentrations ``y``; fills ``m``, ``H`` (level 2)."""
    z[0] = 0.0
    z[1], z[2], z[3] = y[0], y[1], y[2]
    return row(z, level, m, H) - (t[0] * y[0] + t[1] * y[1] + t[2] * y[2])


@njit(cache=True)
def _newton_step(H, g, free, step):
    """``step = -H⁻¹ g`` on the free variables (others 0): diagonally scaled Cholesky of the
    free block of ``H[1:, 1:]``; a scaled gradient step if it is not numerically positive definite."""
    sc = np.empty(3)
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for i in range(3):
        sc[i] = 1.0 / math.sqrt(max(H[i + 1, i + 1], 1e-300))
    for i in range(3):
        if not free[i]:
            A[i, i] = 1.0
            continue
        b[i] = -g[i] * sc[i]
        for j in range(3):
            if free[j]:
                A[i, j] = H[i + 1, j + 1] * sc[i] * sc[j]
    L = np.zeros((3, 3))
    ok = True
    for j in range(3):
        dj = A[j, j]
        for k in range(j):
            dj -= L[j, k] * L[j, k]
        if not dj > 1e-14:
            ok = False
            break
        L[j, j] = math.sqrt(dj)
        for i in range(j + 1, 3):
            sij = A[i, j]
            for k in range(j):
                sij -= L[i, k] * L[j, k]
            L[i, j] = sij / L[j, j]
    if ok:
        for i in range(3):  # forward
            acc = b[i]
            for k in range(i):
                acc -= L[i, k] * b[k]
            b[i] = acc / L[i, i]
        for i in range(2, -1, -1):  # backward
            acc = b[i]
            for k in range(i + 1, 3):
                acc -= L[k, i] * b[k]
            b[i] = acc / L[i, i]
    for i in range(3):
        step[i] = b[i] * sc[i] if free[i] else 0.0


@njit(cache=True)
def _fit_row(s_in, lo, tol, max_iter, out):
    """Concentrations (in the order of ``s_in``, ``max == 0``, ``>= lo``) for one row of moments."""
    order = np.empty(4, np.int64)
    s = sort_descending(s_in, order)
    t = np.array([s[1], s[2], s[3]])
    thresh = tol * t + 1e-300
    # analytic start: linear near the uniform, Gaussian limit with its first correction
    # (z_i ≈ -1/(2 t_i) - 1/2 - t_i - Σ_j t_j / 2 over the concentrated axes) otherwise
    y = np.empty(3)
    half_sum = 0.0
    for i in range(3):
        if t[i] <= 0.2:
            half_sum += 0.5 * t[i]
    for i in range(3):
        if t[i] > 0.2:
            yi = 12.0 * (t[i] - s[0])
        elif t[i] > 0.0:
            yi = min(-0.5 / t[i] - 0.5 - t[i] - half_sum, 0.0)
        else:
            yi = lo
        y[i] = min(max(yi, lo), 0.0)
    z, m, H = np.empty(4), np.empty(4), np.empty((4, 4))
    g, step, trial = np.empty(3), np.empty(3), np.empty(3)
    free = np.empty(3, np.bool_)
    f = _objective(y, t, 2, z, m, H)
    for _ in range(max_iter):
        done = True
        for i in range(3):
            g[i] = m[i + 1] - t[i]
            free[i] = not (y[i] <= lo and g[i] > 0.0)
            if free[i] and abs(g[i]) > thresh[i]:
                done = False
        if done:
            break
        _newton_step(H, g, free, step)
        slope = g[0] * step[0] + g[1] * step[1] + g[2] * step[2]
        accept = f + 1e-13 * abs(f)
        for i in range(3):
            trial[i] = max(y[i] + step[i], lo)
        f1 = _objective(trial, t, 2, z, m, H)
        if f1 <= accept + 1e-4 * slope:
            y[:] = trial
            f = f1
            continue
        length = 0.5
        for _ls in range(40):  # backtracking on the objective alone
            for i in range(3):
                trial[i] = max(y[i] + length * step[i], lo)
            if _objective(trial, t, 0, z, m, H) <= accept + 1e-4 * length * slope:
                break
            length *= 0.5
        y[:] = trial
        f = _objective(y, t, 2, z, m, H)
    zs = np.array([0.0, y[0], y[1], y[2]])
    tied = np.array([0.0, y[0], y[1], y[2]])
    for i in range(4):  # exactly equal targets -> exactly equal concentrations (their mean)
        total = 0.0
        count = 0
        for j in range(4):
            if s[j] == s[i]:
                total += tied[j]
                count += 1
        zs[i] = total / count
    top = zs.max()
    for i in range(4):
        out[order[i]] = max(zs[i] - top, lo)


@njit(cache=True)
def _check_moments(s):
    """``OK``, ``NOT_FINITE``, ``NEGATIVE`` (below -1e-12) or ``NOT_NORMALISED`` (a row's sum
    off 1 by more than 1e-8); valid rows are clipped at 0 and renormalised in place."""
    for i in range(s.shape[0]):
        total = 0.0
        for j in range(4):
            x = s[i, j]
            if not math.isfinite(x):
                return NOT_FINITE
            if x < -1e-12:
                return NEGATIVE
            total += x
        if abs(total - 1.0) > 1e-8:
            return NOT_NORMALISED
    for i in range(s.shape[0]):
        total = 0.0
        for j in range(4):
            s[i, j] = max(s[i, j], 0.0)
            total += s[i, j]
        for j in range(4):
            s[i, j] /= total
    return OK


@njit(cache=True)
def _fit_serial(s, lo, tol, max_iter):
    out = np.empty(s.shape)
    status = _check_moments(s)
    if status == OK:
        for i in range(s.shape[0]):
            _fit_row(s[i], lo, tol, max_iter, out[i])
    return status, out


@njit(cache=True, parallel=True)
def _fit_parallel(s, lo, tol, max_iter):
    out = np.empty(s.shape)
    status = _check_moments(s)
    if status == OK:
        for i in prange(s.shape[0]):
            _fit_row(s[i], lo, tol, max_iter, out[i])
    return status, out


def fit_rows(s: np.ndarray, lo: float, tol: float, max_iter: int):
    """``(status, Z (n, 4))``: maximum-likelihood concentrations for rows of moments ``s``
    (n, 4, C-contiguous float64, renormalised in place): ``max Z = 0`` per row, ``Z >= lo``, in
    the rows' order. ``status`` is ``OK`` or the first problem found (``NOT_FINITE``,
    ``NEGATIVE``, ``NOT_NORMALISED``), in which case nothing is fitted."""
    return (_fit_parallel if s.shape[0] >= PARALLEL_FROM else _fit_serial)(s, float(lo), float(tol), int(max_iter))


@njit(cache=True)
def scatter_fit(S, lo, tol, max_iter):
    """``(status, M, Z)``: the maximum-likelihood Bingham of one symmetric scatter ``S`` (4, 4)
    of trace 1: its eigenvectors ``M`` (columns) and concentrations ``Z`` sorted ascending,
    ``Z[3] == 0``, ``Z >= lo``. ``status`` is ``NEGATIVE`` if an eigenvalue is below -1e-8."""
    w, V = np.linalg.eigh(S)
    if w[0] < -1e-8:
        return NEGATIVE, V, w
    s = np.maximum(w, 0.0)
    s /= s.sum()
    Z = np.empty(4)
    _fit_row(s, lo, tol, max_iter, Z)
    order = np.argsort(Z, kind="mergesort")  # stable; ascending moments give ascending Z
    return OK, np.ascontiguousarray(V[:, order]), Z[order]

