"""Motion models of an orientation track: random walk, constant angular velocity, measured gyro.

A motion model says how the orientation ``q_t`` (and, for some models, a three-vector state
``s_t`` carried with it) moves from one frame to the next. Every model here acts in the
**body frame**, ``q_{t+1} = q_t ⊗ Exp(v_t)`` with ``v_t`` a rotation vector in radians per
frame (``Exp`` as :func:`orienttrack.quaternion.from_rotvec`):

* :class:`RandomWalk` -- ``v_t ~ N(0, sigma² I)``: no knowledge of the motion, no state;
* :class:`ConstantVelocity` -- the state is the body-frame angular velocity ``w``,
  ``w_{t+1} = damping · w_t + N(0, accel_sigma² I)`` (a random-walk angular acceleration;
  ``damping < 1`` makes it the AR(1) velocity of :mod:`orienttrack.trajectory`) and
  ``v_t = w_{t+1} + N(0, sigma² I)``;
* :class:`Gyro` -- a measured rate ``r_t`` (a gyroscope, :func:`orienttrack.data.gyro_readings`)
  with white noise ``noise_sigma`` per axis and an unknown bias ``b``: the state is the bias,
  ``b_{t+1} = b_t + N(0, bias_walk² I)`` (a persistent-bias state, drawn at the start from
  ``N(0, bias_sigma² I)``) and ``v_t = r_t - b_{t+1} + N(0, noise_sigma² I)``.

:meth:`MotionModel.propagate` moves a set of samples (the particles of
:class:`~orienttrack.filters.ParticleFilter` with ``motion=``).
Filters that hold one parametric belief (Bingham, histogram) take the motion as a known
step with noise, ``predict(delta, noise)``; :class:`StepEstimator` supplies both for every
model: it keeps a point estimate of the state (velocity or bias), updated from the
innovation between the predicted and the corrected mode (an alpha-beta filter on SO(3)),
and hands the filter ``delta = Exp(step)`` with an isotropic noise whose per-axis variance is
the model's step variance plus the estimate's own (``state_sigma²``).
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array, as_rng

__all__ = ["MotionModel", "RandomWalk", "ConstantVelocity", "Gyro", "StepEstimator", "run_with_steps", "sigma_to_kappa",
           "as_rates", "MOTIONS"]

#: Motion kinds of the tracking tools: no knowledge, a measured gyro, the true motion.
MOTIONS = ("none", "gyro", "true")


def _sigma(x, name: str, allow_zero: bool = True) -> float:
    if isinstance(x, bool) or not isinstance(x, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number (radians per frame), got {type(x).__name__}")
    v = float(x)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound} (radians per frame), got {x!r}")
    return v


def sigma_to_kappa(sigma: float) -> float:
    """Concentration of the isotropic Bingham noise with per-axis standard deviation ``sigma``.

    Near its mode an isotropic Bingham's rotation vector is Gaussian with variance
    ``2 / kappa`` per axis (DESIGN notes), so ``kappa = 2 / sigma²`` (capped at ``1e8``).
    """
    s = _sigma(sigma, "sigma")
    return 2.0 / s**2 if s > 1.414e-4 else 1e8


def as_rates(rates, n_steps: int, name: str = "rates") -> np.ndarray:
    """Validate measured body rates for ``n_steps`` steps: shape ``(n_steps, 3)``, radians per frame."""
    if rates is None:
        raise ValueError(f"{name} must have shape ({n_steps}, 3) (radians per frame), got None")
    r = as_finite_array(rates, name)
    if r.shape != (int(n_steps), 3):
        raise ValueError(f"{name} must have shape ({n_steps}, 3) (radians per frame), got {r.shape}")
    return r


class MotionModel(ABC):
    """A body-frame motion model with an optional three-vector state (see the module notes).

    Attributes
    ----------
    has_state : bool
        Whether the model carries a state (velocity or bias) with the orientation.
    needs_rates : bool
        Whether :meth:`propagate` needs a measured rate.
    """

    has_state = False
    needs_rates = False

    def initial_state(self, n: int, rng=None) -> np.ndarray:
        """Initial states of ``n`` samples, shape ``(n, 3)`` (zeros for a model without state)."""
        return np.zeros((int(n), 3))

    @abstractmethod
    def propagate(self, q, state, rng=None, rate=None):
        """Move samples one frame.

        Parameters
        ----------
        q : array_like of shape (n, 4)
            Orientations.
        state : array_like of shape (n, 3)
            States (ignored by a model without state).
        rng : None, int or numpy.random.Generator
        rate : array_like of shape (3,), optional
            The measured body rate of this step (radians per frame), for :class:`Gyro`.

        Returns
        -------
        (numpy.ndarray of shape (n, 4), numpy.ndarray of shape (n, 3))
            New orientations (unit, body-frame step) and states.
        """

    @abstractmethod
    def step(self, state, rate=None):
        """Mean step ``v`` (3,) and its per-axis variance for a point estimate ``state`` (3,)."""

    def _check_rate(self, rate):
        if self.needs_rates:
            if rate is None:
                raise ValueError(f"{type(self).__name__} needs the measured rate of every step")
            r = as_finite_array(rate, "rate")
            if r.shape != (3,):
                raise ValueError(f"rate must have shape (3,) (radians per frame), got {r.shape}")
            return r
        return None


def _moved(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = Q.hamilton_product(np.asarray(q, dtype=float), Q.from_rotvec(v))
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


class RandomWalk(MotionModel):
    """``q_{t+1} = q_t ⊗ Exp(v)``, ``v ~ N(0, sigma² I)`` (radians per frame, per axis)."""

    def __init__(self, sigma: float):
        self.sigma = _sigma(sigma, "sigma")

    def propagate(self, q, state, rng=None, rate=None):
        gen = as_rng(rng)
        q = np.asarray(q, dtype=float)
        return _moved(q, self.sigma * gen.standard_normal((len(q), 3))), np.asarray(state, dtype=float)

    def step(self, state, rate=None):
        return np.zeros(3), self.sigma**2

    def __repr__(self) -> str:
        return f"RandomWalk(sigma={self.sigma:g})"


class ConstantVelocity(MotionModel):
    """Constant body-frame angular velocity with a random-walk angular acceleration.

    Parameters
    ----------
    accel_sigma : float
        Per-axis standard deviation of the velocity change per frame (radians per frame²).
    sigma : float
        Per-axis standard deviation of an extra rotation noise per frame (radians).
    damping : float
        ``w_{t+1} = damping · w_t + ...``, in ``[0, 1]`` (1: constant velocity).
    initial_sigma : float
        Per-axis standard deviation of the initial velocity (radians per frame).
    """

    has_state = True

    def __init__(self, accel_sigma: float, sigma: float = 0.0, damping: float = 1.0,
                 initial_sigma: float = 0.05):
        self.accel_sigma = _sigma(accel_sigma, "accel_sigma")
        self.sigma = _sigma(sigma, "sigma")
        d = float(damping)
        if not 0.0 <= d <= 1.0:
            raise ValueError(f"damping must lie in [0, 1], got {damping!r}")
        self.damping = d
        self.initial_sigma = _sigma(initial_sigma, "initial_sigma")

    def initial_state(self, n: int, rng=None) -> np.ndarray:
        return self.initial_sigma * as_rng(rng).standard_normal((int(n), 3))

    def propagate(self, q, state, rng=None, rate=None):
        gen = as_rng(rng)
        q = np.asarray(q, dtype=float)
        w = self.damping * np.asarray(state, dtype=float) + self.accel_sigma * gen.standard_normal((len(q), 3))
        v = w if self.sigma == 0 else w + self.sigma * gen.standard_normal((len(q), 3))
        return _moved(q, v), w

    def step(self, state, rate=None):
        return self.damping * np.asarray(state, dtype=float), self.accel_sigma**2 + self.sigma**2

    def __repr__(self) -> str:
        return f"ConstantVelocity(accel_sigma={self.accel_sigma:g}, sigma={self.sigma:g}, damping={self.damping:g})"


class Gyro(MotionModel):
    """A measured body rate with white noise and an unknown, slowly varying bias.

    Parameters
    ----------
    noise_sigma : float
        Per-axis standard deviation of the rate's white noise (radians per frame).
    bias_sigma : float
        Per-axis standard deviation of the unknown initial bias (0: no bias state).
    bias_walk : float
        Per-axis standard deviation of the bias change per frame.
    """

    has_state = True
    needs_rates = True

    def __init__(self, noise_sigma: float, bias_sigma: float = 0.0, bias_walk: float = 0.0):
        self.noise_sigma = _sigma(noise_sigma, "noise_sigma")
        self.bias_sigma = _sigma(bias_sigma, "bias_sigma")
        self.bias_walk = _sigma(bias_walk, "bias_walk")

    def initial_state(self, n: int, rng=None) -> np.ndarray:
        return self.bias_sigma * as_rng(rng).standard_normal((int(n), 3))

    def propagate(self, q, state, rng=None, rate=None):
        r = self._check_rate(rate)
        gen = as_rng(rng)
        q = np.asarray(q, dtype=float)
        b = np.asarray(state, dtype=float)
        if self.bias_walk > 0:
            b = b + self.bias_walk * gen.standard_normal((len(q), 3))
        v = r - b + self.noise_sigma * gen.standard_normal((len(q), 3))
        return _moved(q, v), b

    def step(self, state, rate=None):
        r = self._check_rate(rate)
        return r - np.asarray(state, dtype=float), self.noise_sigma**2 + self.bias_walk**2

    def __repr__(self) -> str:
        return (f"Gyro(noise_sigma={self.noise_sigma:g}, bias_sigma={self.bias_sigma:g}, "
                f"bias_walk={self.bias_walk:g})")


class StepEstimator:
    """A point estimate of a motion model's state, for filters with one parametric belief.

    Each frame :meth:`prediction` gives the step ``delta = Exp(v)`` and the per-axis standard
    deviation of its noise, ``sqrt(var + state_sigma²)``, for ``Filter.predict``; after the
    filter's update, :meth:`correct` moves the state by ``gain`` times the innovation
    ``e = Log(predicted_mode⁻¹ ⊗ corrected_mode)`` (body frame): the velocity of a
    :class:`ConstantVelocity` model grows by ``gain · e`` (the frames show the object turning
    faster than predicted), the bias of a :class:`Gyro` model shrinks by ``gain · e``. A gain of
    0 keeps the initial state (zero velocity, zero bias); the innovation is clipped at
    ``max_innovation`` radians so that one failed frame cannot throw the state far.

    Parameters
    ----------
    model : MotionModel
    gain : float
        In ``[0, 1]``.
    state_sigma : float
        Per-axis standard deviation attributed to the state estimate (radians per frame).
    max_innovation : float
    """

    def __init__(self, model: MotionModel, gain: float = 0.0, state_sigma: float = 0.0,
                 max_innovation: float = 0.3):
        if not isinstance(model, MotionModel):
            raise TypeError(f"model must be a MotionModel, got {type(model).__name__}")
        g = float(gain)
        if not 0.0 <= g <= 1.0:
            raise ValueError(f"gain must lie in [0, 1], got {gain!r}")
        self.model = model
        self.gain = g
        self.state_sigma = _sigma(state_sigma, "state_sigma")
        self.max_innovation = _sigma(max_innovation, "max_innovation", allow_zero=False)
        self.state = np.zeros(3)

    def prediction(self, rate=None):
        """``(delta (4,), sigma)``: the step of this frame and its noise's per-axis std (radians)."""
        v, var = self.model.step(self.state, rate)
        if isinstance(self.model, ConstantVelocity):
            self.state = v  # the damped velocity is the velocity of this step
        return Q.from_rotvec(v), math.sqrt(var + self.state_sigma**2)

    def correct(self, predicted_mode, corrected_mode) -> None:
        """Move the state by the innovation between the predicted and the corrected mode (4,)."""
        if not self.model.has_state or self.gain == 0.0:
            return
        d = Q.canonical(Q.multiply(Q.conjugate(predicted_mode), corrected_mode))
        e = Q.to_rotvec(d)
        n = float(np.linalg.norm(e))
        if n > self.max_innovation:
            e = e * (self.max_innovation / n)
        sign = -1.0 if isinstance(self.model, Gyro) else 1.0
        self.state = self.state + sign * self.gain * e


def run_with_steps(flt, measurements, estimator: StepEstimator, rates=None, point=None) -> list:
    """Run a parametric filter (Bingham, histogram) with the steps of a :class:`StepEstimator`.

    Frame 0 updates the filter's current belief; every later frame ``t`` predicts with
    ``estimator.prediction(rates[t - 1])`` (an isotropic Bingham noise of that spread), updates
    with ``measurements[t]`` and corrects the estimator from the modes before and after the
    update.

    Parameters
    ----------
    flt : Filter
    measurements : sequence of T Distributions or None
    estimator : StepEstimator
    rates : array_like of shape (T - 1, 3), optional
        Measured rates (for a :class:`Gyro` model).
    point : callable, optional
        ``belief -> mode (4,)`` (default ``belief.mode()``).

    Returns
    -------
    list of T Distributions
        The filtered beliefs.
    """
    from ..distributions.bingham import IsotropicBingham

    measurements = list(measurements)
    r = as_rates(rates, max(len(measurements) - 1, 0)) if estimator.model.needs_rates else None
    mode_of = point or (lambda b: b.mode())
    beliefs = []
    for t, z in enumerate(measurements):
        if t > 0:
            delta, sigma = estimator.prediction(None if r is None else r[t - 1])
            flt.predict(delta, noise=IsotropicBingham(Q.identity(), sigma_to_kappa(sigma)))
            before = mode_of(flt.belief) if estimator.gain > 0 and estimator.model.has_state else None
        flt.update(z)
        belief = flt.belief
        if t > 0 and before is not None and z is not None:
            estimator.correct(before, mode_of(belief))
        beliefs.append(belief)
    return beliefs
