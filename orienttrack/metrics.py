"""Evaluation metrics for orientation distributions and point estimates.

The metrics of the paper's evaluation and a calibration check it does not report:

* :func:`log_likelihood` -- log density of the ground truth, clipped below at a density of
  ``1e-6`` as in the paper ("Evaluation Method"); works for any
  :class:`~orienttrack.distributions.base.Distribution` through its ``log_prob`` (histograms
  through their interpolation, Binghams exactly).
* :func:`modes`, :func:`mode_error` -- the distribution mode and its (symmetric) rotation
  angle error; :func:`angular_error`, :func:`symmetric_angular_error`.
* :func:`add`, :func:`add_s` -- average distance (ADD) and average closest-point distance
  (ADD-S) of model points, metres, as in PoseCNN.
* :func:`auc`, :func:`accuracy_curve`, :func:`add_auc`, :func:`angular_auc` -- area under
  the accuracy-threshold curve (PoseCNN style): thresholds ``0 .. 0.1 m`` for ADD / ADD-S
  (:data:`ADD_MAX_THRESHOLD`) and ``0 .. 180 degrees`` of rotation angle for the symmetric
  angular error (:data:`ANGLE_MAX_THRESHOLD`).
* :func:`confidence_filtering` -- error and rejection rate when estimates whose density is
  below a multiple of the uniform density are rejected (the paper's Table III).
* :func:`hdr_log_thresholds`, :func:`hdr_coverage` -- calibration of highest-density
  regions (HDR): how often the truth lies in a distribution's own 50% / 90% HDR (thin
  wrappers of :mod:`orienttrack.hdr`, which computes every HDR of the package).
* :func:`evaluate` -- all of the above for one set of frames, as an :class:`Evaluation`.

Conventions: quaternions are scalar-first ``(w, x, y, z)`` Hamilton unit quaternions,
active rotations, either sign. Densities are with respect to the rotation measure of total
volume ``pi**2`` (uniform density ``1/pi**2 = 0.1013``, log ``-2.2895``; the paper rounds it
to ``0.101``). Angles are rotation angles ``2 arccos|<p, q>|`` in radians unless a name ends
in ``_deg``. Distances are in the units of the model points (metres for
:data:`orienttrack.data.OBJECTS`).

Distributions are passed either as one distribution (evaluated at every truth) or as a
sequence of ``n`` distributions, one per frame (evaluated at the matching truth).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from . import hdr as _hdr
from . import quaternion as quat
from . import symmetry as sym
from ._validation import as_finite_array

__all__ = [
    "CLIP_DENSITY",
    "UNIFORM_DENSITY",
    "LOG_UNIFORM_DENSITY",
    "ADD_MAX_THRESHOLD",
    "ANGLE_MAX_THRESHOLD",
    "PAPER_THRESHOLD_MULTIPLES",
    "log_likelihood",
    "log_density_at",
    "modes",
    "angular_error",
    "symmetric_angular_error",
    "mode_error",
    "add",
    "add_s",
    "accuracy_curve",
    "auc",
    "add_auc",
    "angular_auc",
    "FilterRow",
    "confidence_filtering",
    "hdr_log_thresholds",
    "hdr_ranks",
    "HDRCoverage",
    "hdr_coverage",
    "Evaluation",
    "evaluate",
]

#: Lowest density the paper's log-likelihood metric admits (values below are clipped).
CLIP_DENSITY = 1e-6
#: Uniform density on rotations w.r.t. the volume-``pi**2`` measure (the paper's 0.101).
UNIFORM_DENSITY = 1.0 / math.pi**2
#: ``log(1/pi**2) = -2.2895`` (the paper's -2.29).
LOG_UNIFORM_DENSITY = -math.log(math.pi**2)
#: Largest ADD / ADD-S threshold of the AUC, metres (PoseCNN).
ADD_MAX_THRESHOLD = 0.1
#: Largest rotation-angle threshold of the angular AUC, radians (180 degrees).
ANGLE_MAX_THRESHOLD = math.pi
#: Threshold multiples of the uniform density used in the paper's Table III (union of its rows).
PAPER_THRESHOLD_MULTIPLES = (None, 1.0, 2.0, 5.0, 10.0, 15.0, 50.0, 100.0, 200.0, 250.0, 1e3, 2e3)


# ------------------------------------------------------------------ helpers


def _is_distribution(d) -> bool:
    return callable(getattr(d, "log_prob", None)) and callable(getattr(d, "mode", None))


def _distribution_list(distributions, n: int | None, name: str = "distributions"):
    """``(single, items)``: one distribution, or a list of ``n`` of them."""
    if _is_distribution(distributions):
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
        if not _is_distribution(d):
            raise TypeError(f"{name}[{i}] must be a Distribution, got {type(d).__name__}")
    if n is not None and len(items) != n:
        raise ValueError(f"{name} has {len(items)} entries but truth has {n} rows")
    return None, items


def _truth_rows(truth, name: str = "truth") -> np.ndarray:
    t = quat.as_quaternion(truth, name)
    if t.ndim != 2:
        raise ValueError(f"{name} must have shape (n, 4) when distributions is a sequence, got {t.shape}")
    return t


def _symmetry_of(symmetry):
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


def _model_points(points, name: str = "points") -> np.ndarray:
    if not isinstance(points, np.ndarray) and hasattr(points, "model_points"):
        points = points.model_points
    p = as_finite_array(points, name, last_dim=3)
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"{name} must have shape (P, 3) with P >= 1, got shape {p.shape}")
    return p


def _errors(errors, name: str = "errors") -> np.ndarray:
    try:
        e = np.asarray(errors, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array, got {type(errors).__name__}") from exc
    if e.ndim != 1:
        e = e.reshape(-1)
    if np.any(np.isnan(e)):
        raise ValueError(f"{name} must not contain NaN")
    if np.any(e < 0):
        raise ValueError(f"{name} must be non-negative (inf marks a failure)")
    return e


def _positive_float(x, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return float(x)


# ------------------------------------------------------------------ likelihood


def log_density_at(distributions, q, *, name: str = "q") -> np.ndarray:
    """Unclipped log density of each distribution at the matching rotation.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    q : array_like of shape (..., 4) for one distribution, (n, 4) for a sequence
        Unit quaternions, either sign.
    name : str
        Name of ``q`` in error messages.

    Returns
    -------
    numpy.ndarray of shape (...) or (n,)
        Natural log of the density w.r.t. the volume-``pi**2`` measure.
    """
    single, items = _distribution_list(distributions, None)
    if single is not None:
        return np.asarray(single.log_prob(quat.as_quaternion(q, name)), dtype=np.float64)
    q = _truth_rows(q, name)
    if len(items) != q.shape[0]:
        raise ValueError(f"distributions has {len(items)} entries but {name} has {q.shape[0]} rows")
    if not items:
        return np.zeros(0)
    return np.array([float(np.asarray(d.log_prob(qi))) for d, qi in zip(items, q)])


def log_likelihood(distributions, truth, clip: float | None = CLIP_DENSITY) -> np.ndarray:
    """Log likelihood of the ground truth, clipped below as in the paper.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
        One distribution for all truths, or one per truth.
    truth : array_like of shape (..., 4), or (n, 4) for a sequence
        Ground-truth unit quaternions, either sign.
    clip : float or None
        Smallest density admitted; the result is ``log(max(p, clip))``. The paper uses
        ``1e-6`` (log ``-13.8155``). ``None`` disables clipping.

    Returns
    -------
    numpy.ndarray of shape (...) or (n,)
        Natural log density w.r.t. the volume-``pi**2`` measure (uniform: ``-2.2895``).

    Raises
    ------
    ValueError
        For a non-positive ``clip`` or mismatched lengths.
    """
    lp = log_density_at(distributions, truth, name="truth")
    if clip is None:
        return lp
    return np.maximum(lp, math.log(_positive_float(clip, "clip")))


# ------------------------------------------------------------------ angular errors


def modes(distributions) -> np.ndarray:
    """Modes of a distribution or of a sequence of them.

    Returns
    -------
    numpy.ndarray of shape (4,) or (n, 4)
        Canonical-sign unit quaternions.
    """
    single, items = _distribution_list(distributions, None)
    if single is not None:
        return quat.canonical(quat.as_quaternion(single.mode(), "mode"))
    if not items:
        return np.zeros((0, 4))
    return quat.canonical(np.stack([quat.as_quaternion(d.mode(), "mode") for d in items]))


def angular_error(estimate, truth) -> np.ndarray:
    """Rotation angle ``2 arccos|<estimate, truth>|`` in radians, ``[0, pi]``, broadcast."""
    return quat.angle(quat.as_quaternion(estimate, "estimate"), quat.as_quaternion(truth, "truth"))


def symmetric_angular_error(estimate, truth, symmetry=None) -> np.ndarray:
    """Rotation angle to the nearest symmetric equivalent of the truth (paper's appendix).

    Parameters
    ----------
    estimate, truth : array_like of shape (..., 4)
        Unit quaternions, either sign; batch shapes broadcast.
    symmetry : FiniteSymmetry, ContinuousSymmetry, None, or an object with ``.symmetry``
        The object's symmetry (right action, object frame). ``None`` is no symmetry.

    Returns
    -------
    numpy.ndarray
        Radians, see :func:`orienttrack.symmetry.symmetric_angle` (finite groups: the
        rotation angle ``min_g angle(estimate, truth ⊗ g)``; continuous: the angle between
        the symmetry axis under the two rotations).
    """
    return sym.symmetric_angle(estimate, truth, _symmetry_of(symmetry))


def mode_error(distributions, truth, symmetry=None) -> np.ndarray:
    """Symmetric rotation-angle error of each distribution's mode, radians.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    truth : array_like of shape (n, 4) (or (..., 4) for one distribution)
    symmetry : see :func:`symmetric_angular_error`; ``None`` gives the plain rotation angle.

    Returns
    -------
    numpy.ndarray of shape (n,) (or (...))
    """
    m = modes(distributions)
    t = quat.as_quaternion(truth, "truth")
    if m.ndim == 2 and t.ndim == 2 and m.shape[0] != t.shape[0]:
        raise ValueError(f"distributions has {m.shape[0]} entries but truth has {t.shape[0]} rows")
    return symmetric_angular_error(m, t, symmetry)


# ------------------------------------------------------------------ ADD / ADD-S


def _relative(estimate, truth, translation_estimate, translation_truth):
    """``R_t^T R_e`` (..., 3, 3) and ``R_t^T (t_e - t_t)`` (..., 3) in the truth's object frame."""
    e = quat.as_quaternion(estimate, "estimate")
    t = quat.as_quaternion(truth, "truth")
    try:
        shape = np.broadcast_shapes(e.shape, t.shape)
    except ValueError:
        raise ValueError(f"estimate and truth shapes do not broadcast: {e.shape} vs {t.shape}") from None
    rel = quat.multiply(quat.conjugate(t), e)
    R = quat.to_matrix(np.broadcast_to(rel, shape))
    if translation_estimate is None and translation_truth is None:
        return R, None
    te = np.zeros(3) if translation_estimate is None else as_finite_array(
        translation_estimate, "translation_estimate", last_dim=3)
    tt = np.zeros(3) if translation_truth is None else as_finite_array(
        translation_truth, "translation_truth", last_dim=3)
    d = te - tt
    Rt = quat.to_matrix(np.broadcast_to(t, shape))
    offset = np.einsum("...ji,...j->...i", Rt, np.broadcast_to(d, shape[:-1] + (3,)))
    return R, offset


_CHUNK_POINTS = 1 << 20  # points transformed at once, bounds memory


def add(estimate, truth, points, *, translation_estimate=None, translation_truth=None) -> np.ndarray:
    """Average distance of model points (ADD, Hinterstoisser et al.; PoseCNN).

    ``ADD = mean_p || (R_e p + t_e) - (R_t p + t_t) ||`` over the model points.

    Parameters
    ----------
    estimate, truth : array_like of shape (..., 4)
        Estimated and true rotations (object to camera), unit quaternions, either sign;
        batch shapes broadcast.
    points : array_like of shape (P, 3), or an object with ``.model_points``
        Model points in the object frame (metres for the built-in objects).
    translation_estimate, translation_truth : array_like of shape (..., 3), optional
        Translations; both default to zero, so that by default ADD measures the
        orientation only (as this library estimates orientation distributions).

    Returns
    -------
    numpy.ndarray of shape (batch,)
        In the units of ``points``.
    """
    p = _model_points(points)
    R, offset = _relative(estimate, truth, translation_estimate, translation_truth)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    of = None if offset is None else offset.reshape(-1, 3)
    out = np.empty(Rf.shape[0])
    step = max(1, _CHUNK_POINTS // p.shape[0])
    for s in range(0, Rf.shape[0], step):
        # || R_t^T(R_e p + t_e - R_t p - t_t) || = || (R_rel - I) p + offset ||
        diff = np.einsum("nij,pj->npi", Rf[s:s + step], p) - p[None]
        if of is not None:
            diff = diff + of[s:s + step, None, :]
        out[s:s + step] = np.linalg.norm(diff, axis=-1).mean(axis=-1)
    return out.reshape(batch)


def add_s(estimate, truth, points, *, translation_estimate=None, translation_truth=None) -> np.ndarray:
    """Average closest-point distance (ADD-S, PoseCNN), for symmetric objects.

    ``ADD-S = mean_p min_p' || (R_e p + t_e) - (R_t p' + t_t) ||`` over the model points.
    Computed in the truth's object frame with one k-d tree over the model points.

    Parameters
    ----------
    estimate, truth, points, translation_estimate, translation_truth
        As in :func:`add`.

    Returns
    -------
    numpy.ndarray of shape (batch,)
        In the units of ``points``; ``add_s <= add`` always.
    """
    p = _model_points(points)
    R, offset = _relative(estimate, truth, translation_estimate, translation_truth)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    of = None if offset is None else offset.reshape(-1, 3)
    tree = cKDTree(p)
    out = np.empty(Rf.shape[0])
    step = max(1, _CHUNK_POINTS // p.shape[0])
    for s in range(0, Rf.shape[0], step):
        x = np.einsum("nij,pj->npi", Rf[s:s + step], p)
        if of is not None:
            x = x + of[s:s + step, None, :]
        dist, _ = tree.query(x.reshape(-1, 3))
        out[s:s + step] = dist.reshape(x.shape[:2]).mean(axis=-1)
    return out.reshape(batch)


# ------------------------------------------------------------------ AUC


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
    e = np.sort(_errors(errors))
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
    e = _errors(errors)
    if e.size == 0:
        raise ValueError("errors must not be empty")
    m = _positive_float(max_threshold, "max_threshold")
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


# ------------------------------------------------------------------ confidence filtering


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
    ld = np.asarray(log_density, dtype=np.float64)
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
        a = np.asarray(e, dtype=np.float64)
        if a.shape != (n,):
            raise ValueError(f"errors[{name!r}] must have shape ({n},), got {a.shape}")
        errs[str(name)] = a
    u = _positive_float(uniform_density, "uniform_density")
    rows = []
    for m in multiples:
        if m is None:
            keep = np.ones(n, dtype=bool)
            thr = 0.0
        else:
            m = _positive_float(m, "multiples entry")
            thr = m * u
            keep = ld >= math.log(thr)
        k = int(np.count_nonzero(keep))
        means = {name: (float(np.mean(a[keep])) if k else float("nan")) for name, a in errs.items()}
        rows.append(FilterRow(None if m is None else float(m), float(thr), k, 1.0 - k / n, means))
    return rows


# ------------------------------------------------------------------ HDR calibration


def hdr_log_thresholds(distribution, levels=(0.5, 0.9), n_samples: int = 2000, rng=None) -> np.ndarray:
    """Log-density thresholds of a distribution's highest-density regions.

    The HDR of mass ``a`` is ``{q : p(q) >= t_a}`` with ``P_{X~p}(p(X) >= t_a) = a``.
    Delegates to :func:`orienttrack.hdr.log_thresholds` (``method="auto"``): exact for a
    grid histogram (its cells), the uniform and an isotropic Bingham, otherwise by Monte
    Carlo from ``n_samples`` draws (the log density at which the draws' cumulative mass,
    densest first, reaches ``a``).

    Parameters
    ----------
    distribution : Distribution
    levels : float or sequence of float in (0, 1)
        Probability masses of the regions (0.5 and 0.9 by default).
    n_samples : int
    rng : None, int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of shape (len(levels),)
        Log densities ``log t_a``.
    """
    return _hdr.log_thresholds(distribution, levels, n_samples=n_samples, rng=rng)


def hdr_ranks(distributions, truth, n_samples: int = 1000, rng=None) -> np.ndarray:
    """Mass of the highest-density region whose boundary passes through the truth.

    ``r = P_{X~p}(p(X) > p(truth))`` (ties, e.g. for the uniform distribution, split at
    random). The truth lies in the HDR of mass ``a`` exactly when ``r < a``; for a
    calibrated estimator ``r`` is uniform on ``[0, 1]`` (a probability-integral-transform
    check). Delegates to :func:`orienttrack.hdr.ranks` (``method="auto"``): exact for grid
    histograms, the uniform and isotropic Binghams, otherwise estimated from
    ``n_samples`` draws of each distribution.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    truth : array_like of shape (m, 4) for one distribution, (n, 4) for a sequence
    n_samples : int
    rng : None, int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of shape (m,) or (n,)
        In ``[0, 1]``.
    """
    return _hdr.ranks(distributions, truth, n_samples=n_samples, rng=rng)


@dataclass(frozen=True)
class HDRCoverage:
    """Coverage of highest-density regions.

    Attributes
    ----------
    levels : numpy.ndarray of shape (L,)
        Nominal masses of the regions.
    ranks : numpy.ndarray of shape (n,)
        Per-truth HDR mass at the truth (:func:`hdr_ranks`).
    coverage : numpy.ndarray of shape (L,)
        Fraction of truths inside each region; equals ``levels`` for a calibrated
        estimator, is below it for an over-confident one and above for an under-confident one.
    """

    levels: np.ndarray
    ranks: np.ndarray
    coverage: np.ndarray

    def as_dict(self) -> dict:
        """``{"50%": coverage, ...}`` with plain floats."""
        return {f"{100 * a:g}%": float(c) for a, c in zip(self.levels, self.coverage)}


def hdr_coverage(distributions, truth, levels=(0.5, 0.9), n_samples: int = 1000, rng=None) -> HDRCoverage:
    """Fraction of truths inside each distribution's own 50% / 90% highest-density region.

    A truth is covered when its HDR rank (:func:`hdr_ranks`) is below ``a``, i.e. when its
    density exceeds the region's threshold (:func:`hdr_log_thresholds`). Delegates to
    :func:`orienttrack.hdr.ranks` and :func:`orienttrack.hdr.coverage`.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    truth : array_like of shape (m, 4) for one distribution, (n, 4) for a sequence
    levels : float or sequence of float in (0, 1)
    n_samples : int
        Draws per distribution.
    rng : None, int or numpy.random.Generator

    Returns
    -------
    HDRCoverage
    """
    lv = _hdr.check_levels(levels)
    r = np.atleast_1d(hdr_ranks(distributions, truth, n_samples=n_samples, rng=rng))
    return HDRCoverage(lv, r, _hdr.coverage(r, lv))


# ------------------------------------------------------------------ everything at once


@dataclass(frozen=True)
class Evaluation:
    """Per-frame metrics of one estimator on one set of frames.

    Attributes
    ----------
    log_likelihood : numpy.ndarray of shape (n,)
        Clipped log likelihood of the truth (:func:`log_likelihood`).
    mode : numpy.ndarray of shape (n, 4)
        Distribution modes.
    mode_error : numpy.ndarray of shape (n,)
        Symmetric rotation-angle error of the mode, radians.
    add, add_s : numpy.ndarray of shape (n,) or None
        ADD and ADD-S of the mode (orientation only), metres; ``None`` without model points.
    point_log_density : numpy.ndarray of shape (n,) or None
        Log density at the base estimator's point estimate (for confidence filtering).
    point_error : numpy.ndarray of shape (n,) or None
        Symmetric rotation-angle error of the point estimate, radians.
    hdr : HDRCoverage or None
    symmetric : bool
        Whether the object has a non-trivial symmetry (then ADD-S is its distance metric).
    """

    log_likelihood: np.ndarray
    mode: np.ndarray
    mode_error: np.ndarray
    add: np.ndarray | None = None
    add_s: np.ndarray | None = None
    point_log_density: np.ndarray | None = None
    point_error: np.ndarray | None = None
    hdr: HDRCoverage | None = None
    symmetric: bool = False

    def __len__(self) -> int:
        return int(self.log_likelihood.shape[0])

    def summary(self) -> dict:
        """Scalar summary: means, medians, AUCs (percent) and HDR coverage.

        Keys: ``n``, ``mean_log_likelihood``, ``mean_mode_error_deg``,
        ``median_mode_error_deg``, ``angular_auc`` (percent, 0..180 degrees),
        ``add_auc`` / ``add_s_auc`` (percent, 0..0.1 m), ``distance_auc`` (ADD-S for a
        symmetric object, ADD otherwise), ``hdr_50`` / ``hdr_90`` when available.
        """
        out = {
            "n": len(self),
            "mean_log_likelihood": float(np.mean(self.log_likelihood)),
            "mean_mode_error_deg": float(np.degrees(np.mean(self.mode_error))),
            "median_mode_error_deg": float(np.degrees(np.median(self.mode_error))),
            "angular_auc": 100.0 * angular_auc(self.mode_error),
        }
        if self.add is not None:
            out["add_auc"] = 100.0 * add_auc(self.add)
            out["add_s_auc"] = 100.0 * add_auc(self.add_s)
            out["distance_auc"] = out["add_s_auc"] if self.symmetric else out["add_auc"]
        if self.hdr is not None:
            for a, c in zip(self.hdr.levels, self.hdr.coverage):
                out[f"hdr_{int(round(100 * a))}"] = float(c)
        return out


def _is_trivial(symmetry) -> bool:
    return symmetry is None or (isinstance(symmetry, sym.FiniteSymmetry) and symmetry.order == 1)


def evaluate(distributions, truth, *, symmetry=None, model_points=None, point=None,
             clip: float | None = CLIP_DENSITY, hdr_levels=(0.5, 0.9), hdr_samples: int = 0,
             rng=None, mode=None) -> Evaluation:
    """All per-frame metrics of a sequence of distributions against the truth.

    Parameters
    ----------
    distributions : sequence of n Distributions (or one for all frames)
    truth : array_like of shape (n, 4)
        Ground-truth rotations.
    symmetry : FiniteSymmetry, ContinuousSymmetry, None, or an object with ``.symmetry``
        (and ``.model_points``, e.g. a :class:`orienttrack.data.objects.SyntheticObject`,
        which then also supplies ``model_points`` when those are not given).
    model_points : array_like of shape (P, 3), optional
        For ADD / ADD-S of the modes.
    point : array_like of shape (n, 4), optional
        The base estimator's point estimates, for confidence filtering.
    clip : float or None
        Log-likelihood clip density (``1e-6``).
    hdr_levels : sequence of float
    hdr_samples : int
        Draws per distribution for HDR coverage; 0 skips it.
    rng : None, int or numpy.random.Generator
    mode : array_like of shape (n, 4), optional
        Modes computed by the caller (e.g. a cheaper approximation for mixtures, whose
        exact :meth:`~orienttrack.distributions.Mixture.mode` runs a local optimisation
        per distribution); by default each distribution's ``mode()``.

    Returns
    -------
    Evaluation
    """
    t = _truth_rows(truth)
    single, items = _distribution_list(distributions, t.shape[0])
    dists = single if single is not None else items
    if model_points is None and hasattr(symmetry, "model_points"):
        model_points = symmetry.model_points
    g = _symmetry_of(symmetry)
    ll = np.atleast_1d(log_likelihood(dists, t, clip=clip))
    if mode is None:
        m = modes(dists)
    else:
        m = quat.canonical(quat.as_quaternion(mode, "mode"))
    m = np.broadcast_to(m, t.shape) if m.ndim == 1 else m
    if m.shape != t.shape:
        raise ValueError(f"mode must have shape {t.shape}, got {m.shape}")
    err = symmetric_angular_error(m, t, g)
    a = a_s = None
    if model_points is not None:
        a = add(m, t, model_points)
        a_s = add_s(m, t, model_points)
    pld = perr = None
    if point is not None:
        p = _truth_rows(point, "point")
        if p.shape != t.shape:
            raise ValueError(f"point must have shape {t.shape}, got {p.shape}")
        pld = np.atleast_1d(log_density_at(dists, p, name="point"))
        perr = symmetric_angular_error(p, t, g)
    hdr = None
    if hdr_samples:
        hdr = hdr_coverage(dists, t, levels=hdr_levels, n_samples=hdr_samples, rng=rng)
    return Evaluation(ll, m, err, a, a_s, pld, perr, hdr, symmetric=not _is_trivial(g))
