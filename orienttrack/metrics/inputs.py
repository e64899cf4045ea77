"""Validation of the metrics' inputs, shared by the modules of :mod:`orienttrack.metrics`.

Documented internal API: each function checks one kind of argument and raises a
``TypeError`` / ``ValueError`` naming it.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from .. import quaternion as quat
from .. import symmetry as sym
from .._validation import as_finite_array, as_real_array


def is_distribution(d) -> bool:
    return callable(getattr(d, "log_prob", None)) and callable(getattr(d, "mode", None))


def as_distribution_list(distributions, n: int | None, name: str = "distributions"):
    """``(single, items)``: one distribution, or a list of ``n`` of them."""
    if is_distribution(distributions):
        return distributions, None
    if isinstance(distributions, (str, bytes)) or not isinstance(distributions, Sequence):
        try:
            distributions = list(distributions)
        except TypeError:
            raise TypeError(
                f"{name} must be a Distribution or a sequence of Distributions, "
                f"got {type(distributions).__name__}"
            ) from None
    items = list(distributions)
    for i, d in enumerate(items):
        if not is_distribution(d):
            raise TypeError(f"{name}[{i}] must be a Distribution, got {type(d).__name__}")
    if n is not None and len(items) != n:
        raise ValueError(f"{name} has {len(items)} entries but truth has {n} rows")
    return None, items


def as_truth_rows(truth, name: str = "truth") -> np.ndarray:
    t = quat.as_quaternion(truth, name)
    if t.ndim != 2:
        raise ValueError(f"{name} must have shape (n, 4) when distributions is a sequence, got {t.shape}")
    return t


def as_symmetry(symmetry):
    """Accept a symmetry group, ``None``, or anything with a ``.symmetry`` attribute."""
    if symmetry is None or isinstance(symmetry, (sym.FiniteSymmetry, sym.ContinuousSymmetry)):
        return symmetry
    if hasattr(symmetry, "symmetry"):
        inner = symmetry.symmetry
        if inner is None or isinstance(inner, (sym.FiniteSymmetry, sym.ContinuousSymmetry)):
            return inner
    raise TypeError(
        "symmetry must be a FiniteSymmetry, a ContinuousSymmetry, None, or an object with a "
        f".symmetry attribute, got {type(symmetry).__name__}"
    )


def as_model_points(points, name: str = "points") -> np.ndarray:
    if not isinstance(points, np.ndarray) and hasattr(points, "model_points"):
        points = points.model_points
    p = as_finite_array(points, name, last_dim=3)
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"{name} must have shape (P, 3) with P >= 1, got shape {p.shape}")
    return p


def as_errors(errors, name: str = "errors") -> np.ndarray:
    e = as_real_array(errors, name)
    if e.ndim != 1:
        e = e.reshape(-1)
    if np.any(np.isnan(e)):
        raise ValueError(f"{name} must not contain NaN")
    if np.any(e < 0):
        raise ValueError(f"{name} must be non-negative (inf marks a failure)")
    return e


def as_positive_float(x, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return float(x)
