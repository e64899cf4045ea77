"""Area under accuracy-threshold curves and the paper's confidence filtering."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_finite_array, as_real_array
from .constants import ADD_MAX_THRESHOLD, ANGLE_MAX_THRESHOLD, UNIFORM_DENSITY
from .inputs import as_errors, as_positive_float


def accuracy_curve(errors, thresholds) -> np.ndarray:
    """Fraction of errors at or below each threshold.

    Parameters
    ----------
    errors : array_like of shape (n,)
        Non-negative errors; ``inf`` counts as a failure at every threshold.
    thresholds : array_like of shape (m,)

    Returns
    -------
    numpy.ndarray of shape (m,)
        ``mean(errors <= t)`` for each threshold ``t``, in ``[0, 1]``.
    """
    e = np.sort(as_errors(errors))
    t = as_finite_array(thresholds, "thresholds")
    if e.size == 0:
        raise ValueError("errors must not be empty")
    return np.searchsorted(e, t, side="right") / e.size


def auc(errors, max_threshold: float, *, method: str = "exact") -> float:
    """Area under the accuracy-threshold curve on ``[0, max_threshold]``, normalised to [0, 1].

    Parameters
    ----------
    errors : array_like of shape (n,)
        Non-negative errors (``inf`` marks a failure).
    max_threshold : float
        Right end of the threshold range (``0.1`` m for ADD / ADD-S as in PoseCNN,
        ``pi`` for rotation angles here).
    method : {"exact", "voc"}
        ``"exact"`` integrates the empirical accuracy curve exactly, which equals
        ``mean(max(0, 1 - e / max_threshold))``. ``"voc"`` reproduces the PoseCNN /
        DenseFusion evaluation toolbox (``VOCap``: right-end rectangles at the sorted
        errors), which exceeds the exact area by ``max(e_i <= max_threshold) / (n
        max_threshold) <= 1 / n``.

    Returns
    -------
    float
        In ``[0, 1]``; the paper's tables print ``100 *`` this.
    """
    e = as_errors(errors)
    if e.size == 0:
        raise ValueError("errors must not be empty")
    m = as_positive_float(max_threshold, "max_threshold")
    if method == "exact":
        return float(np.mean(np.clip(1.0 - e / m, 0.0, 1.0)))
    if method == "voc":
        d = np.sort(e)
        d = d[d <= m]
        n = e.size
        rec = np.concatenate([[0.0], d, [m]])
        prec = np.concatenate([[0.0], np.arange(1, d.size + 1) / n, [d.size / n]])
        prec = np.maximum.accumulate(prec)
        idx = np.nonzero(rec[1:] != rec[:-1])[0] + 1
        return float(np.sum((rec[idx] - rec[idx - 1]) * prec[idx]) / m)
    raise ValueError(f"method must be 'exact' or 'voc', got {method!r}")


def add_auc(distances, max_threshold: float = ADD_MAX_THRESHOLD, *, method: str = "exact") -> float:
    """AUC of ADD or ADD-S distances over thresholds ``0 .. 0.1`` m (PoseCNN); see :func:`auc`."""
    return auc(distances, max_threshold, method=method)


def angular_auc(angles, max_angle: float = ANGLE_MAX_THRESHOLD, *, method: str = "exact") -> float:
    """AUC of (symmetric) rotation-angle errors over thresholds ``0 .. 180`` degrees.

    The paper's appendix table "AUC of Symmetric Angular Error of Distribution Mode" does
    not state its range; this library uses the whole range of the rotation angle,
    ``[0, pi]`` radians, by default (see :func:`auc`). ``angles`` are in radians.
    """
    return auc(angles, max_angle, method=method)


@dataclass(frozen=True)
class FilterRow:
    """One row of a confidence-filtering table (the paper's Table III).

    Attributes
    ----------
    multiple : float or None
        Threshold as a multiple of the uniform density; ``None`` for no threshold.
    threshold : float
        The density threshold ``multiple / pi**2`` (0 when ``multiple`` is None).
    kept : int
        Number of estimates whose density is at or above the threshold.
    rejection : float
        Fraction of estimates rejected, in ``[0, 1]``.
    errors : dict
        For each error name, the mean error over the kept estimates (NaN if none is kept).
    """

    multiple: float | None
    threshold: float
    kept: int
    rejection: float
    errors: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Plain-types dict (JSON-safe except NaN)."""
        return {"multiple": self.multiple, "threshold": self.threshold, "kept": self.kept,
                "rejection": self.rejection, "errors": dict(self.errors)}


def confidence_filtering(log_density, errors, multiples=(None, 1.0, 10.0, 50.0, 100.0, 200.0),
                         *, uniform_density: float = UNIFORM_DENSITY) -> list[FilterRow]:
    """Mean errors and rejection rates when low-density estimates are rejected.

    An estimate is kept when its distribution's density at the base estimator's point
    estimate, ``p(q_hat | phi)``, is at or above ``multiple * uniform_density`` (the paper's
    "Confidence Filtering").

    Parameters
    ----------
    log_density : array_like of shape (n,)
        Log density of each frame's distribution at its point estimate (see
        :func:`log_density_at`), w.r.t. the volume-``pi**2`` measure.
    errors : array_like of shape (n,) or mapping name -> array_like of shape (n,)
        Errors of the point estimates (e.g. symmetric angle in degrees, ADD in metres).
        A bare array is reported under the name ``"error"``.
    multiples : sequence of float or None
        Threshold multiples of the uniform density; ``None`` means no threshold.
    uniform_density : float
        The reference density, ``1/pi**2`` by default (the paper's 0.101).

    Returns
    -------
    list of FilterRow
        One row per multiple, in the given order.
    """
    ld = as_real_array(log_density, "log_density")
    if ld.ndim != 1:
        raise ValueError(f"log_density must have shape (n,), got {ld.shape}")
    if np.any(np.isnan(ld)):
        raise ValueError("log_density must not contain NaN")
    n = ld.size
    if n == 0:
        raise ValueError("log_density must not be empty")
    if not isinstance(errors, Mapping):
        errors = {"error": errors}
    errs = {}
    for name, e in errors.items():
        a = as_real_array(e, f"errors[{name!r}]")
        if a.shape != (n,):
            raise ValueError(f"errors[{name!r}] must have shape ({n},), got {a.shape}")
        errs[str(name)] = a
    u = as_positive_float(uniform_density, "uniform_density")
    rows = []
    for m in multiples:
        if m is None:
            keep = np.ones(n, dtype=bool)
            thr = 0.0
        else:
            m = as_positive_float(m, "multiples entry")
            thr = m * u
            keep = ld >= math.log(thr)
        k = int(np.count_nonzero(keep))
        means = {name: (float(np.mean(a[keep])) if k else float("nan")) for name, a in errs.items()}
        rows.append(FilterRow(None if m is None else float(m), float(thr), k, 1.0 - k / n, means))
    return rows
