"""The paper's grid: the 600-cell refined by tetrahedral subdivision (:func:`so3_grid`).

Construction after Straub et al., as in the paper's appendix "Orientation Gridding": the
120 vertices of the 600-cell and its 600 tetrahedral cells, each split into 8 per level
with the edge midpoints projected onto the 3-sphere, antipodal pairs merged at the end.
Quaternions are scalar-first ``(w, x, y, z)``. :func:`cells_600` and :func:`sphere_mesh`
expose the tetrahedral mesh behind the grid (internal API, for tests and benchmarks).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from scipy.spatial import cKDTree

from .grid import Grid, check_level

__all__ = ["so3_grid"]

_PHI = (1.0 + np.sqrt(5.0)) / 2.0
_MAX_SO3_LEVEL = 5


def _permutations(even: bool):
    """Even or odd permutations of (0, 1, 2, 3), in lexicographic order."""
    perms = []
    for p in itertools.permutations(range(4)):
        inversions = sum(1 for i in range(4) for j in range(i + 1, 4) if p[i] > p[j])
        if (inversions % 2 == 0) == even:
            perms.append(p)
    return perms


@functools.lru_cache(maxsize=None)
def binary_icosahedral(even: bool = True) -> np.ndarray:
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
def cells_600() -> np.ndarray:
    """The 600 tetrahedral cells of the 600-cell (internal API: the mesh behind :func:`so3_grid`).

    Returns
    -------
    numpy.ndarray of int64, shape (600, 4)
        Read-only. Each row holds the indices into :func:`binary_icosahedral` of four
        vertices pairwise 36 degrees apart on S^3 (``<p, q> = phi / 2``): the 4-cliques of
        the 600-cell's edge graph, each listed once with ascending indices.
    """
    v = binary_icosahedral()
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
    cells.flags.writeable = False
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
def sphere_mesh(level: int):
    """The tetrahedral mesh of S^3 behind :func:`so3_grid` at ``level`` (internal API).

    Parameters
    ----------
    level : int
        Number of subdivisions of the 600-cell, ``>= 0`` (memory grows by 8 per level;
        :func:`so3_grid` itself never builds the cells of its finest level).

    Returns
    -------
    vertices : numpy.ndarray of shape (V, 4)
        Unit quaternions of both signs: the 120 vertices of :func:`binary_icosahedral`, then
        each level's projected edge midpoints in edge order.
    antipode : numpy.ndarray of int64, shape (V,)
        ``vertices[antipode] == -vertices``.
    cells : numpy.ndarray of int64, shape (600 * 8**level, 4)
        Vertex indices of the tetrahedra; together they tile S^3.

    All three are read-only and cached per level.
    """
    if level == 0:
        v = np.array(binary_icosahedral())
        out = v, _antipode_index(v), cells_600()
    else:
        v, _, cells = sphere_mesh(level - 1)
        out = _refine(v, cells, with_cells=True)
    for a in out:
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=None)
def _sphere_vertices(level: int):
    """Vertices on S^3 and antipode index at ``level``; finest level needs no cells."""
    if level == 0:
        v, antipode, _ = sphere_mesh(0)
        return v, antipode
    v, _, cells = sphere_mesh(level - 1)
    v, antipode, _ = _refine(v, cells, with_cells=False)
    return v, antipode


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
    level = check_level(level, "level", _MAX_SO3_LEVEL)
    return _so3_grid_cached(level)

