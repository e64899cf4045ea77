"""Near-uniform grids of rotations and their nearest-vertex search.

Two families of grids over SO(3) are provided, both as :class:`Grid` objects holding
scalar-first ``(w, x, y, z)`` unit quaternions of canonical sign (``w >= 0``):

* :func:`so3_grid` -- the 600-cell refined by tetrahedral subdivision with projection
  onto the 3-sphere and antipodal pairs merged (the grid of the paper's appendix
  "Orientation Gridding", after Straub et al.; :mod:`.construction`);
* :func:`healpix_so3_grid` -- the HEALPix-based grid of Yershova et al. as generated
  by Implicit-PDF (``72 * 8**level`` rotations; :mod:`.healpix`).

A :class:`Grid` (:mod:`.grid`) is identified by its content (a fingerprint of its vertex
bytes) and is array-like; its K-nearest search (:mod:`.index`) is exact and deterministic.
Distances are rotation angles ``2 arccos|<p, q>|`` in radians, in ``[0, pi]``, unless
a function says otherwise (:func:`covering_radius` reports degrees).
"""

from .construction import so3_grid
from .grid import Grid, covering_radius
from .healpix import healpix_pix2ang, healpix_so3_grid

__all__ = [
    "Grid",
    "so3_grid",
    "healpix_so3_grid",
    "healpix_pix2ang",
    "covering_radius",
]
