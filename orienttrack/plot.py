"""Plots of orientation distributions and of tracking runs (matplotlib).

Every plotting function works on any :class:`~orienttrack.distributions.base.Distribution`:
the density is evaluated with ``distribution.prob`` at a set of rotations (the vertices
of a grid from :mod:`orienttrack.grids`, samples drawn from the distribution, or rotations
you pass), and the function returns a :class:`matplotlib.figure.Figure`.

Figures are built with :class:`matplotlib.figure.Figure` directly, never through
``pyplot``: nothing here selects a backend, opens a window or calls ``plt.show``, so the
functions are safe in scripts, tests and headless servers (``fig.savefig(path)`` renders
with Agg) and display inline in notebooks. matplotlib is imported when a plot is first
drawn, not by ``import orienttrack`` nor by ``import orienttrack.plot``.

Views
-----
* :func:`axis_angle_heatmap` -- the paper's view: each rotation is drawn at its rotation
  vector (its rotation axis scaled by its rotation angle, a point of the ball of radius
  ``pi``), coloured by density; a 3-D scatter or three 2-D projections.
* :func:`mollweide` -- the Implicit-PDF view: the direction of the rotated body axis on a
  Mollweide map of the sphere, the rotation about that axis (the tilt, see
  :func:`swing_twist`) as colour, the density as marker size, ground truth as a ring.
* :func:`tracking` -- rotation error and log-likelihood of the truth over time, one line
  per filter.

Conventions
-----------
Quaternions are scalar-first ``(w, x, y, z)``, Hamilton product, active rotations;
densities are w.r.t. the rotation measure of total volume ``pi**2`` (uniform
``1/pi**2``); angles are in radians unless an axis label says degrees.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from . import quaternion as Q

__all__ = [
    "axis_angle_coordinates",
    "swing_twist",
    "mollweide_coordinates",
    "evaluate",
    "hdr_threshold",
    "axis_angle_heatmap",
    "mollweide",
    "tracking_errors",
    "tracking",
]

#: Log density of the uniform distribution w.r.t. the volume-pi^2 measure.
_LOG_UNIFORM = -math.log(math.pi**2)
_DEFAULT_LEVEL = 3


# ----------------------------------------------------------------- coordinates


def axis_angle_coordinates(q) -> np.ndarray:
    """Rotation vectors at which :func:`axis_angle_heatmap` draws rotations.

    Parameters
    ----------
    q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions, either sign.

    Returns
    -------
    numpy.ndarray of shape (..., 3)
        ``axis * angle``: the unit rotation axis scaled by the rotation angle in
        ``[0, pi]`` radians (:func:`orienttrack.quaternion.to_rotvec`). Sign-invariant.
    """
    return Q.to_rotvec(Q.as_quaternion(q, "q"))


def _unit_axis(axis, name: str = "axis") -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {axis!r}")
    n = np.linalg.norm(a)
    if n < 1e-12:
        raise ValueError(f"{name} must be non-zero")
    return a / n


def swing_twist(q, axis=(0.0, 0.0, 1.0)):
    """Split rotations into a swing of the body ``axis`` and a twist about it.

    Every rotation factors as ``q = swing ⊗ twist`` where ``twist`` is a rotation by the
    angle ``tilt`` about the body-frame ``axis`` (applied first) and ``swing`` is the
    smallest rotation taking ``axis`` to ``direction = R(q) axis`` (its rotation axis is
    perpendicular to ``axis``). This is the decomposition :func:`mollweide` plots.

    Parameters
    ----------
    q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions, either sign.
    axis : array_like of shape (3,)
        Body-frame reference axis (normalised here); default the body z-axis.

    Returns
    -------
    direction : numpy.ndarray of shape (..., 3)
        Unit vectors ``R(q) axis``: where the body axis points in the world frame.
    tilt : numpy.ndarray of shape (...)
        Twist angle about the body axis in radians, in ``(-pi, pi]``:
        ``2 atan2(<v, axis>, w)`` wrapped, with ``(w, v)`` the quaternion. Sign-invariant.

    Notes
    -----
    With ``axis = z`` and ZYZ Euler angles ``R = Rz(alpha) Ry(beta) Rz(gamma)``, the
    direction is ``(cos alpha sin beta, sin alpha sin beta, cos beta)`` and the tilt is
    ``alpha + gamma`` (wrapped): unlike ``gamma`` alone it is continuous at the north
    pole ``beta = 0``, where it is the whole rotation angle about z. It is undefined
    only at the south pole (``direction = -axis``, ``w = <v, axis> = 0``), where
    ``tilt = 0`` is returned.
    """
    q = Q.as_quaternion(q, "q")
    a = _unit_axis(axis)
    direction = Q.rotate_vectors(q, np.broadcast_to(a, q.shape[:-1] + (3,)))
    along = q[..., 1:] @ a
    tilt = 2.0 * np.arctan2(along, q[..., 0])
    tilt = np.where(tilt > np.pi, tilt - 2.0 * np.pi, tilt)
    tilt = np.where(tilt <= -np.pi, tilt + 2.0 * np.pi, tilt)
    return direction, tilt


def mollweide_coordinates(q, axis=(0.0, 0.0, 1.0)):
    """Map coordinates of rotations in the :func:`mollweide` view.

    Parameters
    ----------
    q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions, either sign.
    axis : array_like of shape (3,)
        Body-frame reference axis (see :func:`swing_twist`).

    Returns
    -------
    longitude : numpy.ndarray of shape (...)
        ``atan2(d_y, d_x)`` of the direction ``d = R(q) axis``, radians in ``[-pi, pi]``.
    latitude : numpy.ndarray of shape (...)
        ``arcsin(d_z)``, radians in ``[-pi/2, pi/2]``.
    tilt : numpy.ndarray of shape (...)
        Twist about the body axis, radians in ``(-pi, pi]`` (:func:`swing_twist`).
    """
    d, tilt = swing_twist(q, axis)
    lon = np.arctan2(d[..., 1], d[..., 0])
    lat = np.arcsin(np.clip(d[..., 2], -1.0, 1.0))
    return lon, lat, tilt


# ------------------------------------------------------------------ evaluation


def evaluate(distribution=None, points=None, *, values=None, level: int = _DEFAULT_LEVEL,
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
    from .distributions.base import Distribution
    from .grids import Grid, so3_grid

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
    from .hdr import check_levels, threshold_from_masses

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


def _check_mass(hdr):
    if hdr is not None and not 0.0 < float(hdr) <= 1.0:
        raise ValueError(f"hdr must be None or a probability mass in (0, 1], got {hdr!r}")


def _marked_rotations(value, name: str) -> np.ndarray | None:
    if value is None:
        return None
    return Q.as_quaternion(value, name).reshape(-1, 4)


def _mode_of(distribution, mode) -> np.ndarray | None:
    if mode is None or mode is False:
        return None
    if mode is True:
        if distribution is None:
            return None
        return Q.as_quaternion(distribution.mode(), "mode").reshape(-1, 4)
    return _marked_rotations(mode, "mode")


# ----------------------------------------------------------- axis-angle heat map


_PROJECTIONS_2D = ((0, 1), (0, 2), (1, 2))
_AXIS_NAMES = ("x", "y", "z")


def axis_angle_heatmap(distribution=None, points=None, *, values=None, level: int = _DEFAULT_LEVEL,
                       n_samples: int = 2000, rng=None, projection: str = "3d", log: bool = False,
                       truth=None, mode=True, hdr: float | None = None, hide_below: float | None = None,
                       cmap: str = "viridis", point_size: float | None = None, ax=None, title: str | None = None,
                       figsize=None):
    """The paper's axis-angle heat map of a distribution over rotations.

    Each rotation is drawn at its rotation vector -- along its rotation axis at a radius
    equal to its rotation angle (radians, inside the ball of radius ``pi``) -- and
    coloured by the density there. Points are drawn in order of increasing density so
    that the densest lie on top.

    Parameters
    ----------
    distribution : Distribution, optional
        Any orienttrack distribution (omit it only when ``values`` are given).
    points, values, level, n_samples, rng
        Where the density is evaluated; see :func:`evaluate`. By default the
        distribution's own grid or the level-3 600-cell grid (25,680 rotations).
    projection : {"3d", "2d"}
        A 3-D scatter in the ball, or three 2-D projections onto the xy, xz and yz
        planes of rotation-vector space.
    log : bool
        Colour by log density instead of density.
    truth : array_like of shape (4,) or (k, 4), optional
        Rotations marked with a red ring (e.g. the ground truth).
    mode : bool or array_like of shape (4,) or (k, 4)
        ``True`` marks ``distribution.mode()`` with a black star; an array marks those
        rotations; ``False`` marks nothing.
    hdr : float, optional
        Highest-density-region overlay: the rotations in the HDR of this mass (see
        :func:`hdr_threshold`) are coloured, the others drawn faint grey.
    hide_below : float, optional
        Leave out points whose density is below this fraction of the largest density.
    cmap : str
        Colormap name.
    point_size : float, optional
        Marker area in points^2; by default ``3000 / n`` for ``n`` coloured points, clipped
        to ``[6, 60]`` (small markers for a fine grid, large ones for a few HDR points).
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D, optional
        Draw into this 3-D axes (``projection="3d"`` only) instead of a new figure.
    title : str, optional
        Figure title.
    figsize : tuple of float, optional
        Size of a new figure in inches.

    Returns
    -------
    matplotlib.figure.Figure
        The figure. Its scatter collections carry gids: ``"density"`` (the coloured
        points; ``get_array()`` holds the plotted densities or log densities),
        ``"outside_hdr"``, ``"mode"`` and ``"truth"``.

    Raises
    ------
    ValueError
        For an unknown ``projection``, a bad ``hdr`` or ``hide_below``, or ``ax`` with
        ``projection="2d"``; see also :func:`evaluate`.
    """
    if projection not in ("3d", "2d"):
        raise ValueError(f"projection must be '3d' or '2d', got {projection!r}")
    _check_mass(hdr)
    if hide_below is not None and not 0.0 <= float(hide_below) < 1.0:
        raise ValueError(f"hide_below must be a fraction in [0, 1), got {hide_below!r}")
    if ax is not None and projection != "3d":
        raise ValueError("ax can only be given with projection='3d'")
    q, density, source = evaluate(distribution, points, values=values, level=level,
                                  n_samples=n_samples, rng=rng)
    keep = np.ones(len(q), dtype=bool)
    if hide_below:
        keep &= density >= float(hide_below) * density.max()
    inside = np.ones(len(q), dtype=bool)
    threshold = None
    if hdr is not None:
        threshold = hdr_threshold(density, hdr, source=source)
        inside = density >= threshold
    coords = axis_angle_coordinates(q)
    with np.errstate(divide="ignore"):
        shown = np.log(density) if log else density
    order = np.argsort(density, kind="stable")
    coloured = order[(keep & inside)[order]]
    faint = order[(keep & ~inside)[order]]
    mode_q = _mode_of(distribution, mode)
    truth_q = _marked_rotations(truth, "truth")
    label = ("log density" if log else "density") + " (volume-$\\pi^2$ measure)"
    finite = shown[np.isfinite(shown)]
    # densities are coloured from 0, log densities over their finite range
    vmin = (float(finite.min()) if finite.size else None) if log else 0.0
    vmax = float(finite.max()) if finite.size else None
    if vmax is not None and vmin is not None and vmax <= vmin:
        vmax = vmin + 1.0

    if point_size is None:
        point_size = float(np.clip(3000.0 / max(coloured.size, 1), 6.0, 60.0))
    fig, axes = _heatmap_axes(projection, ax, figsize)
    for axis, dims in zip(axes, _PROJECTIONS_2D if projection == "2d" else [(0, 1, 2)]):
        def xyz(idx, dims=dims):
            return [coords[idx, d] for d in dims]

        if faint.size:
            axis.scatter(*xyz(faint), s=point_size * 0.5, c="0.8", alpha=0.15, linewidths=0,
                         gid="outside_hdr")
        extra = {} if len(dims) == 2 else {"depthshade": False}  # true colours at any depth
        sc = axis.scatter(*xyz(coloured), c=shown[coloured], cmap=cmap, vmin=vmin, vmax=vmax,
                          s=point_size, linewidths=0, gid="density", **extra)
        if mode_q is not None:
            m = axis_angle_coordinates(mode_q)
            axis.scatter(*[m[:, d] for d in dims], marker="*", s=160, c="k", edgecolors="w",
                         linewidths=0.8, gid="mode", label="mode")
        if truth_q is not None:
            t = axis_angle_coordinates(truth_q)
            axis.scatter(*[t[:, d] for d in dims], marker="o", s=220, facecolors="none",
                         edgecolors="tab:red", linewidths=2.0, gid="truth", label="truth")
        _ball_outline(axis, dims)
    cbar = fig.colorbar(sc, ax=list(axes), shrink=0.7, label=label)
    cbar.formatter.set_useOffset(False)
    heading = title
    if heading is None and hdr is not None:
        heading = f"{100 * float(hdr):g}% highest-density region (density >= {threshold:.3g})"
    if heading:
        fig.suptitle(heading)
    if (mode_q is not None or truth_q is not None) and ax is None:
        axes[0].legend(loc="upper left", fontsize="small")
    return fig


def _new_figure(figsize, layout=None):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout=layout)


def _heatmap_axes(projection: str, ax, figsize):
    if projection == "3d":
        import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3-D projection)

        if ax is not None:
            if getattr(ax, "name", None) != "3d":
                raise ValueError("ax must be a 3-D axes (projection='3d')")
            return ax.figure, [ax]
        fig = _new_figure(figsize or (6.4, 5.6))
        axis = fig.add_subplot(projection="3d")
        axis.set_box_aspect((1, 1, 1))
        axis.computed_zorder = False  # draw in call order: overlays stay on top
        for setter, name in zip((axis.set_xlabel, axis.set_ylabel, axis.set_zlabel), _AXIS_NAMES):
            setter(f"angle · axis$_{name}$ (rad)")
        return fig, [axis]
    fig = _new_figure(figsize or (13.0, 4.4), layout="constrained")
    axes = fig.subplots(1, 3)
    for axis, (i, j) in zip(axes, _PROJECTIONS_2D):
        axis.set_aspect("equal")
        axis.set_xlabel(f"angle · axis$_{_AXIS_NAMES[i]}$ (rad)")
        axis.set_ylabel(f"angle · axis$_{_AXIS_NAMES[j]}$ (rad)")
    return fig, list(axes)


def _ball_outline(axis, dims) -> None:
    t = np.linspace(0.0, 2.0 * np.pi, 181)
    c, s = np.pi * np.cos(t), np.pi * np.sin(t)
    lim = (-1.05 * np.pi, 1.05 * np.pi)
    if len(dims) == 2:
        axis.plot(c, s, color="0.6", lw=0.8, gid="ball")
        axis.set_xlim(lim)
        axis.set_ylim(lim)
        return
    z = np.zeros_like(t)
    for x, y, w in ((c, s, z), (c, z, s), (z, c, s)):
        axis.plot(x, y, w, color="0.6", lw=0.6, gid="ball")
    axis.set_xlim(lim)
    axis.set_ylim(lim)
    axis.set_zlim(lim)


# ------------------------------------------------------------------- Mollweide


def mollweide(distribution=None, points=None, *, values=None, level: int = _DEFAULT_LEVEL,
              n_samples: int = 2000, rng=None, axis=(0.0, 0.0, 1.0), truth=None, mode=True,
              hdr: float | None = None, hide_below: float = 1e-3, max_size: float = 400.0,
              cmap: str = "hsv", ax=None, title: str | None = None, figsize=None):
    """The Implicit-PDF-style Mollweide view of a distribution over rotations.

    Each rotation is split as ``swing ⊗ twist`` about the body ``axis``
    (:func:`swing_twist`): the marker sits at the direction ``R(q) axis`` on a Mollweide
    map of the sphere (longitude ``atan2(d_y, d_x)``, latitude ``arcsin d_z``), its colour
    is the tilt (the rotation about the body axis, cyclic colormap over ``(-pi, pi]``),
    and its area is proportional to the density. Ground-truth rotations are drawn as rings
    in the colour of their tilt.

    Parameters
    ----------
    distribution : Distribution, optional
        Any orienttrack distribution (omit it only when ``values`` are given).
    points, values, level, n_samples, rng
        Where the density is evaluated; see :func:`evaluate`.
    axis : array_like of shape (3,)
        Body-frame reference axis; default the body z-axis.
    truth : array_like of shape (4,) or (k, 4), optional
        Rotations drawn as rings (black outline, tilt colour inside).
    mode : bool or array_like of shape (4,) or (k, 4)
        ``True`` marks ``distribution.mode()`` with a black cross; an array marks those
        rotations; ``False`` marks nothing.
    hdr : float, optional
        Highest-density-region overlay: rotations outside the HDR of this mass are drawn
        as small grey dots instead of coloured markers.
    hide_below : float
        Leave out rotations whose density is below this fraction of the largest density
        (default ``1e-3``; ``0`` keeps every point).
    max_size : float
        Marker area, points^2, of the densest rotation: ``size = max_size * p / max(p)``.
    cmap : str
        Cyclic colormap for the tilt.
    ax : matplotlib.axes.Axes, optional
        A Mollweide axes (``projection="mollweide"``) to draw into.
    title : str, optional
        Axes title.
    figsize : tuple of float, optional
        Size of a new figure in inches.

    Returns
    -------
    matplotlib.figure.Figure
        Scatter collections carry gids ``"density"`` (offsets: longitude, latitude in
        radians; ``get_array()``: tilt; ``get_sizes()``: areas), ``"outside_hdr"``,
        ``"mode"``, ``"truth"``.

    Raises
    ------
    ValueError
        For a bad ``hdr``, ``hide_below``, ``max_size`` or ``axis``, or ``ax`` that is not
        a Mollweide axes; see also :func:`evaluate`.
    """
    _check_mass(hdr)
    if not 0.0 <= float(hide_below) < 1.0:
        raise ValueError(f"hide_below must be a fraction in [0, 1), got {hide_below!r}")
    if not float(max_size) > 0:
        raise ValueError(f"max_size must be positive, got {max_size!r}")
    a = _unit_axis(axis)
    q, density, source = evaluate(distribution, points, values=values, level=level,
                                  n_samples=n_samples, rng=rng)
    keep = density >= float(hide_below) * density.max()
    inside = np.ones(len(q), dtype=bool)
    if hdr is not None:
        inside = density >= hdr_threshold(density, hdr, source=source)
    lon, lat, tilt = mollweide_coordinates(q, a)
    sizes = float(max_size) * density / density.max()
    order = np.argsort(-density, kind="stable")  # big markers first, small ones on top
    coloured = order[(keep & inside)[order]]
    faint = order[(keep & ~inside)[order]]
    from matplotlib.colors import Normalize

    norm = Normalize(-np.pi, np.pi)
    if ax is None:
        fig = _new_figure(figsize or (9.0, 5.4))
        ax = fig.add_subplot(projection="mollweide")
    elif getattr(ax, "name", None) != "mollweide":
        raise ValueError("ax must be a Mollweide axes (projection='mollweide')")
    fig = ax.figure
    if faint.size:
        ax.scatter(lon[faint], lat[faint], s=2.0, c="0.6", alpha=0.4, linewidths=0, gid="outside_hdr")
    sc = ax.scatter(lon[coloured], lat[coloured], s=sizes[coloured], c=tilt[coloured], cmap=cmap,
                    norm=norm, linewidths=0, alpha=0.8, gid="density")
    mode_q = _mode_of(distribution, mode)
    if mode_q is not None:
        mlon, mlat, _ = mollweide_coordinates(mode_q, a)
        ax.scatter(mlon, mlat, marker="x", s=90, c="k", linewidths=2.0, gid="mode", label="mode")
    truth_q = _marked_rotations(truth, "truth")
    if truth_q is not None:
        tlon, tlat, ttilt = mollweide_coordinates(truth_q, a)
        ax.scatter(tlon, tlat, s=max_size * 0.9, facecolors="none", edgecolors="k",
                   linewidths=4.0, gid="truth_outline")
        ax.scatter(tlon, tlat, s=max_size * 0.9, facecolors="none", edgecolors=sc.cmap(norm(ttilt)),
                   linewidths=2.0, gid="truth", label="truth")
    ax.grid(True, alpha=0.4)
    ax.set_xticklabels([])
    ax.tick_params(axis="y", labelsize="small")
    fig.colorbar(sc, ax=ax, orientation="horizontal", fraction=0.05, pad=0.06,
                 label="tilt about the body axis (rad)", ticks=[-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi])
    if title:
        ax.set_title(title)
    if mode_q is not None or truth_q is not None:
        ax.legend(loc="lower right", fontsize="small", markerscale=0.5)
    return fig


# -------------------------------------------------------------------- tracking


def _as_series(values, name: str, length: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D series of shape (T,), got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name} has {arr.shape[0]} frames, expected {length}")
    return arr


def _as_mapping(value, name: str) -> Mapping:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping from filter name to a per-frame series, "
                        f"got {type(value).__name__}")
    return value


def tracking_errors(estimates, truth, symmetry=None) -> np.ndarray:
    """Per-frame rotation error of an estimated trajectory.

    Parameters
    ----------
    estimates : array_like of shape (T, 4)
        Estimated rotations, scalar-first, either sign.
    truth : array_like of shape (T, 4)
        True rotations.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        Object symmetry; errors are then to the nearest symmetric equivalent
        (:func:`orienttrack.symmetry.symmetric_angle`).

    Returns
    -------
    numpy.ndarray of shape (T,)
        Rotation angles in radians, in ``[0, pi]``.
    """
    e = Q.as_quaternion(estimates, "estimates")
    t = Q.as_quaternion(truth, "truth")
    if e.shape != t.shape or e.ndim != 2:
        raise ValueError(f"estimates and truth must both have shape (T, 4), got {e.shape} and {t.shape}")
    if symmetry is None:
        return Q.angle(e, t)
    from .symmetry import symmetric_angle

    return symmetric_angle(e, t, symmetry)


def tracking(errors=None, log_likelihoods=None, *, posteriors=None, estimates=None, truth=None,
             symmetry=None, times=None, degrees: bool = True, uniform_reference: bool = True,
             title: str | None = None, figsize=None):
    """Rotation error and log-likelihood of the truth over time, one line per filter.

    Give per-filter series directly, or let them be computed from the truth:

    * ``errors`` / ``log_likelihoods``: ``{name: (T,) array}`` (errors in radians);
    * ``estimates`` with ``truth``: errors of ``{name: (T, 4) estimates}``;
    * ``posteriors`` with ``truth``: ``{name: sequence of T distributions}``; the error is
      that of each posterior's mode and the log-likelihood is ``log_prob(truth[t])``.

    Series given explicitly take precedence over computed ones for the same name.

    Parameters
    ----------
    errors, log_likelihoods, posteriors, estimates : mapping, optional
        Keyed by filter name, as above.
    truth : array_like of shape (T, 4), optional
        True rotations, scalar-first.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        Object symmetry for the computed errors (:func:`tracking_errors`).
    times : array_like of shape (T,), optional
        x-axis values (default frame index ``0..T-1``).
    degrees : bool
        Plot errors in degrees (default) instead of radians.
    uniform_reference : bool
        Draw the uniform density's log-likelihood ``-log(pi^2) = -2.29`` as a dashed line.
    title : str, optional
        Figure title.
    figsize : tuple of float, optional
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure
        One axes for errors and/or one for log-likelihoods (shared x). Lines carry gids
        ``"error:<name>"`` and ``"loglik:<name>"``; their y data are the plotted values.

    Raises
    ------
    TypeError, ValueError
        If nothing is given to plot, inputs are not mappings, series lengths disagree,
        or ``posteriors`` / ``estimates`` are given without ``truth``.
    """
    errs = {str(k): _as_series(v, f"errors[{k!r}]") for k, v in _as_mapping(errors, "errors").items()}
    lls = {str(k): _as_series(v, f"log_likelihoods[{k!r}]")
           for k, v in _as_mapping(log_likelihoods, "log_likelihoods").items()}
    posteriors = _as_mapping(posteriors, "posteriors")
    estimates = _as_mapping(estimates, "estimates")
    if (posteriors or estimates) and truth is None:
        raise ValueError("posteriors and estimates need truth to compute errors")
    if truth is not None:
        truth_q = Q.as_quaternion(truth, "truth")
        if truth_q.ndim != 2:
            raise ValueError(f"truth must have shape (T, 4), got {truth_q.shape}")
        for name, est in estimates.items():
            errs.setdefault(str(name), tracking_errors(est, truth_q, symmetry))
        for name, seq in posteriors.items():
            if not isinstance(seq, Sequence) or len(seq) != len(truth_q):
                raise ValueError(f"posteriors[{name!r}] must be a sequence of {len(truth_q)} distributions")
            modes = np.stack([Q.as_quaternion(d.mode(), "mode") for d in seq])
            errs.setdefault(str(name), tracking_errors(modes, truth_q, symmetry))
            lls.setdefault(str(name), np.array([float(d.log_prob(t)) for d, t in zip(seq, truth_q)]))
    if not errs and not lls:
        raise TypeError("nothing to plot: give errors, log_likelihoods, or posteriors/estimates with truth")
    lengths = {len(v) for v in list(errs.values()) + list(lls.values())}
    if len(lengths) != 1:
        raise ValueError(f"all series must have the same number of frames, got lengths {sorted(lengths)}")
    (n,) = lengths
    x = np.arange(n) if times is None else _as_series(times, "times", n)
    rows = [kind for kind, data in (("error", errs), ("loglik", lls)) if data]
    fig = _new_figure(figsize or (8.0, 2.8 * len(rows) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0])
    names = list(dict.fromkeys(list(errs) + list(lls)))
    colours = {name: f"C{i % 10}" for i, name in enumerate(names)}
    for axis, kind in zip(axes, rows):
        if kind == "error":
            for name, e in errs.items():
                axis.plot(x, np.degrees(e) if degrees else e, color=colours[name], lw=1.4,
                          label=name, gid=f"error:{name}")
            axis.set_ylabel("rotation error (deg)" if degrees else "rotation error (rad)")
            axis.set_ylim(bottom=0)
        else:
            for name, ll in lls.items():
                axis.plot(x, ll, color=colours[name], lw=1.4, label=name, gid=f"loglik:{name}")
            if uniform_reference:
                axis.axhline(_LOG_UNIFORM, color="0.5", ls="--", lw=1.0, gid="uniform",
                             label="uniform (-2.29)")
            axis.set_ylabel("log-likelihood of truth")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize="small", loc="best")
    axes[-1].set_xlabel("frame" if times is None else "time")
    if title:
        fig.suptitle(title)
    return fig
