"""Density values and highest-density thresholds to plot (:func:`evaluate`, :func:`hdr_threshold`)."""

from __future__ import annotations


import numpy as np

from .. import quaternion as Q
from ..distributions.base import Distribution
from ..grids import Grid, so3_grid
from ..hdr import check_levels, threshold_from_masses
from .common import DEFAULT_LEVEL


def evaluate(distribution=None, points=None, *, values=None, level: int = DEFAULT_LEVEL,
             n_samples: int = 2000, rng=None):
    """Rotations at which to draw a distribution, and its density there.

    Parameters
    ----------
    distribution : Distribution, optional
        Any orienttrack distribution; its ``prob`` gives the density. May be omitted
        when ``values`` are given.
    points : None, "grid", "samples", Grid or array_like of shape (n, 4)
        Where to evaluate:

        * ``None`` -- the distribution's own support points if it is gridded (it has a
          ``grid`` attribute holding a :class:`~orienttrack.grids.Grid`, as a grid
          histogram does; its ``vertices``, rotated with it, are used), else ``"grid"``;
        * ``"grid"`` -- the vertices of :func:`orienttrack.grids.so3_grid` at ``level``;
        * ``"samples"`` -- ``n_samples`` draws from ``distribution.sample``;
        * a :class:`~orienttrack.grids.Grid` -- its vertices;
        * an array -- these rotations (scalar-first unit quaternions, any batch shape,
          flattened).
    values : array_like of shape (n,), optional
        Densities at ``points`` (w.r.t. the volume-``pi**2`` measure), used instead of
        calling ``distribution.prob``; requires an array or Grid ``points``.
    level : int
        Grid level for ``points="grid"`` (default 3: 25,680 rotations, about 6.5 degrees
        apart at worst).
    n_samples : int
        Number of draws for ``points="samples"``.
    rng : None, int or numpy.random.Generator
        Randomness for ``points="samples"``.

    Returns
    -------
    q : numpy.ndarray of shape (n, 4)
        Rotations, scalar-first.
    density : numpy.ndarray of shape (n,)
        Density at ``q`` w.r.t. the volume-``pi**2`` rotation measure.
    source : str
        ``"grid"``, ``"samples"`` or ``"points"``: how ``q`` was obtained, which decides
        how :func:`hdr_threshold` weighs the points.

    Raises
    ------
    TypeError
        If ``distribution`` is not a Distribution, or neither it nor ``values`` is given.
    ValueError
        On malformed ``points`` or ``values``, or negative / non-finite densities.
    """
    if distribution is not None and not isinstance(distribution, Distribution):
        raise TypeError(
            f"distribution must be an orienttrack Distribution, got {type(distribution).__name__}"
        )
    if distribution is None and values is None:
        raise TypeError("give a distribution, or values together with points")
    own_grid = getattr(distribution, "grid", None)
    if points is None and values is None and isinstance(own_grid, Grid):
        # A gridded distribution is drawn at its own (possibly rotated) support points.
        support = np.asarray(getattr(distribution, "vertices", own_grid.vertices))
        q, source = Q.as_quaternion(support, "vertices").reshape(-1, 4), "grid"
    else:
        if points is None:
            points = "grid"
        if isinstance(points, str):
            if values is not None:
                raise ValueError(f"values need explicit points (an array or a Grid), not points={points!r}")
            if points == "grid":
                q, source = so3_grid(level).vertices, "grid"
            elif points == "samples":
                if distribution is None:
                    raise TypeError("points='samples' needs a distribution to sample from")
                if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
                    raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
                q, source = Q.as_quaternion(distribution.sample(int(n_samples), rng=rng), "samples"), "samples"
            else:
                raise ValueError(f"points must be None, 'grid', 'samples', a Grid or an array, got {points!r}")
        elif isinstance(points, Grid):
            q, source = points.vertices, "grid"
        else:
            q, source = Q.as_quaternion(points, "points").reshape(-1, 4), "points"
    if values is None:
        density = np.asarray(distribution.prob(q), dtype=np.float64).reshape(-1)
    else:
        density = np.asarray(values, dtype=np.float64).reshape(-1)
        if density.shape != (len(q),):
            raise ValueError(f"values must have shape ({len(q)},) to match points, got {np.shape(values)}")
    if not np.all(np.isfinite(density)) or np.any(density < 0):
        raise ValueError("densities must be finite and non-negative")
    return np.asarray(q), density, source


def hdr_threshold(density, mass: float = 0.9, *, source: str = "grid", weights=None) -> float:
    """Density level whose super-level set is the highest-density region of ``mass``.

    The HDR of mass ``alpha`` is ``{q : p(q) >= t}`` with the largest ``t`` such that the
    region holds probability at least ``alpha``. Delegates to
    :func:`orienttrack.hdr.threshold_from_masses`, the package's one HDR mechanism: each
    point carries a mass, and ``t`` is the density of the point at which the cumulative
    mass, largest densities first, reaches ``alpha``.

    Parameters
    ----------
    density : array_like of shape (n,)
        Densities at a set of rotations.
    mass : float
        Probability held by the region, in ``(0, 1]``.
    source : {"grid", "points", "samples"}
        How the rotations were obtained (see :func:`evaluate`). For ``"grid"`` and
        ``"points"`` each rotation stands for an equal volume (or ``weights``), so the
        mass of a point is ``density * weight``. For ``"samples"`` (draws from the
        distribution itself) each point carries mass ``1/n``, and ``t`` is the
        ``1 - alpha`` sample quantile of the densities (an order statistic; Hyndman 1996).
    weights : array_like of shape (n,), optional
        Volumes of the points for ``"grid"`` / ``"points"``; equal when omitted.

    Returns
    -------
    float
        The threshold ``t`` (a density w.r.t. the volume-``pi**2`` measure).

    Raises
    ------
    ValueError
        If ``mass`` is outside ``(0, 1]``, ``source`` is unknown, or the densities are
        empty, negative, non-finite or all zero.
    """
    p = np.asarray(density, dtype=np.float64).reshape(-1)
    level = check_levels(mass, "mass", allow_one=True)
    if p.size == 0 or not np.all(np.isfinite(p)) or np.any(p < 0) or not np.any(p > 0):
        raise ValueError("density must be a non-empty array of finite non-negative values, not all zero")
    if source == "samples":
        return float(threshold_from_masses(p, np.ones_like(p), level)[0])
    if source not in ("grid", "points"):
        raise ValueError(f"source must be 'grid', 'points' or 'samples', got {source!r}")
    w = np.ones_like(p) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != p.shape or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"weights must be {p.size} finite non-negative volumes")
    return float(threshold_from_masses(p, p * w, level)[0])
