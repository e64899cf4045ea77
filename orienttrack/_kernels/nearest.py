"""K-nearest-vertex search over per-cell candidate lists, inverse-distance interpolation from
the same search, and the pruning pass that shortens the lists.

The caller (:mod:`orienttrack.grids.index`) cuts the unit 3-sphere, sign folded, into the
cells of the cube ``[-1, 1]^4``: a point ``x`` lies on the face ``f`` of its largest
``|x_f|`` (the first such coordinate), and its other three coordinates divided by ``x_f``
fall into one of ``m^3`` equal cells of ``[-1, 1]^3``. Every cell lists candidate vertices
that hold the ``k`` nearest vertices of every point of the cell (and every vertex tied with
the ``k``-th); :func:`prune` drops those that ``k`` others beat everywhere in the cell.

:func:`knn` and :func:`interpolate` take the queries in blocks: first the cell of every
query of the block, then each query's candidates, then the angles (so that the steps of
neighbouring queries overlap in the processor). A query computes the chord ``|x - s v|`` to
the nearer sign ``s`` of every candidate of its cell and keeps the ``k + 1`` smallest under a
*packed key*: the chord's square with its last ``shift`` bits replaced by the candidate's
position in the list, so that a branch-free network of ``min`` / ``max`` keeps positions along
with distances. Truncation never reorders two squares whose kept bits differ, so where the
``k + 1`` kept keys differ in their kept bits the first ``k`` are exactly the ``k`` nearest,
in order; otherwise (an exact tie, or squares equal but in the dropped bits) the query is
ranked again exactly, by ``(chord, index)``, ties by the lower vertex index. Every query is
answered on its own, so the result depends on nothing but the query and the lists: not on
the batch, the call history or the number of threads.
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

#: Queries per block (fixed, so the split never depends on the thread count).
_BLOCK = 256

#: A finite stand-in for "no candidate yet" in the network (stays finite when packed).
_EMPTY = 1e300

# asin(x) = x + x t P(t), t = x^2, on [0, 1/4]: a least-squares fit at Chebyshev nodes,
# within one ulp of the correctly rounded asin there (checked against mpmath in the tests)
_A0 = 0.16666666666666657
_A1 = 0.0750000000001788
_A2 = 0.04464285708305995
_A3 = 0.03038195205128197
_A4 = 0.022371685055183218
_A5 = 0.017368737555572736
_A6 = 0.013669206552927214
_A7 = 0.01434046906927124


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


@numba.njit(cache=True, inline="always", error_model="numpy")
def _asin_poly(x):
    """The polynomial of :func:`asin` (for ``0 <= x <= 1/4``)."""
    t = x * x
    p = ((((((_A7 * t + _A6) * t + _A5) * t + _A4) * t + _A3) * t + _A2) * t + _A1) * t + _A0
    return x + x * (t * p)


@numba.njit(cache=True, inline="always", error_model="numpy")
def asin(x):
    """``arcsin(min(x, 1))`` for ``x >= 0``: a polynomial up to 1/4 (one ulp), ``math.asin`` above."""
    if x > 0.25:
        return math.asin(min(x, 1.0))
    return _asin_poly(x)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _angles(d2, count, out):
    """Rotation angles ``4 arcsin(chord / 2)`` (radians) of the squared quaternion chords
    ``d2[:count]`` into ``out[:count]`` (flat arrays), by :func:`asin`: its polynomial for all
    in one pass without branches, then again where the half chord exceeds 1/4."""
    for e in range(count):
        out[e] = min(4.0 * _asin_poly(0.5 * math.sqrt(d2[e])), math.pi)
    for e in range(count):
        x = 0.5 * math.sqrt(d2[e])
        if x > 0.25:
            out[e] = min(4.0 * asin(x), math.pi)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _search_block(queries, b0, nb, vertices, original, m, starts, entries, k, shift,
                  cells, raw, key, top, best_d2, best_j):
    """The ``k`` nearest of queries ``b0 .. b0 + nb``: squared chords into
    ``best_d2[i k : i k + k]`` (ascending) and vertex indices into ``best_j[i k : i k + k]``,
    ``i < nb``; the rest are scratch space
    (``raw``, ``key``: a list's length; ``top``: ``k + 1``)."""
    for i in range(nb):
        cells[i] = _cell(queries[b0 + i], m)
    keyi = key.view(np.int64)
    topi = top.view(np.int64)
    low = (np.int64(1) << shift) - 1
    for i in range(nb):
        x0, x1, x2, x3 = queries[b0 + i, 0], queries[b0 + i, 1], queries[b0 + i, 2], queries[b0 + i, 3]
        s0 = starts[cells[i]]
        n = starts[cells[i] + 1] - s0
        for e in range(n):
            row = entries[s0 + e]
            v0, v1, v2, v3 = vertices[row, 0], vertices[row, 1], vertices[row, 2], vertices[row, 3]
            sgn = 1.0 if x0 * v0 + x1 * v1 + x2 * v2 + x3 * v3 >= 0.0 else -1.0
            a0, a1, a2, a3 = x0 - sgn * v0, x1 - sgn * v1, x2 - sgn * v2, x3 - sgn * v3
            d2 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
            raw[e] = d2
            key[e] = d2
        for e in range(n):  # squares are >= 0: their bits order as they do
            keyi[e] = (keyi[e] & ~low) | e
        # keep the k + 1 smallest keys, ascending, by a min / max network (the slots in
        # registers for k = 1 and 4; written out here, as a helper taking the arrays would
        # count references once per query)
        if k == 4:
            t0 = t1 = t2 = t3 = t4 = _EMPTY
            for e in range(n):
                c = key[e]
                lo = min(t0, c)
                c = max(t0, c)
                t0 = lo
                lo = min(t1, c)
                c = max(t1, c)
                t1 = lo
                lo = min(t2, c)
                c = max(t2, c)
                t2 = lo
                lo = min(t3, c)
                c = max(t3, c)
                t3 = lo
                t4 = min(t4, c)
            top[0] = t0
            top[1] = t1
            top[2] = t2
            top[3] = t3
            top[4] = t4
        elif k == 1:
            t0 = t1 = _EMPTY
            for e in range(n):
                c = key[e]
                lo = min(t0, c)
                c = max(t0, c)
                t0 = lo
                t1 = min(t1, c)
            top[0] = t0
            top[1] = t1
        else:
            for t in range(k + 1):
                top[t] = _EMPTY
            for e in range(n):
                c = key[e]
                for t in range(k):
                    lo = min(top[t], c)
                    c = max(top[t], c)
                    top[t] = lo
                top[k] = min(top[k], c)
        exact = True
        for t in range(k):
            exact = exact and (topi[t] >> shift) < (topi[t + 1] >> shift)
        if exact:
            for t in range(k):
                e = topi[t] & low
                best_d2[i * k + t] = raw[e]
                best_j[i * k + t] = original[entries[s0 + e]]
        else:  # a tie within the kept bits: rank by (chord, index)
            for t in range(k):
                best_d2[i * k + t] = np.inf
                best_j[i * k + t] = -1
            for e in range(n):
                d2 = raw[e]
                j = original[entries[s0 + e]]
                p = k
                while p > 0 and (best_d2[i * k + p - 1] > d2 or (best_d2[i * k + p - 1] == d2 and best_j[i * k + p - 1] > j)):
                    if p < k:
                        best_d2[i * k + p] = best_d2[i * k + p - 1]
                        best_j[i * k + p] = best_j[i * k + p - 1]
                    p -= 1
                if p < k:
                    best_d2[i * k + p] = d2
                    best_j[i * k + p] = j


@numba.njit(cache=True, inline="always", error_model="numpy")
def _nearest_block(queries, b0, nb, vertices, original, m, starts, entries, k, shift, longest):
    """The ``k`` nearest vertices of the ``nb`` query rows from ``b0``: ``(best_j, ang)``, each
    (``_BLOCK * k``,), query ``i``'s nearest first at ``i * k``; ``ang`` in radians."""
    cells = np.empty(_BLOCK, dtype=np.int64)
    raw = np.empty(longest)
    key = np.empty(longest)
    top = np.empty(k + 1)
    best_d2 = np.empty(_BLOCK * k)
    best_j = np.empty(_BLOCK * k, dtype=np.int64)
    _search_block(queries, b0, nb, vertices, original, m, starts, entries, k, shift,
                  cells, raw, key, top, best_d2, best_j)
    ang = np.empty(_BLOCK * k)
    _angles(best_d2, nb * k, ang)
    return best_j, ang


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def knn(queries, vertices, original, m, starts, entries, k, shift, longest, out_idx, out_ang):
    """The ``k`` nearest vertices of every query row, nearest first.

    Parameters
    ----------
    queries : float64 (n, 4), unit quaternions (either sign)
    vertices : float64 (N, 4), unit quaternions, in the lists' order
    original : int64 (N,), the index reported (and compared in ties) for each vertex
    m : int, cells per axis of a cube face
    starts : int64 or int32 (4 m^3 + 1,), ``entries[starts[c]:starts[c + 1]]`` lists cell ``c``
    entries : int32, rows of ``vertices``
    k : int, ``1 <= k <=`` the length of every list
    shift : int, bits of the packed key given to a position: ``2**shift >= longest``
    longest : int, the length of the longest list
    out_idx : int64 (n, k), written: vertex indices, nearest first (ties: lower index)
    out_ang : float64 (n, k), written: rotation angles ``4 arcsin(chord / 2)``, radians
    """
    n = queries.shape[0]
    blocks = (n + _BLOCK - 1) // _BLOCK
    for b in numba.prange(blocks):
        b0 = b * _BLOCK
        nb = min(n, b0 + _BLOCK) - b0
        best_j, ang = _nearest_block(queries, b0, nb, vertices, original, m, starts, entries, k, shift, longest)
        for i in range(nb):
            for t in range(k):
                out_idx[b0 + i, t] = best_j[i * k + t]
                out_ang[b0 + i, t] = ang[i * k + t]


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def interpolate(queries, vertices, original, m, starts, entries, k, shift, longest, values, hit_tol, log, out):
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
        b0 = b * _BLOCK
        nb = min(n, b0 + _BLOCK) - b0
        best_j, ang = _nearest_block(queries, b0, nb, vertices, original, m, starts, entries, k, shift, longest)
        weight = np.empty(_BLOCK * k)
        for e in range(nb * k):  # one pass of divisions, as SIMD code
            weight[e] = 1.0 / ang[e]
        for i in range(nb):
            if k == 1 or ang[i * k] <= hit_tol:
                p = values[best_j[i * k]]
            else:
                num = 0.0
                den = 0.0
                for t in range(i * k, i * k + k):
                    num += weight[t] * values[best_j[t]]
                    den += weight[t]
                p = num / den
            if log:
                p = math.log(p) if p > 0.0 else -np.inf
            out[b0 + i] = p


@numba.njit(cache=True, error_model="numpy")
def prune(vertices, m, starts, entries, k, margin, keep):
    """Mark the entries of each cell's list that no ``k`` others beat everywhere in the cell.

    A cell is the box ``lo <= y <= lo + 2 / m`` of ``y = x_others / x_f`` on its face ``f``;
    its points are ``±(1, y) / |(1, y)|``. Vertex ``u`` beats ``v`` on the whole cell when
    ``|<(1, y), u>| > |<(1, y), v>|`` at every ``y`` of the box, which holds when both
    ``<(1, y), u - v>`` and ``<(1, y), u + v>`` keep one sign, beyond ``margin``, over the
    box: each is linear in ``y``, so its extremes are sums over the coordinates. A vertex
    beaten by ``k`` others is never among a point's ``k`` nearest, nor tied with the
    ``k``-th. Each list runs outwards from its cell's centre, and only a vertex at least as
    near the centre can beat ``v`` there, so only the entries before ``v`` are tried.

    Parameters
    ----------
    vertices : float64 (N, 4); m : int
    starts, entries : the lists (see :func:`knn`), each in ascending arc from its cell's centre
    k : int; margin : float, lower bound on the sign margins (beyond rounding)
    keep : bool (len(entries),), written: whether each entry stays
    """
    m3 = m * m * m
    step = 2.0 / m
    lo = np.empty(3)
    for c in range(starts.size - 1):
        f = c // m3
        r = c - f * m3
        lo[0] = -1.0 + (r // (m * m)) * step
        lo[1] = -1.0 + ((r // m) % m) * step
        lo[2] = -1.0 + (r % m) * step
        s0 = starts[c]
        s1 = starts[c + 1]
        for e in range(s0, s1):
            v = entries[e]
            beaten = 0
            for g in range(s0, e):  # only a vertex nearer the centre can beat v everywhere
                if beaten >= k:
                    break
                u = entries[g]
                dn = vertices[u, f] - vertices[v, f]  # extremes of <(1, y), u - v> and of u + v
                dx = dn
                sn = vertices[u, f] + vertices[v, f]
                sx = sn
                t = 0
                for j in range(4):
                    if j != f:
                        a = vertices[u, j] - vertices[v, j]
                        b = vertices[u, j] + vertices[v, j]
                        hi = lo[t] + step
                        dn += min(lo[t] * a, hi * a)
                        dx += max(lo[t] * a, hi * a)
                        sn += min(lo[t] * b, hi * b)
                        sx += max(lo[t] * b, hi * b)
                        t += 1
                if (dn > margin and sn > margin) or (dx < -margin and sx < -margin):
                    beaten += 1
            keep[e] = beaten < k
