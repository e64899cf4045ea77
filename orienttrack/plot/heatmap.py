"""The paper's axis-angle heat map of a distribution (:func:`axis_angle_heatmap`)."""

from __future__ import annotations


import numpy as np
from .common import DEFAULT_LEVEL, check_mass, marked_rotations, mode_of, new_figure
from .coordinates import axis_angle_coordinates
from .density import evaluate, hdr_threshold


_PROJECTIONS_2D = ((0, 1), (0, 2), (1, 2))
_AXIS_NAMES = ("x", "y", "z")


def axis_angle_heatmap(distribution=None, points=None, *, values=None, level: int = DEFAULT_LEVEL,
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
    check_mass(hdr)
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
    mode_q = mode_of(distribution, mode)
    truth_q = marked_rotations(truth, "truth")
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


def _heatmap_axes(projection: str, ax, figsize):
    if projection == "3d":
        import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3-D projection)

        if ax is not None:
            if getattr(ax, "name", None) != "3d":
                raise ValueError("ax must be a 3-D axes (projection='3d')")
            return ax.figure, [ax]
        fig = new_figure(figsize or (6.4, 5.6))
        axis = fig.add_subplot(projection="3d")
        axis.set_box_aspect((1, 1, 1))
        axis.computed_zorder = False  # draw in call order: overlays stay on top
        for setter, name in zip((axis.set_xlabel, axis.set_ylabel, axis.set_zlabel), _AXIS_NAMES):
            setter(f"angle · axis$_{name}$ (rad)")
        return fig, [axis]
    fig = new_figure(figsize or (13.0, 4.4), layout="constrained")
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
