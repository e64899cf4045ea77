"""K-nearest-vertex search over per-cell candidate lists, and inverse-distance interpolation
from the same search.

The caller (:mod:`orienttrack.grids.index`) cuts the unit 3-sphere, sign folded, into the
cells of the cube ``[-1, 1]^4``: a point ``x`` lies on the face ``f`` of its largest
``|x_f|`` (the first such coordinate), and its other three coordinates divided by ``x_f``
fall into one of ``m^3`` equal cells of ``[-1, 1]^3``. Every cell lists candidate vertices,
in ascending quaternion arc ``arccos|<c, v>|`` from the cell centre ``c``, which holds the
``k`` nearest vertices of every point of the cell (and every vertex tied with the ``k``-th).

:func:`knn` walks the whole list of each query's cell (the cells are small, so the lists are
short) and ranks the candidates by the chord ``|x - s v|`` to the nearer sign ``s`` of each
vertex, ties by the lower vertex index. Every query is answered on its own (``prange``), so
the result depends on nothing but the query and the lists: not on the batch, the call
history or the number of threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Whether the ``prange`` loops run on numba's thread pool. Off: on a machine whose other
#: cores are busy, every parallel region waits for its worker threads to be scheduled
#: (measured on a loaded 2-core machine: 32 ms for a 10^4-particle predict that takes
#: 0.7 ms on one thread), so the kernels run on the calling thread. The loops are written so
#: that switching it on changes no result.
PARALLEL = False

#: Queries per parallel task (fixed, so the split never depends on the thread count).
_BLOCK = 512


@numba.njit(cache=True, inline="always", error_model="numpy")
def _cell(x, m):
    """Cell number of ``x`` (4,): face of the largest ``|x_f|``, then ``m^3`` cells of the rest."""
    f = 0
    top = abs(x[0])
    for j in range(1, 4):
        if abs(x[j]) > top:
            top = abs(x[j])
            f = j
    cell = f
    scale = 0.5 * m / x[f]
    for j in range(4):
        if j != f:
            a = math.floor((x[j] + x[f]) * scale)
            cell = cell * m + int(min(max(a, 0.0), m - 1.0))
    return cell


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def knn(queries, vertices, original, m, starts, entries, k, out_idx, out_ang):
    """The ``k`` nearest vertices of every query row, nearest first.

    Parameters
    ----------
    queries : float64 (n, 4), unit quaternions (either sign)
    vertices : float64 (N, 4), unit quaternions, in the lists' order
    original : int64 (N,), the index reported (and compared in ties) for each vertex
    m : int, cells per axis of a cube face
    starts : int64 (4 m^3 + 1,), ``entries[starts[c]:starts[c + 1]]`` lists cell ``c``
    entries : int32, rows of ``vertices``, each list in ascending arc from its cell's centre
    k : int, ``1 <= k <=`` the length of every list
    out_idx : int64 (n, k), written: vertex indices, nearest first (ties: lower index)
    out_ang : float64 (n, k), written: rotation angles ``4 arcsin(chord / 2)``, radians
    """
    n = queries.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for b in numba.prange(blocks):
        best_d2 = np.empty(k)
        best_j = np.empty(k, dtype=np.int64)
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            _knn_one(queries[i], vertices, original, m, starts, entries, k, best_d2, best_j, out_idx[i], out_ang[i])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _knn_one(x, vertices, original, m, starts, entries, k, best_d2, best_j, out_idx, out_ang):
    """:func:`knn` for one query ``x``; ``best_d2``, ``best_j`` are scratch space.

    Walks the whole list of the query's cell, keeping the ``k`` smallest pairs
    ``(|x - s v|², index)`` (``s`` the sign of ``<x, v>``). The list runs outwards from the
    cell's centre, so the ``k`` kept are soon nearly final and most later candidates are
    rejected by the first comparison.
    """
    cell = _cell(x, m)
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    for t in range(k):
        best_d2[t] = np.inf
        best_j[t] = -1
    last = np.inf
    last_j = -1
    floor = -1.0
    for e in range(starts[cell], starts[cell + 1]):
        row = entries[e]
        v0, v1, v2, v3 = vertices[row, 0], vertices[row, 1], vertices[row, 2], vertices[row, 3]
        d = x0 * v0 + x1 * v1 + x2 * v2 + x3 * v3
        if abs(d) < floor:  # |x - s v|² = 2 - 2 |d| exceeds the k-th's, beyond rounding
            continue
        sgn = 1.0 if d >= 0.0 else -1.0
        a0, a1, a2, a3 = x0 - sgn * v0, x1 - sgn * v1, x2 - sgn * v2, x3 - sgn * v3
        d2 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
        if d2 > last:
            continue
        j = original[row]
        if d2 == last and j > last_j:
            continue
        p = k - 1  # insert (d2, j) into the sorted list, dropping the k-th
        while p > 0 and (best_d2[p - 1] > d2 or (best_d2[p - 1] == d2 and best_j[p - 1] > j)):
            best_d2[p] = best_d2[p - 1]
            best_j[p] = best_j[p - 1]
            p -= 1
        best_d2[p] = d2
        best_j[p] = j
        last = best_d2[k - 1]
        last_j = best_j[k - 1]
        floor = 1.0 - 0.5 * last - 1e-12
    for t in range(k):
        out_idx[t] = best_j[t]
        half = 0.5 * math.sqrt(best_d2[t])
        out_ang[t] = min(4.0 * math.asin(min(half, 1.0)), math.pi)


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def interpolate(queries, vertices, original, m, starts, entries, k, values, hit_tol, log, out):
    """Inverse-distance interpolation of ``values`` at every query row, or its log.

    The ``k`` nearest vertices as in :func:`knn` (same arguments), then
    ``Σ w_t f_t / Σ w_t`` with ``w_t = 1 / ang_t``; with ``k = 1``, or where the nearest
    angle is at most ``hit_tol``, a row takes its nearest vertex's value. ``values`` (N,);
    writes ``out`` (n,), the natural log of the interpolant when ``log`` (``-inf`` where
    it is zero).
    """
    n = queries.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for b in numba.prange(blocks):
        best_d2 = np.empty(k)
        best_j = np.empty(k, dtype=np.int64)
        idx = np.empty(k, dtype=np.int64)
        ang = np.empty(k)
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            _knn_one(queries[i], vertices, original, m, starts, entries, k, best_d2, best_j, idx, ang)
            if k == 1 or ang[0] <= hit_tol:
                p = values[idx[0]]
            else:
                num = 0.0
                den = 0.0
                for t in range(k):
                    w = 1.0 / ang[t]
                    num += w * values[idx[t]]
                    den += w
                p = num / den
            if log:
                p = math.log(p) if p > 0.0 else -np.inf
            out[i] = p
