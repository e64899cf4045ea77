"""Unit-quaternion algebra over arrays of any batch shape.

Conventions
-----------
* Quaternions are **scalar-first** ``(w, x, y, z)``, float64 arrays of shape ``(..., 4)``.
* The product is Hamilton's; rotations are **active**: ``rotate_vectors(q, v)`` is
  ``q ⊗ (0, v) ⊗ q*``, and ``multiply(p, q)`` applies ``q`` first, then ``p``.
* ``q`` and ``-q`` are the same rotation. Functions that *return* rotations return a
  canonical sign (see :func:`canonical`); functions that take rotations accept either sign.
* Angles are in radians. The *rotation angle* between ``p`` and ``q`` is
  ``2 arccos |<p, q>|`` in ``[0, pi]``.
* scipy's :class:`~scipy.spatial.transform.Rotation` is scalar-last; convert only through
  :func:`from_scipy` / :func:`to_scipy`. Every function taking a rotation also accepts a
  ``Rotation`` object. gtsam's ``Rot3`` converts through :func:`from_gtsam` / :func:`to_gtsam`.
"""

from __future__ import annotations

import numpy as np

from ._validation import as_finite_array, as_real_array, as_rng, as_shape
from .errors import missing_dependency

__all__ = [
    "UNIT_TOLERANCE",
    "as_quaternion",
    "normalize",
    "identity",
    "multiply",
    "hamilton_product",
    "conjugate",
    "inverse",
    "canonical",
    "dot",
    "angle",
    "to_matrix",
    "from_matrix",
    "from_axis_angle",
    "to_axis_angle",
    "from_rotvec",
    "to_rotvec",
    "exp",
    "log",
    "rotate_vectors",
    "left_matrix",
    "right_matrix",
    "from_scipy",
    "to_scipy",
    "from_gtsam",
    "to_gtsam",
    "random",
    "average",
    "slerp",
]

#: Largest deviation of ``|q|`` from 1 that :func:`as_quaternion` accepts.
UNIT_TOLERANCE = 1e-6
#: ``| |q|^2 - 1 |`` up to which a quaternion counts as unit to rounding and is not rescaled
#: (a rescaled quaternion lands within about 4 eps of 1).
_UNIT_ROUNDING = 8.0 * np.finfo(np.float64).eps


def _is_scipy_rotation(q) -> bool:
    try:
        from scipy.spatial.transform import Rotation
    except ImportError:  # pragma: no cover - scipy is a hard dependency
        return False
    return isinstance(q, Rotation)


def as_quaternion(q, name: str = "q") -> np.ndarray:
    """Validate unit quaternions and return them as a float64 array.

    Parameters
    ----------
    q : array_like of shape (..., 4) or scipy.spatial.transform.Rotation
        Scalar-first unit quaternions (either sign). A scipy ``Rotation`` is converted
        with :func:`from_scipy`.
    name : str
        Argument name used in error messages.

    Returns
    -------
    numpy.ndarray of shape (..., 4)
        The quaternions, rescaled to unit norm to remove rounding (the input must already
        be unit to within :data:`UNIT_TOLERANCE`). Quaternions already unit to rounding
        (``| |q|^2 - 1 | <= 8 eps``) are returned bit for bit, so validating a result again
        changes nothing (``as_quaternion(as_quaternion(q)) == as_quaternion(q)`` exactly).
        Signs are kept as given.

    Raises
    ------
    ValueError
        If the last axis is not of size 4, a value is not finite, or a norm differs from 1
        by more than :data:`UNIT_TOLERANCE` (use :func:`normalize` for raw 4-vectors).
    """
    arr, n2 = checked_with_norm2(q, name)
    # dividing by exactly 1 keeps the bits of quaternions that are already unit to rounding
    scale = np.where(np.abs(n2 - 1.0) <= _UNIT_ROUNDING, 1.0, np.sqrt(n2))
    return arr / scale[..., None]


def as_float_quaternion_array(q, name: str = "q") -> np.ndarray:
    """``q`` as a float64 array of shape (..., 4) (a scipy Rotation is converted); no norm check."""
    if _is_scipy_rotation(q):
        return from_scipy(q)
    arr = as_real_array(q, name)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got shape {arr.shape}")
    return arr


def check_unit_norm2(arr: np.ndarray, norm2: np.ndarray, name: str = "q") -> None:
    """Raise the errors of :func:`as_quaternion` given ``arr`` and its squared norms ``norm2``.

    Non-finite input makes ``norm2`` NaN or inf, which fails the same comparison, so one
    vectorised test covers both checks on the fast path.
    """
    if not np.all(np.abs(norm2 - 1.0) <= 2.0 * UNIT_TOLERANCE):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite (found NaN or inf)")
        worst = float(np.max(np.abs(np.sqrt(norm2) - 1.0)))
        if worst > UNIT_TOLERANCE:
            raise ValueError(
                f"{name} must be unit quaternions (|q| = 1 within {UNIT_TOLERANCE:g}); "
                f"largest deviation {worst:.3g}. Call quaternion.normalize first if intended."
            )


def checked_with_norm2(q, name: str = "q") -> tuple[np.ndarray, np.ndarray]:
    """Validate like :func:`as_quaternion` but skip the rescaling pass.

    For hot paths whose result is homogeneous in ``q`` (a quadratic form divided by
    ``|q|^2``, say), this saves a full copy of a large batch.

    Returns
    -------
    q : numpy.ndarray of shape (..., 4)
        The input as float64, *not* rescaled (unit to within :data:`UNIT_TOLERANCE`).
    norm2 : numpy.ndarray of shape (...)
        ``|q|^2``.
    """
    arr = as_float_quaternion_array(q, name)
    # one pass: |q|^2 is NaN/inf for non-finite input and fails the comparison
    n2 = np.einsum("...i,...i->...", arr, arr)
    check_unit_norm2(arr, n2, name)
    return arr, n2


def normalize(q) -> np.ndarray:
    """Scale 4-vectors to unit norm.

    Parameters
    ----------
    q : array_like of shape (..., 4)

    Returns
    -------
    numpy.ndarray of shape (..., 4)

    Raises
    ------
    ValueError
        On a non-finite value or a zero-norm vector.

    Notes
    -----
    Each vector is first divided by its largest absolute entry, so the norm neither
    overflows (``[1e300, 1e300, 0, 0]``) nor underflows (``[1e-300, 0, 0, 0]``).
    """
    arr = as_finite_array(q, "q", last_dim=4)
    scale = np.max(np.abs(arr), axis=-1, keepdims=True)
    if np.any(scale == 0.0):
        raise ValueError("q contains a zero-norm vector, which is not a rotation")
    arr = arr / scale
    return arr / np.linalg.norm(arr, axis=-1, keepdims=True)


def identity(shape=()) -> np.ndarray:
    """Identity quaternions ``(1, 0, 0, 0)`` of batch shape ``shape``."""
    shape = (shape,) if np.isscalar(shape) else tuple(shape)
    out = np.zeros(shape + (4,))
    out[..., 0] = 1.0
    return out


def hamilton_product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of float arrays of shape ``(..., 4)``, without validation.

    For internal loops whose inputs are already checked unit quaternions (public callers
    use :func:`multiply`, which validates and accepts scipy rotations). Batch shapes
    broadcast; the sign is the algebra's (not canonicalised).
    """
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


#: Former private name of :func:`hamilton_product`, kept while other modules move over.
_raw_multiply = hamilton_product


def multiply(p, q) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` (rotation ``q`` first, then ``p``), broadcast.

    Parameters
    ----------
    p, q : array_like of shape (..., 4) or Rotation
        Unit quaternions; batch shapes broadcast.

    Returns
    -------
    numpy.ndarray of shape (..., 4)
        The product, with the sign given by the algebra (not canonicalised), so that
        products chain exactly.
    """
    return hamilton_product(as_quaternion(p, "p"), as_quaternion(q, "q"))


def conjugate(q) -> np.ndarray:
    """Quaternion conjugate ``(w, -x, -y, -z)``; for unit quaternions the inverse."""
    q = as_quaternion(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inverse = conjugate


def canonical(q) -> np.ndarray:
    """Return the canonical sign of each rotation.

    The canonical representative has ``w > 0``; when ``w == 0`` the first non-zero of
    ``x, y, z`` is made positive. ``canonical(q) == canonical(-q)`` exactly.

    Parameters
    ----------
    q : array_like of shape (..., 4) or Rotation

    Returns
    -------
    numpy.ndarray of shape (..., 4)
    """
    q = as_quaternion(q)
    return _canonical_sign(q)


def _canonical_sign(q: np.ndarray) -> np.ndarray:
    nonzero = q != 0.0
    first = np.argmax(nonzero, axis=-1)
    lead = np.take_along_axis(q, first[..., None], axis=-1)
    return np.where(lead < 0.0, -q, q)


def dot(p, q) -> np.ndarray:
    """Inner product ``<p, q>`` of 4-vectors, broadcast, shape ``(...)``."""
    return np.sum(as_quaternion(p, "p") * as_quaternion(q, "q"), axis=-1)


def angle(p, q) -> np.ndarray:
    """Rotation angle between rotations ``p`` and ``q``.

    Parameters
    ----------
    p, q : array_like of shape (..., 4) or Rotation

    Returns
    -------
    numpy.ndarray of shape (...)
        ``2 arccos |<p, q>|`` in radians, in ``[0, pi]``, sign-invariant. Computed as
        ``2 atan2(|p* ⊗ q|_vec, |<p, q>|)`` for accuracy at small angles.
    """
    p = as_quaternion(p, "p")
    q = as_quaternion(q, "q")
    rel = hamilton_product(p * np.array([1.0, -1.0, -1.0, -1.0]), q)
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))


def to_matrix(q) -> np.ndarray:
    """Rotation matrices of shape ``(..., 3, 3)`` (active: ``R @ v`` rotates ``v``)."""
    q = as_quaternion(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_matrix(matrix, atol: float = 1e-6) -> np.ndarray:
    """Quaternions (canonical sign) from rotation matrices of shape ``(..., 3, 3)``.

    Uses the eigen-free branch selection of Shepperd's method, vectorised.

    Raises
    ------
    ValueError
        If a matrix is not orthogonal with determinant +1 to within ``atol``.
    """
    R = as_finite_array(matrix, "matrix", ndim_min=2)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"matrix must have shape (..., 3, 3), got {R.shape}")
    eye = np.eye(3)
    if np.any(np.abs(R @ np.swapaxes(R, -1, -2) - eye) > atol) or np.any(
        np.abs(np.linalg.det(R) - 1.0) > atol
    ):
        raise ValueError("matrix must be a rotation matrix (orthogonal with determinant +1)")
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack([1 + trace, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1),
            np.stack([R[..., 2, 1] - R[..., 1, 2], 1 + m00 - m11 - m22, R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
            np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0], 1 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]], -1),
            np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1], 1 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )
    diag = np.stack([trace, m00, m11, m22], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return _canonical_sign(q)


def from_axis_angle(axis, angle) -> np.ndarray:
    """Quaternions for rotations by ``angle`` (radians) about ``axis``.

    Parameters
    ----------
    axis : array_like of shape (..., 3)
        Rotation axes; normalised here (a zero axis raises).
    angle : array_like of shape (...)
        Angles in radians; broadcast against ``axis``.

    Returns
    -------
    numpy.ndarray of shape (..., 4)
        ``(cos(a/2), sin(a/2) n)``; the sign is not canonicalised, so angles beyond
        ``pi`` keep their meaning along a path.
    """
    axis = as_finite_array(axis, "axis", last_dim=3)
    # scaled by the largest entry first, so the norm neither overflows nor underflows
    top = np.max(np.abs(axis), axis=-1, keepdims=True)
    if np.any(top == 0.0):
        raise ValueError("axis must be non-zero")
    axis = axis / top
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = as_finite_array(angle, "angle")[..., None]
    half = 0.5 * angle
    vec = np.sin(half) * (axis / norm)
    scalar = np.broadcast_to(np.cos(half), vec.shape[:-1] + (1,))
    return np.concatenate([scalar, vec], axis=-1)


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """Axes ``(..., 3)`` and angles ``(...)`` in ``[0, pi]``; the identity gets axis ``(1, 0, 0)``."""
    v = to_rotvec(q)
    ang = np.linalg.norm(v, axis=-1)
    safe = np.where(ang > 0, ang, 1.0)[..., None]
    axis = np.where(ang[..., None] > 0, v / safe, np.array([1.0, 0.0, 0.0]))
    return axis, ang


def from_rotvec(rotvec) -> np.ndarray:
    """Quaternions from rotation vectors (axis times angle, radians), shape ``(..., 3)``.

    The exponential map ``exp(v) = (cos(|v|/2), sin(|v|/2) v/|v|)``; accurate near zero.
    """
    v = as_finite_array(rotvec, "rotvec", last_dim=3)
    with np.errstate(over="ignore"):
        theta = np.linalg.norm(v, axis=-1, keepdims=True)
    if not np.all(np.isfinite(theta)):
        raise ValueError("rotvec must have a finite norm (an angle below about 1e308 radians)")
    half = 0.5 * theta
    # sin(t/2)/t with a series below 1e-4 rad
    small = theta < 1e-4
    scale = np.where(small, 0.5 - theta**2 / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    return np.concatenate([np.cos(half), scale * v], axis=-1)


def to_rotvec(q) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` with norm (the rotation angle) in ``[0, pi]``.

    The logarithm map of the canonical-sign quaternion; sign-invariant.
    """
    q = _canonical_sign(as_quaternion(q))
    vec = q[..., 1:]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    theta = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-8
    scale = np.where(small, 2.0 / np.maximum(q[..., :1], 1e-300), theta / np.where(small, 1.0, s))
    return scale * vec


exp = from_rotvec
log = to_rotvec


def rotate_vectors(q, v) -> np.ndarray:
    """Rotate 3-vectors ``v`` (..., 3) by ``q`` (..., 4): ``q ⊗ (0, v) ⊗ q*``, broadcast."""
    R = to_matrix(q)
    v = as_finite_array(v, "v", last_dim=3)
    return np.einsum("...ij,...j->...i", R, v)


def left_matrix(p) -> np.ndarray:
    """4x4 matrices ``L(p)`` with ``p ⊗ q = L(p) @ q``; orthogonal for unit ``p``."""
    p = as_quaternion(p, "p")
    if p.shape == (4,):  # one quaternion: from floats (a tenth of the cost of the stacks)
        w, x, y, z = p.tolist()
        return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])
    w, x, y, z = np.moveaxis(p, -1, 0)
    return np.stack(
        [
            np.stack([w, -x, -y, -z], -1),
            np.stack([x, w, -z, y], -1),
            np.stack([y, z, w, -x], -1),
            np.stack([z, -y, x, w], -1),
        ],
        axis=-2,
    )


def right_matrix(q) -> np.ndarray:
    """4x4 matrices ``R(q)`` with ``p ⊗ q = R(q) @ p``; orthogonal for unit ``q``."""
    q = as_quaternion(q)
    if q.shape == (4,):  # one quaternion: from floats (a tenth of the cost of the stacks)
        w, x, y, z = q.tolist()
        return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([w, -x, -y, -z], -1),
            np.stack([x, w, z, -y], -1),
            np.stack([y, -z, w, x], -1),
            np.stack([z, y, -x, w], -1),
        ],
        axis=-2,
    )


def from_scipy(rotation) -> np.ndarray:
    """Scalar-first canonical quaternions from a scipy ``Rotation`` (single or stacked)."""
    if not _is_scipy_rotation(rotation):
        raise TypeError(f"rotation must be a scipy.spatial.transform.Rotation, got {type(rotation).__name__}")
    xyzw = rotation.as_quat()
    return _canonical_sign(np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1))


def to_scipy(q):
    """A scipy ``Rotation`` from scalar-first quaternions ``(..., 4)`` (batch flattened to 1-D if >1-D)."""
    from scipy.spatial.transform import Rotation

    q = as_quaternion(q)
    xyzw = np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
    if xyzw.ndim > 2:
        xyzw = xyzw.reshape(-1, 4)
    return Rotation.from_quat(xyzw)


def from_gtsam(rot3) -> np.ndarray:
    """Canonical scalar-first quaternions from a ``gtsam.Rot3`` or a sequence of them.

    Returns shape ``(4,)`` for one ``Rot3`` and ``(n, 4)`` for a sequence.
    """
    with missing_dependency("orienttrack.quaternion.from_gtsam"):
        import gtsam
    if isinstance(rot3, gtsam.Rot3):
        return from_matrix(rot3.matrix())
    items = list(rot3)
    if not all(isinstance(r, gtsam.Rot3) for r in items):
        raise TypeError("rot3 must be a gtsam.Rot3 or a sequence of gtsam.Rot3")
    if not items:
        return np.zeros((0, 4))
    return from_matrix(np.stack([r.matrix() for r in items]))


def to_gtsam(q):
    """``gtsam.Rot3`` for one quaternion ``(4,)``, or a list of them for ``(n, 4)``."""
    with missing_dependency("orienttrack.quaternion.to_gtsam"):
        import gtsam
    q = as_quaternion(q)
    if q.ndim == 1:
        return gtsam.Rot3.Quaternion(*q)
    return [gtsam.Rot3.Quaternion(*row) for row in q.reshape(-1, 4)]


def random(n=None, rng=None) -> np.ndarray:
    """Uniformly distributed random rotations (Haar measure), canonical sign.

    Parameters
    ----------
    n : None, int or tuple of int
        Batch shape (integers ``>= 0``); ``None`` returns a single quaternion of shape ``(4,)``.
    rng : None, int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of shape ``n + (4,)``

    Raises
    ------
    TypeError
        If ``n`` is not None, an integer or a tuple of integers (``1.5``, ``"3"``, ``True``).
    ValueError
        If a size is negative.
    """
    shape = as_shape(n, "n")
    gen = as_rng(rng)
    g = gen.standard_normal(shape + (4,))
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    return _canonical_sign(g / norm)


def average(q, weights=None) -> np.ndarray:
    """Sign-invariant weighted mean rotation over the second-to-last axis.

    The principal eigenvector of the weighted scatter matrix ``Σ w_i q_i q_iᵀ`` (the
    maximum-likelihood mode of a Bingham fitted to the points).

    Parameters
    ----------
    q : array_like of shape (..., n, 4), ``n >= 1``
    weights : array_like of shape (..., n), optional
        Non-negative weights (not all zero); uniform when omitted.

    Raises
    ------
    ValueError
        If ``n == 0``, or the weights are negative or sum to zero.

    Returns
    -------
    numpy.ndarray of shape (..., 4), canonical sign.
    """
    q = as_quaternion(q)
    if q.ndim < 2:
        raise ValueError(f"q must have shape (..., n, 4), got {q.shape}")
    if q.shape[-2] == 0:
        raise ValueError(f"q must hold at least one rotation to average, got shape {q.shape}")
    if weights is None:
        w = np.ones(q.shape[:-1])
    else:
        w = as_finite_array(weights, "weights")
        if w.shape != q.shape[:-1]:
            try:
                w = np.broadcast_to(w, q.shape[:-1])
            except ValueError:
                raise ValueError(
                    f"weights must have shape {q.shape[:-1]} (or broadcast to it), got {w.shape}"
                ) from None
        if np.any(w < 0) or np.any(np.max(w, axis=-1) <= 0):
            raise ValueError("weights must be non-negative with a positive sum")
        # the eigenvector does not depend on the weights' scale: divide by the largest so that
        # the scatter matrix cannot overflow
        w = w / np.max(w, axis=-1, keepdims=True)
    scatter = np.einsum("...n,...ni,...nj->...ij", w, q, q)
    _, vecs = np.linalg.eigh(scatter)
    return _canonical_sign(vecs[..., :, -1])


def slerp(p, q, t) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc from ``p`` (t=0) to ``q`` (t=1).

    Parameters
    ----------
    p, q : array_like of shape (..., 4)
    t : array_like of shape (...)
        Interpolation parameter, broadcast; values outside [0, 1] extrapolate.

    Returns
    -------
    numpy.ndarray of shape (..., 4), canonical sign.
    """
    p = as_quaternion(p, "p")
    q = as_quaternion(q, "q")
    t = as_finite_array(t, "t")[..., None]
    d = np.sum(p * q, axis=-1, keepdims=True)
    q = np.where(d < 0, -q, q)
    d = np.abs(d)
    omega = np.arccos(np.clip(d, -1.0, 1.0))
    so = np.sin(omega)
    near = so < 1e-9
    safe = np.where(near, 1.0, so)
    a = np.where(near, 1.0 - t, np.sin((1.0 - t) * omega) / safe)
    b = np.where(near, t, np.sin(t * omega) / safe)
    out = a * p + b * q
    return _canonical_sign(out / np.linalg.norm(out, axis=-1, keepdims=True))
