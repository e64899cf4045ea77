"""Finite mixtures of orientation distributions."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp

from .. import quaternion as Q
from .._validation import as_nonnegative_int, as_real_array, as_normalized_weights, as_rng
from .base import Distribution, register, restored_probabilities
from .bingham import Bingham
from .normalizer import bingham_log_normalizer

__all__ = ["Mixture"]


@register
class Mixture(Distribution):
    """Weighted mixture ``p(q) = Σ_k w_k p_k(q)`` of any orientation distributions.

    Parameters
    ----------
    components : sequence of Distribution
        At least one component.
    weights : array_like of shape (K,), optional
        Non-negative with a positive sum; **normalised here** to sum to 1. Equal weights
        when omitted.

    Notes
    -----
    ``multiply`` with a Bingham (or a mixture of Binghams) is exact when every component is
    a Bingham: each component's product is a Bingham and its weight is rescaled by the
    evidence ``∫ p_k b = 2 F(A_k + A_b) / (F_k F_b)`` from the normalisers. ``compose`` and
    ``rotate`` act componentwise.
    """

    kind = "mixture"

    def __init__(self, components, weights=None):
        if isinstance(components, (str, bytes, Distribution)) or not hasattr(components, "__iter__"):
            raise TypeError(f"components must be a sequence of Distributions, got {type(components).__name__}")
        comps = list(components)
        if not comps:
            raise ValueError("components must contain at least one distribution")
        for c in comps:
            if not isinstance(c, Distribution):
                raise TypeError(f"components must be Distributions, got {type(c).__name__}")
        if weights is None:
            w = np.full(len(comps), 1.0 / len(comps))
        else:
            w = as_normalized_weights(weights, "weights", len(comps))
        self._components = tuple(comps)
        self._weights = w
        self._weights.flags.writeable = False

    @classmethod
    def from_log_weights(cls, components, log_weights) -> "Mixture":
        """Build from unnormalised log weights (stable for very different magnitudes)."""
        lw = as_real_array(log_weights, "log_weights")
        if np.any(np.isnan(lw)) or np.all(lw == -np.inf):
            raise ValueError("log_weights must contain a finite value and no NaN")
        return cls(components, np.exp(lw - np.max(lw)))

    @property
    def components(self) -> tuple:
        """The component distributions."""
        return self._components

    @property
    def weights(self) -> np.ndarray:
        """Component weights, shape (K,), summing to 1."""
        return self._weights

    def __len__(self) -> int:
        return len(self._components)

    # ---------------------------------------------------------------- density
    def log_prob(self, q) -> np.ndarray:
        q = Q.as_quaternion(q)
        with np.errstate(divide="ignore"):
            logw = np.log(self._weights)
        terms = np.stack([lw + c.log_prob(q) for lw, c in zip(logw, self._components)], axis=0)
        return logsumexp(terms, axis=0)

    def sample(self, n, rng=None) -> np.ndarray:
        n = as_nonnegative_int(n, "n")
        gen = as_rng(rng)
        if n == 0:
            return np.empty((0, 4))
        counts = gen.multinomial(n, self._weights)
        parts = [c.sample(int(k), rng=gen) for c, k in zip(self._components, counts) if k > 0]
        out = np.concatenate(parts, axis=0)
        return out[gen.permutation(n)]

    def mode(self, refine: int = 3) -> np.ndarray:
        """Best component mode after local ascent of the mixture density.

        The mixture density is evaluated at every component's mode; the ``refine`` best of
        them are refined by BFGS over a rotation-vector perturbation ``exp(v) ⊗ m``, and the
        refined point of highest mixture density is returned.

        Parameters
        ----------
        refine : int
            Number of candidate modes to refine (the others are kept only if they beat
            every refined one, which they cannot after ascent from a better start).
        """
        starts = np.stack([c.mode() for c in self._components])
        start_vals = self.log_prob(starts)
        order = np.argsort(-start_vals, kind="stable")[: max(1, int(refine))]
        best, best_val = Q.canonical(starts[order[0]]), float(start_vals[order[0]])
        for i in order:
            start = starts[i]

            def neg(v, start=start):
                return -float(self.log_prob(Q.multiply(Q.from_rotvec(v), start)))

            res = minimize(neg, np.zeros(3), method="BFGS", options={"gtol": 1e-9, "maxiter": 200})
            if np.isfinite(res.fun) and -res.fun > best_val:
                best, best_val = Q.canonical(Q.multiply(Q.from_rotvec(res.x), start)), -float(res.fun)
        return best

    # -------------------------------------------------------------- transforms
    def rotate(self, left=None, right=None) -> "Mixture":
        return Mixture([c.rotate(left=left, right=right) for c in self._components], self._weights)

    def compose(self, other: Distribution) -> Distribution:
        """Componentwise: ``Σ_k w_k (p_k ∘ other)``; pairwise with another mixture."""
        if isinstance(other, Mixture):
            comps, w = [], []
            for wa, a in zip(self._weights, self._components):
                for wb, b in zip(other._weights, other._components):
                    comps.append(a.compose(b))
                    w.append(wa * wb)
            return Mixture(comps, w)
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        from .uniform import Uniform

        if isinstance(other, Uniform):
            return Uniform()
        return Mixture([c.compose(other) for c in self._components], self._weights)

    def _compose_left(self, left: Distribution) -> "Mixture":
        """``left ∘ self`` componentwise (called by the left operand's ``compose``)."""
        return Mixture([left.compose(c) for c in self._components], self._weights)

    def multiply(self, other: Distribution) -> Distribution:
        """Normalised product; exact for Bingham components times a Bingham or Bingham mixture."""
        if self._all_bingham():
            if isinstance(other, Bingham):
                return self._multiply_binghams([other], np.zeros(1))
            if isinstance(other, Mixture) and other._all_bingham():
                with np.errstate(divide="ignore"):
                    return self._multiply_binghams(list(other._components), np.log(other._weights))
        return super().multiply(other)

    def _all_bingham(self) -> bool:
        return all(isinstance(c, Bingham) for c in self._components)

    def _multiply_binghams(self, others, other_log_weights) -> "Mixture":
        with np.errstate(divide="ignore"):
            logw = np.log(self._weights)
        comps, lws = [], []
        for lwa, a in zip(logw, self._components):
            for lwb, b in zip(other_log_weights, others):
                prod = a.multiply(b)
                # evidence ∫ p_a p_b = 2 F(A_a + A_b) / (F_a F_b)
                log_ev = np.log(2.0) + _log_norm_of(a.exponent_matrix + b.exponent_matrix) - a.log_normalizer - b.log_normalizer
                comps.append(prod)
                lws.append(lwa + lwb + log_ev)
        return Mixture.from_log_weights(comps, lws)

    # ---------------------------------------------------------- serialisation
    def _state(self) -> dict:
        return {"components": list(self._components), "weights": self._weights}

    @classmethod
    def _from_state(cls, state: dict) -> "Mixture":
        comps = state["components"]
        if not isinstance(comps, list):
            raise TypeError("components must be a list of distributions")
        mix = cls(comps)  # validates the components
        # the stored weights, validated and kept bit for bit (dividing by their sum again
        # would drift on each save/load cycle)
        mix._weights = restored_probabilities(state["weights"], "weights", len(comps))
        mix._weights.flags.writeable = False
        return mix

    def __repr__(self) -> str:
        return f"Mixture({len(self._components)} components, weights={np.round(self._weights, 4).tolist()})"


def _log_norm_of(A: np.ndarray) -> float:
    """``log F`` of the Bingham with exponent matrix ``A`` (its eigenvalues)."""
    return float(bingham_log_normalizer(np.linalg.eigvalsh(0.5 * (A + A.T))))
