"""Points uniform within the Voronoi cells of a grid's vertices (internal API).

:meth:`GridHistogram.sample <orienttrack.distributions.GridHistogram.sample>` chooses a cell
by its mass and draws a point uniform (Haar) in it with :func:`sample_in_cells`;
:meth:`GridHistogram.mode <orienttrack.distributions.GridHistogram.mode>` bounds its
off-grid refinement by :func:`cell_radius`. Scalar-first ``(w, x, y, z)`` Hamilton
quaternions; angles are rotation angles in radians.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._memo import BoundedCache
from ..grids import Grid, covering_radius

__all__ = ["cell_radius", "sample_in_cells"]

#: Safety factor on the estimated covering radius: the proposal ball around a vertex.
_RADIUS_FACTOR = 1.3
#: Proposals drawn per pending point in each round of :func:`sample_in_cells`.
_PROPOSALS = 4
#: Estimated covering radii by grid fingerprint (a few bytes each).
_RADII = BoundedCache(1 << 16)


def cell_radius(grid: Grid) -> float:
    """The grid's covering radius (radians), estimated from random rotations; cached by content.

    The largest angle from ``max(20 N, 50,000)`` (at most 300,000) seeded uniform rotations to
    their nearest vertex (:func:`orienttrack.grids.covering_radius`): a lower bound of the true
    covering radius, within a few percent of it for the library grids.
    """

    def build():
        n = int(min(max(20 * len(grid), 50_000), 300_000))
        max_deg, _ = covering_radius(grid, n=n, rng=12345)
        return math.radians(max_deg)

    return _RADII.get_or_build(grid.fingerprint, build)


def _ball_proposals(centres: np.ndarray, radius: float, gen: np.random.Generator):
    """Points uniform (Haar) in the ball of rotation angle ``radius`` around each centre.

    Rejection from the uniform 3-ball in exponential coordinates: the Haar density there is
    proportional to ``2 (1 - cos t) / t**2 <= 1`` with ``t = |v|``. Returns the proposals
    ``(m, 4)`` and a boolean acceptance mask ``(m,)``.
    """
    m = centres.shape[0]
    direction = gen.standard_normal((m, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    t = radius * np.cbrt(gen.random(m))
    ratio = np.where(t > 1e-8, 2.0 * (1.0 - np.cos(t)) / np.maximum(t, 1e-300) ** 2, 1.0)
    accept = gen.random(m) < ratio
    delta = Q.from_rotvec(direction * t[:, None])
    return Q.hamilton_product(centres, delta), accept


def sample_in_cells(grid: Grid, cells: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    """One point uniform (Haar) in the Voronoi cell of each vertex ``cells[i]`` of ``grid``.

    Rejection from the ball of radius 1.3 :func:`cell_radius` around the vertex, accepting a
    Haar-uniform proposal when that vertex is its nearest (ties to the lowest index, as
    :meth:`Grid.nearest <orienttrack.grids.Grid.nearest>`).

    Parameters
    ----------
    grid : Grid
    cells : numpy.ndarray of int, shape (n,)
        Vertex indices.
    gen : numpy.random.Generator

    Returns
    -------
    numpy.ndarray of shape (n, 4)
        Unit quaternions (sign not canonicalised).
    """
    radius = _RADIUS_FACTOR * cell_radius(grid)
    V = grid.vertices
    n = cells.shape[0]
    out = np.empty((n, 4))
    pending = np.arange(n)
    while pending.size:
        target = np.repeat(cells[pending], _PROPOSALS)
        prop, ok = _ball_proposals(V[target], radius, gen)
        near, _ = grid.nearest(prop, k=1)
        ok &= near[:, 0] == target
        ok = ok.reshape(-1, _PROPOSALS)
        got = ok.any(axis=1)
        first = np.argmax(ok, axis=1)
        chosen = prop.reshape(-1, _PROPOSALS, 4)[np.arange(pending.size), first]
        out[pending[got]] = chosen[got]
        pending = pending[~got]
    return out
