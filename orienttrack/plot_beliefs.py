"""Side-by-side Mollweide views of orientation beliefs, with every mode and the truth marked.

:func:`belief_panels` draws one Implicit-PDF-style panel per belief
(:func:`orienttrack.plot.mollweide`: the direction of the rotated body axis on a Mollweide
map, the rotation about that axis as colour, the density as marker area) and marks, in
every panel, the truth **and its symmetric copies** as rings and the belief's point
estimate **and its copies** as crosses, so that each of a symmetric object's equivalent
modes and the truth can be told apart at a glance. Each panel has its own title.

matplotlib is imported when a figure is drawn (never by ``import orienttrack``); figures are
built with :class:`matplotlib.figure.Figure`, never through ``pyplot``.
"""

from __future__ import annotations

import numpy as np

from . import quaternion as Q

__all__ = ["belief_panels", "symmetric_copies"]


def symmetric_copies(q, symmetry=None) -> np.ndarray:
    """``q ⊗ g`` for every element ``g`` of a finite symmetry (``q`` itself without one), shape (k, 4).

    Parameters
    ----------
    q : array_like of shape (4,)
    symmetry : FiniteSymmetry, an object with ``.symmetry``, or None
    """
    q = Q.as_quaternion(q, "q")
    if q.shape != (4,):
        raise ValueError(f"q must have shape (4,), got {q.shape}")
    g = getattr(symmetry, "symmetry", symmetry)
    elements = getattr(g, "elements", None)
    if elements is None or len(elements) <= 1:
        return q[None, :]
    return Q.canonical(Q.multiply(q[None, :], np.asarray(elements)))


def belief_panels(beliefs: dict, truth, *, modes=None, symmetry=None, level: int = 3, ncols: int | None = None,
                  title: str | None = None, axis=(0.0, 0.0, 1.0), panel_size=(5.2, 3.4)):
    """One Mollweide panel per belief, the truth as rings and the point estimates as crosses.

    Parameters
    ----------
    beliefs : dict
        ``panel title -> Distribution``.
    truth : array_like of shape (4,)
        The true rotation; its symmetric copies are ringed too.
    modes : dict, optional
        ``panel title -> point estimate (4,)``; default each belief's ``mode()``. Crosses mark
        the estimate and its symmetric copies.
    symmetry : FiniteSymmetry or object with ``.symmetry``, optional
    level : int
        :func:`orienttrack.grids.so3_grid` level at which the densities are drawn.
    ncols : int, optional
        Panels per row (default: all in one row, at most 3).
    title : str, optional
        Figure title.
    axis : array_like of shape (3,)
        Body-frame reference axis of the Mollweide view.
    panel_size : (float, float)
        Inches per panel.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        For no beliefs or a bad ``truth``.
    """
    if not isinstance(beliefs, dict) or not beliefs:
        raise ValueError("beliefs must be a non-empty dict of title -> Distribution")
    from . import plot

    from matplotlib.figure import Figure

    rings = symmetric_copies(truth, symmetry)
    n = len(beliefs)
    cols = int(ncols) if ncols else min(n, 3)
    rows = -(-n // cols)
    fig = Figure(figsize=(panel_size[0] * cols, panel_size[1] * rows + (0.5 if title else 0.0)),
                 layout="constrained")
    for i, (label, dist) in enumerate(beliefs.items()):
        ax = fig.add_subplot(rows, cols, i + 1, projection="mollweide")
        m = None if modes is None else modes.get(label)
        m = np.asarray(dist.mode() if m is None else m, dtype=float)
        plot.mollweide(dist, level=level, truth=rings, mode=symmetric_copies(m, symmetry), axis=axis, ax=ax,
                       title=label, max_size=200.0)
    if title:
        fig.suptitle(title)
    return fig
