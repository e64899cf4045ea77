"""Particle filter over orientation and a motion state (angular velocity or gyro bias).

Each particle carries an orientation ``q_i`` and a three-vector state ``s_i`` of its
:class:`~orienttrack.filters.motion.MotionModel` (the body-frame angular velocity of
:class:`~orienttrack.filters.motion.ConstantVelocity`, the bias of
:class:`~orienttrack.filters.motion.Gyro`), so the filter learns how fast the object turns
(or how the gyro is biased) from the frames alone: particles whose velocity explains the
sequence of measurements survive the resampling.

* **predict** moves every particle by the model (:meth:`MotionModel.propagate`), with one
  independent draw per particle; a :class:`~orienttrack.filters.motion.Gyro` model is given
  the step's measured rate;
* **update** multiplies the weights by the likelihood at the orientations (log space, with
  the outlier mixture ``(1 - eps) p + eps / pi²`` of :class:`~orienttrack.filters.Filter`),
  resamples systematically when the effective sample size falls below
  ``ess_threshold · n`` and roughens the resampled orientations and states by
  ``roughening · spread · n^(-1/3)`` (spread: per-axis standard deviation of each before
  resampling; Gordon, Salmond and Smith, 1993).

The belief over the orientation is the weighted particle set
(:class:`~orienttrack.distributions.Particles`, kernel density with the rule-of-thumb
bandwidth); :attr:`state_mean` is the weighted mean state.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_positive_int, as_rng
from ..distributions.base import Distribution
from ..distributions.particles import Particles
from ..distributions.uniform import Uniform
from .base import check_outlier_weight
from .motion import MotionModel, as_rates
from .particle_filter import systematic_resample

__all__ = ["MotionParticleFilter"]

_LOG_PI2 = math.log(math.pi**2)


class MotionParticleFilter:
    """Bootstrap particle filter over ``(orientation, motion state)``.

    Parameters
    ----------
    motion : MotionModel
    n_particles : int
    prior : Distribution, optional
        Initial belief over the orientation (``Uniform()`` by default); the states come
        from ``motion.initial_state``.
    outlier_weight : float, optional
        ``eps`` in ``[0, 1)`` (``None``: 0).
    ess_threshold : float
        In ``[0, 1]``.
    roughening : float
        ``>= 0``.
    rng : None, int or numpy.random.Generator
    """

    def __init__(self, motion: MotionModel, n_particles: int = 2000, prior=None, outlier_weight=None,
                 ess_threshold: float = 0.5, roughening: float = 0.2, rng=None):
        if not isinstance(motion, MotionModel):
            raise TypeError(f"motion must be a MotionModel, got {type(motion).__name__}")
        self.motion = motion
        self.n_particles = as_positive_int(n_particles, "n_particles")
        self.outlier_weight = check_outlier_weight(outlier_weight)
        if not (isinstance(ess_threshold, (int, float)) and 0.0 <= ess_threshold <= 1.0):
            raise ValueError(f"ess_threshold must be a number in [0, 1], got {ess_threshold!r}")
        self.ess_threshold = float(ess_threshold)
        if not (isinstance(roughening, (int, float)) and math.isfinite(roughening) and roughening >= 0):
            raise ValueError(f"roughening must be a finite number >= 0, got {roughening!r}")
        self.roughening = float(roughening)
        self.rng = as_rng(rng)
        prior = Uniform() if prior is None else prior
        if not isinstance(prior, Distribution):
            raise TypeError(f"prior must be a Distribution, got {type(prior).__name__}")
        self._q = Q.as_quaternion(prior.sample(self.n_particles, rng=self.rng), "prior samples")
        self._s = motion.initial_state(self.n_particles, self.rng)
        self._w = np.full(self.n_particles, 1.0 / self.n_particles)

    @property
    def quats(self) -> np.ndarray:
        """Orientations (n, 4) (a copy), as :attr:`Particles.quats <orienttrack.distributions.Particles.quats>`."""
        return self._q.copy()

    @property
    def states(self) -> np.ndarray:
        """Motion states (n, 3) (a copy)."""
        return self._s.copy()

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (n,) (a copy)."""
        return self._w.copy()

    @property
    def state_mean(self) -> np.ndarray:
        """Weighted mean motion state (3,): the velocity or bias estimate."""
        return self._w @ self._s

    @property
    def belief(self) -> Particles:
        """The orientation belief as :class:`~orienttrack.distributions.Particles`."""
        return Particles(self._q, self._w)

    def predict(self, rate=None) -> None:
        """Move every particle one frame (``rate``: the measured body rate (3,) of a Gyro model)."""
        self._q, self._s = self.motion.propagate(self._q, self._s, self.rng, rate=rate)

    def update(self, measurement, outlier_weight=None) -> None:
        """Reweight by the likelihood ``measurement`` (``None``: a missing frame), resample if needed."""
        eps = self.outlier_weight if outlier_weight is None else check_outlier_weight(outlier_weight)
        if measurement is None or isinstance(measurement, Uniform):
            return
        if not isinstance(measurement, Distribution):
            raise TypeError(f"measurement must be a Distribution or None, got {type(measurement).__name__}")
        ll = np.asarray(measurement.log_prob(self._q), dtype=float)
        if np.any(np.isnan(ll)) or np.any(ll == np.inf):
            raise ValueError("measurement log density must not be NaN or +inf at the particles")
        if eps > 0.0:
            ll = np.logaddexp(ll + math.log1p(-eps), math.log(eps) - _LOG_PI2)
        with np.errstate(divide="ignore"):
            lw = np.log(self._w) + ll
        top = lw.max()
        if top == -np.inf:
            raise ValueError("the measurement gives every particle zero likelihood")
        w = np.exp(lw - top)
        self._w = w / w.sum()
        if 1.0 / float(self._w @ self._w) < self.ess_threshold * self.n_particles:
            self.resample()

    def resample(self) -> None:
        """Systematic resampling, then roughening of orientations and states (equal weights)."""
        n = self.n_particles
        if self.roughening > 0:
            mean = Q.average(self._q, self._w)
            v = Q.to_rotvec(Q.canonical(Q.multiply(Q.conjugate(mean), self._q)))
            q_spread = math.sqrt(float(self._w @ np.sum(v * v, axis=1)) / 3.0)
            ds = self._s - self._w @ self._s
            s_spread = math.sqrt(float(self._w @ np.sum(ds * ds, axis=1)) / 3.0)
        idx = systematic_resample(self._w, rng=self.rng)
        q, s = self._q[idx], self._s[idx]
        if self.roughening > 0:
            scale = self.roughening * n ** (-1.0 / 3.0)
            step = Q.from_rotvec(scale * q_spread * self.rng.standard_normal((n, 3)))
            q = Q.hamilton_product(q, step)
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            if self.motion.has_state:
                s = s + scale * s_spread * self.rng.standard_normal((n, 3))
        self._q, self._s = q, s
        self._w = np.full(n, 1.0 / n)

    def run(self, measurements, rates=None) -> list:
        """Filter a sequence: frame 0 updates, every later frame predicts (with ``rates[t - 1]``
        for a Gyro model, shape ``(T - 1, 3)``) and updates. Returns the ``T`` beliefs."""
        measurements = list(measurements)
        r = as_rates(rates, max(len(measurements) - 1, 0)) if self.motion.needs_rates else None
        out = []
        for t, z in enumerate(measurements):
            if t > 0:
                self.predict(None if r is None else r[t - 1])
            self.update(z)
            out.append(self.belief)
        return out

    def __repr__(self) -> str:
        return f"MotionParticleFilter({self.motion!r}, n_particles={self.n_particles})"
