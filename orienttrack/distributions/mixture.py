"""Finite mixtures of orientation distributions."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp

from .. import quaternion as Q
from .._validation import as_nonnegative_int, as_real_array, as_normalized_weights, as_rng
from .algebra import COMPONENTWISE, check_power, log_evidence, rule
from .base import Distribution, register, restored_probabilities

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

    def tempered(self, power) -> "Mixture":
        """``p^power`` approximated by tempering each component: ``Σ_k w'_k t_k`` with
        ``t_k = p_k.tempered(power)`` and ``w'_k ∝ w_k^power ∫ p_k^power``.

        Exact for one component, and when the components do not overlap (``(Σ_k w_k p_k)^power
        = Σ_k (w_k p_k)^power`` wherever only one term is non-negligible); between overlapping
        components the tempered density is not a mixture of this form and this is an
        approximation. ``∫ p_k^power`` is read off each component at its mode:
        ``p_k(m)^power / t_k(m)``.
        """
        power = check_power(power)
        if power == 1.0:
            return self
        comps, lws = [], []
        with np.errstate(divide="ignore"):
            logw = np.log(self._weights)
        for lw, c in zip(logw, self._components):
            t = c.tempered(power)
            m = c.mode()
            log_mass = power * float(c.log_prob(m)) - float(t.log_prob(m))
            comps.append(t)
            lws.append(power * lw + log_mass)
        return Mixture.from_log_weights(comps, lws)

    def bingham_terms(self):
        """The components' Bingham terms with the mixture weights (``None`` unless every
        component has them)."""
        parts = [c.bingham_terms() for c in self._components]
        if any(p is None for p in parts):
            return None
        with np.errstate(divide="ignore"):
            logw = np.log(self._weights)
        return (np.concatenate([lw + p[0] for lw, p in zip(logw, parts)]),
                np.concatenate([p[1] for p in parts]))

    def scatter(self) -> np.ndarray:
        """Second-moment matrix ``E[q qᵀ] = Σ_k w_k S_k`` of the components' scatters, (4, 4)."""
        return sum(w * np.asarray(c.scatter()) for w, c in zip(self._weights, self._components))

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


# ------------------------------------------------------------------ algebra rules
@rule("compose", Mixture, Distribution, level=COMPONENTWISE)
def _compose_mixture_left(a: Mixture, b: Distribution, options) -> Mixture:
    """``Σ_k w_k (p_k ∘ b)``."""
    return Mixture([c.compose(b, **_keywords(options)) for c in a.components], a.weights)


@rule("compose", Distribution, Mixture, level=COMPONENTWISE)
def _compose_mixture_right(a: Distribution, b: Mixture, options) -> Mixture:
    """``Σ_k w_k (a ∘ p_k)``."""
    return Mixture([a.compose(c, **_keywords(options)) for c in b.components], b.weights)


@rule("compose", Mixture, Mixture, level=COMPONENTWISE)
def _compose_mixtures(a: Mixture, b: Mixture, options) -> Mixture:
    """Pairwise: ``Σ_jk w_j v_k (p_j ∘ p_k)``."""
    comps, w = [], []
    for wa, ca in zip(a.weights, a.components):
        for wb, cb in zip(b.weights, b.components):
            comps.append(ca.compose(cb, **_keywords(options)))
            w.append(wa * wb)
    return Mixture(comps, w)


def _keywords(options) -> dict:
    return {"rng": options.rng, "tol": options.tol, "match_noise": options.match_noise}


def _multiply_components(a: Mixture, others, other_log_weights) -> Mixture:
    """``Σ_jk w_j v_k p_j q_k`` renormalised: each product weighted by its evidence ``∫ p_j q_k``."""
    with np.errstate(divide="ignore"):
        logw = np.log(a.weights)
    comps, lws = [], []
    for lwa, ca in zip(logw, a.components):
        for lwb, cb in zip(other_log_weights, others):
            try:
                log_ev = log_evidence(ca, cb)
            except TypeError:
                raise TypeError(
                    f"multiply is not defined for a Mixture of {type(ca).__name__} with "
                    f"{type(cb).__name__}: their evidence has no closed form"
                ) from None
            comps.append(ca.multiply(cb))
            lws.append(lwa + lwb + log_ev)
    return Mixture.from_log_weights(comps, lws)


@rule("multiply", Mixture, Distribution, level=COMPONENTWISE)
def _multiply_mixture_left(a: Mixture, b: Distribution) -> Mixture:
    """Exact whenever each component's product with ``b`` and its evidence are
    (Bingham components with a Bingham)."""
    return _multiply_components(a, [b], np.zeros(1))


@rule("multiply", Distribution, Mixture, level=COMPONENTWISE)
def _multiply_mixture_right(a: Distribution, b: Mixture) -> Mixture:
    return _multiply_components(b, [a], np.zeros(1))


@rule("multiply", Mixture, Mixture, level=COMPONENTWISE)
def _multiply_mixtures(a: Mixture, b: Mixture) -> Mixture:
    with np.errstate(divide="ignore"):
        return _multiply_components(a, list(b.components), np.log(b.weights))


@rule("log_evidence", Mixture, Distribution, level=COMPONENTWISE)
def _evidence_mixture_left(a: Mixture, b: Distribution) -> float:
    with np.errstate(divide="ignore"):
        terms = np.log(a.weights) + np.array([log_evidence(c, b) for c in a.components])
    return float(logsumexp(terms))


@rule("log_evidence", Distribution, Mixture, level=COMPONENTWISE)
def _evidence_mixture_right(a: Distribution, b: Mixture) -> float:
    return _evidence_mixture_left(b, a)
