"""Fitting a filter's settings on validation sequences by held-out log-likelihood.

A filter fusing a learned estimator's per-frame distributions has a few settings that no
formula gives: how much a frame's likelihood counts (the power ``a`` of ``p(z | q)**a``), how
wide the process noise is, how fast a velocity or bias estimate moves. And because a learned
estimator's errors on consecutive frames of a video are correlated (the same view looks the
same), multiplying the frames' likelihoods as if independent makes the belief over-confident.
:func:`fit_settings` chooses the settings on **validation sequences** (never the evaluated
ones) by the mean log-likelihood of the truth, a proper score: it rewards a belief that is
both accurate and honestly spread. Three ways to calibrate are compared (``methods``):

* ``"power"`` -- a flat likelihood power searched with the other settings; the belief is
  reported as the filter holds it;
* ``"inflation"`` -- the same search, then the reported belief is inflated,
  ``b(q)**lam / Z`` with ``lam`` in ``inflations`` chosen by log-likelihood (an output
  correction that does not change the filter's state or its point estimate);
* ``"autocorrelation"`` -- the power is not searched but set from the measured correlation
  of the per-frame errors, ``a = 1 / tau`` with ``tau = 1 + 2 sum_k rho_k`` the integrated
  autocorrelation time of the per-frame modes' errors (:func:`integrated_autocorrelation`;
  ``tau`` correlated frames carry about the information of one), then the inflation as above.

With two or more sequences the methods are compared by leave-one-out: each sequence is
scored with the settings a method fits on the others, the method with the best held-out mean
log-likelihood wins, and it is refitted on all sequences. With one sequence ``"inflation"``
is used.

The log-likelihood is a proper score, but it calibrates a belief's regions only when the
belief's *shape* is right; a filter's per-frame errors are heavier-tailed and more correlated
than its Bingham or histogram belief says, and the power that maximises the log-likelihood
then leaves the 50% region holding the truth far less than half the time. So by default
(``calibration="coverage"``) the reported belief is chosen last, by :func:`calibrate_coverage`:
the output power in ``calibration_powers`` (sharpening ones, ``> 1``, included) and the
weight of a uniform part in ``outlier_weights`` whose highest-density regions hold the
validation truths at the nominal rates (``levels``) most closely
(:meth:`FittedSettings.reported` applies them). ``calibration="log_likelihood"`` keeps the
power of the chosen method.

:func:`tempered` is the inflation (and the likelihood power) for every belief kind the
filters produce.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .. import quaternion as Q
from ..distributions.base import Distribution
from ..distributions.mixture import Mixture
from ..distributions.uniform import Uniform
from ..hdr import check_levels, coverage, ranks

__all__ = ["FittedSettings", "ValidationSequence", "CoverageCalibration", "calibrate_coverage", "fit_settings",
           "integrated_autocorrelation", "tempered", "METHODS", "CALIBRATIONS", "CALIBRATION_POWERS",
           "OUTLIER_WEIGHTS", "KEPT_BELIEFS"]

#: Calibration methods of :func:`fit_settings`.
METHODS = ("power", "inflation", "autocorrelation")

#: Default output powers searched by the inflation step.
INFLATIONS = (0.15, 0.25, 0.35, 0.5, 0.7, 0.85, 1.0)

#: How :func:`fit_settings` chooses the output power of the reported beliefs.
CALIBRATIONS = ("coverage", "log_likelihood")
#: Most beliefs :func:`fit_settings` keeps from the scored runs, so that the coverage
#: calibration of the chosen candidate reuses them instead of running the filter again (a
#: level-2 histogram belief holds about 52 KB: about 100 MB at most, freed on return).
KEPT_BELIEFS = 2_000

#: Default uniform weights searched by :func:`calibrate_coverage`.
OUTLIER_WEIGHTS = (0.0, 0.02, 0.05, 0.1, 0.2)

#: Default output powers searched by :func:`calibrate_coverage` (``> 1`` sharpens).
CALIBRATION_POWERS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.42, 0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.4, 1.7, 2.0, 2.5, 3.0)


def tempered(distribution, power: float):
    """``p(q)**power``, renormalised: a likelihood counted ``power`` times, or an inflated belief.

    :meth:`Distribution.tempered <orienttrack.distributions.Distribution.tempered>` of
    ``distribution`` (every kind has it: exact for Binghams, vertex values for a grid
    histogram, tangent-space scaling about the mean for particles, componentwise for
    mixtures), with this module's validation.

    Parameters
    ----------
    distribution : Distribution
    power : float
        ``> 0``; ``1`` returns ``distribution`` itself.

    Raises
    ------
    ValueError
        For a power that is not positive and finite.
    TypeError
        For something that is not a distribution.
    """
    p = float(power)
    if not (math.isfinite(p) and p > 0):
        raise ValueError(f"power must be a positive finite number, got {power!r}")
    if not isinstance(distribution, Distribution):
        raise TypeError(f"tempered supports Bingham, GridHistogram, Particles, Mixture and every other "
                        f"Distribution, got {type(distribution).__name__}")
    return distribution.tempered(p)


@dataclass(frozen=True)
class CoverageCalibration:
    """The outcome of :func:`calibrate_coverage`: how to report a belief so that it is calibrated.

    Attributes
    ----------
    power : float
        Output power ``lam`` of the belief.
    outlier_weight : float
        Weight ``eps`` of the uniform density mixed into the tempered belief.
    levels : numpy.ndarray of shape (L,)
        Nominal masses of the highest-density regions.
    coverage : numpy.ndarray of shape (L,)
        Fraction of the calibration truths inside each region of the reported beliefs.
    untempered : numpy.ndarray of shape (L,)
        The same for the beliefs as given (power 1, no uniform part).
    """

    power: float
    outlier_weight: float
    levels: np.ndarray
    coverage: np.ndarray
    untempered: np.ndarray

    def apply(self, belief):
        """The reported belief ``(1 - eps) b(q)**lam / Z + eps / pi**2`` (``belief`` itself for ``lam = 1, eps = 0``)."""
        b = belief if self.power == 1.0 else tempered(belief, self.power)
        if self.outlier_weight == 0.0:
            return b
        return Mixture([b, Uniform()], [1.0 - self.outlier_weight, self.outlier_weight])

    def as_dict(self) -> dict:
        """JSON-friendly form."""
        return {"power": float(self.power), "outlier_weight": float(self.outlier_weight),
                "levels": [float(x) for x in self.levels], "coverage": [float(x) for x in self.coverage],
                "untempered": [float(x) for x in self.untempered]}


def _uniform_volume_above(beliefs, t: np.ndarray, n: int, seed) -> np.ndarray:
    """Per belief, the uniform mass of ``{q : b(q) > b(truth)}`` from ``n`` shared uniform draws."""
    u = Q.random(n, rng=np.random.default_rng(None if seed is None else seed + 1))
    out = np.empty(len(beliefs))
    for i, (b, ti) in enumerate(zip(beliefs, t)):
        out[i] = np.mean(np.asarray(b.log_prob(u)) > float(b.log_prob(ti)))
    return out


def calibrate_coverage(beliefs, truth, *, powers=CALIBRATION_POWERS, outlier_weights=OUTLIER_WEIGHTS,
                       levels=(0.5, 0.9), n_samples: int = 300, rng=0) -> CoverageCalibration:
    """How to report beliefs so that their HDRs hold the truth at the nominal rates.

    The reported belief is ``(1 - eps) b(q)**lam / Z + eps / pi**2``: the belief tempered by a
    power ``lam`` (:func:`tempered`; below 1 widens an over-confident belief, above 1 sharpens
    an under-confident one) with a uniform part of weight ``eps`` (the chance that the belief
    has lost the truth altogether, which gives the heavy tails that a Bingham or a histogram
    fitted to a filter's errors lacks). Both keep the point estimate and the nesting of the
    regions ``{q : b(q) > c}``, so the HDR rank of a truth under the reported belief is
    ``(1 - eps) r_lam + eps v`` with ``r_lam`` its rank under the tempered belief
    (:func:`orienttrack.hdr.ranks`, the same draws for every power) and ``v`` the uniform
    volume of the region denser than the truth (from ``n_samples`` shared uniform draws).
    The pair in ``powers x outlier_weights`` minimising ``sum_a (coverage_a - a)**2`` is
    returned; among equally good pairs the smallest ``eps``, then the power nearest 1 in
    ratio. Fit it on held-out data (validation sequences), never on the data it is
    reported on.

    Parameters
    ----------
    beliefs : sequence of n Distributions
    truth : array_like of shape (n, 4)
        The true rotation for each belief.
    powers : sequence of float
        Candidate powers, each positive and finite.
    outlier_weights : sequence of float
        Candidate uniform weights, each in ``[0, 1)``; ``(0,)`` tempers only.
    levels : sequence of float in (0, 1)
        Nominal masses of the regions.
    n_samples : int
        Draws per belief for the kinds without an exact HDR, and uniform draws for ``v``.
    rng : int or None
        Seed of the draws (the same for every candidate).

    Returns
    -------
    CoverageCalibration

    Raises
    ------
    ValueError
        For no beliefs, a truth of the wrong shape, or bad powers, weights or levels.
    """
    beliefs = list(beliefs)
    if not beliefs:
        raise ValueError("beliefs must hold at least one distribution")
    t = Q.as_quaternion(truth, "truth")
    if t.shape != (len(beliefs), 4):
        raise ValueError(f"truth must have shape ({len(beliefs)}, 4), one row per belief, got {t.shape}")
    ps = tuple(float(p) for p in powers)
    if not ps or not all(math.isfinite(p) and p > 0 for p in ps):
        raise ValueError(f"powers must be non-empty positive finite numbers, got {powers!r}")
    es = tuple(sorted(float(e) for e in outlier_weights))
    if not es or not all(0.0 <= e < 1.0 for e in es):
        raise ValueError(f"outlier_weights must be non-empty numbers in [0, 1), got {outlier_weights!r}")
    lv = check_levels(levels)
    n_samples = int(n_samples)
    seed = None if rng is None else int(rng)
    v = _uniform_volume_above(beliefs, t, n_samples, seed) if any(e > 0 for e in es) else np.zeros(len(beliefs))
    by_power = {}
    for p in sorted(set(ps) | {1.0}, key=lambda x: abs(math.log(x))):
        b = beliefs if p == 1.0 else [tempered(x, p) for x in beliefs]
        by_power[p] = ranks(b, t, n_samples=n_samples, rng=seed)
    best = None
    for e in es:
        for p in sorted(ps, key=lambda x: abs(math.log(x))):
            cov = coverage((1.0 - e) * by_power[p] + e * v, lv)
            err = float(np.sum((cov - lv) ** 2))
            if best is None or err < best[0] - 1e-12:
                best = (err, p, e, cov)
    return CoverageCalibration(best[1], best[2], lv, best[3], coverage(by_power[1.0], lv))


def integrated_autocorrelation(errors, max_lag: int = 20) -> float:
    """Integrated autocorrelation time ``tau = 1 + 2 sum_k rho_k`` of vector errors.

    Parameters
    ----------
    errors : array_like of shape (T, 3) or sequence of such arrays
        Per-frame error vectors (e.g. body-frame rotation vectors of ``truth⁻¹ ⊗ mode``), of
        one or several sequences.
    max_lag : int
        Largest lag summed; the sum also stops at the first lag whose correlation is not
        positive (the usual truncation of the noisy tail).

    Returns
    -------
    float
        ``tau >= 1``: about the number of consecutive frames that carry the information of
        one independent frame. ``rho_k = sum_t <e_t, e_{t+k}> / sum_t |e_t|^2`` pooled over the
        sequences.
    """
    seqs = [np.asarray(e, dtype=float) for e in (errors if isinstance(errors, (list, tuple)) else [errors])]
    for e in seqs:
        if e.ndim != 2 or e.shape[1] != 3:
            raise ValueError(f"errors must have shape (T, 3), got {e.shape}")
    if int(max_lag) < 1:
        raise ValueError(f"max_lag must be >= 1, got {max_lag!r}")
    den = sum(float(np.sum(e * e)) for e in seqs)
    if not den > 0:
        return 1.0
    tau = 1.0
    for k in range(1, int(max_lag) + 1):
        num = sum(float(np.sum(e[:-k] * e[k:])) for e in seqs if len(e) > k)
        n = sum(len(e) - k for e in seqs if len(e) > k)
        n0 = sum(len(e) for e in seqs)
        if n == 0:
            break
        rho = (num / n) / (den / n0)
        if rho <= 0:
            break
        tau += 2.0 * rho
    return tau


@dataclass(frozen=True)
class ValidationSequence:
    """One validation sequence: per-frame measurements and the truth, plus the motion inputs.

    Attributes
    ----------
    measurements : list of Distributions or None
        Per-frame likelihoods (``T`` entries).
    truth : numpy.ndarray of shape (T, 4)
    rates : numpy.ndarray of shape (T - 1, 3), optional
        Measured body rates (a gyro).
    deltas : numpy.ndarray of shape (T - 1, 4), optional
        True frame-to-frame rotations.
    symmetry : FiniteSymmetry, optional
        The object's symmetry (for the errors of :func:`integrated_autocorrelation`).
    """

    measurements: list
    truth: np.ndarray
    rates: np.ndarray | None = None
    deltas: np.ndarray | None = None
    symmetry: object = None


@dataclass(frozen=True)
class FittedSettings:
    """The outcome of :func:`fit_settings`.

    Attributes
    ----------
    params : dict
        The chosen candidate (``power`` included).
    inflation : float
        Output power ``lam`` applied to the reported beliefs (1: none).
    method : str
        The calibration method kept (one of :data:`METHODS`).
    score : float
        Mean log-likelihood of the truth on all sequences with these settings.
    held_out : dict
        ``method -> mean leave-one-out log-likelihood`` (empty with one sequence).
    tau : float or None
        The integrated autocorrelation time of the per-frame errors (``"autocorrelation"``).
    calibration : CoverageCalibration or None
        How the beliefs are reported when calibrated by coverage (``calibration="coverage"``:
        ``inflation`` is its power, plus its uniform part); ``None`` when ``inflation`` is the
        chosen method's log-likelihood power. :meth:`reported` applies either.
    """

    params: dict
    inflation: float
    method: str
    score: float
    held_out: dict = field(default_factory=dict)
    tau: float | None = None
    calibration: CoverageCalibration | None = None

    def reported(self, belief):
        """``belief`` as these settings report it: :meth:`CoverageCalibration.apply` when
        calibrated by coverage, else tempered by ``inflation``."""
        if self.calibration is not None:
            return self.calibration.apply(belief)
        return belief if self.inflation == 1.0 else tempered(belief, self.inflation)

    def as_dict(self) -> dict:
        """JSON-friendly form."""
        return {"params": {k: float(v) for k, v in self.params.items()}, "inflation": float(self.inflation),
                "method": self.method, "score": float(self.score),
                "held_out": {k: float(v) for k, v in self.held_out.items()},
                "tau": None if self.tau is None else float(self.tau),
                "calibration": None if self.calibration is None else self.calibration.as_dict()}


def _log_likelihoods(beliefs, seq: ValidationSequence, inflations) -> np.ndarray:
    """Summed log-likelihood of the truth for each output power in ``inflations``, shape (L,)."""
    from ..metrics import log_likelihood

    out = []
    for lam in inflations:
        b = beliefs if lam == 1.0 else [tempered(x, lam) for x in beliefs]
        out.append(float(np.sum(log_likelihood(b, seq.truth))))
    return np.array(out)


def _errors(seq: ValidationSequence) -> np.ndarray:
    from ..metrics import modes

    m = modes([z for z in seq.measurements if z is not None])
    t = np.asarray(seq.truth)[[z is not None for z in seq.measurements]]
    g = getattr(getattr(seq.symmetry, "symmetry", seq.symmetry), "elements", None)
    if g is not None and len(g) > 1:
        eq = Q.multiply(m[:, None, :], np.asarray(g)[None])
        m = eq[np.arange(len(m)), np.argmax(np.abs(np.sum(eq * t[:, None, :], axis=-1)), axis=1)]
    return Q.to_rotvec(Q.canonical(Q.multiply(Q.conjugate(t), m)))


def _candidates(grid: dict) -> list:
    keys = list(grid)
    return [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


def _fit(sequences, grid, method, inflations, scored, frames):
    """Fit one method on ``sequences`` (indices into the memo); returns (params, inflation, score, tau)."""
    tau = None
    if method == "autocorrelation":
        tau = integrated_autocorrelation([_errors(s) for s in sequences])
        grid = {**grid, "power": (min(1.0, 1.0 / tau),)}
    lams = inflations if method != "power" else (1.0,)
    best = None
    for params in _candidates(grid):
        total = sum(scored(params, i) for i in range(len(sequences)))
        for j, lam in enumerate(inflations):
            if lam not in lams:
                continue
            s = total[j] / frames
            if best is None or s > best[2]:
                best = (params, lam, s)
    return best + (tau,)


def fit_settings(run, sequences, grid: dict, *, methods=METHODS, inflations=INFLATIONS,
                 calibration: str = "coverage", calibration_powers=CALIBRATION_POWERS,
                 outlier_weights=OUTLIER_WEIGHTS, levels=(0.5, 0.9), hdr_samples: int = 300) -> FittedSettings:
    """Choose a filter's settings on validation sequences by held-out log-likelihood.

    Parameters
    ----------
    run : callable
        ``run(sequence, **params) -> list of T beliefs``: the filter over one
        :class:`ValidationSequence` with one candidate's settings (``params`` always holds a
        ``power``, the likelihood power, which ``run`` applies to the measurements, e.g. with
        :func:`tempered`).
    sequences : sequence of ValidationSequence
        Validation sequences (never the evaluated ones).
    grid : dict
        ``name -> candidate values``; must contain ``"power"`` (values in ``(0, 1]``). Every
        combination is tried.
    methods : sequence of str
        Calibration methods compared (see the module notes), a subset of :data:`METHODS`.
    inflations : sequence of float
        Output powers searched by ``"inflation"`` and ``"autocorrelation"``, each in ``(0, 1]``.
    calibration : {"coverage", "log_likelihood"}
        How the output power of the reported beliefs is chosen: by the HDR coverage of the
        validation truths (:func:`calibrate_coverage` over ``calibration_powers`` at
        ``levels``, with ``hdr_samples`` draws per belief; the chosen settings' beliefs come
        from their scored runs, kept up to :data:`KEPT_BELIEFS` beliefs, else from one more run
        per sequence), or as the chosen method's log-likelihood power.
    calibration_powers, outlier_weights, levels, hdr_samples
        See :func:`calibrate_coverage` (``powers``, ``outlier_weights``, ``levels``, ``n_samples``).

    Returns
    -------
    FittedSettings

    Raises
    ------
    ValueError
        For no sequences, a grid without ``"power"``, an unknown method or bad inflations.
    """
    sequences = list(sequences)
    if not sequences:
        raise ValueError("sequences must hold at least one ValidationSequence")
    for s in sequences:
        if not isinstance(s, ValidationSequence):
            raise TypeError(f"sequences must be ValidationSequence objects, got {type(s).__name__}")
    if not isinstance(grid, dict) or "power" not in grid or not all(len(tuple(v)) for v in grid.values()):
        raise ValueError(f"grid must be a dict of non-empty candidate lists including 'power', got {grid!r}")
    if not all(0.0 < float(a) <= 1.0 for a in grid["power"]):
        raise ValueError(f"grid['power'] values must lie in (0, 1], got {grid['power']!r}")
    methods = tuple(methods)
    if not methods or any(m not in METHODS for m in methods):
        raise ValueError(f"methods must be a non-empty subset of {METHODS}, got {methods!r}")
    inflations = tuple(float(x) for x in inflations)
    if not inflations or not all(0.0 < x <= 1.0 for x in inflations):
        raise ValueError(f"inflations must be non-empty values in (0, 1], got {inflations!r}")
    if calibration not in CALIBRATIONS:
        raise ValueError(f"calibration must be one of {CALIBRATIONS}, got {calibration!r}")
    grid = {k: tuple(v) for k, v in grid.items()}
    lams = tuple(sorted(set(inflations) | {1.0}))
    memo: dict = {}
    kept: dict = {}  # beliefs of scored runs by the same keys, for the coverage calibration

    def params_key(params):
        return tuple(sorted((k, float(v)) for k, v in params.items()))

    def scorer(seqs, offset):
        def get(params, i):
            key = (params_key(params), offset + i)
            if key not in memo:
                beliefs = list(run(seqs[i], **params))
                memo[key] = _log_likelihoods(beliefs, seqs[i], lams)
                if calibration == "coverage" and sum(map(len, kept.values())) + len(beliefs) <= KEPT_BELIEFS:
                    kept[key] = beliefs
            return memo[key]
        return get

    def n_frames(seqs):
        return sum(len(s.truth) for s in seqs)

    scores = {}
    if len(sequences) > 1 and len(methods) > 1:
        # leave one out: each sequence scored with the settings fitted on the others (the
        # runs are memoised per candidate and sequence, so this costs no extra filter runs)
        get = scorer(sequences, 0)
        for method in methods:
            total = 0.0
            for i in range(len(sequences)):
                keep = [j for j in range(len(sequences)) if j != i]
                part = [sequences[j] for j in keep]
                params, inflation, _, _ = _fit(part, grid, method, lams, lambda p, k: get(p, keep[k]),
                                               n_frames(part))
                total += get(params, i)[lams.index(inflation)]
            scores[method] = total / n_frames(sequences)
        method = max(methods, key=lambda m: scores[m])
    else:
        method = "inflation" if "inflation" in methods else methods[0]
    params, inflation, score, tau = _fit(sequences, grid, method, lams, scorer(sequences, 0), n_frames(sequences))
    calib = None
    if calibration == "coverage":
        chosen = params_key(params)
        beliefs = [b for i, s in enumerate(sequences)
                   for b in (kept[(chosen, i)] if (chosen, i) in kept else run(s, **params))]
        truth = np.concatenate([np.asarray(s.truth, dtype=float) for s in sequences])
        calib = calibrate_coverage(beliefs, truth, powers=calibration_powers, outlier_weights=outlier_weights,
                                   levels=levels, n_samples=hdr_samples)
        inflation = calib.power
    return FittedSettings(params, inflation, method, score, scores, tau, calib)
