"""Evaluation of per-frame and filtered beliefs against ground truth.

* :func:`point_estimates` and :func:`mean_angular_error`: the rotation angle from each
  belief's point estimate to the truth (symmetry-aware with a symmetry group);
* :func:`mean_log_likelihood`: the mean log density of the truth under the beliefs;
* :func:`hdr_coverage`: calibration, the fraction of truths inside each belief's highest
  density region (HDR) of mass ``a``, from the truths' HDR ranks of
  :func:`orienttrack.hdr.ranks`: exact for a histogram (a set of cells, read off the cell
  masses; the truth's cell is its nearest support point), the uniform and an isotropic
  Bingham, by Monte Carlo from the belief's own draws otherwise (particles drawn from
  their kernel density estimate, whose density is the one evaluated).

A calibrated belief has coverage equal to the nominal mass. Angles are in radians;
densities are w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import numpy as np

from .. import hdr
from .. import quaternion as Q
from .._validation import as_positive_int
from ..distributions.base import LOG_UNIFORM_DENSITY, Distribution
from ..distributions.histogram import GridHistogram
from ..distributions.particles import Particles

__all__ = [
    "point_estimates",
    "mean_angular_error",
    "angular_errors",
    "mean_log_likelihood",
    "hdr_coverage",
    "histogram_hdr_inside",
]

_ESTIMATES = ("auto", "mode", "mean")


def _beliefs_truth(beliefs, truth):
    items = list(beliefs)
    t = Q.as_quaternion(truth, "truth")
    if t.ndim != 2 or t.shape[0] != len(items):
        raise ValueError(f"truth must have shape ({len(items)}, 4), one row per belief, got {t.shape}")
    for i, b in enumerate(items):
        if b is not None and not isinstance(b, Distribution):
            raise TypeError(f"beliefs[{i}] must be a Distribution or None, got {type(b).__name__}")
    return items, t


def point_estimates(beliefs, estimate: str = "auto") -> np.ndarray:
    """One rotation per belief.

    Parameters
    ----------
    beliefs : sequence of Distribution or None
    estimate : {"auto", "mode", "mean"}
        ``"mode"``: :meth:`Distribution.mode`; ``"mean"``: the principal eigenvector of the
        scatter matrix (``mean()`` of histograms and particles, the mode of a Bingham);
        ``"auto"``: the mean for histograms and particles (their modes are quantised to the
        grid or to one particle), the mode otherwise.

    Returns
    -------
    numpy.ndarray of shape (T, 4)
        NaN rows for ``None`` beliefs.
    """
    if estimate not in _ESTIMATES:
        raise ValueError(f"estimate must be one of {_ESTIMATES}, got {estimate!r}")
    items = list(beliefs)
    out = np.full((len(items), 4), np.nan)
    for i, b in enumerate(items):
        if b is None:
            continue
        if not isinstance(b, Distribution):
            raise TypeError(f"beliefs[{i}] must be a Distribution or None, got {type(b).__name__}")
        use_mean = estimate == "mean" or (estimate == "auto" and isinstance(b, (GridHistogram, Particles)))
        if use_mean and hasattr(b, "mean") and callable(b.mean):
            out[i] = b.mean()
        else:
            out[i] = b.mode()
    return out


def angular_errors(beliefs, truth, symmetry=None, estimate: str = "auto") -> np.ndarray:
    """Rotation angle (radians) from each belief's point estimate to the truth, shape (T,).

    With ``symmetry`` (a finite or continuous group acting on the right) the angle to the
    nearest symmetric equivalent (:func:`orienttrack.symmetry.symmetric_angle`); for a
    symmetric object use ``estimate="mode"`` (the mean of a multimodal belief is
    meaningless). ``None`` beliefs give NaN.
    """
    items, t = _beliefs_truth(beliefs, truth)
    est = point_estimates(items, estimate)
    ok = ~np.isnan(est[:, 0])
    out = np.full(len(items), np.nan)
    if np.any(ok):
        if symmetry is None:
            out[ok] = Q.angle(est[ok], t[ok])
        else:
            from ..symmetry import symmetric_angle

            out[ok] = symmetric_angle(est[ok], t[ok], symmetry)
    return out


def mean_angular_error(beliefs, truth, symmetry=None, estimate: str = "auto") -> float:
    """Mean of :func:`angular_errors` over the frames that have a belief (radians)."""
    e = angular_errors(beliefs, truth, symmetry=symmetry, estimate=estimate)
    if np.all(np.isnan(e)):
        raise ValueError("no frame has a belief")
    return float(np.nanmean(e))


def _symmetrized(items, symmetry):
    if symmetry is None:
        return items
    from ..symmetry import symmetrize

    return [None if b is None else symmetrize(b, symmetry) for b in items]


def mean_log_likelihood(beliefs, truth, missing_as_uniform: bool = True, symmetry=None) -> float:
    """Mean log density of the truth under the beliefs.

    Parameters
    ----------
    beliefs : sequence of Distribution or None
    truth : array_like of shape (T, 4)
    missing_as_uniform : bool
        Score a ``None`` belief (a missing frame, no information) as the uniform density
        ``-log(pi^2)``; otherwise skip it.
    symmetry : FiniteSymmetry, optional
        Score the density of the truth's symmetry orbit, ``(1/|G|) Σ_g p(truth ⊗ g)``: the
        density of the symmetrised belief (:func:`orienttrack.symmetry.symmetrize`). A
        filter with body-frame motion may legitimately break a symmetric object's
        symmetry (``q ⊗ g ⊗ delta ≠ q ⊗ delta ⊗ g``); this scores it on what the
        measurements can tell.
    """
    items, t = _beliefs_truth(beliefs, truth)
    items = _symmetrized(items, symmetry)
    vals = []
    for b, q in zip(items, t):
        if b is None:
            if missing_as_uniform:
                vals.append(LOG_UNIFORM_DENSITY)
            continue
        vals.append(float(b.log_prob(q)))
    if not vals:
        raise ValueError("no frame has a belief")
    return float(np.mean(vals))


def histogram_hdr_inside(histogram: GridHistogram, truth, levels) -> np.ndarray:
    """Whether ``truth`` (4,) lies in the histogram's HDRs of the given masses (exact, from cells).

    The HDR of mass ``a`` is the smallest set of densest cells holding mass ``>= a``; the
    truth's cell (its nearest support point, :func:`orienttrack.hdr.cell_log_density`) is
    inside when its density reaches the region's threshold
    (:func:`orienttrack.hdr.log_thresholds`, exact for a histogram),
    i.e. when the cells strictly denser than it hold less than ``a``.

    Returns
    -------
    numpy.ndarray of bool, shape (len(levels),)
    """
    if not isinstance(histogram, GridHistogram):
        raise TypeError(f"histogram must be a GridHistogram, got {type(histogram).__name__}")
    q = Q.as_quaternion(truth, "truth")
    if q.shape != (4,):
        raise ValueError(f"truth must be one rotation of shape (4,), got {q.shape}")
    lv = hdr.check_levels(levels)
    return hdr.cell_log_density(histogram, q) >= hdr.log_thresholds(histogram, lv, method="exact")


def hdr_coverage(beliefs, truth, levels=(0.5, 0.9), n_samples: int = 1000, rng=None,
                 skip_missing: bool = True, symmetry=None) -> np.ndarray:
    """Fraction of truths inside each belief's HDR of mass ``a``, for each level.

    Delegates to :func:`orienttrack.hdr.ranks` (a truth is inside when its HDR rank is
    below ``a``) and :func:`orienttrack.hdr.coverage`.

    Parameters
    ----------
    beliefs : sequence of Distribution or None
    truth : array_like of shape (T, 4)
    levels : sequence of float in (0, 1)
    n_samples : int
        Monte Carlo samples per belief for kinds without an exact HDR.
    rng : None, int or numpy.random.Generator
    skip_missing : bool
        Skip ``None`` beliefs (otherwise they count as uniform: the truth is inside the HDR
        of mass ``a`` with probability ``a``, scored as ``a``).
    symmetry : FiniteSymmetry, optional
        Use the symmetrised beliefs (HDRs of the orbit density, by Monte Carlo), as in
        :func:`mean_log_likelihood`.

    Returns
    -------
    numpy.ndarray of shape (len(levels),)
        Coverage fractions; calibrated beliefs give the nominal levels.
    """
    items, t = _beliefs_truth(beliefs, truth)
    items = _symmetrized(items, symmetry)
    lv = hdr.check_levels(levels)
    n_samples = as_positive_int(n_samples, "n_samples")
    present = np.array([b is not None for b in items], dtype=bool)
    n_missing = 0 if skip_missing else int(np.count_nonzero(~present))
    if not np.any(present) and n_missing == 0:
        raise ValueError("no frame has a belief")
    inside = np.zeros(lv.shape)
    if np.any(present):
        r = hdr.ranks([b for b in items if b is not None], t[present], n_samples=n_samples, rng=rng)
        inside = hdr.coverage(r, lv) * r.size
    return (inside + n_missing * lv) / (int(np.count_nonzero(present)) + n_missing)
