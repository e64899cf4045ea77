"""Bingham distributions built from measurement parameters.

Three constructions, each exact or with its approximation stated:

* :func:`direction_bingham` — a body-frame unit vector ``b`` observed against a known world
  vector ``w`` with a von Mises–Fisher error of concentration ``kappa``. With ``q``
  body-to-world (``v_world = q ⊗ v_body ⊗ q*``), ``w · R(q) b = qᵀ K q`` with Davenport's
  matrix ``K`` (eigenvalues ``(-1, -1, 1, 1)``), so the likelihood ``exp(kappa w · R(q) b)``
  is *exactly* the Bingham girdle with ``M`` = eigenvectors of ``K`` and
  ``Z = (-2 kappa, -2 kappa, 0, 0)``: every rotation about ``w`` of a rotation that maps
  ``b`` onto ``w`` is equally likely.
* :func:`directions_bingham` — several weighted vector pairs (Wahba's problem): the
  likelihood is the product of the girdles, exactly the Bingham with exponent
  ``Σ_i kappa_i K_i``. Two non-parallel pairs give a full-orientation (TRIAD-like)
  measurement.
* :func:`tangent_bingham` — the Bingham whose log density near its mode ``q0`` equals the
  Gaussian ``-½ δθᵀ Λ δθ`` of the rotation-vector error ``δθ`` (``q = exp(δθ) ⊗ q0`` in
  the world frame, ``q = q0 ⊗ exp(δθ)`` in the body frame) for an information matrix
  ``Λ`` (zero eigenvalues allowed: flat directions, e.g. an unobserved heading). With
  ``m_i`` the unit quaternions along ``δθ_i`` (``m_i · q ≈ δθ_i / 2``) the exponent is
  ``A = -2 Σ_ij Λ_ij m_i m_jᵀ``: principal axes ``m V``, ``Z = -2 λ`` for ``Λ = V diag(λ) Vᵀ``.
  The isotropic case is ``Λ = (1/σ²) I``, ``kappa = 2/σ²``: the rotation-vector error
  variance of :class:`~orienttrack.distributions.IsotropicBingham` is ``2/kappa`` per axis
  (from ``(μ·q)² = cos²(θ/2) ≈ 1 - θ²/4``), exact in the concentrated limit.

Units: a direction's tangent standard deviation ``std`` is in radians and gives
``kappa = 1/std²`` (the von Mises–Fisher tangent components have variance ``1/kappa``
for large ``kappa``).
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array, as_real_array

__all__ = ["davenport_matrix", "direction_bingham", "directions_bingham", "tangent_bingham",
           "concentration_from_std"]

_UNIT_TOL = 1e-6


def _unit_vectors(v, name: str) -> np.ndarray:
    v = as_finite_array(v, name, last_dim=3)
    n = np.linalg.norm(v, axis=-1)
    if np.any(np.abs(n - 1.0) > _UNIT_TOL):
        bad = float(n.reshape(-1)[np.argmax(np.abs(n - 1.0).reshape(-1))])
        raise ValueError(f"{name} must be unit vectors (norm 1 within {_UNIT_TOL:g}), got norm {bad:.6g}")
    return v


def concentration_from_std(std, name: str = "std") -> np.ndarray:
    """von Mises–Fisher concentration ``1/std²`` of a direction with tangent std ``std`` (radians, > 0)."""
    s = as_finite_array(std, name)
    if np.any(s <= 0):
        raise ValueError(f"{name} must be positive (radians), got {s.min():.6g}")
    return 1.0 / (s * s)


def davenport_matrix(body, world) -> np.ndarray:
    """Davenport's ``K`` with ``qᵀ K q = w · R(q) b`` for body-to-world ``q``.

    Parameters
    ----------
    body, world : array_like of shape (..., 3)
        Vectors ``b`` and ``w`` (not checked for unit norm here; ``K`` is bilinear in them).

    Returns
    -------
    numpy.ndarray of shape (..., 4, 4)
        ``K = [[σ, zᵀ], [z, S - σ I]]`` with ``B = w bᵀ``, ``S = B + Bᵀ``, ``σ = tr B``,
        ``z = b × w``; for unit vectors its eigenvalues are ``(-1, -1, 1, 1)``.
    """
    b = as_real_array(body, "body")
    w = as_real_array(world, "world")
    B = w[..., :, None] * b[..., None, :]
    sigma = np.einsum("...ii->...", B)
    z = np.cross(b, w)
    K = np.empty(np.broadcast_shapes(b.shape, w.shape)[:-1] + (4, 4))
    K[..., 0, 0] = sigma
    K[..., 0, 1:] = z
    K[..., 1:, 0] = z
    K[..., 1:, 1:] = B + np.swapaxes(B, -1, -2) - sigma[..., None, None] * np.eye(3)
    return K


def _bingham_from_exponent(A):
    from .bingham import Bingham

    A = 0.5 * (A + A.T)
    Z, M = np.linalg.eigh(A)
    return Bingham(M, Z)


def direction_bingham(body, world, std):
    """The exact Bingham girdle of one direction measurement.

    Parameters
    ----------
    body : array_like of shape (3,)
        Measured direction in the body frame (unit).
    world : array_like of shape (3,)
        The known direction it measures, in the world frame (unit), e.g. up ``(0, 0, 1)``
        for an accelerometer at rest.
    std : float
        Tangent standard deviation of the measured direction, radians (> 0);
        ``kappa = 1/std²``.

    Returns
    -------
    Bingham
        Likelihood ``∝ exp(kappa w · R(q) b)``: ``Z = (-2 kappa, -2 kappa, 0, 0)``.
    """
    b = _unit_vectors(body, "body")
    w = _unit_vectors(world, "world")
    if b.shape != (3,) or w.shape != (3,):
        raise ValueError(f"body and world must have shape (3,), got {b.shape} and {w.shape}")
    kappa = float(concentration_from_std(std))
    from .bingham import Bingham

    # eigenvalues of K are exactly (-1, -1, 1, 1): keep its eigenvectors, set Z exactly
    M = np.linalg.eigh(davenport_matrix(b, w))[1]
    return Bingham(M, np.array([-2.0 * kappa, -2.0 * kappa, 0.0, 0.0]))


def directions_bingham(body, world, std):
    """Product of several direction girdles (Wahba's problem): exact.

    Parameters
    ----------
    body, world : array_like of shape (n, 3)
        Unit vector pairs: ``body[i]`` measures ``world[i]``.
    std : float or array_like of shape (n,)
        Tangent standard deviation of each measured direction, radians (> 0).

    Returns
    -------
    Bingham
        Exponent ``Σ_i K_i / std_i²``; its mode solves Wahba's problem with weights
        ``1/std_i²``. Two or more non-parallel pairs determine the full orientation.
    """
    b = _unit_vectors(body, "body")
    w = _unit_vectors(world, "world")
    if b.ndim != 2 or b.shape != w.shape or len(b) == 0:
        raise ValueError(f"body and world must have the same shape (n, 3) with n >= 1, got {b.shape} and {w.shape}")
    kappa = np.broadcast_to(concentration_from_std(std), (len(b),)) if np.ndim(std) == 0 else \
        concentration_from_std(std)
    if kappa.shape != (len(b),):
        raise ValueError(f"std must be a scalar or have shape ({len(b)},), got {np.shape(std)}")
    A = np.einsum("n,nij->ij", kappa, davenport_matrix(b, w))
    return _bingham_from_exponent(A)


def tangent_bingham(mode, information, frame: str = "world"):
    """Bingham matching a tangent Gaussian of the rotation-vector error about ``mode``.

    Parameters
    ----------
    mode : array_like of shape (4,) or Rotation
        The mode ``q0`` (either sign).
    information : array_like of shape (3, 3)
        Symmetric positive semi-definite information matrix ``Λ`` (inverse covariance,
        radians⁻²) of ``δθ``; zero eigenvalues give flat (girdle) directions.
    frame : {"world", "body"}
        ``q = exp(δθ) ⊗ q0`` (world) or ``q = q0 ⊗ exp(δθ)`` (body).

    Returns
    -------
    Bingham
        ``log p(q) = -½ δθᵀ Λ δθ + const`` to second order in ``δθ``.
    """
    from .bingham import Bingham

    q0 = Q.canonical(Q.as_quaternion(mode, "mode"))
    if q0.shape != (4,):
        raise ValueError(f"mode must have shape (4,), got {q0.shape}")
    L = as_finite_array(information, "information")
    if L.shape != (3, 3):
        raise ValueError(f"information must have shape (3, 3), got {L.shape}")
    if np.max(np.abs(L - L.T)) > 1e-8 * max(1.0, float(np.abs(L).max())):
        raise ValueError("information must be symmetric")
    lam, V = np.linalg.eigh(0.5 * (L + L.T))
    if lam[0] < -1e-8 * max(1.0, float(lam[-1])):
        raise ValueError(f"information must be positive semi-definite, got eigenvalue {lam[0]:.6g}")
    lam = np.maximum(lam, 0.0)
    if frame == "world":
        T = Q.right_matrix(q0)  # m_i = e_i ⊗ q0
    elif frame == "body":
        T = Q.left_matrix(q0)  # m_i = q0 ⊗ e_i
    else:
        raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
    axes = T[:, 1:] @ V
    M = np.column_stack([axes, q0])
    Z = np.concatenate([-2.0 * lam, [0.0]])
    return Bingham(M, Z)


def isotropic_concentration_from_std(std) -> float:
    """``kappa = 2/std²`` for a per-axis rotation-vector standard deviation ``std`` (radians > 0)."""
    try:
        s = float(std)
    except (TypeError, ValueError):
        raise TypeError(f"std must be a real number (radians), got {type(std).__name__}") from None
    if not math.isfinite(s) or s <= 0:
        raise ValueError(f"std must be finite and > 0 (radians), got {s}")
    return 2.0 / (s * s)
