"""The Implicit-PDF view of a distribution on a Mollweide map (:func:`mollweide`)."""

from __future__ import annotations


import numpy as np
from .common import DEFAULT_LEVEL, check_mass, marked_rotations, mode_of, new_figure, unit_axis
from .coordinates import mollweide_coordinates
from .density import evaluate, hdr_threshold


def mollweide(distribution=None, points=None, *, values=None, level: int = DEFAULT_LEVEL,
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
    check_mass(hdr)
    if not 0.0 <= float(hide_below) < 1.0:
        raise ValueError(f"hide_below must be a fraction in [0, 1), got {hide_below!r}")
    if not float(max_size) > 0:
        raise ValueError(f"max_size must be positive, got {max_size!r}")
    a = unit_axis(axis)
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
        fig = new_figure(figsize or (9.0, 5.4))
        ax = fig.add_subplot(projection="mollweide")
    elif getattr(ax, "name", None) != "mollweide":
        raise ValueError("ax must be a Mollweide axes (projection='mollweide')")
    fig = ax.figure
    if faint.size:
        ax.scatter(lon[faint], lat[faint], s=2.0, c="0.6", alpha=0.4, linewidths=0, gid="outside_hdr")
    sc = ax.scatter(lon[coloured], lat[coloured], s=sizes[coloured], c=tilt[coloured], cmap=cmap,
                    norm=norm, linewidths=0, alpha=0.8, gid="density")
    mode_q = mode_of(distribution, mode)
    if mode_q is not None:
        mlon, mlat, _ = mollweide_coordinates(mode_q, a)
        ax.scatter(mlon, mlat, marker="x", s=90, c="k", linewidths=2.0, gid="mode", label="mode")
    truth_q = marked_rotations(truth, "truth")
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
