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

Modules
-------
:mod:`~orienttrack.plot.coordinates` (rotation vectors, swing-twist, Mollweide
coordinates), :mod:`~orienttrack.plot.density` (densities and HDR thresholds to draw),
:mod:`~orienttrack.plot.heatmap`, :mod:`~orienttrack.plot.mollweide_view`,
:mod:`~orienttrack.plot.runs` (tracking runs), and the shared helpers of
:mod:`~orienttrack.plot.common`; every public name is importable from here.

Conventions
-----------
Quaternions are scalar-first ``(w, x, y, z)``, Hamilton product, active rotations;
densities are w.r.t. the rotation measure of total volume ``pi**2`` (uniform
``1/pi**2``); angles are in radians unless an axis label says degrees.
"""


from .coordinates import axis_angle_coordinates, mollweide_coordinates, swing_twist
from .density import evaluate, hdr_threshold
from .heatmap import axis_angle_heatmap
from .mollweide_view import mollweide
from .runs import tracking, tracking_errors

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
