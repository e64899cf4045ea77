"""Particle filter over one orientation, or over an orientation and a motion state, with
vectorised resamplers and roughening.

* **predict** moves every particle by the motion model, ``q_i ⊗ delta ⊗ w_i`` (body frame)
  or ``w_i ⊗ delta ⊗ q_i`` (world frame), with one independent noise draw ``w_i`` per
  particle (an isotropic Bingham about the identity is drawn by inverse-CDF sampling of its
  rotation angle, :func:`sample_isotropic_noise`); or, with a
  :class:`~orienttrack.filters.motion.MotionModel` (``motion=``), each particle also carries
  the model's three-vector state ``s_i`` (the body-frame angular velocity of
  :class:`~orienttrack.filters.motion.ConstantVelocity`, the bias of
  :class:`~orienttrack.filters.motion.Gyro`) and the model moves both
  (:meth:`MotionModel.propagate <orienttrack.filters.motion.MotionModel.propagate>`, given the
  step's measured ``rate`` for a gyro), so the filter learns how fast the object turns or how
  the gyro is biased from the frames alone: particles whose state explains the measurements
  survive the resampling;
* **update** multiplies the weights by the likelihood at the particles (log space), then
  resamples when the effective sample size ``1 / Σ w_i²`` falls below
  ``ess_threshold · n``, and roughens the resampled set.

Resampling
----------
The resamplers here (:func:`systematic_resample`, :func:`stratified_resample`,
:func:`residual_resample`, :func:`multinomial_resample`) take one ``cumsum`` and one
compiled merge of the sorted positions into it (systematic: one compiled pass that counts,
for each particle, the evenly spaced positions below its cumulative weight), and draw from a
``numpy.random.Generator``.
They are used instead of ``filterpy.monte_carlo``'s, which loop in Python over the particles
(measured in ``benchmarks/bench_filters.py``: tens of milliseconds at 10^5 particles against
about a millisecond here), draw from numpy's global random state (so a filter seeded with
``rng=`` would not be reproducible), and whose ``residual_resample`` forms the residuals as
``w - floor(N w)`` instead of ``N w - floor(N w)``. The motion states are resampled with
their orientations.

Roughening
----------
After resampling, duplicated particles are spread by a small random rotation in the body
frame, ``q_i ⊗ exp(s · e_i)`` with ``e_i ~ N(0, I_3)`` and
``s = roughening · sigma · n^(-1/3)`` (Gordon, Salmond and Smith, 1993), ``sigma`` being
the per-axis standard deviation (radians) of the particles' rotation vectors about their
mean before resampling (from the weighted scatter matrix). ``e_i`` is drawn as a chi-3
radius (inverse CDF, tabulated once) times a uniform direction. Motion states are roughened
alike, ``s_i + roughening · sigma_s · n^(-1/3) · N(0, I_3)`` with ``sigma_s`` their weighted
per-axis standard deviation before resampling. ``roughening=0`` switches it off.

Kernels and determinism
-----------------------
The per-particle loops (predict, reweighting, resampling, roughening) are compiled kernels
(:mod:`orienttrack._kernels.particles`). Their random numbers are made up front: the predict and
the roughening take three uniforms per particle from Philox4x32-10, a counter-based generator
(Salmon et al., 2011), as a function of the particle's index and a key of two 32-bit words
drawn from the filter's ``numpy.random.Generator`` (one key per call, drawn in a fixed
order; a compiled SIMD loop, about twice as fast as drawing them from the Generator). Each
particle is computed on its own and every sum over particles runs in particle order, so a
seeded filter gives the same result bit for bit whatever the number of threads or what ran
before.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively;
densities are w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .. import quaternion as Q
from .._memo import BoundedCache
from .._validation import as_finite_array, as_positive_int, as_real_number, as_rng
from ..distributions.base import Distribution
from ..distributions.bingham import IsotropicBingham
from ..distributions.particles import Particles
from ..distributions.uniform import Uniform
from .base import Filter, as_delta
from .motion import MotionModel, as_rates

__all__ = [
    "ParticleFilter",
    "systematic_resample",
    "stratified_resample",
    "residual_resample",
    "multinomial_resample",
    "RESAMPLERS",
    "sample_isotropic_noise",
]

_LOG_PI2 = math.log(math.pi**2)


def _check_weights(weights) -> np.ndarray:
    w = as_finite_array(weights, "weights")
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must have shape (n,) with n >= 1, got {w.shape}")
    if np.any(w < 0) or not w.sum() > 0:
        raise ValueError("weights must be non-negative with a positive sum")
    return w / w.sum()


def _search(weights, positions):
    """Index of the particle each ascending position in ``[0, 1)`` falls on (int64)."""
    from .._kernels.particles import search_sorted

    c = np.cumsum(weights)
    c[-1] = 1.0
    out = np.empty(positions.shape[0], dtype=np.int64)
    search_sorted(c, np.ascontiguousarray(positions, dtype=np.float64), out)
    return out


def _systematic(w: np.ndarray, gen) -> np.ndarray:
    from .._kernels.particles import systematic

    out = np.empty(w.size, dtype=np.int64)
    systematic(w, gen.random(), out)  # = _search(w, (u + arange(n)) / n), counted per particle
    return out


def _stratified(w: np.ndarray, gen) -> np.ndarray:
    n = w.size
    return _search(w, (gen.random(n) + np.arange(n)) / n)


def _multinomial(w: np.ndarray, gen) -> np.ndarray:
    return _search(w, np.sort(gen.random(w.size)))


def _residual(w: np.ndarray, gen) -> np.ndarray:
    n = w.size
    nw = n * w
    copies = np.floor(nw).astype(np.int64)
    base = np.repeat(np.arange(n), copies)
    rest = n - base.size
    if rest == 0:
        return base
    resid = nw - copies
    extra = _search(resid / resid.sum(), np.sort(gen.random(rest)))
    return np.sort(np.concatenate([base, extra]))


#: The resamplers on normalised weights and a Generator (no checks), by name: what the
#: public functions below run after validating, and what the filter runs on its own weights.
_RESAMPLE = {"systematic": _systematic, "stratified": _stratified, "residual": _residual,
             "multinomial": _multinomial}


def systematic_resample(weights, rng=None) -> np.ndarray:
    """Systematic resampling: positions ``(u + i) / n`` with one uniform ``u``.

    Parameters
    ----------
    weights : array_like of shape (n,)
        Non-negative, positive sum (normalised here).
    rng : None, int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of int64, shape (n,)
        Indices of the selected particles, non-decreasing.
    """
    return _systematic(_check_weights(weights), as_rng(rng))


def stratified_resample(weights, rng=None) -> np.ndarray:
    """Stratified resampling: one uniform draw in each stratum ``[i/n, (i+1)/n)``. See :func:`systematic_resample`."""
    return _stratified(_check_weights(weights), as_rng(rng))


def multinomial_resample(weights, rng=None) -> np.ndarray:
    """Multinomial resampling: ``n`` independent draws (sorted). See :func:`systematic_resample`."""
    return _multinomial(_check_weights(weights), as_rng(rng))


def residual_resample(weights, rng=None) -> np.ndarray:
    """Residual resampling: ``floor(n w_i)`` copies of each particle, the rest multinomially
    from the residuals ``n w_i - floor(n w_i)``. See :func:`systematic_resample`."""
    return _residual(_check_weights(weights), as_rng(rng))


#: Inverse-CDF tables of isotropic noise angles by kappa (thread-safe, at most 16 MiB).
_ANGLE_TABLES = BoundedCache(16 << 20)
_TABLE_SIZE = 8193
def _angle_table(kappa: float):
    """Inverse CDF of ``t = sin²(theta/2)`` for ``IsotropicBingham(identity, kappa)``, tabulated.

    With Haar measure the angle ``theta`` has density ``(1 - cos theta) / pi`` on ``[0, pi]``,
    so the isotropic Bingham's angle has density ``∝ sin²(theta/2) exp(kappa cos²(theta/2))``.
    It is tabulated on ``theta = pi u^2`` (dense near 0, where a concentrated noise lives; 8,193
    nodes) and integrated with the trapezoid rule in log-shifted form; the sampler interpolates
    ``t`` linearly in the CDF, and the noise rotation is ``(sqrt(1 - t), sqrt(t) axis)``.
    Returns the kernels' table ``(nodes, lookup)``
    (:func:`orienttrack._kernels.particles.inverse_cdf_table`).
    """

    def build():
        from .._kernels.particles import inverse_cdf_table

        u = np.linspace(0.0, 1.0, _TABLE_SIZE)
        theta = np.pi * u * u
        logp = 2.0 * np.log(np.maximum(np.sin(theta / 2.0), 1e-300)) - kappa * np.sin(theta / 2.0) ** 2
        p = np.exp(logp - logp.max())
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(theta))])
        cdf /= cdf[-1]
        return inverse_cdf_table(cdf, np.sin(theta / 2.0) ** 2)

    return _ANGLE_TABLES.get_or_build(float(kappa), build)


def _chi3_table():
    """Inverse CDF of the norm of a standard normal 3-vector (chi with 3 degrees of freedom).

    Exact CDF ``erf(r / sqrt 2) - sqrt(2 / pi) r exp(-r² / 2)`` at 8,193 radii in ``[0, 12]``
    (the mass beyond 12 is below 1e-30). Returns the kernels' table ``(nodes, lookup)``.
    """

    def build():
        from scipy.special import erf

        from .._kernels.particles import inverse_cdf_table

        r = np.linspace(0.0, 12.0, _TABLE_SIZE)
        cdf = erf(r / math.sqrt(2.0)) - math.sqrt(2.0 / math.pi) * r * np.exp(-0.5 * r * r)
        cdf = np.maximum.accumulate(np.maximum(cdf, 0.0))
        cdf /= cdf[-1]
        return inverse_cdf_table(cdf, r)

    return _ANGLE_TABLES.get_or_build("chi3", build)


def _is_isotropic_noise(noise) -> bool:
    return isinstance(noise, IsotropicBingham) and abs(abs(float(noise.mean()[0])) - 1.0) < 1e-15


def _uniforms(gen, out: np.ndarray) -> np.ndarray:
    """Three uniforms per particle into ``out`` (n, 3): Philox4x32-10 of the particle's index
    under a key of two 32-bit words drawn from ``gen``
    (:func:`orienttrack._kernels.particles.philox_uniforms`)."""
    from .._kernels.particles import philox_uniforms

    key = gen.integers(0, 1 << 32, size=2, dtype=np.int64)
    philox_uniforms(int(key[0]), int(key[1]), out)
    return out


def _moved(q, noise, delta, body: bool, gen, out=None, uniforms=None) -> np.ndarray:
    """``q_i ⊗ delta ⊗ w_i`` (``body``) or ``w_i ⊗ delta ⊗ q_i`` with ``w_i ~ noise``, normalised,
    into ``out`` (n, 4) (a new array when ``None``; never ``q``); ``uniforms`` (n, 3), when
    given, is the buffer the draws are made into."""
    from .._kernels import particles as kernels

    n = q.shape[0]
    out = np.empty((n, 4)) if out is None else out
    d = Q.identity() if delta is None else np.asarray(delta, dtype=float)
    if _is_isotropic_noise(noise):
        uniforms = _uniforms(gen, np.empty((n, 3)) if uniforms is None else uniforms)
        kernels.predict_isotropic(q, uniforms, *_angle_table(float(noise.kappa)), d, body, out)
    else:
        w = np.ascontiguousarray(Q.as_quaternion(noise.sample(n, rng=gen), "noise samples"))
        kernels.predict_draws(q, w, d, body, out)
    return out


def sample_isotropic_noise(kappa: float, n: int, rng=None) -> np.ndarray:
    """Draw ``n`` rotations from ``IsotropicBingham(identity, kappa)`` (fast path for noise).

    The rotation angle by inverse-CDF sampling from a cached table (see :func:`_angle_table`),
    the axis uniform on the sphere; the draws :meth:`ParticleFilter.predict` makes.

    Returns
    -------
    numpy.ndarray of shape (n, 4), canonical sign.
    """
    n = as_positive_int(n, "n")
    noise = IsotropicBingham(Q.identity(), kappa)
    return _moved(np.tile(Q.identity(), (n, 1)), noise, None, True, as_rng(rng))


#: Resamplers by name.
RESAMPLERS = {
    "systematic": systematic_resample,
    "stratified": stratified_resample,
    "residual": residual_resample,
    "multinomial": multinomial_resample,
}


class ParticleFilter(Filter):
    """Bootstrap particle filter over one orientation.

    Parameters
    ----------
    prior : Distribution, optional
        Initial belief; ``n_particles`` are drawn from it (``Uniform()`` by default). A
        :class:`~orienttrack.distributions.Particles` prior of exactly ``n_particles`` is
        taken as is (particles and weights).
    n_particles : int
        Number of particles ``n``.
    noise : Distribution, optional
        Default process noise (anything with ``sample``).
    outlier_weight : float, optional
        Default outlier weight ``eps`` in ``[0, 1)`` of :meth:`update`.
    frame : {"body", "world"}
        Default frame of the motion model.
    resampler : {"systematic", "stratified", "residual", "multinomial"}
    ess_threshold : float
        Resample when the effective sample size drops below ``ess_threshold · n``
        (in ``[0, 1]``; 1 resamples after every update, 0 never).
    roughening : float
        Roughening constant ``K >= 0`` (see the module notes).
    bandwidth : float, optional
        Kernel concentration of the :class:`Particles` belief (``None``: rule of thumb).
    motion : MotionModel, optional
        A motion model with a per-particle state (see the module notes); the states start
        from ``motion.initial_state``. With it, :meth:`predict` moves the particles by the
        model (given ``rate`` for a gyro) and takes no ``delta``, ``noise`` or ``frame``.
    rng : None, int or numpy.random.Generator
    """

    def __init__(self, prior=None, n_particles: int = 1000, noise=None, outlier_weight=None,
                 frame: str = "body", resampler: str = "systematic", ess_threshold: float = 0.5,
                 roughening: float = 0.2, bandwidth=None, motion=None, rng=None):
        super().__init__(noise=noise, outlier_weight=outlier_weight, frame=frame)
        if motion is not None and not isinstance(motion, MotionModel):
            raise TypeError(f"motion must be a MotionModel or None, got {type(motion).__name__}")
        if motion is not None and noise is not None:
            raise ValueError("noise is the motion model's with motion=...; pass one of them, not both")
        self.motion = motion
        self.n_particles = as_positive_int(n_particles, "n_particles")
        if not isinstance(resampler, str) or resampler not in RESAMPLERS:
            raise ValueError(f"resampler must be one of {sorted(RESAMPLERS)}, got {resampler!r}")
        self.resampler = resampler
        self.ess_threshold = as_real_number(ess_threshold, "ess_threshold", minimum=0.0, maximum=1.0)
        self.roughening = as_real_number(roughening, "roughening", minimum=0.0)
        self.bandwidth = (None if bandwidth is None
                          else as_real_number(bandwidth, "bandwidth", minimum=0.0, strict=True))
        self.rng = as_rng(rng)
        self.n_resamples = 0
        if prior is None:
            prior = Uniform()
        if not isinstance(prior, Distribution):
            raise TypeError(f"prior must be a Distribution, got {type(prior).__name__}")
        if isinstance(prior, Particles) and len(prior) == self.n_particles:
            self._q = np.array(prior.quats)
            self._w = np.array(prior.weights)
        else:
            self._q = np.ascontiguousarray(Q.as_quaternion(prior.sample(self.n_particles, rng=self.rng), "prior samples"))
            self._w = np.full(self.n_particles, 1.0 / self.n_particles)
        self._s = None if motion is None else motion.initial_state(self.n_particles, self.rng)
        self._buffers = {}

    def _buffer(self, name: str, shape, dtype=float) -> np.ndarray:
        """The filter's own scratch array ``name``, reused from step to step (fresh pages for
        every step's arrays cost as much as a pass over them)."""
        b = self._buffers.get(name)
        if b is None or b.shape != shape or b.dtype != dtype:
            b = self._buffers[name] = np.empty(shape, dtype=dtype)
        return b

    def _spare(self, current: np.ndarray, name: str) -> np.ndarray:
        """A buffer shaped like ``current`` (the particles or the weights) that is not it."""
        b = self._buffer(name, current.shape, current.dtype)
        if b is current:  # (after a swap the spare is the array in use)
            b = self._buffers[name] = np.empty_like(current)
        return b

    def _swap(self, attr: str, name: str, new: np.ndarray) -> None:
        """Make ``new`` the filter's ``attr`` array; the old one becomes the spare ``name``.
        The filter's arrays never leave it (its properties return copies), so reusing is safe."""
        self._buffers[name] = getattr(self, attr)
        setattr(self, attr, new)

    # ----------------------------------------------------------------- state
    @property
    def quats(self) -> np.ndarray:
        """Particle rotations (n, 4) (a copy), as :attr:`Particles.quats <orienttrack.distributions.Particles.quats>`."""
        return self._q.copy()

    @property
    def particles(self) -> np.ndarray:
        """Deprecated name of :attr:`quats`."""
        warnings.warn("ParticleFilter.particles is deprecated; use ParticleFilter.quats", DeprecationWarning,
                      stacklevel=2)
        return self.quats

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (n,) (a copy)."""
        return self._w.copy()

    @property
    def states(self) -> np.ndarray | None:
        """Motion states (n, 3) (a copy; radians per frame), ``None`` without a motion model."""
        return None if self._s is None else self._s.copy()

    @property
    def state_mean(self) -> np.ndarray | None:
        """Weighted mean motion state (3,), the velocity or bias estimate; ``None`` without a motion model."""
        return None if self._s is None else self._w @ self._s

    def effective_sample_size(self) -> float:
        """Kish's effective sample size ``1 / Σ w_i²`` (a method, as on
        :meth:`Particles.effective_sample_size <orienttrack.distributions.Particles.effective_sample_size>`)."""
        return float(1.0 / np.dot(self._w, self._w))

    @property
    def belief(self) -> Particles:
        """The belief as :class:`~orienttrack.distributions.Particles` (KDE density)."""
        return Particles(self._q, self._w, bandwidth=self.bandwidth)

    def to_bingham(self):
        """Maximum-likelihood Bingham fitted to the weighted particles."""
        from ..distributions.bingham import Bingham

        return Bingham.fit(self._q, self._w)

    def mean(self) -> np.ndarray:
        """Weighted mean rotation (principal eigenvector of the weighted scatter), (4,)."""
        return Q.average(self._q, self._w)

    # --------------------------------------------------------------- predict
    def predict(self, delta=None, noise=None, frame=None, rate=None) -> None:
        """Move every particle: ``q_i ⊗ delta ⊗ w_i`` (body) or ``w_i ⊗ delta ⊗ q_i`` (world).

        See :meth:`Filter.predict`; ``noise`` may be any distribution with ``sample``.
        ``Uniform`` noise redraws every particle uniformly. With a motion model the model
        moves orientations and states instead, given ``rate`` (3,), the step's measured body
        rate in radians per frame, when the model needs one (a gyro).

        Raises
        ------
        ValueError
            For ``delta``, ``noise`` or ``frame`` with a motion model, a missing ``rate`` that
            the model needs, or a ``rate`` without a motion model.
        """
        if self.motion is not None:
            if delta is not None or noise is not None or frame is not None:
                raise ValueError("a ParticleFilter with a motion model moves by it: pass rate=, not delta, "
                                 "noise or frame")
            self._q, self._s = self.motion.propagate(self._q, self._s, self.rng, rate=rate)
            self._q = np.ascontiguousarray(self._q)
            return
        if rate is not None:
            raise ValueError("rate is the measured rate of a motion model's step; this filter has no motion model")
        frame = self._frame(frame)
        noise = self._noise(noise)
        d = as_delta(delta, "delta")
        if noise is not None and isinstance(noise, Uniform):
            self._q = np.ascontiguousarray(Q.random(self.n_particles, rng=self.rng))
            self._w = np.full(self.n_particles, 1.0 / self.n_particles)
            return
        if noise is None and d is None:
            return
        if noise is None:  # q ⊗ d or d ⊗ q: the same kernel with identity draws
            from .._kernels.particles import predict_draws

            out = self._spare(self._q, "quats")
            predict_draws(self._q, np.tile(Q.identity(), (self.n_particles, 1)), d, frame == "body", out)
            self._swap("_q", "quats", out)
            return
        out = _moved(self._q, noise, d, frame == "body", self.rng, out=self._spare(self._q, "quats"),
                     uniforms=self._buffer("uniforms", (self.n_particles, 3)))
        self._swap("_q", "quats", out)

    # ---------------------------------------------------------------- update
    def update(self, measurement, outlier_weight=None) -> None:
        """Reweight by the likelihood, resample if the ESS is low, roughen. See :meth:`Filter.update`."""
        eps = self._eps(outlier_weight)
        if measurement is None or isinstance(measurement, Uniform):
            return
        if not isinstance(measurement, Distribution):
            raise TypeError(f"measurement must be a Distribution or None, got {type(measurement).__name__}")
        from .._kernels.particles import reweight

        # the particles are unit quaternions the filter made: no validation pass over them
        ll = np.ascontiguousarray(measurement.log_prob_unit(self._q), dtype=float)
        if ll.shape != self._w.shape:
            raise ValueError(f"measurement log density must have shape {self._w.shape}, got {ll.shape}")
        floor = math.log(eps) - _LOG_PI2 if eps > 0.0 else -np.inf
        keep = math.log1p(-eps) if eps > 0.0 else 0.0
        w = self._spare(self._w, "weights")
        status, ess = reweight(self._w, ll, keep, floor, w)
        if status == 1:
            raise ValueError("measurement log density must not be NaN or +inf at the particles")
        if status == 2:
            raise ValueError("the measurement gives every particle zero likelihood")
        self._swap("_w", "weights", w)
        if ess < self.ess_threshold * self.n_particles:
            self.resample()

    def resample(self) -> None:
        """Resample with the configured resampler, then roughen (weights become equal)."""
        from .._kernels import particles as kernels

        n = self.n_particles
        sigma = self._spread() if self.roughening > 0 else 0.0
        sigma_s = self._state_spread() if self.roughening > 0 else 0.0
        if self.resampler == "systematic":  # (the others allocate their indices)
            idx = self._buffer("index", (n,), np.int64)
            kernels.systematic(self._w, self.rng.random(), idx)  # the filter's weights are normalised
        else:
            idx = _RESAMPLE[self.resampler](self._w, self.rng)
        out = self._spare(self._q, "quats")
        if sigma > 0:
            kernels.roughen(self._q, idx, _uniforms(self.rng, self._buffer("uniforms", (n, 3))), *_chi3_table(),
                            self.roughening * sigma * n ** (-1.0 / 3.0), out, self._buffer("work", (n,)))
        else:
            kernels.gather(self._q, idx, out)
        self._swap("_q", "quats", out)
        if self._s is not None:
            self._s = self._s[idx]
            if sigma_s > 0:
                self._s += self.roughening * sigma_s * n ** (-1.0 / 3.0) * self.rng.standard_normal((n, 3))
        self._w.fill(1.0 / n)
        self.n_resamples += 1

    def _state_spread(self) -> float:
        """Weighted per-axis standard deviation of the motion states (0 without a state)."""
        if self._s is None or not self.motion.has_state:
            return 0.0
        d = self._s - self._w @ self._s
        return math.sqrt(float(self._w @ np.sum(d * d, axis=1)) / 3.0)

    # ------------------------------------------------------------- sequences
    def run(self, measurements, deltas=None, rates=None) -> list:
        """Filter a whole sequence (see :meth:`Filter.run`).

        With a motion model every later frame ``t`` predicts with the model (given
        ``rates[t - 1]``, shape ``(T - 1, 3)`` in radians per frame, when it needs a measured
        rate) instead of ``deltas``.
        """
        if self.motion is None:
            if rates is not None:
                raise ValueError("rates are the measured rates of a motion model; this filter has no motion model")
            return super().run(measurements, deltas)
        if deltas is not None:
            raise ValueError("a ParticleFilter with a motion model moves by it: pass rates=, not deltas")
        measurements = list(measurements)
        r = as_rates(rates, max(len(measurements) - 1, 0)) if self.motion.needs_rates else None
        out = []
        for t, z in enumerate(measurements):
            if t > 0:
                self.predict(rate=None if r is None else r[t - 1])
            self.update(z)
            out.append(self.belief)
        return out

    def _spread(self) -> float:
        """Per-axis std (radians) of the particles' rotation vectors about their mean.

        From the weighted scatter matrix: with ``l`` its largest eigenvalue (the mean squared
        cosine of the half angle to the mean rotation), ``E[sin²(theta/2)] = 1 - l`` and
        ``E|v|² ≈ 4 (1 - l)`` for small angles, so ``sigma² = 4 (1 - l) / 3``; it only
        scales the roughening.
        """
        from .._kernels.particles import scatter

        top = float(np.linalg.eigvalsh(scatter(self._q, self._w))[-1])
        return math.sqrt(max(4.0 * (1.0 - min(top, 1.0)) / 3.0, 0.0))

    def __repr__(self) -> str:
        motion = "" if self.motion is None else f", motion={self.motion!r}"
        return f"ParticleFilter(n_particles={self.n_particles}, resampler={self.resampler!r}{motion})"
