"""Shared argument checks and random-generator handling.

One mechanism for every public entry point: each helper converts an argument, checks it,
and raises a :class:`TypeError` (wrong kind of value) or :class:`ValueError` (right kind,
bad value) whose message starts with the argument's name. Arrays must hold real numbers:
complex, boolean, string and object input is refused rather than silently converted (numpy
would drop an imaginary part or turn ``True`` into ``1.0``). ``bool`` is not a number here.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "MAX_COUNT",
    "as_rng",
    "as_real_array",
    "as_finite_array",
    "as_positive_int",
    "as_nonnegative_int",
    "as_shape",
    "as_real_number",
    "as_normalized_weights",
]

# numpy dtype kinds that are real numbers: signed / unsigned integers and floats
_REAL_KINDS = "iuf"
#: Largest count (of samples, particles, ...) the integer checks accept: beyond it the
#: arrays would not fit in memory, and numpy would fail with its own errors.
MAX_COUNT = 10**9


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
    ValueError
        If ``rng`` is a negative integer seed.
    """
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (numbers.Integral, np.integer)) and not isinstance(rng, (bool, np.bool_)):
        if rng < 0:
            raise ValueError(f"rng must be a non-negative int seed, got {rng}")
        return np.random.default_rng(int(rng))
    raise TypeError(
        f"rng must be None, an int seed or a numpy.random.Generator, got {type(rng).__name__}"
    )


def as_real_array(x, name: str) -> np.ndarray:
    """``x`` as a float64 array, refusing values that are not real numbers.

    Parameters
    ----------
    x : array_like
        Real numbers (Python or numpy ints and floats, nested sequences of them, arrays).
    name : str
        Argument name used in error messages.

    Raises
    ------
    TypeError
        If ``x`` holds complex, boolean, string or object values, or cannot be converted.
    """
    if isinstance(x, np.ndarray):
        arr = x
    else:
        try:
            arr = np.asarray(x)
        except (TypeError, ValueError) as exc:  # ragged nesting, unconvertible objects
            raise TypeError(f"{name} must be a numeric array, got {type(x).__name__}") from exc
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"{name} must be a numeric array of real numbers, got dtype {arr.dtype} ({type(x).__name__})"
        )
    return arr.astype(np.float64, copy=False)


def as_finite_array(x, name: str, *, last_dim: int | None = None, ndim_min: int = 0) -> np.ndarray:
    """Convert ``x`` to a float64 array and check it is finite and well shaped.

    Parameters
    ----------
    x : array_like
        Input values (real numbers; see :func:`as_real_array`).
    name : str
        Argument name used in error messages.
    last_dim : int, optional
        Required size of the last axis.
    ndim_min : int
        Minimum number of dimensions.
    """
    arr = as_real_array(x, name)
    if arr.ndim < ndim_min:
        raise ValueError(f"{name} must have at least {ndim_min} dimension(s), got shape {arr.shape}")
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(f"{name} must have shape (..., {last_dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return arr


def _check_integer(n, name: str, what: str) -> int:
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be {what}, got {n!r} ({type(n).__name__})")
    if n > MAX_COUNT:
        raise ValueError(f"{name} must be at most {MAX_COUNT:.0e}, got {n}")
    return int(n)


def as_positive_int(n, name: str) -> int:
    """Check that ``n`` is an integer in ``[1, MAX_COUNT]`` (not a bool) and return it as ``int``."""
    n = _check_integer(n, name, "a positive integer")
    if n <= 0:
        raise ValueError(f"{name} must be a positive integer, got {n}")
    return n


def as_nonnegative_int(n, name: str) -> int:
    """Check that ``n`` is an integer in ``[0, MAX_COUNT]`` (not a bool) and return it as ``int``."""
    n = _check_integer(n, name, "an integer >= 0")
    if n < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {n}")
    return n


def as_shape(shape, name: str) -> tuple[int, ...]:
    """A batch shape from ``None`` (``()``), an integer ``>= 0`` or a tuple of them."""
    if shape is None:
        return ()
    if isinstance(shape, (numbers.Integral, np.integer)) and not isinstance(shape, (bool, np.bool_)):
        return (as_nonnegative_int(shape, name),)
    if isinstance(shape, tuple):
        out = tuple(as_nonnegative_int(s, f"{name}[{i}]") for i, s in enumerate(shape))
        if math.prod(out) > MAX_COUNT:
            raise ValueError(f"{name} must describe at most {MAX_COUNT:.0e} items, got shape {out}")
        return out
    raise TypeError(f"{name} must be None, an integer >= 0 or a tuple of them, got {shape!r}")


def as_real_number(x, name: str, *, minimum: float | None = None, strict: bool = False,
                   maximum: float | None = None, allow_inf: bool = False) -> float:
    """Check that ``x`` is a real number (not a bool or string) and return it as ``float``.

    Parameters
    ----------
    x : int, float or numpy real scalar
    name : str
        Argument name used in error messages.
    minimum : float, optional
        Lower bound; ``x >= minimum`` (``x > minimum`` with ``strict``).
    strict : bool
        Make ``minimum`` exclusive.
    maximum : float, optional
        Inclusive upper bound.
    allow_inf : bool
        Accept ``+-inf`` (NaN is always refused).
    """
    if isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in _REAL_KINDS:
        x = x[()]
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (numbers.Real, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {x!r} ({type(x).__name__})")
    value = float(x)
    if math.isnan(value) or (not allow_inf and math.isinf(value)):
        raise ValueError(f"{name} must be a finite number, got {value}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {value:g}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got {value:g}")
    return value


def as_normalized_weights(weights, name: str, n: int) -> np.ndarray:
    """Non-negative weights of shape ``(n,)`` divided by their sum.

    Weights whose plain sum overflows (``[1e308, 1e308]``) are first divided by their
    largest value, so they normalise to the right answer instead of to zeros. Otherwise the
    result is exactly ``w / w.sum()``.

    Raises
    ------
    TypeError, ValueError
        If the weights are not real, finite, of shape ``(n,)``, non-negative, with a positive sum.
    """
    w = as_finite_array(weights, name)
    if w.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {w.shape}")
    if np.any(w < 0):
        raise ValueError(f"{name} must be non-negative")
    top = float(w.max()) if n else 0.0
    if not top > 0:
        raise ValueError(f"{name} must have a positive sum (not all zero)")
    with np.errstate(over="ignore"):
        total = float(w.sum())
    if not math.isfinite(total):
        w = w / top
        total = float(w.sum())
    return w / total
