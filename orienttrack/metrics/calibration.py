"""Calibration of highest-density regions (thin wrappers of :mod:`orienttrack.hdr`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import hdr as _hdr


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
