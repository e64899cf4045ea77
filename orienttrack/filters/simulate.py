"""Seeded simulator of tracking sequences: ground truth, odometry and per-frame measurements.

A sequence is

* a ground-truth trajectory from :func:`orienttrack.trajectory.random_trajectory` (smooth
  random body-frame angular velocity), ``q_{t+1} = q_t ⊗ Δ_t``;
* odometry ``delta_t = Δ_t ⊗ w_t⁻¹`` with ``w_t ~ IsotropicBingham(identity, motion_kappa)``,
  so that ``q_{t+1} = q_t ⊗ delta_t ⊗ w_t`` holds exactly: the filters' body-frame motion
  model with ``noise = IsotropicBingham(identity, motion_kappa)`` is the true model;
* one measurement per frame, a distribution over the orientation used as the likelihood
  ``p(z | q)``: an estimate ``z_t`` is drawn around the truth with a per-frame
  concentration ``kappa_t`` (log-uniform in ``kappa_range``) and reported as the
  distribution centred on ``z_t`` with that concentration. For the isotropic model this is
  ``IsotropicBingham(z_t, kappa_t)``; its density in ``q`` is exactly ``p(z_t | q)``, so
  the per-frame distributions are calibrated;
* a fraction ``missing_rate`` of frames with no measurement (``None``) and a fraction
  ``outlier_rate`` whose estimate is a uniformly random rotation (reported with the same
  confidence as a good frame);
* for a symmetric object (a finite group ``G`` acting on the right), the estimate is drawn
  around ``q_t ⊗ g`` for a random ``g ∈ G``: the measurement lands on any of the
  symmetric modes.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import quaternion as Q
from .._validation import as_positive_int, as_rng
from ..distributions.bingham import Bingham, IsotropicBingham
from ..trajectory import random_trajectory

__all__ = ["SimulatedSequence", "simulate_sequence", "likelihood_of", "anisotropic_noise"]

_MODELS = ("isotropic", "anisotropic")


@dataclass(frozen=True)
class SimulatedSequence:
    """A simulated tracking sequence (see :func:`simulate_sequence`).

    Attributes
    ----------
    truth : numpy.ndarray of shape (T, 4)
        Ground-truth orientations.
    deltas : numpy.ndarray of shape (T - 1, 4)
        Odometry handed to the filters, ``q_{t+1} = q_t ⊗ deltas[t] ⊗ w_t``.
    true_deltas : numpy.ndarray of shape (T - 1, 4)
        The exact increments ``q_t⁻¹ ⊗ q_{t+1}``.
    measurements : list of Distribution or None
        One likelihood per frame (``None``: missing).
    estimates : numpy.ndarray of shape (T, 4)
        The centres ``z_t`` of the measurements (NaN rows for missing frames).
    kappas : numpy.ndarray of shape (T,)
        Per-frame concentrations (largest concentration for the anisotropic model).
    missing, outliers : numpy.ndarray of bool, shape (T,)
    modes : numpy.ndarray of int, shape (T,)
        Index of the symmetry element the estimate was drawn around (0: identity).
    motion_noise : IsotropicBingham
        The true process noise ``w_t``.
    symmetry : FiniteSymmetry or None
    """

    truth: np.ndarray
    deltas: np.ndarray
    true_deltas: np.ndarray
    measurements: list
    estimates: np.ndarray
    kappas: np.ndarray
    missing: np.ndarray
    outliers: np.ndarray
    modes: np.ndarray
    motion_noise: IsotropicBingham
    symmetry: object = field(default=None)

    def __len__(self) -> int:
        return int(self.truth.shape[0])

    def symmetrized_measurements(self) -> list:
        """Each measurement as the equal mixture over the symmetry group's copies (``None`` kept)."""
        from ..symmetry import symmetrize

        return [None if m is None else symmetrize(m, self.symmetry) for m in self.measurements]


def anisotropic_noise(kappa, rng=None) -> Bingham:
    """Bingham noise about the identity with random anisotropic axes.

    Concentrations ``-kappa · (1, r1, r2)`` with ``r ~ U(0.1, 1)`` along random orthonormal
    tangent directions (the columns of a random rotation matrix); mode the identity.
    """
    rng = as_rng(rng)
    R = Q.to_matrix(Q.random(rng=rng))
    axes = np.zeros((4, 4))
    axes[0, 3] = 1.0  # mode: identity
    axes[1:, :3] = R
    Zv = -kappa * np.array([1.0, rng.uniform(0.1, 1.0), rng.uniform(0.1, 1.0), 0.0])
    return Bingham(axes, Zv)


def likelihood_of(z, noise: Bingham) -> Bingham:
    """The likelihood ``q -> p_V(q⁻¹ ⊗ z)`` of the measurement model ``z = q ⊗ v``, ``v ~ noise``.

    As a function of ``q`` it is the Bingham with axes ``z ⊗ m_i*`` (``m_i`` the noise
    axes) and the noise's concentrations (the measurement model of libDirectional's and
    pyrecest's ``update_identity``).
    """
    z = Q.as_quaternion(z, "z")
    cols = Q.multiply(z, Q.conjugate(noise.M.T)).T
    return Bingham(cols, noise.Z)


def simulate_sequence(n_frames: int = 100, rng=None, *, angular_speed: float = 0.05,
                      smoothness: float = 0.9, kappa_range=(20.0, 200.0), motion_kappa: float = 400.0,
                      missing_rate: float = 0.05, outlier_rate: float = 0.05, symmetry=None,
                      model: str = "isotropic") -> SimulatedSequence:
    """Simulate a tracking sequence.

    Parameters
    ----------
    n_frames : int
        Number of frames ``T``.
    rng : None, int or numpy.random.Generator
        Same seed, same sequence.
    angular_speed : float
        Mean rotation per frame of the truth, radians.
    smoothness : float
        AR(1) coefficient of the angular velocity, in ``[0, 1)``.
    kappa_range : (float, float)
        Per-frame measurement concentrations, log-uniform in ``[lo, hi]``, ``0 < lo <= hi``
        (``kappa`` 20 is a per-axis error std of about 18 degrees, 200 about 5.7).
    motion_kappa : float
        Concentration of the odometry noise ``w_t`` (> 0).
    missing_rate, outlier_rate : float
        Probabilities in ``[0, 1]`` that a frame is missing or an outlier (exclusive; a
        frame is an outlier only if present). The first frame is never missing.
    symmetry : FiniteSymmetry, optional
        Object symmetry; measurements land on random symmetric modes.
    model : {"isotropic", "anisotropic"}
        Measurement noise: isotropic Bingham, or Bingham with random anisotropic axes.

    Returns
    -------
    SimulatedSequence
    """
    n_frames = as_positive_int(n_frames, "n_frames")
    gen = as_rng(rng)
    lo, hi = (float(v) for v in kappa_range)
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise ValueError(f"kappa_range must be (lo, hi) with 0 < lo <= hi, got {kappa_range!r}")
    if not (math.isfinite(motion_kappa) and motion_kappa > 0):
        raise ValueError(f"motion_kappa must be a finite number > 0, got {motion_kappa!r}")
    for name, r in (("missing_rate", missing_rate), ("outlier_rate", outlier_rate)):
        if not (0.0 <= r <= 1.0):
            raise ValueError(f"{name} must lie in [0, 1], got {r!r}")
    if model not in _MODELS:
        raise ValueError(f"model must be one of {_MODELS}, got {model!r}")
    if symmetry is not None:
        from ..symmetry import FiniteSymmetry

        if not isinstance(symmetry, FiniteSymmetry):
            raise TypeError(f"symmetry must be a FiniteSymmetry or None, got {type(symmetry).__name__}")

    traj = random_trajectory(n_frames, rng=gen, angular_speed=angular_speed, smoothness=smoothness)
    truth = Q.canonical(traj.quaternions)
    true_deltas = traj.deltas
    motion_noise = IsotropicBingham(Q.identity(), motion_kappa)
    if n_frames > 1:
        w = motion_noise.sample(n_frames - 1, rng=gen)
        deltas = Q.canonical(Q.multiply(true_deltas, Q.conjugate(w)))
    else:
        deltas = np.zeros((0, 4))

    kappas = np.exp(gen.uniform(math.log(lo), math.log(hi), size=n_frames))
    missing = gen.random(n_frames) < missing_rate
    missing[0] = False
    outliers = (gen.random(n_frames) < outlier_rate) & ~missing
    elements = Q.identity()[None] if symmetry is None else symmetry.elements
    modes = gen.integers(0, len(elements), size=n_frames)
    estimates = np.full((n_frames, 4), np.nan)
    measurements: list = []
    for t in range(n_frames):
        if missing[t]:
            measurements.append(None)
            continue
        centre = Q.random(rng=gen) if outliers[t] else Q.multiply(truth[t], elements[modes[t]])
        if model == "isotropic":
            z = IsotropicBingham(centre, kappas[t]).sample(1, rng=gen)[0]
            estimates[t] = z
            measurements.append(IsotropicBingham(z, kappas[t]))
        else:
            noise = anisotropic_noise(kappas[t], gen)
            z = Q.canonical(Q.multiply(centre, noise.sample(1, rng=gen)[0]))
            estimates[t] = z
            measurements.append(likelihood_of(z, noise))
    return SimulatedSequence(
        truth=truth,
        deltas=deltas,
        true_deltas=true_deltas,
        measurements=measurements,
        estimates=estimates,
        kappas=kappas,
        missing=missing,
        outliers=outliers,
        modes=modes,
        motion_noise=motion_noise,
        symmetry=symmetry,
    )
