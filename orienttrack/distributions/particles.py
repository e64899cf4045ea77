"""Weighted particle sets with an isotropic-Bingham kernel density estimate (``Particles``).

Conventions: scalar-first ``(w, x, y, z)`` Hamilton quaternions, active rotations, densities
w.r.t. the rotation measure of total volume ``pi**2`` (uniform density ``1/pi**2``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .. import quaternion as Q
from .._validation import (
    as_finite_array,
    as_nonnegative_int,
    as_normalized_weights,
    as_positive_int,
    as_real_array,
    as_real_number,
    as_rng,
)
from .algebra import POINTWISE, check_power, rule
from .base import (
    Distribution,
    as_rotation_or_identity,
    register,
    restored_probabilities,
)
from .bingham import Bingham, IsotropicBingham
from .normalizer import bingham_log_normalizer

__all__ = ["Particles", "rule_of_thumb_bandwidth"]

_LOG2 = math.log(2.0)
#: Kernel values below this fraction of the kernel peak are neglected in the sparse path.
_KERNEL_CUTOFF = 1e-16
#: (query, particle) pairs per dense block (small enough to stay in cache).
_BLOCK = 1 << 16
#: Up to this many pairs in all, the sum is done densely without a KD-tree.
_DENSE_DIRECT = 1 << 20
#: Below this many particles a dense sum is always cheaper than a range search.
_SPARSE_MIN_PARTICLES = 4096
#: Largest number of (query, particle) pairs held at once by the range search.
_PAIRS = 1 << 21
#: Bandwidth limits (kappa): the kernel stays wider than about 1e-3 rad.
_KAPPA_MAX = 2.0e6
_KAPPA_MIN = 1e-6


def rule_of_thumb_bandwidth(quats, weights) -> float:
    """Silverman-style kernel concentration ``kappa`` for weighted rotations.

    With ``sigma^2`` the weighted mean squared rotation-vector distance to the weighted mean
    rotation, divided by 3 (per-axis variance, radians^2), and ``n_eff = 1 / Σ w_i^2``:
    ``sigma_h = sigma (4 / ((d + 2) n_eff))^(1 / (d + 4))`` with ``d = 3`` and
    ``kappa = 2 / sigma_h^2`` (an isotropic Bingham has per-axis tangent variance about
    ``2 / kappa``), clipped to ``[1e-6, 2e6]``.

    Parameters
    ----------
    quats : array_like of shape (n, 4)
        Unit quaternions (either sign).
    weights : array_like of shape (n,)
        Non-negative weights summing to 1.

    Returns
    -------
    float
        ``kappa``. Like Silverman's rule this suits unimodal sets; it over-smooths
        multimodal ones (pass ``bandwidth=`` then).
    """
    q = Q.as_quaternion(quats, "quats")
    w = as_real_array(weights, "weights")
    scatter = (q * w[:, None]).T @ q
    mean = np.linalg.eigh(0.5 * (scatter + scatter.T))[1][:, -1]
    c = np.minimum(np.abs(q @ mean), 1.0)
    angle = 2.0 * np.arctan2(np.sqrt(np.maximum(1.0 - c * c, 0.0)), c)  # to the mean rotation
    sigma2 = float(np.dot(w, angle * angle)) / 3.0
    n_eff = 1.0 / float(np.dot(w, w))
    d = 3
    h2 = sigma2 * (4.0 / ((d + 2) * n_eff)) ** (2.0 / (d + 4))
    if h2 <= 0:
        return _KAPPA_MAX
    return float(np.clip(2.0 / h2, _KAPPA_MIN, _KAPPA_MAX))


def _check_bandwidth(bandwidth):
    if bandwidth is None:
        return None
    return as_real_number(bandwidth, "bandwidth", minimum=0.0, strict=True)


@register
class Particles(Distribution):
    """Weighted samples of rotations with a kernel density estimate.

    Parameters
    ----------
    quats : array_like of shape (n, 4) or Rotation
        Unit quaternions, scalar-first, either sign (stored canonical).
    weights : array_like of shape (n,), optional
        Non-negative, finite, with a positive sum; **normalised here** to sum to 1. Equal
        weights when omitted.
    bandwidth : float, optional
        Kernel concentration ``kappa > 0``. ``None`` (default) uses
        :func:`rule_of_thumb_bandwidth`, recomputed whenever particles or weights change
        (``multiply``, ``compose``, resampling).

    Notes
    -----
    The density is the kernel density estimate
    ``p(q) = Σ_i w_i K(q; q_i)`` with ``K(q; q_i) = 2 exp(kappa (q_i·q)^2) / F(kappa)`` the
    isotropic Bingham density with mean ``q_i`` (antipodally symmetric; ``F`` the normaliser
    over the full S^3, so each kernel integrates to 1 over rotations). The sum is evaluated
    in log space and never holds more than about 2 million (query, particle) pairs at once:
    densely in cache-sized blocks, or, for 4,096 particles or more, with a KD-tree range
    search per query that drops only the terms below ``1e-16`` times that query's largest
    term (relative error below ``n * 1e-16``, even far from every particle). Queries whose
    range covers most particles are summed densely.
    """

    kind = "particles"

    def __init__(self, quats, weights=None, bandwidth=None):
        q = Q.as_quaternion(quats, "quats")
        if q.ndim != 2 or q.shape[0] == 0:
            raise ValueError(f"quats must have shape (n, 4) with n >= 1, got {q.shape}")
        n = q.shape[0]
        if weights is None:
            w = np.full(n, 1.0 / n)
        else:
            w = as_normalized_weights(weights, "weights", n)
        self._init(Q.canonical(q), w, _check_bandwidth(bandwidth))

    def _init(self, q, w, bandwidth, kappa=None):
        self._q = np.ascontiguousarray(q)
        self._q.flags.writeable = False
        self._w = np.asarray(w, dtype=float)
        self._w.flags.writeable = False
        self._bandwidth_arg = bandwidth
        if kappa is None:
            kappa = bandwidth if bandwidth is not None else rule_of_thumb_bandwidth(self._q, self._w)
        self._kappa = kappa
        self._log_norm = float(bingham_log_normalizer(np.array([-self._kappa] * 3 + [0.0])))
        self._tree = None
        self._support = None

    @classmethod
    def from_log_weights(cls, quats, log_weights, bandwidth=None) -> "Particles":
        """Build from unnormalised log weights (stable for weights of very different size)."""
        lw = as_real_array(log_weights, "log_weights")
        if np.any(np.isnan(lw)) or np.any(lw == np.inf):
            raise ValueError("log_weights must not contain NaN or +inf")
        if lw.size == 0 or np.all(lw == -np.inf):
            raise ValueError("log_weights must contain a finite value")
        return cls(quats, np.exp(lw - lw.max()), bandwidth=bandwidth)

    # --------------------------------------------------------------- attributes
    @property
    def quats(self) -> np.ndarray:
        """Particle rotations, shape (n, 4), canonical sign, read-only."""
        return self._q

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights, shape (n,), summing to 1, read-only."""
        return self._w

    @property
    def bandwidth(self) -> float:
        """Kernel concentration ``kappa`` in use (given, or from the rule of thumb)."""
        return self._kappa

    def __len__(self) -> int:
        return self._q.shape[0]

    def effective_sample_size(self) -> float:
        """Kish's effective sample size ``1 / Σ w_i^2`` (between 1 and ``n``)."""
        return 1.0 / float(np.dot(self._w, self._w))

    def mean(self) -> np.ndarray:
        """Weighted mean rotation (principal eigenvector of the weighted scatter), (4,), canonical."""
        return Q.average(self._q, self._w)

    def to_bingham(self):
        """Weighted maximum-likelihood Bingham (:meth:`Bingham.fit`) of the particles."""
        return Bingham.fit(self._q, self._w)

    # ------------------------------------------------------------------ density
    def _support_set(self):
        """Particles of positive weight and their log weights."""
        if self._support is None:
            pos = self._w > 0
            self._support = (self._q[pos], np.log(self._w[pos]))
        return self._support

    def _tree_of_support(self) -> cKDTree:
        if self._tree is None:
            pts, _ = self._support_set()
            self._tree = cKDTree(np.concatenate([pts, -pts], axis=0))
        return self._tree

    def log_prob(self, q) -> np.ndarray:
        """Log KDE density at ``q`` (..., 4), either sign; shape (...)."""
        q = Q.as_quaternion(q)
        batch = q.shape[:-1]
        flat = q.reshape(-1, 4)
        pts, logw = self._support_set()
        peak = _LOG2 - self._log_norm  # log K at the kernel's mode (Z shifted to max 0)
        if pts.shape[0] < _SPARSE_MIN_PARTICLES or flat.shape[0] * pts.shape[0] <= _DENSE_DIRECT:
            out = self._log_sum_dense(flat, pts, logw)
        else:
            out = self._log_sum_adaptive(flat, pts, logw)
        return (out + peak).reshape(batch)

    def _log_sum_dense(self, x, pts, logw):
        """``log Σ_i w_i exp(kappa (c_i^2 - 1))`` for each row of ``x``, ``c_i = <x, q_i>``, in blocks."""
        kappa = self._kappa
        res = np.empty(x.shape[0])
        shift = logw - kappa
        block = max(1, _BLOCK // pts.shape[0])
        for s in range(0, x.shape[0], block):
            c = x[s : s + block] @ pts.T
            np.square(c, out=c)
            c *= kappa
            c += shift
            top = c.max(axis=1)
            c -= top[:, None]
            np.exp(c, out=c)
            res[s : s + block] = top + np.log(c.sum(axis=1))
        return res

    def _log_sum_adaptive(self, x, pts, logw):
        """As :meth:`_log_sum_dense`, neglecting terms below 1e-16 of each query's largest.

        With ``i1`` the particle nearest to ``x`` (KD-tree) and ``s^2 = 1 - c^2``, a term
        ``w_i exp(kappa c_i^2)`` is below ``1e-16`` times the ``i1`` term whenever
        ``s_i^2 > s_1^2 + (log(1e16) + log(w_max / w_i1)) / kappa``; only particles inside
        that per-query cap are summed (range search in groups of similar radius), so the
        relative error is below ``n * 1e-16``. Queries whose cap covers most particles are
        summed densely.
        """
        kappa = self._kappa
        tree = self._tree_of_support()
        m = pts.shape[0]
        chord1, i1 = tree.query(x, k=1)
        i1 = i1 % m
        c1 = np.clip(1.0 - 0.5 * chord1**2, 0.0, 1.0)
        reach = (1.0 - c1 * c1) + (-math.log(_KERNEL_CUTOFF) + (logw.max() - logw[i1])) / kappa
        out = np.empty(x.shape[0])
        dense = reach >= 1.0
        cmin = np.sqrt(np.clip(1.0 - reach, 0.0, 1.0))
        radius = np.sqrt(np.maximum(2.0 - 2.0 * cmin, 0.0)) * (1.0 + 1e-9) + 1e-12
        todo = np.nonzero(~dense)[0]
        todo = todo[np.argsort(radius[todo], kind="stable")]
        w = np.exp(logw - logw.max())
        # groups of queries whose radii agree within 20 percent share one range search
        pos = 0
        while pos < todo.size:
            r_lo = radius[todo[pos]]
            stop = int(np.searchsorted(radius[todo], 1.2 * r_lo, side="right"))
            group = todo[pos:stop]
            pos = stop
            r = float(radius[group[-1]])
            probe = group[:: max(1, group.size // 32)]
            per_query = float(np.mean(tree.query_ball_point(x[probe], r, return_length=True)))
            if per_query > m / 20.0:
                dense[group] = True
                continue
            block = int(max(1, _PAIRS // max(per_query, 1.0)))
            for s in range(0, group.size, block):
                g = group[s : s + block]
                xb = x[g]
                pairs = cKDTree(xb).sparse_distance_matrix(tree, r, output_type="ndarray")
                qi = pairs["i"].astype(np.int64)
                pj = pairs["j"].astype(np.int64) % m
                c = np.einsum("ij,ij->i", xb[qi], pts[pj])
                ref = c1[g][qi]
                # term relative to the nearest particle's kernel: w_i exp(kappa (c_i^2 - c_1^2))
                val = w[pj] * np.exp(kappa * (c * c - ref * ref))
                total = np.bincount(qi, weights=val, minlength=g.size)
                out[g] = np.log(total) + kappa * (c1[g] ** 2 - 1.0) + logw.max()
        idx = np.nonzero(dense)[0]
        if idx.size:
            out[idx] = self._log_sum_dense(x[idx], pts, logw)
        return out

    # ----------------------------------------------------------------- sampling
    def sample(self, n, rng=None, smooth: bool = False) -> np.ndarray:
        """Draw ``n`` rotations by resampling particles with probability equal to their weight.

        Parameters
        ----------
        n : int
        rng : None, int or numpy.random.Generator
        smooth : bool
            If true, jitter each draw with the kernel: ``q_i ⊗ d`` with ``d`` from the
            isotropic Bingham of mean identity and concentration :attr:`bandwidth`, so the
            samples follow the KDE density :meth:`prob` exactly.

        Returns
        -------
        numpy.ndarray of shape (n, 4), canonical sign.
        """
        n = as_nonnegative_int(n, "n")
        gen = as_rng(rng)
        idx = gen.choice(len(self), size=n, p=self._w)
        out = self._q[idx]  # stored with canonical sign
        if smooth:
            jitter = IsotropicBingham(Q.identity(), self._kappa).sample(n, rng=gen)
            out = Q.canonical(Q.hamilton_product(out, jitter))
        return out

    def resample(self, n=None, rng=None, smooth: bool = False) -> "Particles":
        """Equally weighted :class:`Particles` drawn with :meth:`sample` (default ``n = len(self)``).

        An explicit bandwidth is kept; an automatic one is recomputed.
        """
        n = len(self) if n is None else as_positive_int(n, "n")
        return Particles(self.sample(n, rng=rng, smooth=smooth), bandwidth=self._bandwidth_arg)

    def mode(self, candidates: int = 1000) -> np.ndarray:
        """Particle of highest KDE density among the ``candidates`` largest-weight ones, (4,).

        Parameters
        ----------
        candidates : int
            How many of the highest-weight particles are scored (all if fewer).
        """
        candidates = as_positive_int(candidates, "candidates")
        m = min(candidates, len(self))
        top = np.argsort(-self._w, kind="stable")[:m]
        score = self.log_prob(self._q[top])
        return self._q[top[int(np.argmax(score))]].copy()

    # --------------------------------------------------------------- transforms
    def rotate(self, left=None, right=None) -> "Particles":
        """Exact pushforward ``q -> left ⊗ q ⊗ right`` of every particle (weights, bandwidth kept).

        The KDE of the rotated set is exactly the pushforward of this KDE (the kernel depends
        only on ``|<q_i, q>|``, which is invariant under left and right multiplication).
        """
        left = as_rotation_or_identity(left, "left")
        right = as_rotation_or_identity(right, "right")
        q = Q.hamilton_product(Q.hamilton_product(left, self._q), right)
        # the rule of thumb is rotation invariant: keep the bandwidth in use
        return Particles._trusted(Q.canonical(q), self._w, self._bandwidth_arg, self._kappa)

    @classmethod
    def _trusted(cls, q, w, bandwidth_arg, kappa=None) -> "Particles":
        """Build from already validated unit quaternions and normalised weights."""
        obj = cls.__new__(cls)
        obj._init(q, w, bandwidth_arg, kappa)
        return obj

    def tempered(self, power) -> "Particles":
        """``p^power`` for a unimodal cloud: particles moved away from (``power < 1``) or
        towards (``power > 1``) the weighted mean rotation by ``1 / sqrt(power)`` in tangent
        space, weights kept, kernel concentration times ``power``.

        Exact for a Gaussian cloud in tangent space (tempering scales its covariance by
        ``1 / power``) and so for concentrated unimodal beliefs; it can widen a belief, which
        reweighting the particles cannot. Not meant for multimodal clouds (the mean lies
        between the modes): temper their components (e.g. a :class:`Mixture`) instead.
        """
        power = check_power(power)
        if power == 1.0:
            return self
        mean = Q.average(self._q, self._w)
        v = Q.to_rotvec(Q.canonical(Q.hamilton_product(Q.conjugate(mean), self._q)))
        moved = Q.canonical(Q.hamilton_product(mean, Q.from_rotvec(v / math.sqrt(power))))
        return Particles._trusted(moved, self._w, max(power * self._kappa, _KAPPA_MIN))

    def scatter(self) -> np.ndarray:
        """Weighted second-moment matrix ``Σ w_i q_i q_iᵀ`` of the particles, (4, 4)."""
        return (self._q * self._w[:, None]).T @ self._q

    # ---------------------------------------------------------- serialisation
    def _state(self) -> dict:
        return {"quats": np.array(self._q), "weights": np.array(self._w), "bandwidth": self._bandwidth_arg}

    @classmethod
    def _from_state(cls, state: dict) -> "Particles":
        # validated, then kept bit for bit: renormalising again would drift on each cycle
        q = Q.canonical(Q.as_quaternion(state["quats"], "quats"))  # bit for bit: unit to rounding
        if q.ndim != 2 or q.shape[0] == 0:
            raise ValueError(f"quats must have shape (n, 4) with n >= 1, got {q.shape}")
        w = restored_probabilities(state["weights"], "weights", q.shape[0])
        return cls._trusted(q, w, _check_bandwidth(state.get("bandwidth")))

    def __repr__(self) -> str:
        return f"Particles(n={len(self)}, n_eff={self.effective_sample_size():.4g}, kappa={self._kappa:.4g})"


# ------------------------------------------------------------------ algebra rules
@rule("compose", Particles, Distribution, level=POINTWISE)
def _compose_particles_left(a: Particles, b: Distribution, options) -> Particles:
    """Particles ``q_i ⊗ d_i`` with one independent draw ``d_i ~ b`` per particle (weights
    kept; an automatic bandwidth recomputed)."""
    draws = Q.as_quaternion(b.sample(len(a), rng=as_rng(options.rng)), "draws")
    return Particles._trusted(Q.canonical(Q.hamilton_product(a.quats, draws)), a.weights, a._bandwidth_arg)


@rule("compose", Distribution, Particles, level=POINTWISE)
def _compose_particles_right(a: Distribution, b: Particles, options) -> Particles:
    """Particles ``d_i ⊗ q_i`` with ``d_i ~ a`` (world-frame noise)."""
    draws = Q.as_quaternion(a.sample(len(b), rng=as_rng(options.rng)), "draws")
    return Particles._trusted(Q.canonical(Q.hamilton_product(draws, b.quats)), b.weights, b._bandwidth_arg)


@rule("multiply", Particles, Distribution, level=POINTWISE)
def _multiply_particles_left(a: Particles, b: Distribution) -> Particles:
    """Bayes update: weights ``w_i · b.prob(q_i)``, renormalised (log space)."""
    with np.errstate(divide="ignore"):
        lw = np.log(a.weights) + np.asarray(b.log_prob(a.quats), dtype=float)
    if np.any(np.isnan(lw)) or np.all(lw == -np.inf):
        raise ValueError(f"the product with {type(b).__name__} gives every particle zero weight")
    w = np.exp(lw - lw.max())
    return Particles._trusted(a.quats, w / w.sum(), a._bandwidth_arg)


@rule("multiply", Distribution, Particles, level=POINTWISE)
def _multiply_particles_right(a: Distribution, b: Particles) -> Particles:
    return _multiply_particles_left(b, a)
