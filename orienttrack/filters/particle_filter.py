"""Particle filter over one orientation, with vectorised resamplers and roughening.

* **predict** moves every particle by the motion model, ``q_i ⊗ delta ⊗ w_i`` (body frame)
  or ``w_i ⊗ delta ⊗ q_i`` (world frame), with one independent noise draw ``w_i`` per
  particle (an isotropic Bingham about the identity is drawn by inverse-CDF sampling of its
  rotation angle, :func:`sample_isotropic_noise`);
* **update** multiplies the weights by the likelihood at the particles (log space), then
  resamples when the effective sample size ``1 / Σ w_i²`` falls below
  ``ess_threshold · n``, and roughens the resampled set.

Resampling
----------
The resamplers here (:func:`systematic_resample`, :func:`stratified_resample`,
:func:`residual_resample`, :func:`multinomial_resample`) are vectorised (one ``cumsum``
and one ``searchsorted``) and draw from a ``numpy.random.Generator``. They are used instead
of ``filterpy.monte_carlo``'s: those loop in Python over the particles (about 100 ms at
10^5 particles against about 1-2 ms here, see ``benchmarks/bench_filters.py``), draw from
numpy's global random state (so a filter seeded with ``rng=`` would not be reproducible),
and filterpy's ``residual_resample`` forms the residuals as ``w - floor(N w)`` instead of
``N w - floor(N w)``.

Roughening
----------
After resampling, duplicated particles are spread by a small random rotation in the body
frame, ``q_i ⊗ exp(s · e_i)`` with ``e_i ~ N(0, I_3)`` and
``s = roughening · sigma · n^(-1/3)`` (Gordon, Salmond and Smith, 1993), ``sigma`` being
the per-axis standard deviation (radians) of the particles' rotation vectors about their
mean before resampling (from the weighted scatter matrix, see ``ParticleFilter._spread``).
``roughening=0`` switches it off.

Layout and threads
------------------
The particles are kept as C-contiguous rows ``(4, n)`` (coordinate, particle) and exposed
as their transpose, an ``(n, 4)`` view: every elementwise step of predict, resample and
roughening runs over contiguous memory, and a likelihood that reads rows (a
:class:`~orienttrack.distributions.GridHistogram`) takes them without a copy. No step calls
a threaded BLAS routine (small ``(4, 4)`` products and the scatter matrix use einsum): its
worker threads keep spinning after the call and take a core from the threads below. From
``2**15`` particles the noise's normals are drawn on a worker thread while the main thread
turns the uniforms into angles, and the particle products run on two halves; the generator
is used by one thread at a time in the same order, so a seeded filter draws the same
numbers either way.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively;
densities are w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array, as_positive_int, as_real_number, as_rng
from ..distributions.base import Distribution
from ..distributions.bingham import IsotropicBingham
from ..distributions.particles import Particles
from ..distributions.uniform import Uniform
from .base import Filter, as_delta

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
    c = np.cumsum(weights)
    c[-1] = 1.0
    return np.minimum(np.searchsorted(c, positions, side="right"), len(weights) - 1)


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
    w = _check_weights(weights)
    n = w.size
    return _search(w, (as_rng(rng).random() + np.arange(n)) / n)


def stratified_resample(weights, rng=None) -> np.ndarray:
    """Stratified resampling: one uniform draw in each stratum ``[i/n, (i+1)/n)``. See :func:`systematic_resample`."""
    w = _check_weights(weights)
    n = w.size
    return _search(w, (as_rng(rng).random(n) + np.arange(n)) / n)


def multinomial_resample(weights, rng=None) -> np.ndarray:
    """Multinomial resampling: ``n`` independent draws (sorted). See :func:`systematic_resample`."""
    w = _check_weights(weights)
    return _search(w, np.sort(as_rng(rng).random(w.size)))


def residual_resample(weights, rng=None) -> np.ndarray:
    """Residual resampling: ``floor(n w_i)`` copies of each particle, the rest multinomially
    from the residuals ``n w_i - floor(n w_i)``. See :func:`systematic_resample`."""
    w = _check_weights(weights)
    n = w.size
    nw = n * w
    copies = np.floor(nw).astype(np.int64)
    base = np.repeat(np.arange(n), copies)
    rest = n - base.size
    if rest == 0:
        return base
    resid = nw - copies
    extra = _search(resid / resid.sum(), np.sort(as_rng(rng).random(rest)))
    return np.sort(np.concatenate([base, extra]))


_ANGLE_TABLES: dict = {}
_TABLE_SIZE = 8193
#: Buckets of the uniform-spacing index that brackets a draw in the angle table.
_LOOKUP_SIZE = 1 << 16


def _angle_table(kappa: float):
    """Inverse CDF of the rotation angle of ``IsotropicBingham(identity, kappa)``, tabulated.

    With Haar measure the angle ``theta`` has density ``(1 - cos theta) / pi`` on ``[0, pi]``,
    so the isotropic Bingham's angle has density ``∝ sin²(theta/2) exp(kappa cos²(theta/2))``.
    It is tabulated on ``theta = pi u^2`` (dense near 0, where a concentrated noise lives; 8,193
    nodes), integrated with the trapezoid rule in log-shifted form and inverted by linear
    interpolation.

    Returns ``(cdf, theta, slopes, lookup, crowded)``: ``slopes[j]`` is the slope of the
    piece ``[cdf[j], cdf[j+1]]`` (as :func:`numpy.interp` computes it), ``lookup[b]`` the
    last node ``j`` with ``cdf[j] <= b / 2**16`` and ``crowded[b]`` whether more than one
    node lies in ``(b / 2**16, (b + 1) / 2**16]`` (see :func:`_interp_table`).
    """
    hit = _ANGLE_TABLES.get(kappa)
    if hit is not None:
        return hit
    u = np.linspace(0.0, 1.0, _TABLE_SIZE)
    theta = np.pi * u * u
    logp = 2.0 * np.log(np.maximum(np.sin(theta / 2.0), 1e-300)) - kappa * np.sin(theta / 2.0) ** 2
    p = np.exp(logp - logp.max())
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(theta))])
    cdf /= cdf[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        slopes = np.diff(theta) / np.diff(cdf)
    lookup = np.searchsorted(cdf, np.arange(_LOOKUP_SIZE + 1) / _LOOKUP_SIZE, side="right") - 1
    crowded = np.diff(lookup) > 1
    if len(_ANGLE_TABLES) > 64:
        _ANGLE_TABLES.clear()
    _ANGLE_TABLES[kappa] = (cdf, theta, slopes, lookup, crowded)
    return _ANGLE_TABLES[kappa]


def _interp_table(x: np.ndarray, cdf, theta, slopes, lookup, crowded) -> np.ndarray:
    """``numpy.interp(x, cdf, theta)`` for ``x`` in ``[0, 1)``, bit for bit, without a binary search.

    The bracketing node ``j`` (the last with ``cdf[j] <= x``) is ``lookup[b]`` or the node
    after it when the bucket ``b = floor(2**16 x)`` holds at most one node (one comparison);
    the few draws in crowded buckets are bracketed by ``searchsorted``. The value is numpy's
    own formula, ``slopes[j] * (x - cdf[j]) + theta[j]`` (``theta[j]`` where
    ``x == cdf[j]``). Gathers use ``mode="clip"`` (no bounds pass; ``j + 1`` past the last
    node reads the last node, whose ``cdf`` is 1 > ``x``).
    """
    b = (x * _LOOKUP_SIZE).astype(np.intp)  # exact: the scale is a power of two
    np.minimum(b, _LOOKUP_SIZE - 1, out=b)
    j = np.take(lookup, b, mode="clip")
    j += np.take(cdf, j + 1, mode="clip") <= x
    last = cdf.size - 2
    np.minimum(j, last, out=j)
    far = np.nonzero(np.take(crowded, b, mode="clip"))[0]
    if far.size:
        j[far] = np.minimum(np.searchsorted(cdf, x[far], side="right") - 1, last)
    at = np.take(cdf, j, mode="clip")
    out = np.take(slopes, j, mode="clip")
    out *= x - at
    out += np.take(theta, j, mode="clip")
    exact = at == x
    if np.any(exact):
        out[exact] = theta[j[exact]]
    return out


#: Batches of at least this many particles split their elementwise work over two threads.
_THREADED_MIN = 1 << 15


def _isotropic_noise_rows(kappa: float, n: int, gen: np.random.Generator, threaded: bool = False) -> np.ndarray:
    """The draws of :func:`sample_isotropic_noise` as rows ``(4, n)`` (w, x, y, z), C-contiguous.

    The angle from one uniform per draw, then the axis from three standard normals per draw
    (drawn as rows ``(3, n)``), normalised together with the sine of the half angle. With
    ``threaded``, the normals are drawn on a worker thread (numpy's generators release the
    GIL while they fill an array) while this thread turns the uniforms into angles; the
    generator is used by one thread at a time and in the same order, so the draws are
    those of the unthreaded path.
    """
    uniforms = gen.random(n)
    angle = _interp_table(uniforms, *_angle_table(float(kappa)))
    half = np.multiply(angle, 0.5, out=angle)
    out = np.empty((4, n))
    np.cos(half, out=out[0])
    scale = np.sin(half)
    axis = gen.standard_normal((3, n))
    norm = axis[0] * axis[0]
    norm += axis[1] * axis[1]
    norm += axis[2] * axis[2]
    np.sqrt(norm, out=norm)
    scale /= norm
    np.multiply(axis, scale, out=out[1:])
    return out


def sample_isotropic_noise(kappa: float, n: int, rng=None) -> np.ndarray:
    """Draw ``n`` rotations from ``IsotropicBingham(identity, kappa)`` (fast path for noise).

    The rotation angle by inverse-CDF sampling from a cached table (see :func:`_angle_table`),
    the axis uniform on the sphere.

    Returns
    -------
    numpy.ndarray of shape (n, 4), canonical sign.
    """
    return np.ascontiguousarray(_isotropic_noise_rows(kappa, int(n), as_rng(rng)).T)


def _multiply_rows(p: np.ndarray, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product of quaternions stored as rows ``(4, n)``; same arithmetic as ``Q.multiply``.

    ``p`` and ``q`` may be strided views (the transpose of an ``(n, 4)`` array, say); the
    product is written into ``out`` (rows ``(4, n)``, a new array by default).
    """
    if out is None:
        out = np.empty((4, p.shape[1]))
    tmp = np.empty_like(out[0])
    for row, terms in enumerate(_PRODUCT_TERMS):
        acc = out[row]
        for j, (sign, a, b) in enumerate(terms):
            if j == 0:
                np.multiply(p[a], q[b], out=acc)
                continue
            np.multiply(p[a], q[b], out=tmp)
            if sign > 0:
                acc += tmp
            else:
                acc -= tmp
    return out


# Terms of the Hamilton product, row by row, in the order ``Q._raw_multiply`` sums them:
# (sign, index into p, index into q).
_PRODUCT_TERMS = (
    ((1, 0, 0), (-1, 1, 1), (-1, 2, 2), (-1, 3, 3)),
    ((1, 0, 1), (1, 1, 0), (1, 2, 3), (-1, 3, 2)),
    ((1, 0, 2), (-1, 1, 3), (1, 2, 0), (1, 3, 1)),
    ((1, 0, 3), (1, 1, 2), (-1, 2, 1), (1, 3, 0)),
)


def _matrix_rows(m: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``m @ rows`` for a (4, 4) matrix and rows ``(4, n)``, without BLAS.

    numpy's einsum loop, single-threaded: a threaded BLAS product for this shape is fast
    itself, but its worker threads then spin for a while and take a core away from the
    threads of the likelihood (the nearest-vertex search of a histogram) on a two-core
    machine.
    """
    return np.einsum("ij,jn->in", m, rows)


def _normalized_rows(q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rows ``(4, n)`` divided by their norm, as ``q / np.linalg.norm(q.T, axis=-1)``.

    Written into ``out`` (any ``(4, n)`` array or view, e.g. the transpose of an ``(n, 4)``
    array; a new array by default).
    """
    norm = q[0] * q[0]
    for j in (1, 2, 3):
        norm += q[j] * q[j]
    np.sqrt(norm, out=norm)
    return np.divide(q, norm, out=out)


def _moved_rows(q: np.ndarray, w: np.ndarray, m, body: bool, threaded: bool) -> np.ndarray:
    """Normalised ``q ⊗ (m w)`` (``body``) or ``(m w) ⊗ q`` as new rows ``(4, n)``.

    ``q`` and ``w`` are rows ``(4, n)``, ``m`` a (4, 4) matrix or ``None`` (identity); with
    ``threaded`` the two halves of the columns run on two threads (:func:`_by_halves`).
    """
    out = np.empty((4, q.shape[1]))

    def move(cols):
        noise = w[:, cols] if m is None else _matrix_rows(m, w[:, cols])
        rows = _multiply_rows(q[:, cols], noise) if body else _multiply_rows(noise, q[:, cols])
        _normalized_rows(rows, out=out[:, cols])

    _by_halves(move, q.shape[1], threaded)
    return out


def _roughened_rows(q: np.ndarray, step: np.ndarray, threaded: bool) -> np.ndarray:
    """Normalised ``q ⊗ exp(step)`` as new rows ``(4, n)`` for rows ``q`` and rotation vectors
    ``step`` ``(3, n)``; with ``threaded`` the two halves of the columns run on two threads."""
    out = np.empty((4, q.shape[1]))

    def roughen(cols):
        _normalized_rows(_multiply_rows(q[:, cols], _rotvec_rows(step[:, cols])), out=out[:, cols])

    _by_halves(roughen, q.shape[1], threaded)
    return out


def _by_halves(work, n: int, threaded: bool) -> None:
    """Run ``work(cols)`` over the columns ``0..n`` of the caller's rows: as two halves on the
    grid's two threads with ``threaded``, else at once (elementwise work, so the result does
    not depend on the split)."""
    work(slice(None))


def _as_rows(q: np.ndarray) -> np.ndarray:
    """Particles ``q`` (n, 4) as C-contiguous rows ``(4, n)`` (no copy if ``q.T`` already is).

    The filter keeps its particles as the transpose ``rows.T`` of such rows, an (n, 4) view
    whose every coordinate is contiguous: the row helpers here and the likelihoods that
    read rows (e.g. :meth:`GridHistogram.prob <orienttrack.distributions.GridHistogram.prob>`)
    run over it without copies.
    """
    return np.ascontiguousarray(np.asarray(q, dtype=float).T)


def _rotvec_rows(v: np.ndarray) -> np.ndarray:
    """``Q.from_rotvec`` of rotation vectors stored as rows ``(3, n)``, as rows ``(4, n)``."""
    theta = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    half = 0.5 * theta
    small = theta < 1e-4
    scale = np.where(small, 0.5 - theta**2 / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    out = np.empty((4, v.shape[1]))
    np.cos(half, out=out[0])
    np.multiply(scale, v, out=out[1:])
    return out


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
    rng : None, int or numpy.random.Generator
    """

    def __init__(self, prior=None, n_particles: int = 1000, noise=None, outlier_weight=None,
                 frame: str = "body", resampler: str = "systematic", ess_threshold: float = 0.5,
                 roughening: float = 0.2, bandwidth=None, rng=None):
        super().__init__(noise=noise, outlier_weight=outlier_weight, frame=frame)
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
            self._q = _as_rows(prior.quats).T
            self._w = np.array(prior.weights)
        else:
            self._q = _as_rows(Q.as_quaternion(prior.sample(self.n_particles, rng=self.rng), "prior samples")).T
            self._w = np.full(self.n_particles, 1.0 / self.n_particles)

    # ----------------------------------------------------------------- state
    @property
    def particles(self) -> np.ndarray:
        """Particle rotations (n, 4) (a copy)."""
        return self._q.copy()

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (n,) (a copy)."""
        return self._w.copy()

    @property
    def effective_sample_size(self) -> float:
        """``1 / Σ w_i²`` (summed by einsum: a threaded BLAS dot can stall on busy cores)."""
        return float(1.0 / np.einsum("i,i->", self._w, self._w))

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
    def predict(self, delta=None, noise=None, frame=None) -> None:
        """Move every particle: ``q_i ⊗ delta ⊗ w_i`` (body) or ``w_i ⊗ delta ⊗ q_i`` (world).

        See :meth:`Filter.predict`; ``noise`` may be any distribution with ``sample``.
        ``Uniform`` noise redraws every particle uniformly.
        """
        frame = self._frame(frame)
        noise = self._noise(noise)
        d = as_delta(delta, "delta")
        q = self._q
        if noise is not None and isinstance(noise, Uniform):
            self._q = _as_rows(Q.random(self.n_particles, rng=self.rng)).T
            self._w = np.full(self.n_particles, 1.0 / self.n_particles)
            return
        if noise is not None:
            # noise as rows (4, n): every elementwise step runs over contiguous memory
            threaded = self.n_particles >= _THREADED_MIN
            if isinstance(noise, IsotropicBingham) and abs(abs(noise.mean[0]) - 1.0) < 1e-15:
                w = _isotropic_noise_rows(noise.kappa, self.n_particles, self.rng, threaded)
            else:
                w = np.asarray(noise.sample(self.n_particles, rng=self.rng), dtype=float).T
            # d ⊗ w = L(d) w or w ⊗ d = R(d) w, then q ⊗ (d ⊗ w) or (w ⊗ d) ⊗ q
            m = None if d is None else (Q.left_matrix(d) if frame == "body" else Q.right_matrix(d))
            self._q = _moved_rows(q.T, w, m, frame == "body", threaded).T
            return
        if d is not None:  # q ⊗ d = R(d) q, d ⊗ q = L(d) q: one (n, 4) x (4, 4) product
            q = q @ (Q.right_matrix(d) if frame == "body" else Q.left_matrix(d)).T
        self._q = _as_rows(q / np.linalg.norm(q, axis=-1, keepdims=True)).T

    # ---------------------------------------------------------------- update
    def update(self, measurement, outlier_weight=None) -> None:
        """Reweight by the likelihood, resample if the ESS is low, roughen. See :meth:`Filter.update`."""
        eps = self._eps(outlier_weight)
        if measurement is None or isinstance(measurement, Uniform):
            return
        if not isinstance(measurement, Distribution):
            raise TypeError(f"measurement must be a Distribution or None, got {type(measurement).__name__}")
        ll = np.asarray(measurement.log_prob(self._q), dtype=float)
        # a NaN or +inf makes the sum NaN or +inf (one pass; -inf alone leaves it below +inf)
        if not ll.sum() < np.inf and (np.any(np.isnan(ll)) or np.any(ll == np.inf)):
            raise ValueError("measurement log density must not be NaN or +inf at the particles")
        if eps > 0.0:
            ll = np.logaddexp(ll + math.log1p(-eps), math.log(eps) - _LOG_PI2)
        with np.errstate(divide="ignore"):
            lw = np.log(self._w)
        lw += ll
        top = lw.max()
        if top == -np.inf:
            raise ValueError("the measurement gives every particle zero likelihood")
        lw -= top
        w = np.exp(lw, out=lw)
        w /= w.sum()
        self._w = w
        if self.effective_sample_size < self.ess_threshold * self.n_particles:
            self.resample()

    def resample(self) -> None:
        """Resample with the configured resampler, then roughen (weights become equal)."""
        sigma = self._spread() if self.roughening > 0 else 0.0
        n = self.n_particles
        idx = RESAMPLERS[self.resampler](self._w, rng=self.rng)
        threaded = n >= _THREADED_MIN
        # the roughening normals come next from the generator: drawn on a worker thread
        # while this one gathers the particles
        rows = np.take(self._q.T, idx, axis=1)  # (4, n): the particle rows, gathered row by row
        if sigma > 0:
            step = self.rng.standard_normal((3, n))
            step *= self.roughening * sigma * n ** (-1.0 / 3.0)
            rows = _roughened_rows(rows, step, threaded)
        self._q = rows.T
        self._w = np.full(self.n_particles, 1.0 / self.n_particles)
        self.n_resamples += 1

    def _spread(self) -> float:
        """Per-axis std (radians) of the particles' rotation vectors about their mean.

        From the weighted scatter matrix: with ``l`` its largest eigenvalue (the mean squared
        cosine of the half angle to the mean rotation), ``E[sin²(theta/2)] = 1 - l`` and
        ``E|v|² ≈ 4 (1 - l)`` for small angles, so ``sigma² = 4 (1 - l) / 3``. Ten dot
        products over the particle rows; it only scales the roughening.
        """
        rows = self._q.T
        weighted = rows * self._w
        S = np.empty((4, 4))
        for i in range(4):  # einsum dots: no threaded BLAS call (see _matrix_rows)
            for j in range(i, 4):
                S[i, j] = S[j, i] = np.einsum("n,n->", weighted[i], rows[j])
        top = float(np.linalg.eigvalsh(S)[-1])
        return math.sqrt(max(4.0 * (1.0 - min(top, 1.0)) / 3.0, 0.0))

    def __repr__(self) -> str:
        return f"ParticleFilter(n_particles={self.n_particles}, resampler={self.resampler!r})"
