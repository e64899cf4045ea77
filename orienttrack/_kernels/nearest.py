"""K-nearest-vertex search over per-cell candidate lists, and inverse-distance interpolation.

The caller (:mod:`orienttrack.grids.index`) cuts the unit 3-sphere, sign folded, into the
cells of the cube ``[-1, 1]^4``: a point ``x`` lies on the face ``f`` of its largest
``|x_f|`` (the first such coordinate), and its other three coordinates divided by ``x_f``
fall into one of ``m^3`` equal cells of ``[-1, 1]^3``. Every cell lists candidate vertices,
in ascending quaternion arc ``arccos|<c, v>|`` from the cell centre ``c``, which holds the
``k`` nearest vertices of every point of the cell (and every vertex tied with the ``k``-th).

:func:`knn` ranks the candidates of each query by the chord ``|x - s v|`` to the nearer sign
``s`` of each vertex, ties by the lower vertex index, and stops at the first candidate that
the triangle inequality puts beyond the current ``k``-th nearest. Every query is answered
on its own (``prange``), so the result depends on nothing but the query and the lists:
not on the batch, the call history or the number of threads.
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

#: Added to every arc bound (radians): more than the rounding of the arcs compared.
MARGIN = 1e-9
#: Queries per parallel task (fixed, so the split never depends on the thread count).
_BLOCK = 512


@numba.njit(cache=True, inline="always", error_model="numpy")
def _locate(x, m, c):
    """Cell number of ``x`` (4,); writes the unit cell centre, turned towards ``x``, into ``c``."""
    f = 0
    top = abs(x[0])
    for j in range(1, 4):
        if abs(x[j]) > top:
            top = abs(x[j])
            f = j
    s = 1.0 if x[f] > 0.0 else -1.0
    cell = f
    norm2 = 1.0
    scale = 0.5 * m / x[f]
    for j in range(4):
        if j == f:
            c[j] = 1.0
            continue
        a = math.floor((x[j] + x[f]) * scale)
        a = min(max(a, 0.0), m - 1.0)
        cell = cell * m + int(a)
        c[j] = (a + 0.5) * (2.0 / m) - 1.0
        norm2 += c[j] * c[j]
    inv = 1.0 / math.sqrt(norm2)
    for j in range(4):
        c[j] *= inv * s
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
    entries : int32, rows of ``vertices``, in ascending arc from their cell's centre
    k : int, ``1 <= k <=`` the length of every list
    out_idx : int64 (n, k), written: vertex indices, nearest first (ties: lower index)
    out_ang : float64 (n, k), written: rotation angles ``4 arcsin(chord / 2)``, radians
    """
    n = queries.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for b in numba.prange(blocks):
        c = np.empty(4)
        best_d2 = np.empty(k)
        best_j = np.empty(k, dtype=np.int64)
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            _knn_one(queries[i], vertices, original, m, starts, entries, k, c, best_d2, best_j, out_idx[i], out_ang[i])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _knn_one(x, vertices, original, m, starts, entries, k, c, best_d2, best_j, out_idx, out_ang):
    """:func:`knn` for one query ``x``; ``c``, ``best_d2``, ``best_j`` are scratch space.

    Works with cosines: with ``cr`` a lower bound on ``cos r`` (``r`` the arc from ``x`` to
    the cell centre) and ``ck = |<x, v_k>|`` for the current ``k``-th nearest, a candidate
    with ``|<c, v>| < cos(arc_k + r)`` (less a margin) is farther than ``v_k``, and so is
    every later one.
    """
    cell = _locate(x, m, c)
    cr = abs(c[0] * x[0] + c[1] * x[1] + c[2] * x[2] + c[3] * x[3]) - 2e-15
    sr = math.sqrt(max(1.0 - cr * cr, 0.0)) + 1e-12
    for t in range(k):
        best_d2[t] = np.inf
        best_j[t] = -1
    ck = -1.0  # |<x, v>| of the current k-th nearest, for a cheap first test
    stop_cos = -1.0  # candidates with |<c, v>| below this are too far to matter
    count = 0
    for e in range(starts[cell], starts[cell + 1]):
        row = entries[e]
        v = vertices[row]
        if count == k:
            cv = abs(c[0] * v[0] + c[1] * v[1] + c[2] * v[2] + c[3] * v[3])
            if cv < stop_cos:
                break
        d = x[0] * v[0] + x[1] * v[1] + x[2] * v[2] + x[3] * v[3]
        if count == k and abs(d) < ck - 1e-12:
            continue
        j = original[row]
        sgn = 1.0 if d >= 0.0 else -1.0
        d2 = 0.0
        for t in range(4):
            diff = x[t] - sgn * v[t]
            d2 += diff * diff
        last = best_d2[k - 1]
        if count == k and (d2 > last or (d2 == last and j > best_j[k - 1])):
            continue
        p = min(count, k - 1)  # insert (d2, j) into the sorted prefix
        while p > 0 and (best_d2[p - 1] > d2 or (best_d2[p - 1] == d2 and best_j[p - 1] > j)):
            best_d2[p] = best_d2[p - 1]
            best_j[p] = best_j[p - 1]
            p -= 1
        best_d2[p] = d2
        best_j[p] = j
        if count < k:
            count += 1
        if count == k:
            ck = 1.0 - 0.5 * best_d2[k - 1]  # chord^2 = 2 - 2 |<x, v>|
            sk = math.sqrt(max(1.0 - ck * ck, 0.0)) + 1e-12
            stop_cos = ck * cr - sk * sr - MARGIN  # cos(arc_k + r), lowered
    for t in range(k):
        out_idx[t] = best_j[t]
        half = 0.5 * math.sqrt(best_d2[t])
        out_ang[t] = min(4.0 * math.asin(min(half, 1.0)), math.pi)


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def idw(idx, ang, values, hit_tol, out):
    """Inverse-distance interpolation ``Σ w_t f_t / Σ w_t``, ``w_t = 1 / ang_t``, per row.

    ``idx`` (n, k) vertex indices and ``ang`` (n, k) rotation angles (radians, nearest
    first) from :func:`knn`; ``values`` (N,). With ``k = 1``, or where the nearest angle is at
    most ``hit_tol``, a row takes its nearest vertex's value. Writes ``out`` (n,).
    """
    n, k = idx.shape
    for i in numba.prange(n):
        if k == 1 or ang[i, 0] <= hit_tol:
            out[i] = values[idx[i, 0]]
            continue
        num = 0.0
        den = 0.0
        for t in range(k):
            w = 1.0 / ang[i, t]
            num += w * values[idx[i, t]]
            den += w
        out[i] = num / den
