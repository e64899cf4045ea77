"""Diffusion kernels: the sparse transition matrix of a grid histogram composed with noise.

:func:`diffusion_kernel` gives the matrix ``T`` with ``p' = T p`` for a
:class:`~orienttrack.distributions.GridHistogram` composed with a noise distribution on either
side (a prediction step of a grid Bayes filter); kernels of isotropic Bingham noise are cached
by content (the grid's fingerprint and the noise's parameters) in :data:`KERNEL_CACHE`.
:func:`cached_kernel`, :func:`check_grid`, :func:`check_tol`, :func:`is_conjugation_invariant`
and :func:`is_identity` are the internal API that :mod:`~orienttrack.distributions.histogram` uses.

Conventions: scalar-first ``(w, x, y, z)`` Hamilton quaternions, active rotations, densities
w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import functools
import math
import numbers

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .. import quaternion as Q
from .._memo import BoundedCache
from ..grids import Grid
from .base import Distribution

__all__ = ["diffusion_kernel", "clear_diffusion_kernel_cache", "KERNEL_CACHE"]

#: Largest number of (query, vertex) pairs evaluated at once in dense kernels.
_DENSE_BLOCK = 1 << 21


def check_grid(grid) -> Grid:
    """``grid`` itself when it is a :class:`~orienttrack.grids.Grid`; TypeError otherwise."""
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be an orienttrack.grids.Grid, got {type(grid).__name__}")
    return grid


def is_identity(q: np.ndarray) -> bool:
    """Whether the unit quaternion ``q`` (4,) is exactly the identity (either sign)."""
    return bool(abs(abs(q[0]) - 1.0) < 1e-15 and not np.any(q[1:]))

#: Kernels of isotropic Bingham noise, keyed by content (grid fingerprint, noise, tol);
#: thread-safe, at most 256 MiB.
KERNEL_CACHE = BoundedCache(256 << 20)


def clear_diffusion_kernel_cache() -> None:
    """Drop every kernel cached by :func:`diffusion_kernel`."""
    KERNEL_CACHE.clear()


def _kernel_key(grid: Grid, noise, side: str, tol: float):
    from .bingham import IsotropicBingham

    if type(noise) is not IsotropicBingham:
        return None
    mean = noise.mean()  # stored with the canonical sign
    # exp(kappa <e, x>^2) is invariant under conjugation x -> g x g*: both sides coincide.
    side_key = "both" if is_identity(mean) else side
    return (grid.fingerprint, side_key, tuple(np.round(mean, 15).tolist()), float(noise.kappa), tol)


def is_conjugation_invariant(noise) -> bool:
    """Whether ``noise`` is an isotropic Bingham about the identity, ``exp(kappa (e·x)^2)``,
    whose law is unchanged by ``x -> g ⊗ x ⊗ g⁻¹`` for every ``g``."""
    from .bingham import IsotropicBingham

    return type(noise) is IsotropicBingham and is_identity(noise.mean())


def check_tol(tol) -> float:
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real):
        raise TypeError(f"tol must be a real number, got {type(tol).__name__}")
    tol = float(tol)
    if not 0.0 < tol < 1.0:
        raise ValueError(f"tol must lie in (0, 1), got {tol}")
    return tol


def cached_kernel(grid: Grid, noise, side: str, tol: float) -> sp.csr_matrix:
    """:func:`diffusion_kernel` on validated arguments: a cache look-up by content (O(1):
    the grid's stored fingerprint, the noise's parameters) for isotropic Bingham noise."""
    key = _kernel_key(grid, noise, side, tol)
    if key is None:
        return _build_kernel(grid, noise, side, tol)
    return KERNEL_CACHE.get_or_build(key, lambda: _build_kernel(grid, noise, side, tol))


def diffusion_kernel(grid, noise, side: str = "right", tol: float = 1e-8) -> sp.csr_matrix:
    """Sparse transition matrix of a grid histogram under composition with ``noise``.

    Parameters
    ----------
    grid : Grid
        Grid with vertices ``v_1..v_N``.
    noise : Distribution
        Distribution of the increment ``w``.
    side : {"right", "left"}
        ``"right"``: body-frame noise, ``q' = q ⊗ w``; the density of ``q'`` at ``v_i`` is
        ``Σ_j mass_j p_w(v_j⁻¹ ⊗ v_i)``. ``"left"``: world-frame noise, ``q' = w ⊗ q``;
        ``Σ_j mass_j p_w(v_i ⊗ v_j⁻¹)``.
    tol : float
        Relative truncation threshold in ``(0, 1)``: in each column, entries below ``tol``
        times the column's largest entry are dropped.

    Returns
    -------
    scipy.sparse.csr_matrix of shape (N, N)
        ``T[i, j] ∝ p_w(v_j⁻¹ ⊗ v_i)`` (right) or ``p_w(v_i ⊗ v_j⁻¹)`` (left), truncated,
        with **columns summing to 1**: ``T[i, j]`` is the probability of moving from cell
        ``j`` to cell ``i``, so ``T @ probabilities`` are the cell masses after the step and
        mass is conserved exactly. Shared and cached: do not modify it in place.

    Notes
    -----
    For a :class:`~orienttrack.distributions.Bingham` noise (isotropic or not) only pairs
    within the cap where the density can exceed ``tol`` times its peak are evaluated, found
    with a KD-tree range search (the cap uses the weakest concentration); every column
    always keeps at least the vertex nearest to the noise mode's image, so a noise narrower
    than the grid spacing moves mass to the nearest vertex rather than losing it. A
    :class:`~orienttrack.distributions.Mixture` of Binghams gives the weighted sum of its
    components' kernels (each truncated and normalised on its own). Other noise kinds are
    evaluated densely in blocks of source columns, ``N^2`` density evaluations (fine up to
    level 2, 3,240 cells, for closed-form densities; slow for a histogram noise, whose
    every evaluation is a nearest-vertex search).

    Kernels for :class:`~orienttrack.distributions.IsotropicBingham` noise are cached by
    content (the grid's fingerprint, side, mean, kappa, tol) in :data:`KERNEL_CACHE`, which
    takes a lock and holds at most 256 MiB; an isotropic Bingham with identity mean,
    ``exp(kappa (e·x)^2)``, is invariant under conjugation, so its left and right kernels
    coincide and share one cache entry. The grid must resolve the noise (spacing well
    below ``sqrt(2/kappa)``) for the composed histogram to be accurate.
    """
    grid = check_grid(grid)
    if not isinstance(noise, Distribution):
        raise TypeError(f"noise must be a Distribution, got {type(noise).__name__}")
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return cached_kernel(grid, noise, side, check_tol(tol))


def _relative(vi: np.ndarray, vj: np.ndarray, side: str) -> np.ndarray:
    conj = vj * np.array([1.0, -1.0, -1.0, -1.0])
    if side == "right":
        return Q.hamilton_product(conj, vi)
    return Q.hamilton_product(vi, conj)


def _build_kernel(grid: Grid, noise, side: str, tol: float) -> sp.csr_matrix:
    from .bingham import Bingham, IsotropicBingham

    V = grid.vertices
    n = V.shape[0]
    log_tol = math.log(tol)
    from .mixture import Mixture

    if isinstance(noise, Mixture) and all(isinstance(c, Bingham) for c in noise.components):
        # weighted sum of the (column-stochastic) component kernels, each sparse
        parts = [w * _build_kernel(grid, c, side, tol) for w, c in zip(noise.weights, noise.components) if w > 0]
        kernel = sp.csr_matrix(functools.reduce(lambda a, b: a + b, parts))
        kernel.sort_indices()
        for arr in (kernel.data, kernel.indices, kernel.indptr):
            arr.flags.writeable = False
        return kernel
    rows = cols = logp = None
    if isinstance(noise, Bingham):
        kappa_weak = -float(noise.Z[2])
        mode = noise.mode()
        centres = Q.hamilton_product(V, mode) if side == "right" else Q.hamilton_product(mode, V)
        peak = float(noise.log_prob(mode))
        near = grid.nearest(centres, k=1)[0][:, 0]
        lp_near = noise.log_prob(_relative(V[near], V, side))
        # Column j's largest entry is >= its nearest vertex's, so an entry kept by the
        # relative threshold has density >= peak * exp(-reach); since
        # log p <= peak - kappa_weak sin^2(theta/2), theta the angle to the centre, it lies
        # in the cap kappa_weak sin^2(theta/2) <= reach, which holds the nearest vertex too.
        reach = -log_tol + max(peak - float(np.min(lp_near)), 0.0)
        if kappa_weak > reach:
            cmin = math.sqrt(1.0 - reach / kappa_weak)
            radius = math.sqrt(max(2.0 - 2.0 * cmin, 0.0)) * (1.0 + 1e-9) + 1e-12
            pairs = cKDTree(centres).sparse_distance_matrix(
                cKDTree(np.concatenate([V, -V])), radius, output_type="ndarray"
            )
            cols = pairs["i"].astype(np.int64)
            rows = pairs["j"].astype(np.int64) % n
            del pairs
            if type(noise) is IsotropicBingham:
                # p(x) ∝ exp(kappa (mean·x)^2) and mean·(v_j* v_i) = <v_j mean, v_i>
                c = np.einsum("ij,ij->i", centres[cols], V[rows])
                logp = peak + noise.kappa * (c * c - 1.0)
            else:
                logp = noise.log_prob(_relative(V[rows], V[cols], side))
    if rows is None:
        rows, cols, logp = _dense_pairs(V, noise, side, log_tol)
    order = np.argsort(cols, kind="stable")
    rows, cols, logp = rows[order], cols[order], logp[order]
    starts = np.searchsorted(cols, np.arange(n))
    colmax = np.maximum.reduceat(logp, starts)
    keep = logp >= colmax[cols] + log_tol
    rows, cols, logp = rows[keep], cols[keep], logp[keep]
    vals = np.exp(logp - colmax[cols])
    colsum = np.bincount(cols, weights=vals, minlength=n)
    vals /= colsum[cols]
    # entries are sorted by column: build the CSC form directly, then convert
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))])
    kernel = sp.csc_matrix((vals, rows, indptr), shape=(n, n)).tocsr()
    kernel.sort_indices()
    for arr in (kernel.data, kernel.indices, kernel.indptr):
        arr.flags.writeable = False
    return kernel


def _dense_pairs(V: np.ndarray, noise, side: str, log_tol: float):
    """All pairs evaluated in blocks of source columns; keep those within ``tol`` of their column max."""
    n = V.shape[0]
    block = max(1, _DENSE_BLOCK // n)
    out_r, out_c, out_l = [], [], []
    for start in range(0, n, block):
        j = np.arange(start, min(start + block, n))
        rel = _relative(V[None, :, :], V[j][:, None, :], side)  # (b, N, 4), rel[b, i]
        lp = np.asarray(noise.log_prob(rel), dtype=float)
        cmax = lp.max(axis=1, keepdims=True)
        bb, ii = np.nonzero(lp >= cmax + log_tol)
        out_r.append(ii)
        out_c.append(j[bb])
        out_l.append(lp[bb, ii])
    return np.concatenate(out_r), np.concatenate(out_c), np.concatenate(out_l)
