"""The interface shared by every orientation filter.

A filter holds a belief over one object's orientation (a
:class:`~orienttrack.distributions.Distribution`) and advances it frame by frame:

* :meth:`Filter.predict` applies the motion model. A known relative rotation ``delta``
  (odometry, or angular velocity times the frame interval) and process noise ``w`` (a
  distribution) move the orientation to ``q ⊗ delta ⊗ w`` in the **body** frame (the
  default) or to ``w ⊗ delta ⊗ q`` in the **world** frame.
* :meth:`Filter.update` multiplies the belief by a measurement used as the likelihood:
  a distribution whose density, as a function of the orientation ``q``, is ``p(z | q)``.
  ``None`` is a missing frame (the belief is left as the prediction). An outlier weight
  ``eps`` replaces the likelihood by ``(1 - eps) p(z | q) + eps / pi**2``, the mixture with
  the uniform density, so that one wrong frame cannot destroy the track.
* :meth:`Filter.run` does both over a whole sequence and returns the per-frame beliefs.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively;
densities are taken with respect to the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod

import numpy as np

from .. import quaternion as Q
from ..distributions.base import Distribution

__all__ = ["Filter", "FRAMES", "check_frame", "check_outlier_weight", "as_delta", "as_deltas"]

#: Frames a motion model may act in.
FRAMES = ("body", "world")


def check_frame(frame) -> str:
    """Return ``frame`` if it is ``"body"`` or ``"world"``; raise ``ValueError`` otherwise."""
    if not isinstance(frame, str) or frame not in FRAMES:
        raise ValueError(f"frame must be 'body' or 'world', got {frame!r}")
    return frame


def check_outlier_weight(eps, name: str = "outlier_weight") -> float:
    """Validate an outlier weight: ``None`` -> 0, otherwise a real number in ``[0, 1)``."""
    if eps is None:
        return 0.0
    if isinstance(eps, bool) or not isinstance(eps, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number in [0, 1) or None, got {type(eps).__name__}")
    eps = float(eps)
    if not (math.isfinite(eps) and 0.0 <= eps < 1.0):
        raise ValueError(f"{name} must lie in [0, 1), got {eps}")
    return eps


def check_noise(noise, name: str = "noise"):
    """Validate process noise: ``None`` (no noise) or a :class:`Distribution`."""
    if noise is not None and not isinstance(noise, Distribution):
        raise TypeError(f"{name} must be a Distribution or None, got {type(noise).__name__}")
    return noise


def as_delta(delta, name: str = "delta", batch: int | None = None) -> np.ndarray | None:
    """Validate a relative rotation.

    Parameters
    ----------
    delta : None, array_like of shape (4,) or (batch, 4), or scipy Rotation
        ``None`` is the identity (no known motion).
    batch : int, optional
        Number of tracks of a batched filter: then ``(batch, 4)`` is also accepted.

    Returns
    -------
    None or numpy.ndarray of shape (4,) or (batch, 4)
    """
    if delta is None:
        return None
    d = Q.as_quaternion(delta, name)
    if d.shape == (4,):
        return d
    if batch is not None and d.shape == (batch, 4):
        return d
    expected = "(4,)" if batch is None else f"(4,) or ({batch}, 4)"
    raise ValueError(f"{name} must have shape {expected}, got {d.shape}")


def as_deltas(deltas, n_frames: int, name: str = "deltas"):
    """Validate per-step relative rotations for a sequence of ``n_frames`` frames.

    Returns a list of ``n_frames - 1`` entries (each ``None`` or a ``(..., 4)`` array).
    ``deltas`` may be ``None`` (no known motion), an array of shape ``(n_frames - 1, ..., 4)``
    or a sequence of ``n_frames - 1`` rotations or ``None``.
    """
    steps = max(n_frames - 1, 0)
    if deltas is None:
        return [None] * steps
    if isinstance(deltas, np.ndarray) or (
        not isinstance(deltas, (list, tuple)) and hasattr(deltas, "__array__")
    ):
        arr = Q.as_quaternion(deltas, name)
        if arr.ndim < 2 or arr.shape[0] != steps:
            raise ValueError(f"{name} must have shape ({steps}, ..., 4) for {n_frames} frames, got {arr.shape}")
        return list(arr)
    seq = list(deltas)
    if len(seq) != steps:
        raise ValueError(f"{name} must have {steps} entries (one per step between {n_frames} frames), got {len(seq)}")
    return [None if d is None else Q.as_quaternion(d, f"{name}[{i}]") for i, d in enumerate(seq)]


class Filter(ABC):
    """A recursive Bayesian filter over one object's orientation.

    Parameters
    ----------
    noise : Distribution, optional
        Default process noise ``w`` of :meth:`predict` (``None``: no noise).
    outlier_weight : float, optional
        Default outlier weight ``eps`` in ``[0, 1)`` of :meth:`update` (``None``: 0).
    frame : {"body", "world"}
        Default frame of the motion model.
    """

    def __init__(self, noise=None, outlier_weight=None, frame: str = "body"):
        self.noise = check_noise(noise)
        self.outlier_weight = check_outlier_weight(outlier_weight)
        self.frame = check_frame(frame)

    # ------------------------------------------------------------ interface
    @property
    @abstractmethod
    def belief(self) -> Distribution:
        """The current belief over the orientation (a distribution)."""

    @abstractmethod
    def predict(self, delta=None, noise=None, frame=None) -> None:
        """Apply the motion model ``q -> q ⊗ delta ⊗ w`` (body) or ``w ⊗ delta ⊗ q`` (world).

        Parameters
        ----------
        delta : None, array_like of shape (4,), or scipy Rotation
            Known relative rotation of this step; ``None`` is the identity.
        noise : Distribution, optional
            Process noise ``w``; defaults to the filter's ``noise``.
        frame : {"body", "world"}, optional
            Defaults to the filter's ``frame``.
        """

    @abstractmethod
    def update(self, measurement, outlier_weight=None) -> None:
        """Multiply the belief by the likelihood ``measurement`` (``None``: missing frame).

        Parameters
        ----------
        measurement : Distribution or None
            Its density as a function of ``q`` is the likelihood ``p(z | q)``.
        outlier_weight : float, optional
            ``eps`` in ``[0, 1)``: the likelihood becomes ``(1 - eps) p + eps / pi**2``.
            Defaults to the filter's ``outlier_weight``.
        """

    # ------------------------------------------------------------- sequences
    def run(self, measurements, deltas=None) -> list:
        """Filter a whole sequence.

        Frame 0 updates the current belief with ``measurements[0]``; every later frame ``t``
        first predicts with ``deltas[t - 1]`` and the filter's default noise, then updates
        with ``measurements[t]``.

        Parameters
        ----------
        measurements : sequence of Distribution or None
            One likelihood per frame; ``None`` marks a missing frame.
        deltas : None, array_like of shape (T - 1, 4), or sequence of T - 1 rotations
            Relative rotations between consecutive frames (``None``: unknown, identity).

        Returns
        -------
        list of Distribution
            The filtered belief after each frame (length ``T``).
        """
        measurements = list(measurements)
        steps = as_deltas(deltas, len(measurements))
        beliefs = []
        for t, z in enumerate(measurements):
            if t > 0:
                self.predict(steps[t - 1])
            self.update(z)
            beliefs.append(self.belief)
        return beliefs

    def _noise(self, noise):
        return self.noise if noise is None else check_noise(noise)

    def _frame(self, frame):
        return self.frame if frame is None else check_frame(frame)

    def _eps(self, outlier_weight):
        return self.outlier_weight if outlier_weight is None else check_outlier_weight(outlier_weight)
