"""Filters on rendered videos: per-frame versus filtered error, log-likelihood and calibration.

For one object, a learned estimator gives an orientation distribution per video frame
(the "per-frame" estimate); each filter of :data:`~.components.FILTERS` fuses those frames
with a motion model, in up to three forms (:class:`Variant`):

* **random walk** (the filter rows): the motion between frames is unknown; the filters
  predict with isotropic process noise sized from the video's mean angular speed and use
  an outlier weight so that a wrong frame cannot end a track;
* **histogram smoother (offline)**: :meth:`HistogramFilter.smooth`, the forward-backward
  recursion over the whole video with the same random-walk model. Each frame's belief then
  uses the later frames too, which removes the filter's lag; it is an offline estimate
  (evaluation after the fact), not a causal tracker;
* **known motion**: the filter is handed the true frame-to-frame rotations (the video
  generator's body-frame angular velocity, as a gyroscope or odometry would give) through
  ``predict(delta=...)``; only the residual needs process noise.

The Bingham filter holds one Bingham mode (with its antipode), so it cannot represent the
``|G|`` equally likely modes of a symmetric object's likelihood: for an object with a
non-trivial finite symmetry its rows are reported as not applicable instead of being run;
the particle filter's belief is read modulo the symmetry (:func:`as_symmetric_estimate`).

How much a frame's likelihood counts (``likelihood_power``, :func:`temper`) and how wide the
process noise is (``noise_scale``) decide the filter's memory: a long memory averages more
frames but lags behind the motion and carries a per-frame error that persists over many
frames (a learned estimator's errors are view-dependent, so consecutive frames share them).
:func:`choose_by_validation` sets both per variant, automatically, on a **validation video
of a different seed**: the candidate pair with the highest mean log-likelihood of the truth
(a proper score, so it rewards a belief that is both accurate and honestly spread). The
evaluated video is never used for the choice.

For every frame and every estimate the metrics are those of
:func:`orienttrack.metrics.evaluate`: symmetric rotation-angle error of the mode, clipped
log-likelihood of the truth and HDR coverage (50% / 90%); :func:`lag_frames` measures how
many frames an estimate trails the truth.

``orienttrack track`` (:func:`run_track`) runs this for one video and writes a table, a
figure of error and log-likelihood over time, and ``results.json``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import metrics
from .. import quaternion as quat
from .components import FILTERS, MissingComponentError, get_method, require
from .pipeline import (
    BaseEstimatorSettings,
    Progress,
    base_estimator,
    estimator_inputs,
    fast_modes,
    fit_method,
    grid_features,
    scene_settings,
    torch_threads,
)
from .report import Report, markdown_table

__all__ = [
    "TrackingResult",
    "TrackingSettings",
    "ValidationChoice",
    "Variant",
    "as_symmetric_estimate",
    "choose_all_by_validation",
    "choose_by_validation",
    "default_method",
    "error_correlation",
    "is_symmetric",
    "lag_frames",
    "make_filter",
    "noise_concentration",
    "per_frame_distributions",
    "prepare_estimator",
    "render_video",
    "run_track",
    "run_variant",
    "temper",
    "track_video",
    "tracking_figure",
    "tracking_table",
    "variants",
]


@dataclass(frozen=True)
class TrackingSettings:
    """How the filters are configured.

    Attributes
    ----------
    noise_scale : float
        Process-noise standard deviation per axis as a multiple of the video's
        per-axis angular-velocity standard deviation (``angular_speed / sqrt(8/pi)``).
    outlier_weight : float
        Weight of the uniform density mixed into each frame's likelihood.
    histogram_level : int
        Level of the :func:`orienttrack.grids.so3_grid` of the histogram filter.
    n_particles : int
        Particles of the particle filter.
    hdr_samples : int
        Draws per distribution for the HDR coverage.
    likelihood_power : float
        Exponent ``a`` in ``(0, 1]`` applied to each per-frame likelihood before the update
        (:func:`temper`). ``1`` is exact Bayes for independent frames; a learned estimator's
        errors on consecutive frames of a video are strongly correlated (the same view looks
        the same), and multiplying ``T`` such likelihoods as if independent makes the
        posterior over-confident by about that factor; ``a = 1 / n_eff`` counts about
        ``n_eff`` frames as one.
    power_candidates : tuple of float
        Values of ``likelihood_power`` searched by :func:`choose_by_validation`, each in ``(0, 1]``.
    noise_scale_candidates : tuple of float
        Values of ``noise_scale`` searched by :func:`choose_by_validation`, each positive.

    Notes
    -----
    ``likelihood_power`` and ``noise_scale`` are used as they are when no validation video
    is given; with one, every variant gets its own pair from the candidates.
    """

    noise_scale: float = 2.0
    outlier_weight: float = 0.05
    histogram_level: int = 2
    n_particles: int = 2000
    hdr_samples: int = 300
    likelihood_power: float = 1.0
    power_candidates: tuple = (0.1, 0.3, 1.0)
    noise_scale_candidates: tuple = (0.5, 1.0, 2.0, 4.0, 8.0)

    def __post_init__(self):
        if not 0.0 < float(self.likelihood_power) <= 1.0:
            raise ValueError(f"likelihood_power must be in (0, 1], got {self.likelihood_power!r}")
        if not self.power_candidates or not all(0.0 < float(a) <= 1.0 for a in self.power_candidates):
            raise ValueError(f"power_candidates must be non-empty values in (0, 1], got {self.power_candidates!r}")
        if not self.noise_scale_candidates or not all(float(c) > 0.0 for c in self.noise_scale_candidates):
            raise ValueError("noise_scale_candidates must be non-empty positive values, "
                             f"got {self.noise_scale_candidates!r}")


def temper(distribution, power: float):
    """The likelihood ``p(q)**power``, renormalised, for the kinds the per-frame estimators output.

    Parameters
    ----------
    distribution : Bingham, IsotropicBingham or GridHistogram
    power : float
        In ``(0, 1]``; ``1`` returns ``distribution`` itself.

    Returns
    -------
    Distribution
        A Bingham with concentrations ``power * Z`` (an isotropic one keeps its mean with
        ``power * kappa``), or a histogram on the same grid with values ``p_i ** power``
        (interpolated with the same ``k`` and carrying the same rotation). The histogram
        case tempers the vertex values, not the interpolant between them.

    Raises
    ------
    TypeError
        For another kind of distribution.
    """
    if power == 1.0:
        return distribution
    dist = require("orienttrack.distributions.bingham", "likelihood tempering")
    hist = require("orienttrack.distributions.histogram:GridHistogram", "likelihood tempering")
    if isinstance(distribution, dist.IsotropicBingham):
        return dist.IsotropicBingham(distribution.mean, power * distribution.kappa)
    if isinstance(distribution, dist.Bingham):
        return dist.Bingham(distribution.M, power * np.asarray(distribution.Z))
    if isinstance(distribution, hist):
        v = np.asarray(distribution.values, dtype=np.float64)
        out = hist(distribution.grid, np.exp(power * (np.log(np.maximum(v, 1e-300)) - np.log(v.max()))),
                   k=distribution.k)
        return out.rotate(left=distribution.left, right=distribution.right)
    raise TypeError(f"temper supports Bingham and GridHistogram likelihoods, got {type(distribution).__name__}")


def noise_concentration(angular_speed: float, noise_scale: float = 2.0) -> float:
    """Concentration ``kappa`` of isotropic Bingham process noise for a random-walk model.

    Near its mode an isotropic Bingham's rotation vector is Gaussian with variance
    ``2 / kappa`` per axis (DESIGN notes); the per-axis standard deviation of the video's
    angular velocity is ``angular_speed / sqrt(8 / pi)`` (:mod:`orienttrack.trajectory`).

    Parameters
    ----------
    angular_speed : float
        Mean rotation per frame, radians.
    noise_scale : float
        Multiple of that standard deviation used as the noise's.

    Returns
    -------
    float
        ``kappa = 2 / (noise_scale * sigma)^2``.
    """
    if not angular_speed > 0 or not noise_scale > 0:
        raise ValueError(f"angular_speed and noise_scale must be positive, got {angular_speed}, {noise_scale}")
    sigma = noise_scale * angular_speed / math.sqrt(8.0 / math.pi)
    return 2.0 / sigma**2


def make_filter(key: str, kappa: float, settings: TrackingSettings, seed: int = 0):
    """A fresh filter of kind ``key`` (``"bingham"``, ``"histogram"`` or ``"particle"``).

    Parameters
    ----------
    key : str
    kappa : float
        Concentration of the isotropic Bingham process noise (identity mean, body frame).
    settings : TrackingSettings
    seed : int
        Seed of the particle filter.

    Raises
    ------
    ValueError
        For an unknown key.
    MissingComponentError
        If that filter is not available.
    """
    specs = {f.key: f for f in FILTERS}
    if key not in specs:
        raise ValueError(f"unknown filter {key!r}; known: {', '.join(specs)}")
    cls = specs[key].load()
    iso = require("orienttrack.distributions.bingham:IsotropicBingham", "the filters' process noise")
    noise = iso(quat.identity(), kappa)
    if key == "bingham":
        return cls(noise=noise, outlier_weight=settings.outlier_weight)
    if key == "histogram":
        grids = require("orienttrack.grids", "the histogram filter")
        return cls(grid=grids.so3_grid(settings.histogram_level), noise=noise,
                   outlier_weight=settings.outlier_weight)
    return cls(n_particles=settings.n_particles, noise=noise, outlier_weight=settings.outlier_weight, rng=seed)


#: Reason reported instead of the Bingham filter's numbers for a symmetric object.
#: (One Bingham mode, with its antipode, cannot hold the ``|G|`` equivalent modes of a symmetric object.)
BINGHAM_NOT_APPLICABLE = "n/a (symmetric object)"


@dataclass(frozen=True)
class Variant:
    """One way of fusing the frames: a filter, its smoother, with or without known motion.

    Attributes
    ----------
    filter : str
        Filter key (``"bingham"``, ``"histogram"`` or ``"particle"``).
    smoother : bool
        Forward-backward smoothing over the whole video (histogram filter only; offline).
    known_motion : bool
        Predict with the true frame-to-frame rotations (``predict(delta=...)``) instead of a
        pure random walk.
    """

    filter: str
    smoother: bool = False
    known_motion: bool = False

    def __post_init__(self):
        if self.smoother and self.filter != "histogram":
            raise ValueError(f"only the histogram filter has a smoother, got filter {self.filter!r}")

    @property
    def key(self) -> str:
        """Name in :attr:`TrackingResult.estimates`: ``"histogram"``, ``"histogram smoother"``,
        ``"bingham known motion"``, ..."""
        return self.filter + (" smoother" if self.smoother else "") + (" known motion" if self.known_motion else "")

    @property
    def label(self) -> str:
        """Row label: ``"histogram filter"``, ``"histogram smoother (offline)"``, ``"... + known motion"``."""
        base = f"{self.filter} smoother (offline)" if self.smoother else f"{self.filter} filter"
        return base + (" + known motion" if self.known_motion else "")


def variants(filters=("bingham", "histogram", "particle"), *, smoother: bool = False,
             known_motion=()) -> list:
    """The variants to run: each filter with a random walk, then the smoother and known-motion rows.

    Parameters
    ----------
    filters : sequence of str
        Filter keys run with a random-walk model.
    smoother : bool
        Add the histogram smoother (when ``"histogram"`` is among ``filters``).
    known_motion : sequence of str
        Filter keys also run with the known motion (those not in ``filters`` are left out).

    Returns
    -------
    list of Variant
    """
    out = [Variant(f) for f in filters]
    if smoother and "histogram" in filters:
        out.append(Variant("histogram", smoother=True))
    out += [Variant(f, known_motion=True) for f in known_motion if f in filters]
    return out


def is_symmetric(obj) -> bool:
    """Whether ``obj`` (or its ``.symmetry``) has a finite symmetry group of order > 1."""
    g = getattr(obj, "symmetry", obj)
    return g is not None and getattr(g, "order", 1) > 1


def run_variant(variant: Variant, measurements, *, angular_speed: float, deltas=None, power: float = 1.0,
                noise_scale: float = 2.0, settings: TrackingSettings | None = None, seed: int = 0,
                return_filtered: bool = False):
    """Fuse per-frame likelihoods with one variant and return its belief at every frame.

    Parameters
    ----------
    variant : Variant
    measurements : sequence of T Distributions or None
        Per-frame likelihoods (``None``: missing frame).
    angular_speed : float
        Mean rotation per frame of the video, radians (sizes the process noise).
    deltas : array_like of shape (T - 1, 4), optional
        True body-frame rotations between frames, ``q[t+1] = q[t] ⊗ deltas[t]``; required for a
        known-motion variant, ignored otherwise.
    power : float
        Likelihood exponent (:func:`temper`).
    noise_scale : float
        Process noise as a multiple of the per-axis angular-velocity standard deviation
        (:func:`noise_concentration`).
    settings : TrackingSettings, optional
        Grid level, particle count and outlier weight.
    seed : int
        Seed of the particle filter.
    return_filtered : bool
        For a smoother variant, also return the filtered beliefs of its forward pass (the
        same as the filter variant's with these settings).

    Returns
    -------
    list of T Distributions
        Filtered (or, for the smoother, smoothed) beliefs; with ``return_filtered`` and a
        smoother, the pair ``(smoothed, filtered)``.
    """
    settings = settings or TrackingSettings()
    if variant.known_motion and deltas is None:
        raise ValueError(f"variant {variant.key!r} needs deltas (the known motion)")
    flt = make_filter(variant.filter, noise_concentration(angular_speed, noise_scale), settings, seed=seed)
    likelihoods = [None if z is None else temper(z, power) for z in measurements]
    steps = np.asarray(deltas) if variant.known_motion else None
    if variant.smoother:
        if return_filtered:
            smoothed, filtered = flt.smooth(likelihoods, deltas=steps, return_filtered=True)
            return list(smoothed), list(filtered)
        return list(flt.smooth(likelihoods, deltas=steps))
    return list(flt.run(likelihoods, deltas=steps))


def as_symmetric_estimate(beliefs, variant: Variant, symmetry) -> list:
    """A variant's beliefs read modulo the object's symmetry, where that changes them.

    Resampling leaves a particle filter's particles on one of a symmetric object's
    equivalent modes, although the orientation is known only up to the group, so its density
    at the truth itself (rather than at an equivalent) is arbitrary. For a symmetric object
    the particle filter's beliefs are therefore symmetrised (the equal mixture of their
    copies under the group, :func:`orienttrack.symmetry.symmetrize`); the grid beliefs
    already hold every mode and are returned as they are.

    Parameters
    ----------
    beliefs : list of Distributions
    variant : Variant
    symmetry : FiniteSymmetry or None

    Returns
    -------
    list of Distributions
    """
    if variant.filter != "particle" or not is_symmetric(symmetry):
        return beliefs
    sym = require("orienttrack.symmetry:symmetrize", "reading a particle belief modulo the symmetry")
    return [sym(b, symmetry) for b in beliefs]


@dataclass(frozen=True)
class ValidationChoice:
    """The likelihood power and noise scale chosen for one variant on a validation video.

    Attributes
    ----------
    power : float
    noise_scale : float
    scores : dict
        ``(power, noise_scale) -> mean clipped log-likelihood of the truth`` for every candidate.
    """

    power: float
    noise_scale: float
    scores: dict


def choose_by_validation(variant: Variant, video, measurements, *, settings: TrackingSettings | None = None,
                         seed: int = 0, symmetry=None) -> ValidationChoice:
    """Pick ``(likelihood_power, noise_scale)`` for ``variant`` on a validation video.

    Every pair of ``settings.power_candidates`` x ``settings.noise_scale_candidates`` is run
    over the validation video; the pair with the highest mean clipped log-likelihood of the
    truth wins (on a tie, the first in the order noise scale outer, power inner). The
    log-likelihood is a proper score: it is maximised by a belief that puts its mass where
    the truth is, so it penalises both a lagging mode and an over- or under-confident
    spread, which are what the two parameters control.

    Parameters
    ----------
    variant : Variant
    video : orienttrack.data.Video
        The validation video (a different seed from the evaluated one); supplies the truth,
        the angular speed and the deltas.
    measurements : sequence of T Distributions
        The per-frame estimates of the validation video.
    settings : TrackingSettings, optional
    seed : int
        Seed of the particle filter (the choice is deterministic for a seed).
    symmetry : FiniteSymmetry, optional
        The object's symmetry (:func:`as_symmetric_estimate`).

    Returns
    -------
    ValidationChoice
    """
    return choose_all_by_validation([variant], video, measurements, settings=settings, seed=seed,
                                    symmetry=symmetry)[variant.key]


def choose_all_by_validation(variant_list, video, measurements, *, settings: TrackingSettings | None = None,
                             seed: int = 0, symmetry=None) -> dict:
    """:func:`choose_by_validation` for several variants, sharing the runs they have in common.

    A smoother's forward pass is its filter's run, so a filter variant and the smoother
    variant of the same filter and motion are scored from one run per candidate pair.
    ``symmetry`` (the object's) is used as by :func:`as_symmetric_estimate`.

    Returns
    -------
    dict
        ``variant key -> ValidationChoice``.
    """
    settings = settings or TrackingSettings()
    truth = np.asarray(video.quaternions)
    measurements = list(measurements)
    if len(measurements) != len(truth):
        raise ValueError(f"measurements has {len(measurements)} frames, the validation video {len(truth)}")
    speed = float(video.params.get("angular_speed", 0.05))
    deltas = getattr(video, "deltas", None)
    by_key = {v.key: v for v in variant_list}
    scores = {key: {} for key in by_key}

    def score(beliefs) -> float:
        return float(np.mean(metrics.log_likelihood(beliefs, truth)))

    # noise scale outer: the histogram filter's diffusion kernel is then reused across powers
    for scale in settings.noise_scale_candidates:
        for power in settings.power_candidates:
            pair = (float(power), float(scale))
            kw = {"angular_speed": speed, "deltas": deltas, "power": pair[0], "noise_scale": pair[1],
                  "settings": settings, "seed": seed}
            for key, variant in by_key.items():
                if pair in scores[key]:
                    continue
                partner = replace(variant, smoother=not variant.smoother).key if variant.filter == "histogram" else None
                if partner in by_key:
                    smoother = variant if variant.smoother else by_key[partner]
                    smoothed, filtered = run_variant(smoother, measurements, return_filtered=True, **kw)
                    scores[smoother.key][pair] = score(smoothed)
                    scores[replace(smoother, smoother=False).key][pair] = score(filtered)
                else:
                    beliefs = as_symmetric_estimate(run_variant(variant, measurements, **kw), variant, symmetry)
                    scores[key][pair] = score(beliefs)
    out = {}
    for key, table in scores.items():
        pairs = list(table)
        best = pairs[int(np.argmax([table[k] for k in pairs]))]
        out[key] = ValidationChoice(best[0], best[1], table)
    return out


def lag_frames(modes, truth, symmetry=None, max_lag: int = 15) -> int:
    """How many frames an estimate trails the truth.

    Parameters
    ----------
    modes : array_like of shape (T, 4)
        Point estimates per frame.
    truth : array_like of shape (T, 4)
    symmetry : FiniteSymmetry or None
    max_lag : int
        Largest shift tried (capped at ``T // 2``).

    Returns
    -------
    int
        The shift ``k`` in ``[0, max_lag]`` that minimises the mean symmetric angle between
        ``modes[t]`` and ``truth[t - k]``: 0 for an estimate that follows the truth, about
        the filter's memory for one that averages past frames.
    """
    m = quat.as_quaternion(modes, "modes")
    t = quat.as_quaternion(truth, "truth")
    if m.shape != t.shape or m.ndim != 2:
        raise ValueError(f"modes and truth must both have shape (T, 4), got {m.shape} and {t.shape}")
    n = len(t)
    top = max(0, min(int(max_lag), n // 2))
    means = [np.mean(metrics.symmetric_angular_error(m[k:], t[: n - k], symmetry)) for k in range(top + 1)]
    return int(np.argmin(means))


def error_correlation(modes, truth, lag: int = 5, symmetry=None) -> float:
    """Correlation of a point estimate's error between frames ``lag`` apart.

    The error of frame ``t`` is the body-frame rotation vector ``e_t = log(q_t⁻¹ ⊗ m_t)`` of the
    estimate ``m_t`` (for a symmetric object, its equivalent ``m_t ⊗ g`` nearest the truth).

    Parameters
    ----------
    modes, truth : array_like of shape (T, 4)
    lag : int
        Frame distance, ``1 <= lag < T``.
    symmetry : FiniteSymmetry or None

    Returns
    -------
    float
        ``mean_t <e_t, e_{t+lag}> / mean_t |e_t|^2``: about 0 for errors that are independent
        from frame to frame, 1 for a constant error (a bias that no averaging of frames can
        remove).
    """
    m = quat.as_quaternion(modes, "modes")
    t = quat.as_quaternion(truth, "truth")
    if m.shape != t.shape or m.ndim != 2:
        raise ValueError(f"modes and truth must both have shape (T, 4), got {m.shape} and {t.shape}")
    if not 1 <= int(lag) < len(t):
        raise ValueError(f"lag must lie in [1, {len(t) - 1}] for {len(t)} frames, got {lag!r}")
    if is_symmetric(symmetry):
        g = np.asarray(getattr(symmetry, "symmetry", symmetry).elements)
        equivalents = quat.multiply(m[:, None, :], g[None, :, :])
        nearest = np.argmax(np.abs(np.sum(equivalents * t[:, None, :], axis=-1)), axis=1)
        m = equivalents[np.arange(len(m)), nearest]
    e = quat.to_rotvec(quat.canonical(quat.multiply(quat.conjugate(t), m)))
    lag = int(lag)
    return float(np.mean(np.sum(e[:-lag] * e[lag:], axis=1)) / np.mean(np.sum(e * e, axis=1)))


@dataclass
class TrackingResult:
    """Per-frame and filtered metrics of one video.

    Attributes
    ----------
    object_name : str
    method : str
        Key of the per-frame estimator.
    truth : numpy.ndarray of shape (T, 4)
    occluded : numpy.ndarray of shape (T,), bool
    estimates : dict
        ``name -> list of T distributions``; ``"per-frame"`` and one entry per variant
        (:attr:`Variant.key`).
    evaluations : dict
        ``name -> orienttrack.metrics.Evaluation``.
    times_s : dict
        ``name -> seconds`` spent running each variant (without its validation).
    labels : dict
        ``name -> row label`` (:attr:`Variant.label`).
    choices : dict
        ``name -> (likelihood_power, noise_scale)`` each variant ran with.
    validated : bool
        Whether ``choices`` came from a validation video (else from the settings).
    not_applicable : dict
        ``name -> reason`` for variants that were not run (the Bingham filter on a symmetric object).
    symmetry : FiniteSymmetry or None
        The object's symmetry (for the lag).
    """

    object_name: str
    method: str
    truth: np.ndarray
    occluded: np.ndarray
    estimates: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)
    times_s: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    choices: dict = field(default_factory=dict)
    validated: bool = False
    not_applicable: dict = field(default_factory=dict)
    symmetry: object = None

    def summary(self) -> dict:
        """``name -> dict`` of scalar metrics (see :meth:`orienttrack.metrics.Evaluation.summary`),
        plus the same metrics over the occluded frames only (``occluded_*``), the lag in frames,
        the correlation of the mode's error between frames 5 apart (``error_correlation_5``),
        the ``likelihood_power`` and ``noise_scale`` used, and ``{"not_applicable": reason}``
        for a variant that was not run."""
        out = {}
        occ = np.asarray(self.occluded, dtype=bool)
        names = list(self.evaluations) + [n for n in self.labels if n not in self.evaluations]
        names = ["per-frame"] + sorted((n for n in names if n != "per-frame"), key=self._row_order)
        for name in names:
            if name in self.not_applicable:
                out[name] = {"not_applicable": self.not_applicable[name]}
                continue
            if name not in self.evaluations:
                continue
            ev = self.evaluations[name]
            s = ev.summary()
            s["time_s"] = float(self.times_s.get(name, float("nan")))
            s["lag_frames"] = lag_frames(ev.mode, self.truth, self.symmetry)
            if len(self.truth) > 5:
                s["error_correlation_5"] = error_correlation(ev.mode, self.truth, 5, self.symmetry)
            if name in self.choices:
                s["likelihood_power"], s["noise_scale"] = (float(v) for v in self.choices[name])
            if occ.any():
                s["occluded_mean_mode_error_deg"] = float(np.degrees(np.mean(ev.mode_error[occ])))
                s["occluded_mean_log_likelihood"] = float(np.mean(ev.log_likelihood[occ]))
            out[name] = s
        return out

    def _row_order(self, name) -> int:
        order = list(self.labels)
        return order.index(name) if name in order else len(order)


def track_video(video, measurements, obj, *, method: str, filters=("bingham", "histogram", "particle"),
                settings: TrackingSettings | None = None, seed: int = 0, progress: Progress | None = None,
                skip_missing: bool = True, smoother: bool = False, known_motion=(),
                validation=None) -> TrackingResult:
    """Run the filters over one video's per-frame distributions and evaluate everything.

    Parameters
    ----------
    video : orienttrack.data.Video
        Supplies the truth, the occlusion flags, the angular speed (``params``) and, for the
        known-motion variants, the true frame-to-frame rotations (``deltas``).
    measurements : sequence of T Distributions
        The per-frame estimates, used as the filters' likelihoods.
    obj : SyntheticObject
        Symmetry and model points for the metrics.
    method : str
        Key of the estimator that produced ``measurements`` (for the record).
    filters : sequence of str
        Filter keys run with a random-walk model. For a symmetric object the Bingham filter's
        rows are recorded as not applicable (:data:`BINGHAM_NOT_APPLICABLE`).
    settings : TrackingSettings, optional
    seed : int
    progress : Progress, optional
    skip_missing : bool
        Leave out (with a progress line) a filter that is not available instead of failing.
    smoother : bool
        Add the histogram filter's forward-backward smoother (an offline estimate).
    known_motion : sequence of str
        Filter keys also run with the video's true motion (``predict(delta=...)``).
    validation : (Video, sequence of Distributions), optional
        A validation video of another seed and its per-frame estimates: each variant's
        likelihood power and noise scale are then chosen on it (:func:`choose_by_validation`)
        instead of taken from ``settings``.

    Returns
    -------
    TrackingResult
    """
    settings = settings or TrackingSettings()
    log = progress or Progress(False)
    measurements = list(measurements)
    truth = np.asarray(video.quaternions)
    if len(measurements) != len(truth):
        raise ValueError(f"measurements has {len(measurements)} frames, the video {len(truth)}")
    speed = float(video.params.get("angular_speed", 0.05))
    symmetry = getattr(obj, "symmetry", None)
    res = TrackingResult(obj.name, method, truth, np.asarray(video.occluded, dtype=bool),
                         validated=validation is not None, symmetry=symmetry)
    res.estimates["per-frame"] = measurements
    res.times_s["per-frame"] = 0.0
    runnable = []
    for variant in variants(filters, smoother=smoother, known_motion=known_motion):
        res.labels[variant.key] = variant.label
        if variant.filter == "bingham" and is_symmetric(obj):
            res.not_applicable[variant.key] = BINGHAM_NOT_APPLICABLE
            log(f"{obj.name}: {variant.label}: not applicable to a symmetric object")
            continue
        try:
            make_filter(variant.filter, 1.0, settings, seed=seed)
        except MissingComponentError as exc:
            if not skip_missing:
                raise
            log(f"{obj.name}: skipping the {variant.label}: {exc}")
            del res.labels[variant.key]
            continue
        runnable.append(variant)
    choices = {}
    if validation is not None and runnable:
        t = time.perf_counter()
        choices = choose_all_by_validation(runnable, validation[0], validation[1], settings=settings, seed=seed,
                                           symmetry=symmetry)
        n_pairs = len(settings.power_candidates) * len(settings.noise_scale_candidates)
        log(f"{obj.name}: chose likelihood power and noise scale for {len(runnable)} variants on the "
            f"{len(validation[0].quaternions)}-frame validation video ({n_pairs} candidate pairs each) in "
            f"{time.perf_counter() - t:.1f} s")
    for variant in runnable:
        if variant.key in choices:
            power, scale = choices[variant.key].power, choices[variant.key].noise_scale
        else:
            power, scale = settings.likelihood_power, settings.noise_scale
        t = time.perf_counter()
        beliefs = run_variant(variant, measurements, angular_speed=speed, deltas=getattr(video, "deltas", None),
                              power=power,
                              noise_scale=scale, settings=settings, seed=seed)
        res.times_s[variant.key] = time.perf_counter() - t
        res.estimates[variant.key] = as_symmetric_estimate(beliefs, variant, symmetry)
        res.choices[variant.key] = (power, scale)
        log(f"{obj.name}: {variant.label} over {len(measurements)} frames in {res.times_s[variant.key]:.1f} s "
            f"(likelihood power {power:g}, noise scale {scale:g}{', validated' if validation is not None else ''})")
    for name, dists in res.estimates.items():
        res.evaluations[name] = metrics.evaluate(dists, truth, symmetry=obj, hdr_samples=settings.hdr_samples,
                                                 rng=seed, mode=fast_modes(dists))
    return res


#: Filters also run with the known motion by :func:`run_track` and the demo.
KNOWN_MOTION_FILTERS = ("bingham", "histogram")

#: How the metrics are defined (report text).
METRICS_TEXT = ("Errors are symmetric rotation angles of each distribution's mode (degrees); lag is the shift in "
                "frames at which the mode best matches the past truth; log-likelihoods are of the truth, clipped "
                "at 1e-6 (uniform: -2.29); HDR columns give the fraction of frames whose truth lies in the "
                "estimate's 50% / 90% highest-density region (calibrated: 0.50 / 0.90).")


def method_text(validation_frames: int) -> str:
    """Report text describing the fused rows and how their settings were chosen."""
    return ("Filter rows use a random-walk motion model (no knowledge of the motion); the histogram smoother "
            "runs forward-backward over the whole video with the same model, so each frame also uses later "
            "frames: an offline estimate, not a causal tracker. Rows marked + known motion are handed the true "
            "frame-to-frame rotation (the generator's angular velocity, as a gyroscope or odometry would give). "
            "Each row's likelihood power and process-noise scale (power / noise column; noise as a multiple of "
            "the per-axis angular-velocity spread) were chosen automatically on a validation video of another "
            f"seed ({validation_frames} frames): the candidate pair with the highest mean log-likelihood of the "
            "truth. The Bingham filter is not applicable to a symmetric object: one Bingham mode cannot hold "
            "its equivalent modes; the particle filter's belief, whose particles settle on one equivalent mode, "
            "is read modulo the symmetry.")


def tracking_table(results) -> str:
    """Markdown table: one row per (object, estimate) with error, lag, log-likelihood and HDR coverage.

    The ``power / noise`` column gives the likelihood power and noise scale a row ran with;
    ``lag`` the frames its mode trails the truth (:func:`lag_frames`). A variant that does not
    apply to the object gets a row with its reason and no numbers.

    Parameters
    ----------
    results : sequence of TrackingResult
    """
    rows = []
    for r in results:
        summary = r.summary()
        for name, s in summary.items():
            label = r.method if name == "per-frame" else r.labels.get(name, f"{name} filter")
            if "not_applicable" in s:
                rows.append([r.object_name, f"{label}: {s['not_applicable']}"] + [None] * 8)
                continue
            choice = r.choices.get(name)
            rows.append([r.object_name, label, s["mean_mode_error_deg"], s["median_mode_error_deg"],
                         s.get("occluded_mean_mode_error_deg"), s["lag_frames"], s["mean_log_likelihood"],
                         s.get("hdr_50"), s.get("hdr_90"), "-" if choice is None else f"{choice[0]:g} / {choice[1]:g}"])
    return markdown_table(["object", "estimate", "mean err (deg)", "median err (deg)", "occluded err (deg)",
                           "lag (frames)", "mean loglik", "HDR 50%", "HDR 90%", "power / noise"], rows)


def tracking_figure(result: TrackingResult, path) -> Path:
    """Save error and log-likelihood over time (one line per estimate) to ``path`` (PNG)."""
    plot = require("orienttrack.plot", "the tracking figure")
    names = {n: result.labels.get(n, n) for n in result.evaluations}
    names["per-frame"] = f"per-frame ({result.method})"
    errors = {names[n]: ev.mode_error for n, ev in result.evaluations.items()}
    lls = {names[n]: ev.log_likelihood for n, ev in result.evaluations.items()}
    fig = plot.tracking(errors=errors, log_likelihoods=lls,
                        title=f"{result.object_name}: per-frame vs fused estimates")
    if result.occluded.any():
        for ax in fig.axes:
            idx = np.nonzero(result.occluded)[0]
            ax.axvspan(idx.min(), idx.max(), color="0.85", zorder=0, label="occluded")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def default_method(obj) -> str:
    """``"bingham_regression"`` for an object without symmetry, ``"comparison"`` otherwise."""
    g = obj.symmetry
    trivial = getattr(g, "order", None) == 1
    return "bingham_regression" if trivial else "comparison"


@dataclass(frozen=True)
class _TrackSize:
    base: BaseEstimatorSettings
    n_fit: int
    fit_budget_s: float
    frames: int
    settings: TrackingSettings
    fit_epochs: int = 60
    validation_frames: int = 60


def _track_size(tiny: bool, seed: int) -> _TrackSize:
    """Sizes of ``orienttrack track`` and the demo (``tiny``: a seconds-long smoke run)."""
    if tiny:
        return _TrackSize(BaseEstimatorSettings(n_train=64, image_size=32, time_budget_s=1.5, epochs=1, width=8,
                                                feature_dim=32, seed=seed),
                          n_fit=64, fit_budget_s=1.0, frames=8,
                          settings=TrackingSettings(histogram_level=1, n_particles=300, hdr_samples=50,
                                                    power_candidates=(0.3, 1.0), noise_scale_candidates=(1.0, 4.0)),
                          fit_epochs=2, validation_frames=8)
    return _TrackSize(BaseEstimatorSettings(n_train=2400, image_size=32, time_budget_s=50.0, epochs=30, width=16,
                                            feature_dim=128, seed=seed, scene="simple"),
                      n_fit=1200, fit_budget_s=10.0, frames=100,
                      settings=TrackingSettings(histogram_level=2, n_particles=1500, hdr_samples=200,
                                                likelihood_power=0.1),
                      fit_epochs=30)


def prepare_estimator(obj_name: str, method_key: str, size, *, seed: int = 0, cache: bool = True,
                      progress: Progress | None = None):
    """Base estimator plus a fitted per-frame estimator for one object.

    Parameters
    ----------
    obj_name : str
        Object name.
    method_key : str
        Key of :data:`~.components.PAPER_METHODS`.
    size : _TrackSize
        Data, training and filter sizes (see :func:`orienttrack.experiments.demo.demo_size`).
    seed : int
    cache : bool
        Reuse cached data and base estimator.
    progress : Progress, optional

    Returns
    -------
    (PoseNet, Estimator, GridFeatures or None, dict)
        The base estimator, the fitted per-frame estimator, the evaluation-grid features of
        a comparison method (else ``None``) and a dict of training information.
    """
    log = progress or Progress(False)
    data = require("orienttrack.data", "the tracking experiments")
    net, info = base_estimator(obj_name, size.base, cache=cache, progress=log)
    method = get_method(method_key)
    ds = data.make_dataset(obj_name, size.n_fit, seed=seed + 1, size=size.base.image_size, progress=False,
                           settings=scene_settings(size.base.scene), cache=cache)
    n_val = max(1, len(ds) // 5)
    fit_rec = estimator_inputs(net, ds.images, ds.quaternions, mc_dropout=8 if method.key == "dropout" else 0,
                               seed=seed)
    train, val = fit_rec[: len(ds) - n_val], fit_rec[len(ds) - n_val:]
    gf_train = gf_eval = None
    if method.needs_grid_features:
        log(f"{obj_name}: rendering the grid for {method.long_label}")
        gf_train = grid_features(net, obj_name, 1, size.base.image_size)
        gf_eval = (gf_train if size.settings.histogram_level == 1
                   else grid_features(net, obj_name, size.settings.histogram_level, size.base.image_size))
    log(f"{obj_name}: fitting {method.long_label}")
    est, fit_time = fit_method(method, train, val, grid_features_train=gf_train, time_budget_s=size.fit_budget_s,
                               epochs=size.fit_epochs, seed=seed)
    info = {**info, "fit_time_s": fit_time, "method": method.key}
    return net, est, gf_eval, info


#: Offset added to the seed for the evaluated video and for the validation video of :func:`render_video`.
VIDEO_SEED_OFFSET = 100
VALIDATION_SEED_OFFSET = 200


def render_video(obj_name: str, n_frames: int, size, net, estimator, method_key: str, *, grid_features_eval=None,
                 seed: int = 0, validation: bool = False, cache: bool = True):
    """Render a video with one occlusion event (from 20 frames) and estimate a distribution per frame.

    Parameters
    ----------
    obj_name : str
    n_frames : int
    size : _TrackSize
        Image size and scene.
    net, estimator, method_key, grid_features_eval
        As for :func:`per_frame_distributions`.
    seed : int
        The evaluated video has seed ``seed + 100``, the validation video ``seed + 200`` (never
        the same trajectory, scene or noise).
    validation : bool
        Render the validation video.
    cache : bool

    Returns
    -------
    (Video, list of Distributions)
    """
    data = require("orienttrack.data", "the tracking experiments")
    offset = VALIDATION_SEED_OFFSET if validation else VIDEO_SEED_OFFSET
    video = data.make_video(obj_name, n_frames=int(n_frames), seed=seed + offset, size=size.base.image_size,
                            occlusion_events=1 if n_frames >= 20 else 0, settings=scene_settings(size.base.scene),
                            cache=cache)
    dists = per_frame_distributions(net, estimator, method_key, video.frames, grid_features_eval=grid_features_eval,
                                    seed=seed)
    return video, dists


def per_frame_distributions(net, estimator, method_key: str, frames, *, grid_features_eval=None, seed: int = 0):
    """The estimator's distribution for each frame of a video.

    Parameters
    ----------
    net : PoseNet
    estimator : fitted Estimator
    method_key : str
    frames : ndarray of shape (T, S, S, 3), uint8
    grid_features_eval : GridFeatures, optional
        For the comparison methods.
    seed : int
        Seed of the MC-dropout masks (dropout method only).

    Returns
    -------
    list of T Distributions
    """
    from .pipeline import predict_method

    method = get_method(method_key)
    rec = estimator_inputs(net, frames, mc_dropout=8 if method.key == "dropout" else 0, seed=seed)
    return predict_method(method, estimator, rec, grid_features_eval=grid_features_eval)


def run_track(obj: str = "box", frames: int | None = None, out=None, method: str | None = None, filters=None,
              tiny: bool = False, seed: int = 0, progress: bool = True, cache: bool = True,
              threads: int | None = 1) -> dict:
    """``orienttrack track``: the filters over one rendered video of one object.

    Parameters
    ----------
    obj : str
        Object name.
    frames : int, optional
        Video length (default 100; 8 with ``tiny``).
    out : path, optional
        Output folder (default ``./orienttrack-track-<obj>``).
    method : str, optional
        Per-frame estimator key (default :func:`default_method`).
    filters : sequence of str, optional
        Filter keys (default all).
    tiny : bool
        Tiny data and models (a smoke run; numbers are meaningless).
    seed : int
    progress : bool
    cache : bool
    threads : int or None
        Torch intra-op threads (:func:`~.pipeline.torch_threads`).

    Returns
    -------
    dict
        The summary written to ``results.json``.
    """
    with torch_threads(threads):
        return _run_track(obj, frames, out, method, filters, tiny, seed, progress, cache)


def _run_track(obj, frames, out, method, filters, tiny, seed, progress, cache) -> dict:
    data = require("orienttrack.data", "orienttrack track")
    o = data.get_object(obj)
    log = Progress(progress)
    size = _track_size(tiny, seed)
    n_frames = int(frames) if frames is not None else size.frames
    method = method or default_method(o)
    filters = tuple(filters) if filters else tuple(f.key for f in FILTERS)
    out = Path(out) if out is not None else Path(f"orienttrack-track-{o.name}")
    net, est, gf_eval, info = prepare_estimator(o.name, method, size, seed=seed, cache=cache, progress=log)
    log(f"{o.name}: rendering a {n_frames}-frame video and a {size.validation_frames}-frame validation video")
    video, dists = render_video(o.name, n_frames, size, net, est, method, grid_features_eval=gf_eval, seed=seed,
                                cache=cache)
    validation = render_video(o.name, size.validation_frames, size, net, est, method, grid_features_eval=gf_eval,
                              seed=seed, validation=True, cache=cache)
    res = track_video(video, dists, o, method=method, filters=filters, settings=size.settings, seed=seed,
                      progress=log, smoother=True, known_motion=KNOWN_MOTION_FILTERS, validation=validation)
    report = Report(out, f"Tracking {o.name} over {n_frames} frames")
    report.text(f"Per-frame estimator: {get_method(method).long_label}. " + method_text(size.validation_frames)
                + " " + METRICS_TEXT)
    table = tracking_table([res])
    report.table(table)
    fig = tracking_figure(res, report.figure_dir / f"tracking-{o.name}.png")
    report.figure(fig, f"{o.name}: error and log-likelihood over time")
    report.results = {"object": o.name, "method": method, "frames": n_frames, "base_estimator": info,
                      "summary": res.summary()}
    path = report.write()
    print(table)
    print(f"wrote {path} and {fig}")
    return report.results
