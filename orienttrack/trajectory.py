"""Smooth random ground-truth orientation trajectories.

The model shared by the synthetic videos (:mod:`orienttrack.data.videos`) and the
filters' simulator. The angular velocity is a discrete Ornstein-Uhlenbeck (AR(1))
process in the **body frame**:

.. math::

    \\omega_0 \\sim N(0, \\sigma^2 I_3), \\qquad
    \\omega_{t+1} = \\rho\\, \\omega_t + \\sqrt{1 - \\rho^2}\\, \\sigma\\, \\varepsilon_t,
    \\quad \\varepsilon_t \\sim N(0, I_3),

so every :math:`\\omega_t` has the stationary law :math:`N(0, \\sigma^2 I_3)` and
consecutive velocities have correlation :math:`\\rho` (``smoothness``). The
orientation integrates it on the right:

.. math::

    \\Delta_t = \\exp(\\omega_t), \\qquad q_{t+1} = q_t \\otimes \\Delta_t ,

where :math:`\\exp` maps a rotation vector (radians per frame) to a unit quaternion.
:math:`\\sigma` is set so that the mean rotation per frame
:math:`E\\lvert\\omega_t\\rvert = \\sigma \\sqrt{8/\\pi}` equals ``angular_speed``.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively
(the object-to-camera rotation in the videos).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from . import quaternion as quat
from ._validation import as_real_array, as_rng

__all__ = ["Trajectory", "random_trajectory", "integrate_angular_velocities", "speed_to_sigma"]


def speed_to_sigma(angular_speed: float) -> float:
    """Per-axis standard deviation giving a mean rotation of ``angular_speed`` per frame.

    Parameters
    ----------
    angular_speed : float
        Mean rotation angle per frame, radians.

    Returns
    -------
    float
        :math:`\\sigma = \\text{angular\\_speed} / \\sqrt{8/\\pi}` (radians per frame
        per axis), since :math:`E\\lvert\\omega\\rvert = \\sigma\\sqrt{8/\\pi}` for
        :math:`\\omega \\sim N(0, \\sigma^2 I_3)`.
    """
    return float(angular_speed) / np.sqrt(8.0 / np.pi)


@dataclass(frozen=True)
class Trajectory:
    """A sampled orientation trajectory.

    Attributes
    ----------
    quaternions : ndarray, shape (T, 4)
        Orientations ``q_t`` (scalar-first). Signs are kept continuous along the
        trajectory (not canonicalised) so that ``q[t+1] == q[t] ⊗ deltas[t]`` holds
        exactly as arrays.
    deltas : ndarray, shape (T-1, 4)
        Body-frame increments ``Δ_t = exp(ω_t)``, canonical sign (``w >= 0``).
    angular_velocities : ndarray, shape (T-1, 3)
        Body-frame rotation vectors ``ω_t``, radians per frame.
    angular_speed : float
        Mean rotation per frame the trajectory was drawn with, radians.
    smoothness : float
        AR(1) coefficient ``ρ`` of the angular velocity.
    """

    quaternions: np.ndarray
    deltas: np.ndarray
    angular_velocities: np.ndarray
    angular_speed: float
    smoothness: float

    def __len__(self) -> int:
        return int(self.quaternions.shape[0])

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return len(self)

    @property
    def sigma(self) -> float:
        """Per-axis stationary standard deviation of ``ω_t``, radians per frame."""
        return speed_to_sigma(self.angular_speed)


def integrate_angular_velocities(start, angular_velocities) -> tuple[np.ndarray, np.ndarray]:
    """Integrate body-frame rotation vectors: ``q[t+1] = q[t] ⊗ exp(ω_t)``.

    Parameters
    ----------
    start : array_like, shape (4,)
        Initial unit quaternion ``q_0`` (scalar-first; either sign).
    angular_velocities : array_like, shape (T-1, 3)
        Rotation vectors ``ω_t`` in radians per frame, body frame.

    Returns
    -------
    quaternions : ndarray, shape (T, 4)
        The orientations, sign-continuous starting from ``start`` as given.
    deltas : ndarray, shape (T-1, 4)
        The increments ``exp(ω_t)``.
    """
    q0 = quat.as_quaternion(start, name="start")
    if q0.shape != (4,):
        raise ValueError(f"start must be a single quaternion of shape (4,), got shape {q0.shape}")
    w = as_real_array(angular_velocities, "angular_velocities")
    if w.ndim != 2 or w.shape[1] != 3:
        raise ValueError(f"angular_velocities must have shape (T-1, 3), got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("angular_velocities must be finite")
    deltas = quat.from_rotvec(w) if len(w) else np.zeros((0, 4))
    qs = np.empty((len(w) + 1, 4))
    qs[0] = q0
    for t in range(len(w)):  # a recursion: each step needs the previous one
        qs[t + 1] = quat.hamilton_product(qs[t], deltas[t])
    return qs, deltas


def random_trajectory(
    n_frames: int,
    rng=None,
    angular_speed: float = 0.05,
    smoothness: float = 0.9,
    start=None,
) -> Trajectory:
    """Draw a smooth random trajectory with an AR(1) body-frame angular velocity.

    Parameters
    ----------
    n_frames : int
        Number of frames ``T >= 1``.
    rng : None, int or numpy.random.Generator
        Randomness source; the same seed gives the same trajectory.
    angular_speed : float
        Mean rotation per frame, radians (default 0.05 rad, about 2.9 degrees).
        ``0`` gives a constant orientation.
    smoothness : float
        AR(1) coefficient ``ρ`` in ``[0, 1)`` of the angular velocity (0: independent
        increments, a random walk on SO(3); close to 1: nearly constant spin).
    start : array_like, shape (4,), optional
        Initial orientation; uniformly random if omitted (drawn first from ``rng``).

    Returns
    -------
    Trajectory
        ``quaternions`` (T, 4), ``deltas`` (T-1, 4) with ``q[t+1] = q[t] ⊗ deltas[t]``
        and ``angular_velocities`` (T-1, 3) in radians per frame.

    Raises
    ------
    ValueError
        For ``n_frames < 1``, a negative or non-finite ``angular_speed``, ``smoothness``
        outside ``[0, 1)`` or an invalid ``start``.
    """
    if not isinstance(n_frames, (numbers.Integral, np.integer)) or isinstance(n_frames, bool):
        raise TypeError(f"n_frames must be an int, got {type(n_frames).__name__}")
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    if not np.isfinite(angular_speed) or angular_speed < 0:
        raise ValueError(f"angular_speed must be a finite number >= 0 (rad/frame), got {angular_speed}")
    if not np.isfinite(smoothness) or not 0.0 <= smoothness < 1.0:
        raise ValueError(f"smoothness must lie in [0, 1), got {smoothness}")
    gen = as_rng(rng)
    q0 = quat.random(rng=gen) if start is None else quat.as_quaternion(start, name="start")
    if q0.shape != (4,):
        raise ValueError(f"start must be a single quaternion of shape (4,), got shape {q0.shape}")
    sigma = speed_to_sigma(angular_speed)
    eps = gen.standard_normal((max(n_frames - 1, 0), 3))
    omegas = np.empty_like(eps)
    if len(eps):
        omegas[0] = sigma * eps[0]
        innov = np.sqrt(1.0 - smoothness**2) * sigma
        for t in range(1, len(eps)):
            omegas[t] = smoothness * omegas[t - 1] + innov * eps[t]
    qs, deltas = integrate_angular_velocities(q0, omegas)
    return Trajectory(
        quaternions=qs,
        deltas=deltas,
        angular_velocities=omegas,
        angular_speed=float(angular_speed),
        smoothness=float(smoothness),
    )
