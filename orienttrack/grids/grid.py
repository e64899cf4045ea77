"""The :class:`Grid` type: a fixed set of rotations, identified by its content, with a
K-nearest-vertex search.

Quaternions are scalar-first ``(w, x, y, z)`` unit quaternions; distances are rotation
angles ``2 arccos|<p, q>|`` in radians, in ``[0, pi]``, unless a function says otherwise
(:func:`covering_radius` reports degrees).
"""

from __future__ import annotations

import hashlib
import numbers
import threading

import numpy as np

from .. import quaternion as quat
from .._validation import as_rng
from .index import NearestIndex

__all__ = ["Grid", "covering_radius", "check_level"]

#: Neighbour counts for which a grid keeps an index at once (most recently used first).
_INDICES_KEPT = 4
#: Rows whose squared norm is this close to 1 are stored as given (not rescaled).
_UNIT_ROUNDING = 1e-15


def check_level(level, name: str, maximum: int) -> int:
    """``level`` as an int in ``[0, maximum]``; TypeError / ValueError naming ``name`` otherwise.

    Internal API shared by the grid families (:mod:`.construction`, :mod:`.healpix`).
    """
    if isinstance(level, bool) or not isinstance(level, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be an integer, got {level!r}")
    if not 0 <= level <= maximum:
        raise ValueError(f"{name} must be between 0 and {maximum}, got {level}")
    return int(level)


class Grid:
    """An immutable set of rotations with a nearest-vertex search.

    Parameters
    ----------
    vertices : array_like of shape (N, 4)
        Scalar-first unit quaternions (unit to within 1e-6). They are stored with
        canonical sign (:func:`orienttrack.quaternion.canonical`) in the order given, as a
        read-only array; rows whose squared norm is within 1e-15 of 1 are kept bit for
        bit, others are rescaled to unit norm. No two should represent the same rotation
        (not checked here).
    name : str
        Family name of the grid, e.g. ``"so3"`` or ``"healpix"`` (a label: not part of the
        grid's identity).
    level : int
        Refinement level within the family (a label, as ``name``).

    Notes
    -----
    **Identity is content.** :attr:`fingerprint` is a SHA-256 digest of the stored vertex
    bytes (shape included), computed once here; two grids compare and hash equal exactly
    when their vertices agree bit for bit, in the same order, whatever their names. Caches
    of anything computed over a grid's vertices key on the fingerprint, never on the grid
    object, so they neither confuse two grids nor keep one alive.

    **Array-like.** A grid is usable wherever an ``(N, 4)`` array of rotations is:
    ``np.asarray(grid)`` is :attr:`vertices` (read-only), ``len(grid)`` is ``N``,
    ``grid[i]`` indexes the vertices and iteration yields them, so
    ``dist.prob(so3_grid(3))`` works.

    **Search.** :meth:`nearest` walks per-cell candidate lists
    (:class:`~orienttrack.grids.index.NearestIndex`, built on first use per ``k`` and kept
    with the grid for the last few ``k``) with one compiled kernel. Ties between equidistant
    vertices go to the lowest index, so the answer depends on the query alone.
    """

    __slots__ = ("_vertices", "_name", "_level", "_fingerprint", "_indices", "_lock", "__weakref__")

    def __init__(self, vertices, name: str, level: int):
        if not isinstance(name, str) or not name:
            raise TypeError(f"name must be a non-empty string, got {name!r}")
        if isinstance(level, bool) or not isinstance(level, (numbers.Integral, np.integer)):
            raise TypeError(f"level must be an integer, got {level!r}")
        raw, norm2 = quat.checked_with_norm2(vertices, "vertices")
        if raw.ndim != 2 or raw.shape[0] == 0:
            raise ValueError(f"vertices must have shape (N, 4) with N >= 1, got shape {raw.shape}")
        # rows unit to rounding are kept bit for bit, so Grid(grid.vertices) == grid
        unit = np.abs(norm2 - 1.0) <= _UNIT_ROUNDING
        v = np.where(unit[:, None], raw, raw / np.sqrt(norm2)[:, None])
        lead = v[np.arange(v.shape[0]), np.argmax(v != 0.0, axis=1)]  # first non-zero: canonical sign
        v = np.ascontiguousarray(v * np.where(lead < 0.0, -1.0, 1.0)[:, None] + 0.0)  # no negative zeros
        v.flags.writeable = False
        digest = hashlib.sha256(np.asarray(v.shape, dtype=np.int64).tobytes() + v.tobytes()).hexdigest()
        object.__setattr__(self, "_vertices", v)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_level", int(level))
        object.__setattr__(self, "_fingerprint", digest)
        object.__setattr__(self, "_indices", {})
        object.__setattr__(self, "_lock", threading.Lock())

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

    @property
    def fingerprint(self) -> str:
        """str: hex SHA-256 of the vertex array (shape and bytes); the grid's identity."""
        return self._fingerprint

    def describe(self) -> str:
        """Short human-readable name: family, level, size and the start of the fingerprint."""
        return f"{self._name} level {self._level} ({len(self)} vertices, {self._fingerprint[:12]})"

    # ------------------------------------------------------------ array-like
    def __len__(self) -> int:
        return self._vertices.shape[0]

    def __array__(self, dtype=None, copy=None):
        if copy:
            return np.array(self._vertices, dtype=dtype)
        return self._vertices if dtype is None else self._vertices.astype(dtype, copy=False)

    def __getitem__(self, item):
        return self._vertices[item]

    def __iter__(self):
        return iter(self._vertices)

    @property
    def shape(self) -> tuple:
        """tuple: ``(N, 4)``, the shape of :attr:`vertices`."""
        return self._vertices.shape

    # --------------------------------------------------------------- identity
    def __eq__(self, other):
        if not isinstance(other, Grid):
            return NotImplemented
        return self._fingerprint == other._fingerprint

    def __hash__(self):
        return hash(("Grid", self._fingerprint))

    def __repr__(self):
        return f"Grid(name={self._name!r}, level={self._level}, n={len(self)}, fingerprint={self._fingerprint[:12]!r})"

    def __reduce__(self):
        return (Grid, (np.array(self._vertices), self._name, self._level))

    # ----------------------------------------------------------------- search
    def _index(self, k: int) -> NearestIndex:
        """The candidate lists for ``k`` neighbours (built once under the grid's lock)."""
        with self._lock:
            index = self._indices.pop(k, None)
            if index is None:
                index = NearestIndex(self._vertices, k)
            self._indices[k] = index  # most recently used last
            while len(self._indices) > _INDICES_KEPT:
                del self._indices[next(iter(self._indices))]
            return index

    def nearest(self, q, k: int = 1):
        """Find the ``k`` grid vertices nearest to each query rotation.

        Parameters
        ----------
        q : array_like of shape (..., 4), scipy.spatial.transform.Rotation or Grid
            Query rotations, scalar-first unit quaternions of either sign (``q`` and
            ``-q`` give identical answers). Inputs unit to within 1e-6 are rescaled to
            unit norm before the search.
        k : int
            Number of neighbours, ``1 <= k <= len(self)``.

        Returns
        -------
        indices : numpy.ndarray of int64, shape (..., k)
            Row indices into :attr:`vertices`, nearest first; exactly equidistant vertices
            in ascending index order.
        angles : numpy.ndarray of float64, shape (..., k)
            Rotation angles ``4 arcsin(c / 2)`` in radians, ``c = |q - s v|`` the chord
            to the nearer sign ``s`` of each vertex, ascending.

        Raises
        ------
        ValueError
            If ``q`` is not an array of unit quaternions or ``k`` is out of range.
        TypeError
            If ``k`` is not an integer.

        Notes
        -----
        The answer is a function of each query alone (not of the batch, earlier calls or
        the number of threads): the ``k`` smallest ``(chord, index)`` pairs over all
        vertices. The first call for a given ``k`` builds the candidate lists (about 0.5-0.8 s
        at level 2 and 1-2 s at level 3 of :func:`~orienttrack.grids.so3_grid`).
        """
        n = len(self)
        if isinstance(k, bool) or not isinstance(k, (numbers.Integral, np.integer)):
            raise TypeError(f"k must be an integer, got {k!r}")
        if not 1 <= k <= n:
            raise ValueError(f"k must be between 1 and the number of vertices ({n}), got {k}")
        q = quat.as_quaternion(q, "q")
        batch = q.shape[:-1]
        idx, angles = self.nearest_unit(np.ascontiguousarray(q.reshape(-1, 4)), int(k))
        return idx.reshape(batch + (k,)), angles.reshape(batch + (k,))

    def nearest_unit(self, flat: np.ndarray, k: int):
        """:meth:`nearest` of validated unit quaternions (internal API, no checks).

        ``flat`` is a C-contiguous float64 (n, 4) array; returns (n, k) indices and angles.
        """
        return self._index(k).query(flat)

    def interpolate_unit(self, flat: np.ndarray, k: int, values: np.ndarray, hit_tol: float,
                         log: bool = False) -> np.ndarray:
        """Inverse-distance interpolation of per-vertex ``values`` at validated unit quaternions
        (internal API, no checks; :meth:`NearestIndex.interpolate
        <orienttrack.grids.index.NearestIndex.interpolate>` over the same search as
        :meth:`nearest`).

        ``flat`` is a C-contiguous float64 (n, 4) array, ``values`` (N,) float64; returns (n,),
        the log of the interpolant when ``log``.
        """
        return self._index(k).interpolate(flat, values, hit_tol, log)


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
