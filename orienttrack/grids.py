"""Near-uniform grids of rotations and their nearest-vertex index.

Two families of grids over SO(3) are provided, both as :class:`Grid` objects holding
scalar-first ``(w, x, y, z)`` unit quaternions of canonical sign (``w >= 0``):

* :func:`so3_grid` -- the 600-cell refined by tetrahedral subdivision with projection
  onto the 3-sphere and antipodal pairs merged (the grid of the paper's appendix
  "Orientation Gridding", after Straub et al.);
* :func:`healpix_so3_grid` -- the HEALPix-based grid of Yershova et al. as generated
  by Implicit-PDF (``72 * 8**level`` rotations).

Distances are rotation angles ``2 arccos|<p, q>|`` in radians, in ``[0, pi]``, unless
a function says otherwise (:func:`covering_radius` reports degrees).
"""

from __future__ import annotations

import concurrent.futures
import functools
import itertools
import numbers
import os

import numpy as np
from scipy.spatial import cKDTree

from . import quaternion as quat
from ._validation import as_rng

__all__ = [
    "Grid",
    "so3_grid",
    "healpix_so3_grid",
    "healpix_pix2ang",
    "covering_radius",
]

_PHI = (1.0 + np.sqrt(5.0)) / 2.0
_MAX_SO3_LEVEL = 5
_MAX_HEALPIX_LEVEL = 6


# ----------------------------------------------------------------------------- Grid


class Grid:
    """An immutable set of rotations with a nearest-vertex index.

    Parameters
    ----------
    vertices : array_like of shape (N, 4)
        Scalar-first unit quaternions. They are stored with canonical sign
        (:func:`orienttrack.quaternion.canonical`) in the order given, as a read-only
        array. No two should represent the same rotation (not checked here).
    name : str
        Family name of the grid, e.g. ``"so3"`` or ``"healpix"``.
    level : int
        Refinement level within the family.

    Notes
    -----
    Two grids compare equal, and hash equal, when their ``name`` and ``level`` agree;
    the vertices of a named grid are a deterministic function of these two, which makes
    grids usable as keys for caching anything computed over their vertices.

    The nearest-vertex index (:meth:`nearest`) is a ``scipy.spatial.cKDTree`` over the
    ``2N`` points ``vertices`` and ``-vertices``, built on first use and kept. Grids that
    keep answering large batches also get a cell table (:class:`_CellIndex`), which gives
    the same neighbours several times faster.
    """

    __slots__ = ("_vertices", "_name", "_level", "_tree", "_buckets", "_large_queries", "_tree_queries")

    def __init__(self, vertices, name: str, level: int):
        if not isinstance(name, str) or not name:
            raise TypeError(f"name must be a non-empty string, got {name!r}")
        if isinstance(level, bool) or not isinstance(level, (numbers.Integral, np.integer)):
            raise TypeError(f"level must be an integer, got {level!r}")
        v = quat.as_quaternion(vertices, "vertices")
        if v.ndim != 2 or v.shape[0] == 0:
            raise ValueError(f"vertices must have shape (N, 4) with N >= 1, got shape {v.shape}")
        v = np.ascontiguousarray(quat.canonical(v) + 0.0)  # no negative zeros
        v.flags.writeable = False
        object.__setattr__(self, "_vertices", v)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_level", int(level))
        object.__setattr__(self, "_tree", None)
        object.__setattr__(self, "_buckets", {})
        object.__setattr__(self, "_large_queries", 0)
        object.__setattr__(self, "_tree_queries", 0)

    def __setattr__(self, key, value):
        raise AttributeError("Grid is immutable")

    @property
    def vertices(self) -> np.ndarray:
        """numpy.ndarray of shape (N, 4): canonical-sign unit quaternions (read-only)."""
        return self._vertices

    @property
    def name(self) -> str:
        """str: family name of the grid."""
        return self._name

    @property
    def level(self) -> int:
        """int: refinement level within the family."""
        return self._level

    def __len__(self) -> int:
        return self._vertices.shape[0]

    def __eq__(self, other):
        if not isinstance(other, Grid):
            return NotImplemented
        return (self._name, self._level) == (other._name, other._level)

    def __hash__(self):
        return hash(("Grid", self._name, self._level))

    def __repr__(self):
        return f"Grid(name={self._name!r}, level={self._level}, n={len(self)})"

    def __reduce__(self):
        return (Grid, (np.array(self._vertices), self._name, self._level))

    def _kdtree(self) -> cKDTree:
        if self._tree is None:
            both = np.concatenate([self._vertices, -self._vertices], axis=0)
            object.__setattr__(self, "_tree", cKDTree(both))
        return self._tree

    def nearest(self, q, k: int = 1):
        """Find the ``k`` grid vertices nearest to each query rotation.

        Parameters
        ----------
        q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
            Query rotations, scalar-first unit quaternions of either sign (``q`` and
            ``-q`` give identical answers). Inputs unit to within 1e-6 are rescaled to
            unit norm before the search.
        k : int
            Number of neighbours, ``1 <= k <= len(self)``.

        Returns
        -------
        indices : numpy.ndarray of int64, shape (..., k)
            Row indices into :attr:`vertices`, nearest first.
        angles : numpy.ndarray of float64, shape (..., k)
            Rotation angles ``2 arccos|<q, v>|`` in radians, ascending.

        Raises
        ------
        ValueError
            If ``q`` is not an array of unit quaternions or ``k`` is out of range.
        TypeError
            If ``k`` is not an integer.

        Notes
        -----
        The search runs on the chord distance ``c = |q - s v|`` over both signs
        ``s = +-1`` and converts it exactly with ``angle = 4 arcsin(c / 2)``. When the
        ``k``-th neighbour is farther than 180 degrees less a rounding margin (possible
        only when ``k`` is close to ``N``), both signs of one vertex could enter the
        ``k`` nearest; those rows are answered by brute force instead.

        Grids of up to 32,768 vertices that answer a second batch of at least 32,768
        queries (``k <= 8``), or more than 2^21 queries in batches of at least 2,048, build
        a cell table once (:class:`_CellIndex`; 2 to 5 seconds at levels 2 and 3) and then
        answer every batch of at least 2,048 queries through it, on two threads. It holds
        ``4 m^3`` cells with a list of ``width`` candidate vertices each (uint16), the
        cells' radii and, per cell, how much of its list a query needs at each of 16
        distances from the centre: 19 MiB at level 2 and 46 MiB at level 3 of
        :func:`so3_grid`. It returns the same indices and bit-identical distances as the KD-tree,
        except that exactly tied neighbours may come in another order (and, where they tie
        for the ``k``-th place, another of them may be returned).
        """
        n = len(self)
        if isinstance(k, bool) or not isinstance(k, (numbers.Integral, np.integer)):
            raise TypeError(f"k must be an integer, got {k!r}")
        if not 1 <= k <= n:
            raise ValueError(f"k must be between 1 and the number of vertices ({n}), got {k}")
        q = quat.as_quaternion(q, "q")
        batch = q.shape[:-1]
        idx, angles = self._nearest_flat(q.reshape(-1, 4), int(k))
        return idx.reshape(batch + (k,)), angles.reshape(batch + (k,))

    def _nearest_flat(self, flat: np.ndarray, k: int):
        """:meth:`nearest` of validated unit quaternions ``flat`` (n, 4): indices and angles, (n, k)."""
        cells = self._cell_index(k, flat.shape[0])
        if cells is not None:
            idx, chord, rest = cells.query(flat)
            if rest.size:
                idx[rest], chord[rest] = self._tree_query(flat[rest], k)
        else:
            idx, chord = self._tree_query(flat, k)
        return idx, _chord_angles(chord)

    def _nearest_reduce(self, rows: np.ndarray, k: int, reduce) -> np.ndarray:
        """``reduce`` of the ``k`` nearest vertices of each query column of ``rows`` (4, n).

        ``rows`` holds validated unit quaternions, C-contiguous. ``reduce(indices, angles)``
        maps vertex indices (int64) and rotation angles (radians), both (k, b) and nearest
        first as :meth:`nearest` returns them (transposed), to one float64 per query, (b,).
        Through the cell table it runs block by block on the table's threads (it must be
        thread-safe); the KD-tree's rows go through it at once, turned to canonical sign
        first so that ties among neighbours break the same way for ``q`` and ``-q`` (the
        cell table is sign-symmetric bit for bit). Returns (n,) float64 in query order.
        """
        cells = self._cell_index(k, rows.shape[1])
        if cells is None:
            return self._tree_reduce(rows.T, k, reduce)
        out, rest = cells.query_reduce(rows, reduce)
        if rest.size:
            out[rest] = self._tree_reduce(rows[:, rest].T, k, reduce)
        return out

    def _tree_reduce(self, flat: np.ndarray, k: int, reduce) -> np.ndarray:
        idx, chord = self._tree_query(quat._canonical_sign(flat), k)  # no rescaling: the rows are unit
        return reduce(np.ascontiguousarray(idx.T), _chord_angles(np.ascontiguousarray(chord.T)))

    def _cell_index(self, k: int, n_queries: int):
        """The cell table for ``k`` neighbours, once this grid has answered large batches.

        Batches of at least ``_CELL_USE_MIN`` queries use the table once it exists. It is
        built (in 2 to 5 seconds for the level-2 and level-3 grids) on the second batch of
        at least ``_CELL_MIN_BATCH`` queries, or once batches of at least ``_CELL_USE_MIN``
        have sent ``_CELL_BUILD_QUERIES`` queries to the KD-tree (about as long as the
        build takes), so one-off queries never pay for it; ``None`` otherwise.
        """
        if n_queries < _CELL_USE_MIN or len(self) > _CELL_MAX_VERTICES or k > _CELL_MAX_K:
            return None
        hit = self._buckets.get(k)
        if hit is not None:
            return hit or None
        object.__setattr__(self, "_large_queries", self._large_queries + (n_queries >= _CELL_MIN_BATCH))
        object.__setattr__(self, "_tree_queries", self._tree_queries + n_queries)
        if self._large_queries < 2 and self._tree_queries <= _CELL_BUILD_QUERIES:
            return None
        index = _CellIndex(self._vertices, self._kdtree(), k)
        self._buckets[k] = index if index.useful else False
        return index if index.useful else None

    def _tree_query(self, flat: np.ndarray, k: int):
        """KD-tree search: (indices, chord distances), both (n, k), nearest first."""
        n = len(self)
        workers = -1 if flat.shape[0] >= 4096 else 1  # threads pay off only for large batches
        chord, idx = self._kdtree().query(flat, k=list(range(1, k + 1)), workers=workers)
        chord = np.asarray(chord, dtype=np.float64).reshape(-1, k)
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, k) % n
        # Both signs of one vertex can appear only if a chord reaches sqrt(2).
        risky = chord[:, -1] > np.sqrt(2.0) - 1e-9
        if np.any(risky):
            rows = np.nonzero(risky)[0]
            absdot = np.abs(flat[rows] @ self._vertices.T)
            order = np.argsort(-absdot, axis=1, kind="stable")[:, :k]
            idx[rows] = order
            d = np.take_along_axis(absdot, order, axis=1)
            chord[rows] = np.sqrt(np.maximum(2.0 - 2.0 * np.minimum(d, 1.0), 0.0))
        return idx, chord


def _block_size(n: int) -> int:
    """Queries per block for a batch of ``n``: ``_CELL_CHUNK``, or half the batch (at least
    ``_CELL_MIN_CHUNK``) so that a medium batch still gives both threads a block."""
    return min(_CELL_CHUNK, max(_CELL_MIN_CHUNK, -(-n // 2)))


def _longest_first(n: int, size: int) -> range:
    """Starts of the blocks of ``size`` over ``n`` queries ordered by prefix length, last
    (longest prefixes) first, so that the two threads finish together."""
    return range((n - 1) // size * size, -1, -size) if n else range(0)


def _chord_angles(chord: np.ndarray) -> np.ndarray:
    """Rotation angles ``4 arcsin(c / 2)`` (radians, at most ``pi``) of chords ``c = |q - v|``, in place."""
    chord *= 0.5
    np.minimum(chord, 1.0, out=chord)
    angles = np.arcsin(chord, out=chord)
    angles *= 4.0
    return np.minimum(angles, np.pi, out=angles)


# ------------------------------------------------------------------ cell index

#: The second batch of at least this many queries builds the cell table.
_CELL_MIN_BATCH = 32768
#: Batches of at least this many queries use the cell table once it exists.
_CELL_USE_MIN = 2048
#: ... which is also built once such batches have sent more queries than this to the KD-tree.
_CELL_BUILD_QUERIES = 1 << 21
#: Grids larger than this keep the KD-tree only (the table would grow too large).
_CELL_MAX_VERTICES = 1 << 15
#: Largest number of neighbours served by the cell table.
_CELL_MAX_K = 8
#: At most this many cells (4 m^3).
_CELL_MAX_CELLS = 1 << 19
#: Queries per block (two threads share the blocks; each numpy call in a block releases and
#: takes back the GIL, so blocks much smaller than this lose to contention between the threads).
_CELL_CHUNK = 16384
#: Smallest block.
_CELL_MIN_CHUNK = 2048
#: Threads answering blocks.
_CELL_THREADS = 2
#: Steps of a query's distance from its cell centre in the table of prefix lengths.
_CELL_LEVELS = 16
# The three coordinates other than the largest one, per hypercube face.
_OTHER_AXES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


_POOL: dict = {}


def _pool() -> concurrent.futures.ThreadPoolExecutor:
    """The module's thread pool for cell-table blocks, started on first use (per process)."""
    pid = os.getpid()
    if _POOL.get("pid") != pid:  # a forked child does not inherit the parent's threads
        _POOL["pid"] = pid
        _POOL["pool"] = concurrent.futures.ThreadPoolExecutor(max_workers=_CELL_THREADS)
    return _POOL["pool"]


class _CellIndex:
    """Exact ``k``-nearest-vertex lookup for a fixed grid through a table of cells.

    A query ``x`` (either sign) falls on the face ``f`` of the hypercube of its largest
    ``|x_f|``; its other three coordinates divided by ``x_f`` lie in ``[-1, 1]^3``, cut
    into ``m^3`` cells. For every cell with centre ``c`` and angular radius ``rho`` (the
    largest quaternion arc ``arccos|<c, y>|`` to a point ``y`` of the cell, reached at a
    corner) the table lists, nearest to ``c`` first, every vertex ``v`` with
    ``arc(c, v) <= arc_k(c) + 2 rho``, ``arc_k(c)`` being the arc to the ``k``-th nearest
    vertex of ``c``. By the triangle inequality of the arc metric this holds the ``k``
    nearest vertices of every query in the cell; more precisely, a query at arc ``r`` from
    its centre needs only the prefix of the list with ``arc(c, v) <= arc_k(c) + 2 r``. The
    prefix length is tabulated per cell for ``_CELL_LEVELS`` steps of ``r`` up to ``rho``
    (:attr:`prefix`), at least ``k + 1`` long.

    A batch is answered in two passes. The first finds every query's cell and prefix
    length (from an upper bound on ``r``); the queries are then ordered by prefix length
    (a stable sort) and answered in blocks of that order, each block over the longest
    prefix it holds. A block takes ``|<x, v>|`` over its candidates (padded with a zero
    vertex), ranks them by one sort of int64 keys that pack each value with its position in
    the list (:func:`_pack`), keeps the ``k`` largest and returns their chord distances
    ``|x - s v|`` (``s`` the sign of the nearer copy) computed as the KD-tree computes them.
    The packing perturbs a value by less than 64 units in its last place; a query whose
    ``k + 1`` largest keys are not all well apart (a tie or a near tie) is ranked again by
    chord over its prefix, as the KD-tree ranks, so indices and distances agree with the
    KD-tree search except for exact ties. Vertices beyond a query's prefix are farther than its ``k``-th
    nearest by at least the margin of 1e-9 rad added to every bound, so they can neither
    enter the ``k`` nearest nor tie with the ``k``-th. Cells whose candidate list would be
    too long are answered by the KD-tree. The table holds int16 vertex indices (int32 for
    grids of 32,767 or more).
    """

    def __init__(self, vertices: np.ndarray, tree: cKDTree, k: int):
        n = vertices.shape[0]
        self.k = k
        m = int(np.clip(round(3.0 * n ** (1.0 / 3.0)), 4, round((_CELL_MAX_CELLS / 4) ** (1.0 / 3.0))))
        self.m = m
        centres, rho = self._cells(m)
        width = 4 * k + 16
        chord, near = tree.query(centres, k=min(width, 2 * n), workers=-1)
        arc = 2.0 * np.arcsin(np.minimum(chord / 2.0, 1.0))  # arc on S^3 to the nearer sign, ascending
        reach = arc[:, k - 1] + 2.0 * rho + 1e-9
        inside = arc <= reach[:, None]
        count = inside.sum(axis=1)
        slow = (count >= arc.shape[1]) | (reach >= np.pi / 2.0 - 1e-6)
        fast_counts = count[~slow]
        self.useful = fast_counts.size > 0 and float(np.mean(slow)) < 0.05
        # at least k + 1 columns, so that every row has a (k + 1)-th value to compare with
        w = max(int(fast_counts.max()) if fast_counts.size else k, k + 1)  # at most 4 k + 16 <= 2**_SLOT_BITS
        # signed candidates: row j < n is vertex j, row n + j its negative, row 2 n the padding
        table = np.where(inside[:, :w], near[:, :w], 2 * n)
        table[slow] = 2 * n
        self.table = table.astype(np.uint16 if 2 * n < np.iinfo(np.uint16).max else np.int32)
        self.prefix = self._prefix_lengths(arc[:, :w], rho, k, slow)
        self.slow = slow
        self.level_scale = _CELL_LEVELS / rho  # r * level_scale: the level of a distance r from the centre
        self.vertices = vertices
        # (4, 2 n + 1): the vertices, their negatives and the padding zero vertex, by coordinate
        self.signed = np.ascontiguousarray(np.concatenate([vertices, -vertices, np.zeros((1, 4))]).T)
        self.unsigned = np.concatenate([np.arange(n), np.arange(n), [0]])  # vertex of each signed row
        # cell number of face f: f m^3 + ijk @ weights[:, f] (exact in float64)
        weights = np.zeros((4, 4))
        for f in range(4):
            a, b, c = _OTHER_AXES[f]
            weights[a, f], weights[b, f], weights[c, f] = m * m, m, 1
        self.weights = weights

    @staticmethod
    def _prefix_lengths(arc: np.ndarray, rho: np.ndarray, k: int, slow: np.ndarray) -> np.ndarray:
        """Candidates each cell's queries need, per level of their distance from the centre.

        ``prefix[c, j]`` (uint8, shape (cells, ``_CELL_LEVELS``)) counts the listed vertices
        with ``arc(c, v) <= arc_k(c) + 2 r_j + 1e-9``, ``r_j = rho (j + 1) / _CELL_LEVELS``,
        raised to ``k + 1`` and at most the table width; the last level is the whole list.
        ``arc`` (cells, w) holds the ascending arcs from the centre to the listed vertices.
        Cells answered by the KD-tree get ``k + 1``.
        """
        levels = np.arange(1, _CELL_LEVELS + 1) / _CELL_LEVELS
        levels[-1] = 1.0
        prefix = np.empty((arc.shape[0], _CELL_LEVELS), dtype=np.uint8)
        for j, level in enumerate(levels):
            bound = arc[:, k - 1] + 2.0 * rho * level + 1e-9
            prefix[:, j] = np.count_nonzero(arc <= bound[:, None], axis=1)
        np.clip(prefix, k + 1, arc.shape[1], out=prefix)
        prefix[slow] = k + 1
        return prefix

    @staticmethod
    def _cells(m: int):
        """Unit centres (4 m^3, 4) of all cells and their angular radii (arc, radians)."""
        edge = np.arange(m + 1) * (2.0 / m) - 1.0
        mid = 0.5 * (edge[1:] + edge[:-1])
        ijk = np.indices((m, m, m)).reshape(3, -1).T
        m3 = m**3
        centres = np.zeros((4 * m3, 4))
        rho = np.zeros(4 * m3)
        for f in range(4):
            rows = slice(f * m3, (f + 1) * m3)
            c = np.zeros((m3, 4))
            c[:, f] = 1.0
            c[:, _OTHER_AXES[f]] = mid[ijk]
            c /= np.linalg.norm(c, axis=1, keepdims=True)
            centres[rows] = c
            for corner in itertools.product((0, 1), repeat=3):
                y = np.zeros((m3, 4))
                y[:, f] = 1.0
                y[:, _OTHER_AXES[f]] = edge[ijk + np.array(corner)]
                y /= np.linalg.norm(y, axis=1, keepdims=True)
                cos = np.minimum(np.abs(np.einsum("ij,ij->i", y, c)), 1.0)
                rho[rows] = np.maximum(rho[rows], np.arccos(cos))
        return centres, rho

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """Cell number of each query row (n, 4)."""
        return self._cell_of_rows(np.ascontiguousarray(x.T))[0]

    def _cell_of_rows(self, x: np.ndarray):
        """Cells of the query columns of ``x`` (4, n) and where the queries lie in them.

        Returns the cell numbers (the face of the first largest ``|x_f|``), that coordinate
        ``x_f`` (n,), whose sign turns ``x`` towards the cell centre, and ``|<x, c>|`` (n,)
        for the cell centres ``c``, computed from the cell coordinates (the centre of cell
        ``i`` along an axis is at ``(i + 1/2) 2/m - 1``) to within a few units in the last
        place.
        """
        m = self.m
        size = np.abs(x)
        face = np.zeros(x.shape[1], dtype=np.intp)
        top = size[0].copy()
        lead = x[0].copy()
        for j in (1, 2, 3):
            larger = size[j] > top
            face[larger] = j
            np.maximum(top, size[j], out=top)
            np.copyto(lead, x[j], where=larger)
        ratio = np.divide(x, lead, out=size)  # in [-1, 1] exactly: |x_j| <= |x_f|
        ratio += 1.0
        ratio *= 0.5 * m
        np.floor(ratio, out=ratio)
        np.minimum(ratio, m - 1.0, out=ratio)
        local = ratio[0] * np.take(self.weights[0], face, mode="clip")
        term = np.empty_like(local)
        for j in (1, 2, 3):
            np.take(self.weights[j], face, out=term, mode="clip")
            term *= ratio[j]
            local += term
        centre = np.multiply(ratio, 2.0 / m, out=ratio)  # the centre, unnormalised, (4, n)
        centre += 1.0 / m - 1.0
        np.put(centre.reshape(-1), face * x.shape[1] + np.arange(x.shape[1]), 1.0)
        dot = centre[0] * x[0]
        norm2 = centre[0] * centre[0]
        for j in (1, 2, 3):
            np.multiply(centre[j], x[j], out=term)
            dot += term
            np.multiply(centre[j], centre[j], out=term)
            norm2 += term
        np.abs(dot, out=dot)
        dot /= np.sqrt(norm2, out=norm2)
        return face * m**3 + local.astype(np.intp), lead, dot

    def _prefix_of_rows(self, cell: np.ndarray, cos: np.ndarray) -> np.ndarray:
        """Prefix length (uint8, (n,)) queries in cells ``cell`` at ``cos = |<x, c>|`` need.

        The level comes from an upper bound on the query's arc ``r`` to the centre:
        ``arccos`` of the computed cosine less 4e-15, more than its rounding error (``cos``
        is overwritten).
        """
        cos -= 4e-15
        np.minimum(cos, 1.0, out=cos)
        r = np.arccos(cos, out=cos)
        r *= np.take(self.level_scale, cell, mode="clip")
        level = np.minimum(r, _CELL_LEVELS - 1.0, out=r).astype(np.intp)  # truncation: floor of r >= 0
        level += cell * _CELL_LEVELS
        return np.take(self.prefix.reshape(-1), level, mode="clip")

    def query(self, x: np.ndarray):
        """Indices (n, k) and chords (n, k), nearest first, for query rows ``x`` (n, 4).

        Also returns the query numbers (int64, ascending) left to the KD-tree, whose rows
        hold no answer. See :meth:`_locate` and :meth:`_block`; each block writes its
        queries' rows of ``k`` values (one cache line each) into the results.
        """
        rows = np.ascontiguousarray(x.T)
        n, k = rows.shape[1], self.k
        size = _block_size(n)
        turned, cell, need, order = self._locate(rows)
        idx = np.empty((n, k), dtype=np.int64)
        chord = np.empty((n, k))

        def answer(s):
            block = order[s : s + size]
            near, dist, slow = self._block(turned, block, cell, need)
            idx[block] = near.T
            chord[block] = dist.T
            return slow

        return idx, chord, self._slow_rows(self._map(answer, _longest_first(n, size)))

    def query_rows(self, x: np.ndarray):
        """:meth:`query` for query columns ``x`` (4, n): indices and chords as rows (k, n)."""
        idx, chord, rest = self.query(x.T)
        return np.ascontiguousarray(idx.T), np.ascontiguousarray(chord.T), rest

    def query_reduce(self, x: np.ndarray, reduce):
        """``reduce(indices, angles)`` of every block of query columns ``x`` (4, n), in query order.

        ``reduce`` maps the ``k`` nearest vertex indices (int64) and their rotation angles
        ``4 arcsin(chord / 2)`` (radians, at most ``pi``), both (k, b) and nearest first, to
        one float64 per query (b,); it runs on the block threads. Returns the (n,) results,
        which are meaningless for the returned query numbers (int64, ascending) left to the
        KD-tree. The blocks' results are written in the order of prefix length and put back
        in query order once, which costs one scatter of ``n`` values instead of ``2 k n``.
        """
        n = x.shape[1]
        size = _block_size(n)
        turned, cell, need, order = self._locate(x)
        ranked = np.empty(n)

        def answer(s):
            rows = order[s : s + size]
            near, dist, slow = self._block(turned, rows, cell, need)
            ranked[s : s + rows.size] = reduce(near, _chord_angles(dist))
            return slow

        slow = self._slow_rows(self._map(answer, _longest_first(n, size)))
        out = np.empty(n)
        out[order] = ranked
        return out, slow

    def _locate(self, x: np.ndarray):
        """First pass over query columns ``x`` (4, n), in blocks on the threads.

        Returns the queries turned towards their cell centres (``x * sign(x_f)``, (4, n)),
        their cells (intp, (n,)), prefix lengths (uint8, (n,)) and the query numbers in
        ascending order of prefix length (a stable sort, so ascending within each length).
        """
        n = x.shape[1]
        size = _block_size(n)
        cell = np.empty(n, dtype=np.intp)
        need = np.empty(n, dtype=np.uint8)
        turned = np.empty((4, n))

        def locate(s):
            block = slice(s, s + size)
            c, lead, cos = self._cell_of_rows(x[:, block])
            cell[block] = c
            np.multiply(x[:, block], np.copysign(1.0, lead), out=turned[:, block])
            need[block] = self._prefix_of_rows(c, cos)

        self._map(locate, range(0, n, _block_size(n)))
        return turned, cell, need, np.argsort(need, kind="stable")

    @staticmethod
    def _slow_rows(parts) -> np.ndarray:
        return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)

    @staticmethod
    def _map(func, starts):
        """``[func(s) for s in starts]``, on the thread pool when there are several blocks."""
        starts = list(starts)
        if len(starts) > 1:
            return list(_pool().map(func, starts))
        return [func(s) for s in starts]

    def _block(self, x, rows, cell, need):
        """The ``k`` nearest vertices (int64) and chords, both (k, b), of the queries ``rows`` (b,).

        Also returns the queries of ``rows`` (int64) left to the KD-tree. ``x`` (4, n) holds
        the queries turned towards their cell centres (``x_f > 0``), so the listed copy of
        each of their ``k`` nearest vertices is the nearer one and has a positive
        ``<x, v>``. ``rows`` comes in ascending order of prefix length, so the last one needs
        the longest prefix ``p``; every query of the block ranks the first ``p`` candidates
        of its cell. The block works on rows (coordinate or candidate, query), so that every
        elementwise step runs over contiguous memory. Each candidate's ``max(<x, v>, 0)`` is
        packed with its position in the candidate list into one int64 (see :func:`_pack`)
        and a selection network picks the ``k + 1`` largest (:func:`_top_rows`). Where the ``k + 1`` largest packed values are pairwise at
        least ``_PACK_GAP`` apart their order is that of the exact values (the packing moves
        a value by less than half the gap); the other queries (near ties) are ranked by
        their chords over the whole prefix instead (:meth:`_exact_rows`).
        """
        k = self.k
        b = rows.size
        width = int(need[rows[-1]])
        xb = np.take(x, rows, axis=1)  # (4, b)
        cells = np.take(cell, rows)
        # (p, b): the prefix, then rows; intp, which np.take uses without converting
        cand = np.take(self.table, cells, axis=0)[:, :width].T.astype(np.intp, order="C")
        dot = self._dots(xb, cand)
        top = _top_rows(_pack(dot), k + 1)  # (k + 1, b): the k + 1 largest packed values, descending
        at = np.bitwise_and(top[:k], _SLOT_MASK)  # (k, b) positions in the candidate lists
        at *= b
        at += np.arange(b)
        near = np.take(cand.reshape(-1), at, mode="clip")  # signed vertex rows (k, b)
        dist = self._chords(xb, near)
        gap = np.subtract(top[0], top[1])
        for j in range(1, k):
            np.minimum(gap, top[j] - top[j + 1], out=gap)
        unclear = np.nonzero(gap < _PACK_GAP)[0]
        if unclear.size:
            near[:, unclear], dist[:, unclear] = self._exact_rows(xb[:, unclear], cand[:, unclear])
        return np.take(self.unsigned, near, mode="clip"), dist, rows[self.slow[cells]].astype(np.int64)

    def _dots(self, x: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """``<x, v>`` (r, b) for queries ``x`` (4, b) and signed vertex rows ``vertices`` (r, b).

        Coordinate by coordinate: one gather from a coordinate row of the signed vertices,
        then the products along the queries.
        """
        dot = np.take(self.signed[0], vertices, mode="clip")  # (mode "clip" or "wrap": no bounds pass)
        dot *= x[0]
        term = np.empty_like(dot)
        for j in (1, 2, 3):
            np.take(self.signed[j], vertices, out=term, mode="clip")
            term *= x[j]
            dot += term
        return dot

    def _chords(self, x: np.ndarray, near: np.ndarray) -> np.ndarray:
        """Chords ``|x - v|`` (k, b) to the signed vertex rows ``near`` (k, b).

        Summed over the coordinates in order, as the KD-tree does. The KD-tree's distance
        of the original query ``s x`` (``s = +-1``) to the copy ``s v`` is the same bit for
        bit: negation is exact, so each difference only changes sign.
        """
        sq = np.take(self.signed[0], near, mode="clip")
        np.subtract(x[0], sq, out=sq)
        sq *= sq
        d = np.empty(near.shape)
        for j in (1, 2, 3):
            np.take(self.signed[j], near, out=d, mode="clip")
            np.subtract(x[j], d, out=d)
            d *= d
            sq += d
        return np.sqrt(sq, out=sq)

    def _exact_rows(self, x, cand):
        """Signed vertex rows and chords (k, r) of the ``k`` nearest of queries ``x`` (4, r)
        among their candidates ``cand`` (p, r), ranked by chord as the KD-tree ranks them
        (exact chord ties by position in the list; the padding vertex never)."""
        chord = self._chords(x, cand)
        chord[cand == self.signed.shape[1] - 1] = np.inf
        order = np.argsort(chord, axis=0, kind="stable")[: self.k]
        return np.take_along_axis(cand, order, axis=0), np.take_along_axis(chord, order, axis=0)


#: Low bits of a packed ``|<x, v>|`` that hold the candidate's position in its list.
_SLOT_BITS = 6
_SLOT_MASK = (1 << _SLOT_BITS) - 1
#: Packed values at least this far apart (as int64) rank as the ``|<x, v>|`` they pack.
_PACK_GAP = 1 << (_SLOT_BITS + 1)


def _pack(dot: np.ndarray) -> np.ndarray:
    """``max(dot, 0)`` (w, b) viewed as int64 with its low ``_SLOT_BITS`` bits replaced by the row number.

    The int64 view of a non-negative float64 is increasing in its value, and the packed
    value lies within ``2**_SLOT_BITS`` of it; so two packed values ``_PACK_GAP`` or more
    apart compare as the values they came from (equal values pack in row order). Rows
    number at most ``2**_SLOT_BITS``.
    """
    packed = np.maximum(dot, 0.0).view(np.int64)
    packed &= ~_SLOT_MASK
    packed |= np.arange(dot.shape[0], dtype=np.int64)[:, None]
    return packed


def _top_rows(rows: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` largest values of each column of ``rows`` (p, b), descending, as (count, b).

    A comparator network (:func:`_selection_network`) of elementwise minima and maxima
    over whole rows: for the short columns here (p of 5 to 16) it is about twice as fast
    as sorting the transposed rows, and needs no transposes. ``rows`` is overwritten.
    """
    p = rows.shape[0]
    wires = list(rows)
    spare = np.empty_like(wires[0])
    for i, j in _selection_network(p, count):
        np.minimum(wires[i], wires[j], out=spare)
        np.maximum(wires[i], wires[j], out=wires[j])
        wires[i], spare = spare, wires[i]
    return np.stack(wires[: p - count - 1 : -1] if p > count else wires[::-1])


@functools.lru_cache(maxsize=None)
def _selection_network(p: int, count: int) -> tuple:
    """Comparators ``(i, j)``, ``i < j``, that leave the ``count`` largest of ``p`` wires sorted on
    the last ``count`` wires (ascending).

    Batcher's odd-even merge sort for the next power of two, without the comparators that
    touch a wire ``>= p`` (think of those wires as holding +inf: such comparators do
    nothing) and without those that cannot reach the last ``count`` wires.
    """
    size = 1
    while size < p:
        size *= 2
    network = []

    def merge(lo, hi, r):
        step = 2 * r
        if step < hi - lo:
            merge(lo, hi, step)
            merge(lo + r, hi, step)
            network.extend((i, i + r) for i in range(lo + r, hi - r, step))
        else:
            network.append((lo, lo + r))

    def sort(lo, hi):
        if hi > lo:
            mid = lo + (hi - lo) // 2
            sort(lo, mid)
            sort(mid + 1, hi)
            merge(lo, hi, 1)

    sort(0, size - 1)
    needed = set(range(max(p - count, 0), p))
    kept = []
    for i, j in reversed([c for c in network if c[1] < p]):
        if i in needed or j in needed:
            kept.append((i, j))
            needed.update((i, j))
    return tuple(reversed(kept))


# ------------------------------------------------------------- 600-cell construction


def _permutations(even: bool):
    """Even or odd permutations of (0, 1, 2, 3), in lexicographic order."""
    perms = []
    for p in itertools.permutations(range(4)):
        inversions = sum(1 for i in range(4) for j in range(i + 1, 4) if p[i] > p[j])
        if (inversions % 2 == 0) == even:
            perms.append(p)
    return perms


@functools.lru_cache(maxsize=None)
def _binary_icosahedral_full(even: bool = True) -> np.ndarray:
    """The 120 unit quaternions of a binary icosahedral group (both signs).

    The 8 of the form ``(+-1, 0, 0, 0)`` and permutations, the 16
    ``(+-1/2, +-1/2, +-1/2, +-1/2)``, and the 96 even (``even=True``) or odd
    permutations of ``(+-phi/2, +-1/2, +-1/(2 phi), 0)``, scalar-first, with ``phi``
    the golden ratio. The two choices are mirror images (both are 600-cells); negation
    maps each set onto itself bit for bit. Read-only (120, 4) array.
    """
    pts = []
    for i in range(4):
        for s in (1.0, -1.0):
            v = np.zeros(4)
            v[i] = s
            pts.append(v)
    for signs in itertools.product((0.5, -0.5), repeat=4):
        pts.append(np.array(signs))
    base = (_PHI / 2.0, 0.5, 1.0 / (2.0 * _PHI))
    for perm in _permutations(even):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            v = np.zeros(4)
            for pos, val, sgn in zip(perm, base, signs):
                v[pos] = val * sgn
            pts.append(v)
    out = np.array(pts)
    out.flags.writeable = False
    return out


def _adjacency(vertices: np.ndarray) -> np.ndarray:
    gram = vertices @ vertices.T
    # Neighbours on the 600-cell are 36 degrees apart on S^3: <p, q> = phi / 2.
    return np.abs(gram - _PHI / 2.0) < 1e-9


@functools.lru_cache(maxsize=None)
def _cells_600() -> np.ndarray:
    """The 600 tetrahedral cells of the 600-cell as (600, 4) vertex indices."""
    v = _binary_icosahedral_full()
    adj = _adjacency(v)
    n = v.shape[0]
    i, j = np.nonzero(np.triu(adj, 1))
    # Triangles i < j < k.
    k_ok = adj[i] & adj[j] & (np.arange(n)[None, :] > j[:, None])
    t, k = np.nonzero(k_ok)
    tri = np.stack([i[t], j[t], k], axis=1)
    l_ok = adj[tri[:, 0]] & adj[tri[:, 1]] & adj[tri[:, 2]] & (np.arange(n)[None, :] > tri[:, 2:3])
    t, l_ = np.nonzero(l_ok)
    cells = np.concatenate([tri[t], l_[:, None]], axis=1)
    if cells.shape[0] != 600:  # pragma: no cover - guards the construction itself
        raise RuntimeError(f"expected 600 cells of the 600-cell, found {cells.shape[0]}")
    return cells


def _antipode_index(vertices: np.ndarray) -> np.ndarray:
    """Index of the antipode of every vertex (the vertex set must be symmetric)."""
    tree = cKDTree(vertices)
    dist, idx = tree.query(-vertices, k=1)
    if np.max(dist) > 1e-8:  # pragma: no cover - guards the construction itself
        raise RuntimeError("vertex set is not symmetric under q -> -q")
    return idx.astype(np.int64)


# Corner tetrahedra and the three octahedron splittings, in terms of the tetrahedron's
# vertices 0..3 and the midpoints 4..9 of its edges (01, 02, 03, 12, 13, 23).
_EDGE_PAIRS = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])
_M01, _M02, _M03, _M12, _M13, _M23 = range(4, 10)
_CORNERS = np.array(
    [
        (0, _M01, _M02, _M03),
        (1, _M01, _M12, _M13),
        (2, _M02, _M12, _M23),
        (3, _M03, _M13, _M23),
    ]
)
# Each diagonal (p, p') with the 4-cycle of the remaining midpoints around it.
_DIAGONALS = np.array([(_M01, _M23), (_M02, _M13), (_M03, _M12)])
_CYCLES = np.array(
    [
        (_M02, _M12, _M13, _M03),
        (_M01, _M12, _M23, _M03),
        (_M01, _M13, _M23, _M02),
    ]
)
_OCTA_SPLITS = np.array(
    [
        [(d[0], d[1], c[i], c[(i + 1) % 4]) for i in range(4)]
        for d, c in zip(_DIAGONALS, _CYCLES)
    ]
)  # (3 diagonals, 4 tetrahedra, 4 local indices)


def _refine(vertices: np.ndarray, cells: np.ndarray, with_cells: bool):
    """One tetrahedral subdivision step on S^3.

    Returns the new vertex array (old vertices first, then the projected edge
    midpoints in edge order), the antipode index of the new vertices, and, if asked,
    the (8 T, 4) refined cells.
    """
    n_old = vertices.shape[0]
    ends = cells[:, _EDGE_PAIRS]  # (T, 6, 2)
    lo = np.minimum(ends[..., 0], ends[..., 1])
    hi = np.maximum(ends[..., 0], ends[..., 1])
    key = lo * n_old + hi
    edge_keys, edge_of = np.unique(key.ravel(), return_inverse=True)
    a, b = edge_keys // n_old, edge_keys % n_old
    mid = vertices[a] + vertices[b]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    new_vertices = np.concatenate([vertices, mid], axis=0)
    antipode = _antipode_index(new_vertices)
    if not with_cells:
        return new_vertices, antipode, None

    local = np.concatenate([cells, n_old + edge_of.reshape(-1, 6)], axis=1)  # (T, 10)
    corners = local[:, _CORNERS]  # (T, 4, 4)
    # Choose the octahedron diagonal: shortest chord, ties broken by the pair labels
    # (min index of each antipodal pair) of its endpoints. Both criteria are identical
    # for a cell and its antipodal copy, so the refinement commutes with q -> -q.
    diag = local[:, _DIAGONALS]  # (T, 3, 2)
    chord = np.linalg.norm(new_vertices[diag[..., 0]] - new_vertices[diag[..., 1]], axis=-1)
    shortest = chord.min(axis=1, keepdims=True)
    tied = chord <= shortest * (1.0 + 1e-9)
    label = np.minimum(np.arange(new_vertices.shape[0]), antipode)
    lab = label[diag]
    n_new = np.int64(new_vertices.shape[0])
    tie_key = np.minimum(lab[..., 0], lab[..., 1]) * n_new + np.maximum(lab[..., 0], lab[..., 1])
    tie_key = np.where(tied, tie_key, np.iinfo(np.int64).max)
    choice = np.argmin(tie_key, axis=1)  # (T,)
    split_local = _OCTA_SPLITS[choice]  # (T, 4, 4)
    octa = np.take_along_axis(local, split_local.reshape(-1, 16), axis=1).reshape(-1, 4, 4)
    new_cells = np.concatenate([corners, octa], axis=1).reshape(-1, 4)
    return new_vertices, antipode, new_cells


@functools.lru_cache(maxsize=None)
def _sphere_mesh(level: int):
    """Vertices on S^3 (both signs), antipode index and cells at ``level``."""
    if level == 0:
        v = np.array(_binary_icosahedral_full())
        return v, _antipode_index(v), _cells_600()
    v, _, cells = _sphere_mesh(level - 1)
    return _refine(v, cells, with_cells=True)


@functools.lru_cache(maxsize=None)
def _sphere_vertices(level: int):
    """Vertices on S^3 and antipode index at ``level``; finest level needs no cells."""
    if level == 0:
        v, antipode, _ = _sphere_mesh(0)
        return v, antipode
    v, _, cells = _sphere_mesh(level - 1)
    v, antipode, _ = _refine(v, cells, with_cells=False)
    return v, antipode


def _check_level(level, name: str, maximum: int) -> int:
    if isinstance(level, bool) or not isinstance(level, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be an integer, got {level!r}")
    if not 0 <= level <= maximum:
        raise ValueError(f"{name} must be between 0 and {maximum}, got {level}")
    return int(level)


@functools.lru_cache(maxsize=None)
def _so3_grid_cached(level: int) -> Grid:
    v, antipode = _sphere_vertices(level)
    keep = np.arange(v.shape[0]) < antipode
    return Grid(v[keep], name="so3", level=level)


def so3_grid(level: int) -> Grid:
    """The paper's 600-cell grid of rotations, refined ``level`` times.

    Construction (appendix "Orientation Gridding" of the paper, after Straub et al.):
    the 120 vertices of the 600-cell (the binary icosahedral group: ``(+-1, 0, 0, 0)``
    and permutations, ``(+-1/2, +-1/2, +-1/2, +-1/2)`` and the even permutations of
    ``(+-phi/2, +-1/2, +-1/(2 phi), 0)``, scalar-first) and its 600
    tetrahedral cells (the 4-cliques of the graph joining vertices 36 degrees apart on
    S^3) are refined ``level`` times. Each step splits every tetrahedron into 8: the 4
    corner tetrahedra at its vertices and the central octahedron of its 6 edge
    midpoints, cut into 4 along its shortest diagonal; new vertices are the edge
    midpoints projected radially onto S^3. The octahedron diagonal is chosen by a
    criterion that is invariant under ``q -> -q`` (shortest chord; exact ties, which
    occur at every regular octahedron, are broken by the labels of the antipodal pairs
    of its endpoints), so the refined vertex set stays antipodally symmetric. Finally
    each antipodal pair is merged into one rotation.

    Parameters
    ----------
    level : int
        Number of subdivisions, 0 to 5. Levels are built on first use and cached in
        memory; level 4 (204,960 rotations) takes about a second, level 5 (1,638,720)
        about ten seconds and 1.5 GB of memory.

    Returns
    -------
    Grid
        ``name="so3"``. Vertex counts are 60, 420, 3,240, 25,680, 204,960 and 1,638,720
        at levels 0 to 5. The vertices are canonical-sign unit quaternions ordered by
        construction: the grid at ``level`` is a prefix of the grid at ``level + 1``.

    Raises
    ------
    TypeError, ValueError
        If ``level`` is not an integer in range.

    Notes
    -----
    Measured covering radius (rotation angle from a uniformly random rotation to its
    nearest vertex, max / mean over 10^5 samples) is about 44 / 30, 26 / 15, 13 / 7.8,
    6.6 / 3.9 and 3.3 / 2.0 degrees at levels 0 to 4. The paper's coarse training grid
    ("about 26 degrees") is level 1. The paper reports "3885 unique vertices" and
    "about 10 degrees" after two subdivisions; this construction has 3,240 rotations at
    level 2 (6,480 points on S^3: the 120 vertices, 720 midpoints of the 600-cell's
    edges and 5,640 midpoints of the level-1 edges) with a 13 degree covering radius.
    Other ways of keeping "half" of the level-2 points on S^3 do not give 3885 either
    (w > 0: 3,039; w >= 0: 3,441; vertices of the cells whose centroid has w > 0:
    3,555), so the count is not forced here (see ``docs/grids.md``).
    """
    level = _check_level(level, "level", _MAX_SO3_LEVEL)
    return _so3_grid_cached(level)


# ----------------------------------------------------------------------------- HEALPix

_JRLL = np.array([2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4], dtype=np.int64)
_JPLL = np.array([1, 3, 5, 7, 0, 2, 4, 6, 1, 3, 5, 7], dtype=np.int64)


def _compact_bits(v: np.ndarray) -> np.ndarray:
    """Gather the even bits of ``v`` into a contiguous integer."""
    v = v & 0x5555555555555555
    v = (v | (v >> 1)) & 0x3333333333333333
    v = (v | (v >> 2)) & 0x0F0F0F0F0F0F0F0F
    v = (v | (v >> 4)) & 0x00FF00FF00FF00FF
    v = (v | (v >> 8)) & 0x0000FFFF0000FFFF
    v = (v | (v >> 16)) & 0x00000000FFFFFFFF
    return v


def healpix_pix2ang(nside: int, ipix, nest: bool = True):
    """Pixel centres of a HEALPix sphere tessellation (pure numpy, as ``healpy.pix2ang``).

    Parameters
    ----------
    nside : int
        Resolution parameter, a power of two ``>= 1``; there are ``12 nside**2`` pixels.
    ipix : array_like of int
        Pixel indices in ``[0, 12 nside**2)``, any shape.
    nest : bool
        Nested (``True``) or ring (``False``) pixel ordering.

    Returns
    -------
    theta, phi : numpy.ndarray of float64, shape of ``ipix``
        Colatitude in ``[0, pi]`` and longitude in ``[0, 2 pi)``, radians.

    Raises
    ------
    TypeError, ValueError
        If ``nside`` is not a positive power of two or a pixel index is out of range.
    """
    if isinstance(nside, bool) or not isinstance(nside, (numbers.Integral, np.integer)):
        raise TypeError(f"nside must be an integer, got {nside!r}")
    nside = int(nside)
    if nside < 1 or nside & (nside - 1):
        raise ValueError(f"nside must be a positive power of two, got {nside}")
    pix = np.asarray(ipix)
    if pix.dtype.kind not in "iu":
        raise TypeError(f"ipix must be an integer array, got dtype {pix.dtype}")
    pix = pix.astype(np.int64)
    npix = 12 * nside * nside
    if pix.size and (pix.min() < 0 or pix.max() >= npix):
        raise ValueError(f"ipix must lie in [0, {npix}) for nside={nside}")
    if nest:
        return _pix2ang_nest(nside, pix)
    return _pix2ang_ring(nside, pix)


def _pix2ang_nest(nside: int, pix: np.ndarray):
    npface = nside * nside
    face = pix // npface
    ipf = pix % npface
    ix = _compact_bits(ipf)
    iy = _compact_bits(ipf >> 1)
    jr = _JRLL[face] * nside - ix - iy - 1
    nr = np.where(jr < nside, jr, np.where(jr > 3 * nside, 4 * nside - jr, nside))
    z = np.where(
        jr < nside,
        1.0 - nr * nr / (3.0 * npface),
        np.where(jr > 3 * nside, nr * nr / (3.0 * npface) - 1.0, (2 * nside - jr) * 2.0 / (3.0 * nside)),
    )
    tmp = _JPLL[face] * nr + ix - iy
    tmp = np.where(tmp < 0, tmp + 8 * nr, tmp)
    phi = (np.pi / 4.0) * tmp / nr
    phi = np.mod(phi, 2.0 * np.pi)
    return np.arccos(np.clip(z, -1.0, 1.0)), phi


def _pix2ang_ring(nside: int, pix: np.ndarray):
    npix = 12 * nside * nside
    ncap = 2 * nside * (nside - 1)
    z = np.empty(pix.shape)
    phi = np.empty(pix.shape)
    north = pix < ncap
    south = pix >= npix - ncap
    equator = ~(north | south)
    # North polar cap.
    p = pix[north]
    iring = (1 + np.floor(np.sqrt(1 + 2 * p)).astype(np.int64)) >> 1
    iring = np.where(2 * iring * (iring - 1) > p, iring - 1, iring)
    iring = np.where(2 * (iring + 1) * iring <= p, iring + 1, iring)
    iphi = p + 1 - 2 * iring * (iring - 1)
    z[north] = 1.0 - iring * iring / (3.0 * nside * nside)
    phi[north] = (iphi - 0.5) * np.pi / (2.0 * iring)
    # Equatorial belt.
    p = pix[equator] - ncap
    iring = p // (4 * nside) + nside
    iphi = p % (4 * nside) + 1
    fodd = np.where((iring + nside) % 2 == 1, 1.0, 0.5)
    z[equator] = (2 * nside - iring) * 2.0 / (3.0 * nside)
    phi[equator] = (iphi - fodd) * np.pi / (2.0 * nside)
    # South polar cap.
    p = npix - pix[south]
    iring = (1 + np.floor(np.sqrt(2 * p - 1)).astype(np.int64)) >> 1
    iring = np.where(2 * iring * (iring - 1) >= p, iring - 1, iring)
    iring = np.where(2 * (iring + 1) * iring < p, iring + 1, iring)
    iphi = 4 * iring + 1 - (p - 2 * iring * (iring - 1))
    z[south] = iring * iring / (3.0 * nside * nside) - 1.0
    phi[south] = (iphi - 0.5) * np.pi / (2.0 * iring)
    return np.arccos(np.clip(z, -1.0, 1.0)), phi


def _axis_quaternion(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(np.shape(angle) + (4,))
    q[..., 0] = np.cos(angle / 2.0)
    q[..., 1 + axis] = np.sin(angle / 2.0)
    return q


@functools.lru_cache(maxsize=None)
def _healpix_grid_cached(level: int) -> Grid:
    nside = 2**level
    theta, phi = healpix_pix2ang(nside, np.arange(12 * nside * nside), nest=True)
    # Implicit-PDF takes azimuth = arctan2(y, x) of the pixel centre, in (-pi, pi].
    azimuth = np.where(phi > np.pi, phi - 2.0 * np.pi, phi)
    tilts = np.linspace(0.0, 2.0 * np.pi, 6 * 2**level, endpoint=False)
    first = quat.multiply(_axis_quaternion(0, azimuth), _axis_quaternion(2, theta))  # (P, 4)
    third = _axis_quaternion(0, tilts)  # (T, 4)
    q = quat.multiply(first[None, :, :], third[:, None, :]).reshape(-1, 4)
    return Grid(q, name="healpix", level=level)


def healpix_so3_grid(level: int) -> Grid:
    """The HEALPix-based SO(3) grid of Yershova et al., as built by Implicit-PDF.

    Construction, following Implicit-PDF's ``generate_healpix_grid``: take the
    ``12 * 4**level`` HEALPix pixel centres at ``nside = 2**level`` with colatitude
    ``theta`` and azimuth ``a`` (in ``(-pi, pi]``), and ``6 * 2**level`` equally spaced
    tilts ``t = 2 pi j / (6 * 2**level)``. Each pair gives the rotation matrix
    ``R = Rx(a) Rz(theta) Rx(t)`` (intrinsic X-Z-X Euler angles; Implicit-PDF composes
    ``from_euler`` factors of tensorflow-graphics, which are rotations about x, z and x).
    This equals the Yershova Z-Y-Z grid ``Rz(a) Ry(theta) Rz(t)`` conjugated by the
    cyclic axis permutation ``(x, y, z) -> (y, z, x)``, so the grid's quality is that
    of the Yershova grid.

    Parameters
    ----------
    level : int
        Recursion level, 0 to 6 (``72 * 8**level`` rotations: 72, 576, 4,608, 36,864,
        ...). Cached in memory after first use.

    Returns
    -------
    Grid
        ``name="healpix"``, canonical-sign quaternions ordered tilt-major, then by
        nested HEALPix pixel index. Implicit-PDF uses ring order from ``pix2vec``; the
        set of rotations is the same, only the order differs. No two points of this
        grid coincide as rotations (pixel centres never sit on the poles, where the
        Euler parameterisation degenerates), so nothing is merged.

    Raises
    ------
    TypeError, ValueError
        If ``level`` is not an integer in range.
    """
    level = _check_level(level, "level", _MAX_HEALPIX_LEVEL)
    return _healpix_grid_cached(level)


# ------------------------------------------------------------------ covering radius


def covering_radius(grid: Grid, n: int = 100_000, rng=0):
    """Estimate how far a random rotation can be from its nearest grid vertex.

    Parameters
    ----------
    grid : Grid
        The grid to measure.
    n : int
        Number of uniformly random rotations to test.
    rng : None, int or numpy.random.Generator
        Source of the random rotations (default seed 0, reproducible).

    Returns
    -------
    max_deg, mean_deg : float
        Maximum and mean, over the samples, of the rotation angle to the nearest vertex,
        in degrees. The maximum is a lower bound on the true covering radius that
        tightens as ``n`` grows.

    Raises
    ------
    TypeError, ValueError
        If ``grid`` is not a :class:`Grid` or ``n`` is not a positive integer.
    """
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a Grid, got {type(grid).__name__}")
    if isinstance(n, bool) or not isinstance(n, (numbers.Integral, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    samples = quat.random(int(n), rng=as_rng(rng))
    _, ang = grid.nearest(samples, k=1)
    deg = np.degrees(ang[:, 0])
    return float(deg.max()), float(deg.mean())
