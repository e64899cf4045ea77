"""The uniform distribution over rotations."""

from __future__ import annotations

import numpy as np

from .. import quaternion as Q
from .._validation import as_nonnegative_int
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

    def rotate(self, left=None, right=None) -> "Uniform":
        # the uniform distribution is invariant, but the arguments are still validated
        as_rotation_or_identity(left, "left")
        as_rotation_or_identity(right, "right")
        return self

    def compose(self, other: Distribution) -> "Uniform":
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        return Uniform()

    def multiply(self, other: Distribution) -> Distribution:
        if not isinstance(other, Distribution):
            raise TypeError(f"other must be a Distribution, got {type(other).__name__}")
        return other

    def _state(self) -> dict:
        return {}

    @classmethod
    def _from_state(cls, state: dict) -> "Uniform":
        return cls()

    def __eq__(self, other) -> bool:
        return isinstance(other, Uniform)

    __hash__ = object.__hash__
