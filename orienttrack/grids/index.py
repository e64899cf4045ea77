"""Exact K-nearest-vertex index of a fixed set of rotations.

:class:`NearestIndex` holds, for one vertex set and one ``k``, the per-cell candidate lists
that the compiled search :func:`orienttrack._kernels.nearest.knn` walks. The sign-folded
3-sphere is cut into the ``4 m^3`` cells of the cube ``[-1, 1]^4`` (face of the largest
``|x_f|``, then ``m^3`` cells of the other three coordinates divided by ``x_f``). A cell with
centre ``c`` and angular radius ``rho`` (largest quaternion arc ``arccos|<c, y>|`` to a point
``y`` of the cell, reached at a corner) lists, nearest to ``c`` first, every vertex ``v``
with ``arc(c, v) <= arc_k(c) + 2 rho``, ``arc_k(c)`` the arc to the ``k``-th nearest vertex
of ``c``: by the triangle inequality this holds the ``k`` nearest vertices of every point of
the cell, ties included. :func:`orienttrack._kernels.nearest.prune` then drops every vertex
that ``k`` others beat at every point of the cell (a test on the cell's corners, exact up to a
margin far beyond rounding), which shortens the lists by a third (level 2: 4.3 to 2.7
candidates for ``k = 1``, 14.0 to 8.6 for ``k = 4``).

The search ranks candidates by the chord ``|x - s v|`` (``s`` the sign of ``<x, v>``),
exactly tied vertices by their index (lowest first), so the answer is a function of the
query alone: the same for any batch, cell size, call history or number of threads, and the
same as a brute-force search that ranks all vertices by ``(chord, index)``.

Quaternions are scalar-first ``(w, x, y, z)``; angles are rotation angles in radians.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["NearestIndex", "brute_force_nearest"]

#: Cells per vertex for k = 1, divided by sqrt(k) for k neighbours: small cells keep every
#: list a few candidates longer than k, since the search walks whole lists.
_CELLS_PER_VERTEX = 64.0
#: Largest number of cells per axis (4 m^3 <= 131,072 cells, so the lists stay a few MiB;
#: finer grids get longer lists).
_MAX_M = 32
#: Margin (radians) added to every list bound, beyond the rounding of the arcs.
_BOUND_MARGIN = 1e-8
#: Margin by which a vertex must beat another over a whole cell for the pruning to count it
#: (in ``<(1, y), u ± v>``, whose rounding is about 1e-15).
_PRUNE_MARGIN = 1e-9


def _cells(m: int):
    """Unit centres (4 m^3, 4) of the cells, in the kernel's numbering, and their radii (arc)."""
    edge = np.arange(m + 1) * (2.0 / m) - 1.0
    mid = 0.5 * (edge[1:] + edge[:-1])
    ijk = np.indices((m, m, m)).reshape(3, -1).T  # row-major: the kernel's cell = (f m + a) m + b) m + c
    m3 = m**3
    centres = np.zeros((4 * m3, 4))
    rho = np.zeros(4 * m3)
    for f in range(4):
        rows = slice(f * m3, (f + 1) * m3)
        others = [j for j in range(4) if j != f]
        c = np.zeros((m3, 4))
        c[:, f] = 1.0
        c[:, others] = mid[ijk]
        c /= np.linalg.norm(c, axis=1, keepdims=True)
        centres[rows] = c
        for corner in itertools.product((0, 1), repeat=3):
            y = np.zeros((m3, 4))
            y[:, f] = 1.0
            y[:, others] = edge[ijk + np.array(corner)]
            y /= np.linalg.norm(y, axis=1, keepdims=True)
            cos = np.minimum(np.abs(np.einsum("ij,ij->i", y, c)), 1.0)
            rho[rows] = np.maximum(rho[rows], np.arccos(cos))
    return centres, rho


def _morton_order(vertices: np.ndarray, bits: int = 6) -> np.ndarray:
    """Vertex order along a Z-order curve of the cube-face cells (``2**bits`` per axis).

    Neighbouring vertices end up near each other in memory, so a cell's candidates share
    cache lines.
    """
    face = np.argmax(np.abs(vertices), axis=1)
    lead = vertices[np.arange(vertices.shape[0]), face]
    key = face.astype(np.int64) << (3 * bits)
    size = 1 << bits
    for j in range(4):
        others = face != j
        a = np.zeros(vertices.shape[0], dtype=np.int64)
        a[others] = np.clip(np.floor((vertices[others, j] / lead[others] + 1.0) * 0.5 * size), 0, size - 1)
        # the three other coordinates take the bit slots 0, 1, 2 in ascending order
        pos = np.where(face > j, j, j - 1)  # slot of coordinate j among the face's others
        for bit in range(bits):
            key |= np.where(others, ((a >> bit) & 1) << (3 * bit + pos), 0)
    return np.argsort(key, kind="stable")


def _arc(chord: np.ndarray) -> np.ndarray:
    """Quaternion arc of a chord on the unit 3-sphere."""
    return 2.0 * np.arcsin(np.minimum(0.5 * chord, 1.0))


class NearestIndex:
    """Candidate lists for the ``k`` nearest of ``vertices`` (see the module notes).

    Parameters
    ----------
    vertices : numpy.ndarray of shape (N, 4)
        Unit quaternions, C-contiguous float64 (kept by reference).
    k : int
        Number of neighbours, ``1 <= k <= N``.

    Attributes
    ----------
    m : int
        Cells per axis of a cube face (``4 m^3`` cells).
    starts, entries : numpy.ndarray
        The lists, ``entries[starts[c]:starts[c + 1]]`` for cell ``c`` (int32 or int64, int32), as
        positions in :attr:`ordered`.
    ordered, original : numpy.ndarray
        The vertices along a Z-order curve of the cells (N, 4), and the index of each in
        ``vertices`` (int64).
    longest, shift : int
        The length of the longest list, and the bits of the search's packed keys that hold a
        position in a list (``2**shift >= longest``).
    nbytes : int
        Memory held by the lists.
    """

    def __init__(self, vertices: np.ndarray, k: int):
        n = vertices.shape[0]
        self.vertices = vertices
        self.k = k
        m = min(max(1, int(round((_CELLS_PER_VERTEX * n / (4.0 * math.sqrt(k))) ** (1.0 / 3.0)))), _MAX_M)
        centres, rho = _cells(m)
        tree = cKDTree(np.concatenate([vertices, -vertices]))
        chord, _ = tree.query(centres, k=min(k, n))
        chord = np.asarray(chord).reshape(centres.shape[0], -1)
        bound = _arc(chord[:, -1]) + 2.0 * rho + _BOUND_MARGIN
        full = bound >= math.pi / 2.0 - 1e-6  # both signs of a vertex could qualify: list all
        lengths = np.zeros(centres.shape[0], dtype=np.int64)
        parts = {}  # cell -> its list, gathered per pass
        todo = np.flatnonzero(~full)
        width = 4 * k + 16
        while todo.size:
            w = min(width, 2 * n)
            reach = 2.0 * np.sin(0.5 * bound[todo])  # chord of each list's bound
            dist, near = tree.query(centres[todo], k=w, distance_upper_bound=float(reach.max()))
            dist = np.asarray(dist).reshape(todo.size, w)
            near = np.asarray(near).reshape(todo.size, w)
            inside = dist <= reach[:, None]  # a prefix of each row: distances ascend
            done = ~inside[:, -1] | (w == 2 * n)
            rows = np.flatnonzero(done)
            lengths[todo[rows]] = inside[rows].sum(axis=1)
            parts[w] = (todo[rows], near[rows], inside[rows])
            todo = todo[~done]
            width *= 2
        for cell in np.flatnonzero(full):
            arc = np.arccos(np.minimum(np.abs(vertices @ centres[cell]), 1.0))
            parts[-1 - cell] = (np.array([cell]), np.argsort(arc, kind="stable")[None, :], np.ones((1, n), bool))
            lengths[cell] = n
        starts = np.concatenate([[0], np.cumsum(lengths)])
        entries = np.empty(starts[-1], dtype=np.int32)
        for cells, near, inside in parts.values():
            # position of each kept entry: its cell's start plus its rank in the row
            pos = starts[cells][:, None] + np.cumsum(inside, axis=1) - 1
            entries[pos[inside]] = near[inside] % n
        # vertices in Z order: the lists refer to positions in that order
        order = _morton_order(vertices)
        position = np.empty(n, dtype=np.int32)
        position[order] = np.arange(n, dtype=np.int32)
        self.ordered = np.ascontiguousarray(vertices[order])
        self.original = order.astype(np.int64)
        entries = position[entries]
        # drop the candidates that k others beat everywhere in their cell
        from .._kernels.nearest import prune

        keep = np.empty(entries.size, dtype=np.bool_)
        prune(self.ordered, m, starts, entries, k, _PRUNE_MARGIN, keep)
        kept = np.concatenate([[0], np.cumsum(keep)])
        starts = kept[starts]
        self.m = m
        self.starts = starts.astype(np.int64 if starts[-1] >= 2**31 else np.int32)
        self.entries = entries[keep]
        self.longest = int(np.max(np.diff(starts)))
        self.shift = max(1, (self.longest - 1).bit_length())
        self.nbytes = self.starts.nbytes + self.entries.nbytes + self.ordered.nbytes + self.original.nbytes

    def query(self, flat: np.ndarray):
        """Indices (int64) and rotation angles (radians) of the ``k`` nearest, both (n, k).

        ``flat`` (n, 4) holds unit quaternions of either sign, C-contiguous float64.
        """
        from .._kernels.nearest import knn

        n = flat.shape[0]
        idx = np.empty((n, self.k), dtype=np.int64)
        ang = np.empty((n, self.k))
        knn(flat, self.ordered, self.original, self.m, self.starts, self.entries, self.k, self.shift, self.longest,
            idx, ang)
        return idx, ang

    def interpolate(self, flat: np.ndarray, values: np.ndarray, hit_tol: float, log: bool) -> np.ndarray:
        """Inverse-distance interpolation of ``values`` (N,) from the ``k`` nearest, (n,).

        :func:`orienttrack._kernels.nearest.interpolate` (weights ``1 / angle``; the nearest
        vertex's value within ``hit_tol`` of it or for ``k = 1``), its log when ``log``.
        ``flat`` as in :meth:`query`; ``values`` C-contiguous float64.
        """
        from .._kernels.nearest import interpolate

        out = np.empty(flat.shape[0])
        interpolate(flat, self.ordered, self.original, self.m, self.starts, self.entries, self.k, self.shift,
                    self.longest, values, float(hit_tol), bool(log), out)
        return out


def brute_force_nearest(vertices: np.ndarray, queries: np.ndarray, k: int):
    """Reference search: rank all vertices by ``(chord to the nearer sign, index)``.

    ``O(N M)`` numpy, the deliberately simple reference the index is tested against.
    Returns indices (int64) and rotation angles (radians), both (M, k), nearest first.
    """
    q = queries[:, None, :]
    v = vertices[None, :, :]
    # sums in coordinate order, as the kernel adds them (so exact ties tie here too)
    dot = q[..., 0] * v[..., 0] + q[..., 1] * v[..., 1] + q[..., 2] * v[..., 2] + q[..., 3] * v[..., 3]
    sign = np.where(dot >= 0.0, 1.0, -1.0)[..., None]
    diff = (q - sign * v) ** 2
    d2 = diff[..., 0] + diff[..., 1] + diff[..., 2] + diff[..., 3]
    order = np.lexsort((np.broadcast_to(np.arange(vertices.shape[0]), d2.shape), d2), axis=-1)[:, :k]
    chord = np.sqrt(np.take_along_axis(d2, order, axis=1))
    return order.astype(np.int64), np.minimum(4.0 * np.arcsin(np.minimum(0.5 * chord, 1.0)), np.pi)
