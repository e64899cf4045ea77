"""All metrics for one set of frames (:func:`evaluate`, :class:`Evaluation`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import quaternion as quat
from .. import symmetry as sym
from .accuracy import add_auc, angular_auc
from .calibration import HDRCoverage, hdr_coverage
from .constants import CLIP_DENSITY
from .inputs import as_distribution_list, as_symmetry, as_truth_rows
from .likelihood import log_density_at, log_likelihood, mode_error, modes, symmetric_angular_error
from .pose import add, add_s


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
    t = as_truth_rows(truth)
    single, items = as_distribution_list(distributions, t.shape[0])
    dists = single if single is not None else items
    if model_points is None and hasattr(symmetry, "model_points"):
        model_points = symmetry.model_points
    g = as_symmetry(symmetry)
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
        p = as_truth_rows(point, "point")
        if p.shape != t.shape:
            raise ValueError(f"point must have shape {t.shape}, got {p.shape}")
        pld = np.atleast_1d(log_density_at(dists, p, name="point"))
        perr = symmetric_angular_error(p, t, g)
    hdr = None
    if hdr_samples:
        hdr = hdr_coverage(dists, t, levels=hdr_levels, n_samples=hdr_samples, rng=rng)
    return Evaluation(ll, m, err, a, a_s, pld, perr, hdr, symmetric=not _is_trivial(g))
