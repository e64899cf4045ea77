"""Object symmetry groups and symmetry-aware distances between rotations.

An object symmetry acts on the **right**, in the object frame: the rotations ``q`` and
``q ⊗ g`` of an object with symmetry ``g`` look identical. Quaternions are scalar-first
``(w, x, y, z)``, Hamilton product, active rotations; ``q`` and ``-q`` are the same
rotation. Angles are in radians.

Groups are :class:`FiniteSymmetry` (built by :func:`trivial`, :func:`cyclic`,
:func:`dihedral`, :func:`tetrahedral`, :func:`octahedral`, :func:`icosahedral`) or
:class:`ContinuousSymmetry` (free rotation about an axis, optionally with a flip).
Functions that take a symmetry also accept ``None`` for the trivial group.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import quaternion as quat
from ._validation import as_finite_array, as_positive_int
from .distributions.mixture import Mixture
from .grids.construction import binary_icosahedral

__all__ = [
    "FiniteSymmetry",
    "ContinuousSymmetry",
    "trivial",
    "cyclic",
    "dihedral",
    "tetrahedral",
    "octahedral",
    "icosahedral",
    "symmetric_angle",
    "symmetrize",
    "canonicalize",
]

_GROUP_TOL = 1e-10
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _check_group(e: np.ndarray) -> None:
    """Raise ValueError unless the canonical (m, 4) rotations ``e`` form a group."""
    m = e.shape[0]
    both = np.concatenate([e, -e], axis=0)
    tree = cKDTree(both)
    # Chord tolerance matching |<p, q>| > 1 - _GROUP_TOL.
    tol = np.sqrt(2.0 * _GROUP_TOL)
    d, _ = tree.query(e, k=2)
    if np.any(d[:, 1] <= tol):
        raise ValueError("elements contain the same rotation more than once")
    if not np.any(e[:, 0] > 1.0 - _GROUP_TOL):
        raise ValueError("elements do not contain the identity (1, 0, 0, 0)")
    rows = max(1, 200_000 // m)
    for start in range(0, m, rows):
        prod = quat.multiply(e[start:start + rows, None, :], e[None, :, :]).reshape(-1, 4)
        d, _ = tree.query(prod, k=1, distance_upper_bound=2.0 * tol)
        if np.any(d > tol):
            raise ValueError("elements are not closed under multiplication")


class FiniteSymmetry:
    """A finite group of rotations acting on the right (object frame).

    Parameters
    ----------
    elements : array_like of shape (m, 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions (either sign) of the group's rotations, each
        rotation once. They must contain the identity and be closed under the
        quaternion product up to sign (a finite closed set of rotations is a group).
    name : str, optional
        A label, e.g. ``"D4"``.

    Attributes
    ----------
    elements : numpy.ndarray of shape (m, 4)
        Canonical-sign quaternions (read-only), identity first, then by ascending
        rotation angle, then lexicographically.
    order : int
        Number of rotations ``m``.
    name : str or None

    Raises
    ------
    ValueError
        If an element is not a unit quaternion, a rotation appears twice, the identity is
        missing, or a product of two elements is not an element ("elements are not
        closed under multiplication"). Comparisons use a tolerance of 1e-10 on
        ``|<p, q>|`` (rotations closer than about 3e-5 rad are the same). The check
        costs ``m**2`` products.
    """

    __slots__ = ("_elements", "_name")

    def __init__(self, elements, name: str | None = None, *, _check: bool = True):
        if name is not None and not isinstance(name, str):
            raise TypeError(f"name must be a string or None, got {type(name).__name__}")
        e = quat.as_quaternion(elements, "elements")
        if e.ndim == 1:
            e = e[None, :]
        if e.ndim != 2:
            raise ValueError(f"elements must have shape (m, 4), got shape {e.shape}")
        e = quat.canonical(e) + 0.0  # no negative zeros
        if _check:
            _check_group(e)
        angle = 2.0 * np.arctan2(np.linalg.norm(e[:, 1:], axis=1), np.abs(e[:, 0]))
        is_identity = e[:, 0] > 1.0 - _GROUP_TOL
        rounded = np.round(e, 9)
        keys = [rounded[:, 3], rounded[:, 2], rounded[:, 1], rounded[:, 0],
                np.round(angle, 9), ~is_identity]
        order = np.lexsort(keys)
        e = np.ascontiguousarray(e[order])
        e.flags.writeable = False
        object.__setattr__(self, "_elements", e)
        object.__setattr__(self, "_name", name)

    def __setattr__(self, key, value):
        raise AttributeError("FiniteSymmetry is immutable")

    @property
    def elements(self) -> np.ndarray:
        """numpy.ndarray of shape (m, 4): canonical quaternions, identity first."""
        return self._elements

    @property
    def order(self) -> int:
        """int: number of rotations in the group."""
        return self._elements.shape[0]

    @property
    def name(self):
        """str or None: label of the group."""
        return self._name

    def __len__(self) -> int:
        return self.order

    def __repr__(self):
        label = f"{self._name!r}, " if self._name else ""
        return f"FiniteSymmetry({label}order={self.order})"

    def __eq__(self, other):
        if not isinstance(other, FiniteSymmetry):
            return NotImplemented
        if other.order != self.order:
            return False
        return bool(np.all(np.max(np.abs(self._elements @ other._elements.T), axis=1)
                           > 1.0 - _GROUP_TOL))

    def __hash__(self):
        # Equality compares element sets (names may differ), so only the order is hashed.
        return hash(("FiniteSymmetry", self.order))

    def __reduce__(self):
        return (_rebuild, (np.array(self._elements), self._name))


def _rebuild(elements, name):
    return FiniteSymmetry(elements, name, _check=False)


def _unit_axis(axis, name: str) -> np.ndarray:
    a = as_finite_array(axis, name, last_dim=3)
    if a.shape != (3,):
        raise ValueError(f"{name} must be a single 3-vector, got shape {a.shape}")
    norm = np.linalg.norm(a)
    if norm < 1e-12:
        raise ValueError(f"{name} must be a non-zero 3-vector")
    return a / norm


def _perpendicular(axis: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to the unit vector ``axis``."""
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(axis)))] = 1.0
    v = np.cross(axis, helper)
    return v / np.linalg.norm(v)


def _half_turn(axis: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], axis])


class ContinuousSymmetry:
    """Free rotation about one axis (object frame), optionally with a flip.

    Parameters
    ----------
    axis : array_like of shape (3,)
        Symmetry axis in the object frame; normalised here.
    flip : bool
        If true, the group also contains the 180 degree rotations about every axis
        perpendicular to ``axis`` (a can or a cylinder: the axis may point either way).
        Without flip the group is SO(2) about ``axis`` (a bowl, a cone).

    Attributes
    ----------
    axis : numpy.ndarray of shape (3,)
        Unit symmetry axis (read-only).
    flip : bool
    """

    __slots__ = ("_axis", "_flip")

    def __init__(self, axis=(0.0, 0.0, 1.0), flip: bool = False):
        if not isinstance(flip, (bool, np.bool_)):
            raise TypeError(f"flip must be a bool, got {flip!r}")
        a = _unit_axis(axis, "axis")
        a.flags.writeable = False
        object.__setattr__(self, "_axis", a)
        object.__setattr__(self, "_flip", bool(flip))

    def __setattr__(self, key, value):
        raise AttributeError("ContinuousSymmetry is immutable")

    @property
    def axis(self) -> np.ndarray:
        """numpy.ndarray of shape (3,): unit symmetry axis."""
        return self._axis

    @property
    def flip(self) -> bool:
        """bool: whether 180 degree flips about perpendicular axes are included."""
        return self._flip

    def __repr__(self):
        return f"ContinuousSymmetry(axis={tuple(self._axis.tolist())}, flip={self._flip})"

    def __eq__(self, other):
        if not isinstance(other, ContinuousSymmetry):
            return NotImplemented
        if self._flip != other._flip:
            return False
        d = float(self._axis @ other._axis)
        return d > 1.0 - 1e-12 or (self._flip and d < -1.0 + 1e-12)

    def __hash__(self):
        return hash(("ContinuousSymmetry", self._flip))

    def discretize(self, n: int, flip_axis=None) -> FiniteSymmetry:
        """A finite subgroup approximating this symmetry.

        Parameters
        ----------
        n : int
            Number of rotations about the axis (steps of ``2 pi / n``).
        flip_axis : array_like of shape (3,), optional
            Axis of the 180 degree flip when :attr:`flip` is true; must be perpendicular
            to :attr:`axis`. By default the cross product of the axis with the
            coordinate axis it is least aligned with.

        Returns
        -------
        FiniteSymmetry
            ``cyclic(n, axis)`` (order ``n``), or with flip ``dihedral(n, axis,
            flip_axis)`` (order ``2 n``).
        """
        n = as_positive_int(n, "n")
        if not self._flip:
            if flip_axis is not None:
                raise ValueError("flip_axis is only meaningful for a symmetry with flip=True")
            return cyclic(n, self._axis)
        if flip_axis is None:
            flip_axis = _perpendicular(self._axis)
        return dihedral(n, self._axis, flip_axis)


# ----------------------------------------------------------------- constructors


def trivial() -> FiniteSymmetry:
    """The trivial group ``{identity}`` (an object without symmetry)."""
    return FiniteSymmetry(quat.identity((1,)), name="C1")


def cyclic(n: int, axis=(0.0, 0.0, 1.0)) -> FiniteSymmetry:
    """The cyclic group C_n: rotations by ``2 pi k / n``, ``k = 0..n-1``, about ``axis``.

    Parameters
    ----------
    n : int
        Order of the group, ``>= 1``.
    axis : array_like of shape (3,)
        Rotation axis in the object frame (normalised here); default ``z``.

    Returns
    -------
    FiniteSymmetry
        Order ``n``, name ``"C{n}"``.
    """
    n = as_positive_int(n, "n")
    a = _unit_axis(axis, "axis")
    k = np.arange(n)
    elements = quat.from_axis_angle(np.broadcast_to(a, (n, 3)), 2.0 * np.pi * k / n)
    return FiniteSymmetry(elements, name=f"C{n}", _check=False)


def dihedral(n: int, axis=(0.0, 0.0, 1.0), flip_axis=(1.0, 0.0, 0.0)) -> FiniteSymmetry:
    """The dihedral group D_n: C_n about ``axis`` and ``n`` half turns across it.

    Parameters
    ----------
    n : int
        Number of rotations about ``axis``, ``>= 1``.
    axis : array_like of shape (3,)
        Main axis, normalised here; default ``z``.
    flip_axis : array_like of shape (3,)
        Axis of one of the 180 degree flips; must be perpendicular to ``axis``
        (``|cos| < 1e-6``); normalised here; default ``x``. The other flips are about
        ``flip_axis`` rotated by ``pi k / n`` about ``axis``.

    Returns
    -------
    FiniteSymmetry
        Order ``2 n``, name ``"D{n}"``: the elements ``c_k`` and ``f ⊗ c_k``. A box with
        three distinct side lengths is ``dihedral(2)``.

    Raises
    ------
    ValueError
        If ``flip_axis`` is not perpendicular to ``axis``.
    """
    n = as_positive_int(n, "n")
    a = _unit_axis(axis, "axis")
    f = _unit_axis(flip_axis, "flip_axis")
    if abs(float(a @ f)) > 1e-6:
        raise ValueError(
            f"flip_axis must be perpendicular to axis, got cos(angle) = {float(a @ f):.3g}"
        )
    rot = quat.from_axis_angle(np.broadcast_to(a, (n, 3)), 2.0 * np.pi * np.arange(n) / n)
    flips = quat.multiply(_half_turn(f), rot)
    return FiniteSymmetry(np.concatenate([rot, flips], axis=0), name=f"D{n}", _check=False)


def _tetrahedral_elements() -> np.ndarray:
    axes = np.eye(4)
    halves = np.array([[0.5, sx * 0.5, sy * 0.5, sz * 0.5]
                       for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)])
    return np.concatenate([axes, halves], axis=0)


def tetrahedral() -> FiniteSymmetry:
    """The rotation group T of the regular tetrahedron (order 12).

    Standard orientation: the tetrahedron with vertices ``(1, 1, 1)``,
    ``(1, -1, -1)``, ``(-1, 1, -1)``, ``(-1, -1, 1)``. Elements: the identity, the half
    turns about ``x``, ``y``, ``z`` and the rotations by +-120 degrees about the four
    diagonals ``(+-1, +-1, +-1)``, i.e. the quaternions ``(1, 0, 0, 0)``, ``(0, 1, 0, 0)``
    and permutations, and ``(1/2)(1, +-1, +-1, +-1)``.
    """
    return FiniteSymmetry(_tetrahedral_elements(), name="T")


def octahedral() -> FiniteSymmetry:
    """The rotation group O of the cube / octahedron (order 24).

    Standard orientation: the cube with faces normal to ``x``, ``y``, ``z`` (vertices
    ``(+-1, +-1, +-1)``). Elements: those of :func:`tetrahedral` and the quaternions
    ``(1, +-1, 0, 0) / sqrt(2)`` and permutations (quarter turns about the coordinate
    axes and half turns about the face diagonals).
    """
    extra = []
    for i in range(4):
        for j in range(i + 1, 4):
            for s in (1.0, -1.0):
                v = np.zeros(4)
                v[i], v[j] = 1.0, s
                extra.append(v / np.sqrt(2.0))
    return FiniteSymmetry(np.concatenate([_tetrahedral_elements(), np.array(extra)]), name="O")


def icosahedral() -> FiniteSymmetry:
    """The rotation group I of the icosahedron / dodecahedron (order 60).

    Standard orientation: the icosahedron whose 12 vertices are the cyclic permutations
    of ``(0, +-1, +-phi)`` (``phi`` the golden ratio). Elements: the 120 vertices of the
    600-cell modulo sign, in the form ``(+-1, 0, 0, 0)`` and permutations,
    ``(+-1/2, +-1/2, +-1/2, +-1/2)`` and the **odd** permutations of
    ``(+-phi/2, +-1/2, +-1/(2 phi), 0)`` (scalar-first). The even permutations, used by
    :func:`orienttrack.grids.so3_grid`, give the mirror-image group, that of the
    icosahedron on the cyclic permutations of ``(0, +-phi, +-1)``.
    """
    full = np.array(binary_icosahedral(even=False))
    half = full[(full[:, 0] > 1e-12) | ((np.abs(full[:, 0]) <= 1e-12) & _first_positive(full))]
    return FiniteSymmetry(half, name="I")


def _first_positive(q: np.ndarray) -> np.ndarray:
    """True where the first non-zero component of ``q`` is positive."""
    nz = np.abs(q) > 1e-12
    first = np.argmax(nz, axis=1)
    return q[np.arange(q.shape[0]), first] > 0


# ----------------------------------------------------------------- distances


def _as_symmetry(symmetry):
    if symmetry is None:
        return trivial()
    if isinstance(symmetry, (FiniteSymmetry, ContinuousSymmetry)):
        return symmetry
    raise TypeError(
        "symmetry must be a FiniteSymmetry, a ContinuousSymmetry or None, "
        f"got {type(symmetry).__name__}"
    )


def symmetric_angle(estimate, truth, symmetry) -> np.ndarray:
    """Rotation angle from ``estimate`` to the nearest symmetric equivalent of ``truth``.

    Parameters
    ----------
    estimate, truth : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions of either sign; the batch shapes broadcast.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        The object's symmetry group (right action); ``None`` is the trivial group.

    Returns
    -------
    numpy.ndarray of shape (broadcast batch shape)
        Radians, in ``[0, pi]`` for a finite group.

        * Finite group: ``min_g angle(estimate, truth ⊗ g)`` with the rotation angle
          ``2 arccos|<p, q>|``. The paper's appendix writes the quaternion arc
          ``arccos|<q p, q_hat>|``; this function returns the rotation angle, twice
          that. It is symmetric in its two arguments.
        * Continuous symmetry about axis ``xi`` (paper's appendix): with
          ``x = truth ξ truth^-1`` and ``x_hat = estimate ξ estimate^-1``, the angle
          ``arccos(x · x_hat)`` in ``[0, pi]``; with ``flip`` the angle to the nearer of
          ``+-x``, ``arccos|x · x_hat|`` in ``[0, pi/2]``. This equals
          ``min_phi angle(estimate, truth ⊗ rot(ξ, phi))`` (and the minimum over the
          flipped copies too, with ``flip``): the swing-twist decomposition of
          ``truth^-1 ⊗ estimate`` leaves only its swing, whose rotation angle is the
          angle between ``ξ`` and its image.

    Raises
    ------
    ValueError, TypeError
        If the quaternions are invalid, the batch shapes do not broadcast, or
        ``symmetry`` is of the wrong type.
    """
    sym = _as_symmetry(symmetry)
    e = quat.as_quaternion(estimate, "estimate")
    t = quat.as_quaternion(truth, "truth")
    try:
        shape = np.broadcast_shapes(e.shape, t.shape)
    except ValueError as exc:
        raise ValueError(
            f"estimate and truth batch shapes do not broadcast: {e.shape} vs {t.shape}"
        ) from exc
    e = np.broadcast_to(e, shape)
    t = np.broadcast_to(t, shape)
    if isinstance(sym, ContinuousSymmetry):
        x = quat.rotate_vectors(t, sym.axis)
        xh = quat.rotate_vectors(e, sym.axis)
        cos = np.sum(x * xh, axis=-1)
        sin = np.linalg.norm(np.cross(x, xh), axis=-1)
        if sym.flip:
            cos = np.abs(cos)
        return np.arctan2(sin, cos)
    g = sym.elements
    # <e, t ⊗ g> = <t* ⊗ e, g>: one relative rotation per pair, then a matrix product.
    rel = quat.multiply(t * _CONJ, e)
    best = np.argmax(np.abs(rel @ g.T), axis=-1)
    residual = quat.multiply(g[best] * _CONJ, rel)
    return 2.0 * np.arctan2(np.linalg.norm(residual[..., 1:], axis=-1), np.abs(residual[..., 0]))


def symmetrize(distribution, symmetry):
    """The equally weighted mixture of a distribution's symmetric copies.

    Parameters
    ----------
    distribution : orienttrack.distributions.base.Distribution
        Any distribution with ``rotate(right=...)``.
    symmetry : FiniteSymmetry or None
        Finite group ``G`` (right action). ``None`` or a group of order 1 returns
        ``distribution`` itself.

    Returns
    -------
    orienttrack.distributions.mixture.Mixture
        ``(1 / |G|) sum_g p(q ⊗ g^-1)``, i.e. the mixture of
        ``distribution.rotate(right=g)`` over the group's elements with weights
        ``1 / |G|``, in the order of :attr:`FiniteSymmetry.elements`. Its density is
        invariant under ``q -> q ⊗ g``.

    Raises
    ------
    TypeError
        If ``symmetry`` is a :class:`ContinuousSymmetry`: a continuous group can be
        symmetrised only approximately; use ``symmetry.discretize(n)`` to pick a finite
        subgroup (``n`` rotations about the axis, ``2 n`` with flip) and symmetrise
        over that.
    """
    sym = _as_symmetry(symmetry)
    if isinstance(sym, ContinuousSymmetry):
        raise TypeError(
            "a continuous symmetry can be symmetrised only approximately: call "
            "symmetrize(distribution, symmetry.discretize(n)) with a finite n"
        )
    if not hasattr(distribution, "rotate"):
        raise TypeError(
            f"distribution must provide rotate(right=...), got {type(distribution).__name__}"
        )
    if sym.order == 1:
        return distribution
    components = [distribution.rotate(right=g) for g in sym.elements]
    weights = np.full(sym.order, 1.0 / sym.order)
    return Mixture(components, weights)


def canonicalize(q, symmetry) -> np.ndarray:
    """A deterministic representative of each rotation's symmetry orbit.

    Parameters
    ----------
    q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions, either sign.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        The object's symmetry group (right action).

    Returns
    -------
    numpy.ndarray of shape (..., 4)
        The canonical-sign element of the orbit ``{q ⊗ g}`` nearest the identity (the
        one with the largest ``|w|``). For a finite group ties, which have measure zero,
        go to the first element in :attr:`FiniteSymmetry.elements` order. For a
        continuous symmetry about ``ξ`` the twist angle is solved in closed form:
        ``(q ⊗ rot(ξ, phi))_w = q_w cos(phi/2) - (q_vec · ξ) sin(phi/2)``; with flip the
        better of the two cosets is taken. ``canonicalize(q ⊗ g) == canonicalize(q)``
        up to rounding, away from ties.
    """
    sym = _as_symmetry(symmetry)
    q = quat.as_quaternion(q, "q")
    if isinstance(sym, FiniteSymmetry):
        g = sym.elements
        # (q ⊗ g)_w = <q, g*>.
        best = np.argmax(np.abs(q @ (g * _CONJ).T), axis=-1)
        return quat.canonical(quat.multiply(q, g[best]))
    xi = sym.axis

    def untwist(p):
        s = p[..., 1:] @ xi
        half = np.arctan2(-s, p[..., 0])
        rot = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * xi], axis=-1)
        return quat.multiply(p, rot)

    out = untwist(q)
    if sym.flip:
        other = untwist(quat.multiply(q, _half_turn(_perpendicular(xi))))
        take = np.abs(other[..., 0]) > np.abs(out[..., 0])
        out = np.where(take[..., None], other, out)
    return quat.canonical(out)
