"""Weighted particle sets with an isotropic-Bingham kernel density estimate (``Particles``).

Conventions: scalar-first ``(w, x, y, z)`` Hamilton quaternions, active rotations, densities
w.r.t. the rotation measure of total volume ``pi**2`` (uniform density ``1/pi**2``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy.spatial import cKDTree

from .. import quaternion as Q
from .._validation import as_finite_array, as_positive_int, as_rng
from .base import Distribution, as_rotation_or_identity, register
from .normalizer import bingham_log_normalizer

__all__ = ["Particles", "rule_of_thumb_bandwidth"]

_LOG2 = math.log(2.0)
#: Kernel values below this fraction of the kernel peak are neglected in the sparse path.
_KERNEL_CUTOFF = 1e-16
#: Largest number of (query, particle) pairs held at once.
_BLOCK = 1 << 21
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
    w = np.asarray(weights, dtype=float)
    mean = Q.average(q, w)
    rel = Q.multiply(Q.conjugate(mean), q)
    sq = np.sum(Q.to_rotvec(rel) ** 2, axis=-1)
    sigma2 = float(np.dot(w, sq)) / 3.0
    n_eff = 1.0 / float(np.dot(w, w))
    d = 3
    h2 = sigma2 * (4.0 / ((d + 2) * n_eff)) ** (2.0 / (d + 4))
    if h2 <= 0:
        return _KAPPA_MAX
    return float(np.clip(2.0 / h2, _KAPPA_MIN, _KAPPA_MAX))


def _check_bandwidth(bandwidth):
    if bandwidth is None:
        return None
    if isinstance(bandwidth, bool) or not isinstance(bandwidth, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"bandwidth must be None or a positive real kappa, got {type(bandwidth).__name__}")
    kappa = float(bandwidth)
    if not (math.isfinite(kappa) and kappa > 0):
        raise ValueError(f"bandwidth must be a finite kappa > 0, got {bandwidth}")
    return kappa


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
    over the full S^3, so each kernel integrates to 1 over rotations). Evaluation is exact
    up to neglected kernel tails below ``1e-16`` of the kernel peak: for a narrow kernel the
    particles within the kernel's reach are found with a KD-tree, otherwise (and for queries
    with no particle in reach) the sum is done densely in blocks of at most about 2 million
    (query, particle) pairs, in log space.
    """

    kind = "particles"
    absorbs_products = True

    def __init__(self, quats, weights=None, bandwidth=None):
        q = Q.as_quaternion(quats, "quats")
        if q.ndim != 2 or q.shape[0] == 0:
            raise ValueError(f"quats must have shape (n, 4) with n >= 1, got {q.shape}")
        n = q.shape[0]
        if weights is None:
            w = np.full(n, 1.0 / n)
        else:
            w = as_finite_array(weights, "weights")
            if w.shape != (n,):
                raise ValueError(f"weights must have shape ({n},), got {w.shape}")
            if np.any(w < 0):
                raise ValueError("weights must be non-negative")
            total = float(w.sum())
            if not total > 0:
                raise ValueError("weights must have a positive sum")
            w = w / total
        self._init(Q.canonical(q), w, _check_bandwidth(bandwidth))

    def _init(self, q, w, bandwidth):
        self._q = np.ascontiguousarray(q)
        self._q.flags.writeable = False
        self._w = np.asarray(w, dtype=float)
        self._w.flags.writeable = False
        self._bandwidth_arg = bandwidth
        self._kappa = bandwidth if bandwidth is not None else rule_of_thumb_bandwidth(self._q, self._w)
        self._log_norm = float(bingham_log_normalizer(np.array([-self._kappa] * 3 + [0.0])))
        self._tree = None
        self._support = None

    @classmethod
    def from_log_weights(cls, quats, log_weights, bandwidth=None) -> "Particles":
        """Build from unnormalised log weights (stable for weights of very different size)."""
        lw = np.asarray(log_weights, dtype=float)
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
        from .bingham import Bingham

        return Bingham.fit(self._q, self._w)

    # ------------------------------------------------------------------ density
    def _support_set(self):
        """Particles of positive weight and their log weights."""
        if self._support is None:
            pos = self._w > 0
            self._support = (self._q[pos], np.log(self._w[pos]))
        return self._support

    def _reach(self) -> float:
        """``1 - c^2`` below which the kernel is above the cutoff; >= 1 means everywhere."""
        return -math.log(_KERNEL_CUTOFF) / self._kappa

    def log_prob(self, q) -> np.ndarray:
        """Log KDE density at ``q`` (..., 4), either sign; shape (...)."""
        q = Q.as_quaternion(q)
        batch = q.shape[:-1]
        flat = q.reshape(-1, 4)
        pts, logw = self._support_set()
        peak = _LOG2 - self._log_norm  # log K at the kernel's mode (Z shifted to max 0)
        reach = self._reach()
        out = np.full(flat.shape[0], -np.inf)
        # cap fraction of the rotation volume within reach: (t - sin t) / pi
        if reach < 1.0:
            t = 2.0 * math.asin(math.sqrt(reach))
            frac = (t - math.sin(t)) / math.pi
        else:
            frac = 1.0
        if frac < 0.05 and flat.shape[0] * pts.shape[0] > _BLOCK:
            done = self._log_prob_sparse(flat, pts, logw, reach, out)
            rest = np.nonzero(~done)[0]
        else:
            rest = np.arange(flat.shape[0])
        if rest.size:
            out[rest] = self._log_prob_dense(flat[rest], pts, logw)
        return (out + peak).reshape(batch)

    def _log_prob_dense(self, x, pts, logw):
        """``log Σ_i w_i exp(kappa (c_i^2 - 1))`` for each row of ``x``, in blocks."""
        kappa = self._kappa
        res = np.empty(x.shape[0])
        block = max(1, _BLOCK // pts.shape[0])
        for s in range(0, x.shape[0], block):
            c = x[s : s + block] @ pts.T
            a = kappa * (c * c - 1.0) + logw
            amax = a.max(axis=1)
            res[s : s + block] = amax + np.log(np.exp(a - amax[:, None]).sum(axis=1))
        return res

    def _log_prob_sparse(self, x, pts, logw, reach, out):
        """Sum over particles within reach (KD-tree); returns mask of rows answered."""
        if self._tree is None:
            self._tree = cKDTree(np.concatenate([pts, -pts], axis=0))
        m = pts.shape[0]
        cmin = math.sqrt(max(1.0 - reach, 0.0))
        radius = math.sqrt(max(2.0 - 2.0 * cmin, 0.0)) * (1.0 + 1e-9) + 1e-12
        w = np.exp(logw)
        done = np.zeros(x.shape[0], dtype=bool)
        # expected pairs per query ~ 2 m frac; keep blocks near _BLOCK pairs
        t = 2.0 * math.asin(math.sqrt(min(reach, 1.0)))
        per_query = max(1.0, m * (t - math.sin(t)) / math.pi)
        block = int(max(1, _BLOCK // per_query))
        for s in range(0, x.shape[0], block):
            xb = x[s : s + block]
            pairs = cKDTree(xb).sparse_distance_matrix(self._tree, radius, output_type="ndarray")
            qi = pairs["i"].astype(np.int64)
            pj = pairs["j"].astype(np.int64) % m
            c = np.einsum("ij,ij->i", xb[qi], pts[pj])
            val = w[pj] * np.exp(self._kappa * (c * c - 1.0))
            total = np.bincount(qi, weights=val, minlength=xb.shape[0])
            ok = total > 0
            with np.errstate(divide="ignore"):
                out[s : s + block][ok] = np.log(total[ok])
            done[s : s + block] = ok
        return done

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
        n = as_positive_int(n, "n")
        gen = as_rng(rng)
        idx = gen.choice(len(self), size=n, p=self._w)
        out = self._q[idx]
        if smooth:
            from .bingham import IsotropicBingham

            jitter = IsotropicBingham(Q.identity(), self._kappa).sample(n, rng=gen)
            out = Q.multiply(out, jitter)
        return Q.canonical(out)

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
        q = Q.multiply(Q.multiply(left, self._q), right)
        obj = Particles.__new__(Particles)
        obj._init(Q.canonical(q), self._w, self._bandwidth_arg)
        if self._bandwidth_arg is None:
            obj._kappa = self._kappa  # the rule of thumb is rotation invariant
            obj._log_norm = self._log_norm
        return obj

    def compose(self, other: Distribution, rng=None) -> Distribution:
        """Particles ``q_i ⊗ d_i`` with one independent draw ``d_i ~ other`` per particle.

        Weights are kept; an automatic bandwidth is recomputed. Composition with
        :class:`~orienttrack.distributions.Uniform` returns ``Uniform()``.

        Parameters
        ----------
        other : Distribution
        rng : None, int or numpy.random.Generator
        """
        from .uniform import Uniform

        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        if isinstance(other, Uniform):
            return Uniform()
        draws = other.sample(len(self), rng=as_rng(rng))
        return Particles(Q.multiply(self._q, draws), self._w, bandwidth=self._bandwidth_arg)

    def _compose_left(self, left: Distribution, rng=None) -> Distribution:
        """Particles ``d_i ⊗ q_i`` with ``d_i ~ left`` (called by ``left.compose(self)``)."""
        from .uniform import Uniform

        if not isinstance(left, Distribution):
            raise TypeError(f"left must be a Distribution, got {type(left).__name__}")
        if isinstance(left, Uniform):
            return Uniform()
        draws = left.sample(len(self), rng=as_rng(rng))
        return Particles(Q.multiply(draws, self._q), self._w, bandwidth=self._bandwidth_arg)

    def multiply(self, other: Distribution) -> "Particles":
        """Bayes update: weights ``w_i · other.prob(q_i)``, renormalised (log space).

        Raises
        ------
        ValueError
            If every new weight is zero.
        """
        from .uniform import Uniform

        if isinstance(other, Uniform):
            return self
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        with np.errstate(divide="ignore"):
            lw = np.log(self._w) + np.asarray(other.log_prob(self._q), dtype=float)
        if np.any(np.isnan(lw)) or np.all(lw == -np.inf):
            raise ValueError(
                f"the product with {type(other).__name__} gives every particle zero weight"
            )
        return Particles(self._q, np.exp(lw - lw.max()), bandwidth=self._bandwidth_arg)

    # ---------------------------------------------------------- serialisation
    def _state(self) -> dict:
        return {"quats": np.array(self._q), "weights": np.array(self._w), "bandwidth": self._bandwidth_arg}

    @classmethod
    def _from_state(cls, state: dict) -> "Particles":
        return cls(state["quats"], state["weights"], bandwidth=state.get("bandwidth"))

    def __repr__(self) -> str:
        return f"Particles(n={len(self)}, n_eff={self.effective_sample_size():.4g}, kappa={self._kappa:.4g})"
