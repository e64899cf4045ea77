"""Helpers shared by the plotting modules (documented internal API of :mod:`orienttrack.plot`)."""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q


#: Log density of the uniform distribution w.r.t. the volume-pi^2 measure.
LOG_UNIFORM = -math.log(math.pi**2)
#: Grid level at which densities are evaluated by default (:func:`orienttrack.grids.so3_grid`).
DEFAULT_LEVEL = 3


def unit_axis(axis, name: str = "axis") -> np.ndarray:
    """``axis`` (a finite, non-zero 3-vector) scaled to unit length; ``ValueError`` otherwise."""
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {axis!r}")
    n = np.linalg.norm(a)
    if n < 1e-12:
        raise ValueError(f"{name} must be non-zero")
    return a / n


def check_mass(hdr):
    """Raise ``ValueError`` unless ``hdr`` is ``None`` or a probability mass in ``(0, 1]``."""
    if hdr is not None and not 0.0 < float(hdr) <= 1.0:
        raise ValueError(f"hdr must be None or a probability mass in (0, 1], got {hdr!r}")


def marked_rotations(value, name: str) -> np.ndarray | None:
    """Rotations to mark on a plot as an ``(n, 4)`` array (``None`` stays ``None``)."""
    if value is None:
        return None
    return Q.as_quaternion(value, name).reshape(-1, 4)


def mode_of(distribution, mode) -> np.ndarray | None:
    """The rotations to mark as the mode: ``mode=True`` takes ``distribution.mode()``,
    ``None``/``False`` none, anything else the given rotations, as ``(n, 4)``."""
    if mode is None or mode is False:
        return None
    if mode is True:
        if distribution is None:
            return None
        return Q.as_quaternion(distribution.mode(), "mode").reshape(-1, 4)
    return marked_rotations(mode, "mode")


def new_figure(figsize, layout=None):
    """A :class:`matplotlib.figure.Figure` (never through ``pyplot``; imports matplotlib)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout=layout)
