"""Coordinates of rotations for plotting: rotation vectors, swing-twist, Mollweide."""

from __future__ import annotations


import numpy as np

from .. import quaternion as Q
from .common import unit_axis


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
    a = unit_axis(axis)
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
