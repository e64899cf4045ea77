"""The uniform distribution over rotations."""

from __future__ import annotations

import numpy as np

from .. import quaternion as Q
from .._validation import as_nonnegative_int
from .algebra import ABSORBING, check_power, rule
from .base import LOG_UNIFORM_DENSITY, Distribution, as_rotation_or_identity, register

__all__ = ["Uniform"]


@register
class Uniform(Distribution):
    """The uniform (Haar) distribution over rotations.

    Its density is ``1/pi**2`` everywhere (log ``-2.2895``), w.r.t. the volume-``pi**2``
    rotation measure. It is the identity of :meth:`multiply` and absorbs :meth:`compose`.
    """

    kind = "uniform"

    def log_prob(self, q) -> np.ndarray:
        q = Q.as_quaternion(q)
        return np.full(q.shape[:-1], LOG_UNIFORM_DENSITY)

    def sample(self, n, rng=None) -> np.ndarray:
        return Q.random(as_nonnegative_int(n, "n"), rng=rng)

    def mode(self) -> np.ndarray:
        """Every rotation is a mode; returns the identity by convention."""
        return Q.identity()

    def mean(self) -> np.ndarray:
        """No axis is preferred; returns the identity by convention (like :meth:`mode`)."""
        return Q.identity()

    def rotate(self, left=None, right=None) -> "Uniform":
        # the uniform distribution is invariant, but the arguments are still validated
        as_rotation_or_identity(left, "left")
        as_rotation_or_identity(right, "right")
        return self

    def tempered(self, power) -> "Uniform":
        """The uniform distribution itself (a constant density stays constant)."""
        check_power(power)
        return self

    def bingham_terms(self):
        """One term with exponent ``A = 0`` (see :meth:`Distribution.bingham_terms`)."""
        return np.zeros(1), np.zeros((1, 4, 4))

    def scatter(self) -> np.ndarray:
        """Second-moment matrix ``E[q qᵀ] = I / 4``, shape (4, 4)."""
        return np.eye(4) / 4.0

    def _state(self) -> dict:
        return {}

    @classmethod
    def _from_state(cls, state: dict) -> "Uniform":
        return cls()

    def __eq__(self, other) -> bool:
        return isinstance(other, Uniform)

    __hash__ = object.__hash__


# ------------------------------------------------------------------ algebra rules
@rule("compose", Distribution, Uniform, level=ABSORBING)
@rule("compose", Uniform, Distribution, level=ABSORBING)
def _compose_uniform(a, b, options) -> Uniform:
    # q_a ⊗ q_b is uniform as soon as one factor is (the measure is bi-invariant)
    return Uniform()


@rule("multiply", Distribution, Uniform, level=ABSORBING)
def _multiply_by_uniform(a, b) -> Distribution:
    return a


@rule("multiply", Uniform, Distribution, level=ABSORBING)
def _multiply_uniform(a, b) -> Distribution:
    return b


@rule("log_evidence", Distribution, Uniform, level=ABSORBING)
@rule("log_evidence", Uniform, Distribution, level=ABSORBING)
def _evidence_uniform(a, b) -> float:
    # ∫ p / pi^2 dμ = 1 / pi^2 for any normalised density p
    return LOG_UNIFORM_DENSITY
