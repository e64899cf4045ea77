"""The registry of synthetic objects with exactly known symmetry groups.

Each :class:`SyntheticObject` couples a procedural mesh (metres, object frame) with the
symmetry group of that mesh **including its colours**: for every element ``g`` of
``symmetry``, the mesh rotated by ``g`` is the same coloured surface, so an image
rendered at object-to-camera rotation ``q`` equals the one rendered at ``q ⊗ g``.

Objects (YCB-like sizes):

========== ============================================ ===============================
name        shape                                        symmetry
========== ============================================ ===============================
mug         cylinder with a handle, coloured top/bottom  trivial (1 element)
box         box with six distinct face colours           trivial (1 element)
block       square-section wooden block (85x85x200 mm)   dihedral D4 about z (8)
can         uniform can (textureless)                    continuous about z with flip
bowl        open bowl                                    continuous about z, no flip
tetrahedron regular tetrahedron                          tetrahedral (12)
cube        cube                                         octahedral (24)
icosahedron regular icosahedron                          icosahedral (60)
cone        cone                                         continuous about z, no flip
cylinder    cylinder                                     continuous about z with flip
========== ============================================ ===============================

The Platonic solids are built from the symmetry group itself (their vertices are orbits
of the group's rotation axes), so mesh and group agree in whatever frame the group uses.
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .. import quaternion as quat
from .. import symmetry as sym
from .._validation import as_rng
from . import meshes

__all__ = ["SyntheticObject", "OBJECTS", "get_object", "object_names"]

_N_MODEL_POINTS = 2048


@dataclass(frozen=True, eq=False)
class SyntheticObject:
    """A renderable object with an exact symmetry group.

    Attributes
    ----------
    name : str
        Registry key.
    mesh : orienttrack.data.meshes.Mesh
        Coloured mesh in the object frame, metres, centred at the origin.
    symmetry : orienttrack.symmetry.FiniteSymmetry or orienttrack.symmetry.ContinuousSymmetry
        The rotations ``g`` (object frame) under which the coloured mesh is invariant.
    model_points : ndarray, shape (2048, 3)
        Points drawn uniformly by area on the surface (metres), for ADD / ADD-S.
    description : str
        One line saying what the object is.
    continuous_axis : ndarray, shape (3,) or None
        Unit symmetry axis in the object frame for continuous symmetries, else ``None``.
    continuous_flip : bool
        Whether a continuous symmetry includes the half turn about an axis
        perpendicular to ``continuous_axis``.
    """

    name: str
    mesh: meshes.Mesh
    symmetry: object
    model_points: np.ndarray
    description: str
    continuous_axis: np.ndarray | None = None
    continuous_flip: bool = False
    _extra: dict = field(default_factory=dict, repr=False)

    @property
    def radius(self) -> float:
        """Bounding-sphere radius about the origin, metres."""
        return self.mesh.radius

    @functools.cached_property
    def diameter(self) -> float:
        """Largest distance between two model points, metres (ADD thresholds use 10%)."""
        p = self.model_points
        hull_idx = _hull_indices(p)
        h = p[hull_idx]
        return float(np.max(np.linalg.norm(h[:, None] - h[None], axis=-1)))

    @property
    def is_continuous(self) -> bool:
        """True for a continuous (axial) symmetry."""
        return self.continuous_axis is not None

    @property
    def n_symmetries(self) -> float:
        """Number of symmetry elements (``inf`` for continuous symmetries)."""
        if self.is_continuous:
            return float("inf")
        return int(len(np.asarray(self.symmetry.elements)))

    def symmetry_elements(self, n_continuous: int = 36, rng=None) -> np.ndarray:
        """Symmetry rotations as quaternions, shape (m, 4).

        For a finite group all its elements. For a continuous symmetry, ``n_continuous``
        rotations about the axis (random angles when ``rng`` is given, else evenly
        spaced), each also composed with the flip when the symmetry has one
        (``2 * n_continuous`` rows then).
        """
        if not self.is_continuous:
            return np.asarray(self.symmetry.elements, dtype=np.float64)
        if rng is None:
            ang = 2 * np.pi * np.arange(n_continuous) / n_continuous
        else:
            ang = as_rng(rng).uniform(0, 2 * np.pi, n_continuous)
        rot = quat.from_axis_angle(np.broadcast_to(self.continuous_axis, (n_continuous, 3)), ang)
        if self.continuous_flip:
            rot = np.concatenate([rot, quat.multiply(rot, flip_quaternion(self.continuous_axis))])
        return rot

    def __repr__(self) -> str:
        return f"SyntheticObject({self.name!r}, faces={self.mesh.n_faces}, symmetries={self.n_symmetries})"


def flip_quaternion(axis) -> np.ndarray:
    """Half turn about a fixed unit axis perpendicular to ``axis`` (shape (4,)).

    The perpendicular is ``normalize(axis × e)`` with ``e`` the basis vector least
    aligned with ``axis`` (for ``axis = z`` that is the x axis' half turn up to sign).
    """
    a = np.asarray(axis, dtype=np.float64)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    p = np.cross(e, a)
    p /= np.linalg.norm(p)
    return np.concatenate([[0.0], p])


def _hull_indices(p: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    return np.unique(ConvexHull(p).simplices)


def _seed(name: str) -> int:
    return zlib.crc32(name.encode())


def _finalize(name, mesh, symmetry, description, axis=None, flip=False) -> SyntheticObject:
    pts = mesh.sample_surface(_N_MODEL_POINTS, np.random.default_rng(_seed(name)))
    pts.setflags(write=False)
    ax = None if axis is None else np.asarray(axis, dtype=np.float64)
    return SyntheticObject(name, mesh, symmetry, pts, description, ax, bool(flip))


# --------------------------------------------------------------------------- builders

_Z = np.array([0.0, 0.0, 1.0])
_X = np.array([1.0, 0.0, 0.0])


def _mug():
    r, h = 0.040, 0.095
    body = meshes.cylinder(r, h, segments=48, side_color=(0.78, 0.16, 0.12),
                           top_color=(0.24, 0.13, 0.07), bottom_color=(0.62, 0.62, 0.60))
    # a C-shaped handle on +x, lower end nearer the bottom than the upper end is to the top
    t = np.linspace(0, np.pi, 17)
    z_top, z_bot = 0.030, -0.022
    zc, rz = 0.5 * (z_top + z_bot), 0.5 * (z_top - z_bot)
    path = np.stack([r - 0.004 + 0.030 * np.sin(t), np.zeros_like(t), zc + rz * np.cos(t)], 1)
    handle = meshes.tube(path, 0.0065, sides=12, color=(0.78, 0.16, 0.12))
    return _finalize("mug", meshes.merge(body, handle), sym.trivial(),
                     "mug: red cylinder with a handle, dark top, grey bottom (no symmetry)")


def _box():
    cols = [(0.85, 0.15, 0.15), (0.15, 0.65, 0.20), (0.15, 0.30, 0.85),
            (0.92, 0.85, 0.15), (0.80, 0.20, 0.75), (0.95, 0.55, 0.10)]
    mesh = meshes.box((0.089, 0.038, 0.175), cols)
    # a white label on the +x face, off-centre, so the box reads as textured
    label = meshes.box((0.002, 0.020, 0.050), (0.95, 0.95, 0.95)).transformed(
        translation=(0.0455, 0.006, 0.040))
    return _finalize("box", meshes.merge(mesh, label), sym.trivial(),
                     "box (sugar-box size) with six distinct face colours and a label (no symmetry)")


def _block():
    mesh = meshes.box((0.085, 0.085, 0.200), (0.80, 0.62, 0.38))
    return _finalize("block", mesh, sym.dihedral(4, axis=_Z, flip_axis=_X),
                     "square-section wooden block, 85x85x200 mm (dihedral D4 about z, 8 elements)")


def _can():
    mesh = meshes.cylinder(0.051, 0.139, segments=64, side_color=(0.60, 0.62, 0.66))
    return _finalize("can", mesh, sym.ContinuousSymmetry(_Z, flip=True),
                     "textureless can, 102 mm x 139 mm (continuous about z, with flip)", _Z, True)


def _bowl():
    ang = np.linspace(0.0, 0.5 * np.pi, 10)
    R, H, wall = 0.080, 0.055, 0.005
    outer = np.stack([R * np.sin(ang), -H * np.cos(ang)], 1)
    inner = np.stack([(R - wall) * np.sin(ang[::-1]), -(H - wall) * np.cos(ang[::-1])], 1)
    prof = np.concatenate([outer, inner]) + np.array([0.0, 0.5 * H])
    cols = np.array([(0.85, 0.82, 0.35)] * 9 + [(0.85, 0.82, 0.35)] + [(0.90, 0.88, 0.50)] * 9)
    mesh = meshes.revolution(prof, segments=64, color=cols)
    return _finalize("bowl", mesh, sym.ContinuousSymmetry(_Z, flip=False),
                     "open bowl, 160 mm wide (continuous about z, no flip)", _Z, False)


def _axes_of_order(elements: np.ndarray, order: int) -> np.ndarray:
    """Unit rotation axes (both signs) of the group elements of exact order ``order``."""
    q = np.asarray(elements, dtype=np.float64)
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    ang = 2 * np.arccos(np.clip(q[:, 0], -1, 1))
    keep = np.isclose(ang, 2 * np.pi / order, atol=1e-6)
    ax = q[keep, 1:] / np.linalg.norm(q[keep, 1:], axis=1, keepdims=True)
    return _unique_rows(np.concatenate([ax, -ax]))


def _unique_rows(p: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    out = []
    for row in p:
        if not any(np.linalg.norm(row - o) < tol for o in out):
            out.append(row)
    return np.array(out)


def _orbit(elements: np.ndarray, point) -> np.ndarray:
    pts = quat.rotate_vectors(np.asarray(elements, dtype=np.float64), np.broadcast_to(point, (len(elements), 3)))
    return _unique_rows(pts)


def _regular_polyhedron(name: str, group, verts, count: int, color, description: str):
    """Convex hull of ``verts`` (unit directions, ``count`` of them) at circumradius 60 mm."""
    if len(verts) != count:
        raise RuntimeError(f"{name}: the symmetry group gives {len(verts)} vertex directions, expected {count}")
    return _finalize(name, meshes.convex_hull(0.060 * verts, color), group, description)


def _tetrahedron():
    g = sym.tetrahedral()
    verts = _orbit(g.elements, _axes_of_order(g.elements, 3)[0])
    return _regular_polyhedron("tetrahedron", g, verts, 4, (0.30, 0.70, 0.85),
                               "regular tetrahedron, circumradius 60 mm (tetrahedral, 12)")


def _cube():
    g = sym.octahedral()
    return _regular_polyhedron("cube", g, _axes_of_order(g.elements, 3), 8, (0.85, 0.45, 0.30),
                               "cube, circumradius 60 mm (octahedral, 24)")


def _icosahedron():
    g = sym.icosahedral()
    return _regular_polyhedron("icosahedron", g, _axes_of_order(g.elements, 5), 12, (0.55, 0.80, 0.35),
                               "regular icosahedron, circumradius 60 mm (icosahedral, 60)")


def _cone():
    mesh = meshes.cone(0.045, 0.110, segments=64, color=(0.85, 0.75, 0.30))
    return _finalize("cone", mesh, sym.ContinuousSymmetry(_Z, flip=False),
                     "cone, 90 mm base, 110 mm tall (continuous about z, no flip)", _Z, False)


def _cylinder():
    mesh = meshes.cylinder(0.035, 0.110, segments=64, side_color=(0.45, 0.55, 0.85))
    return _finalize("cylinder", mesh, sym.ContinuousSymmetry(_Z, flip=True),
                     "cylinder, 70 mm x 110 mm (continuous about z, with flip)", _Z, True)


_BUILDERS = {
    "mug": _mug,
    "box": _box,
    "block": _block,
    "can": _can,
    "bowl": _bowl,
    "tetrahedron": _tetrahedron,
    "cube": _cube,
    "icosahedron": _icosahedron,
    "cone": _cone,
    "cylinder": _cylinder,
}


class _Registry(Mapping):
    """Read-only mapping ``name -> SyntheticObject``, built on first access."""

    def __init__(self, builders):
        self._builders = dict(builders)
        self._built: dict[str, SyntheticObject] = {}

    def __getitem__(self, name: str) -> SyntheticObject:
        if name not in self._builders:
            raise KeyError(f"unknown object {name!r}; known: {', '.join(self._builders)}")
        if name not in self._built:
            self._built[name] = self._builders[name]()
        return self._built[name]

    def __iter__(self):
        return iter(self._builders)

    def __len__(self) -> int:
        return len(self._builders)

    def __repr__(self) -> str:
        return f"OBJECTS({', '.join(self._builders)})"


OBJECTS: Mapping = _Registry(_BUILDERS)
"""Mapping ``name -> SyntheticObject`` of all built-in objects (built lazily)."""


def object_names() -> list[str]:
    """Names of the registered objects, in registry order."""
    return list(OBJECTS)


def get_object(obj) -> SyntheticObject:
    """Resolve a name or a :class:`SyntheticObject` to the object.

    Raises
    ------
    ValueError
        For an unknown name.
    TypeError
        For anything else.
    """
    if isinstance(obj, SyntheticObject):
        return obj
    if isinstance(obj, str):
        if obj not in OBJECTS:
            raise ValueError(f"object must be one of {', '.join(OBJECTS)}; got {obj!r}")
        return OBJECTS[obj]
    raise TypeError(f"object must be a name (str) or a SyntheticObject, got {type(obj).__name__}")
