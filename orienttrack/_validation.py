"""Shared argument checks and random-generator handling."""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["as_rng", "as_finite_array", "as_positive_int"]


def as_rng(rng=None) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` for ``rng``.

    Parameters
    ----------
    rng : None, int or numpy.random.Generator
        ``None`` gives a fresh unseeded generator, an int seeds a new one and a
        generator is returned as is.

    Raises
    ------
    TypeError
        If ``rng`` is none of these.
    """
    if rng is None or isinstance(rng, (numbers.Integral, np.integer)):
        return np.random.default_rng(rng)
    if isinstance(rng, np.random.Generator):
        return rng
    raise TypeError(
        f"rng must be None, an int seed or a numpy.random.Generator, got {type(rng).__name__}"
    )


def as_finite_array(x, name: str, *, last_dim: int | None = None, ndim_min: int = 0) -> np.ndarray:
    """Convert ``x`` to a float64 array and check it is finite and well shaped.

    Parameters
    ----------
    x : array_like
        Input values.
    name : str
        Argument name used in error messages.
    last_dim : int, optional
        Required size of the last axis.
    ndim_min : int
        Minimum number of dimensions.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array, got {type(x).__name__}") from exc
    if arr.ndim < ndim_min:
        raise ValueError(f"{name} must have at least {ndim_min} dimension(s), got shape {arr.shape}")
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(f"{name} must have shape (..., {last_dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return arr


def as_positive_int(n, name: str) -> int:
    """Check that ``n`` is a positive integer and return it as ``int``."""
    if isinstance(n, bool) or not isinstance(n, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be a positive integer, got {n!r}")
    if n <= 0:
        raise ValueError(f"{name} must be a positive integer, got {n}")
    return int(n)
