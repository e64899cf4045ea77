"""Single-video tracking rows: each filter under a random walk, the smoother, the known motion.

For one object, a learned estimator gives an orientation distribution per video frame
(the "per-frame" estimate); each filter of :data:`~.components.FILTERS` fuses those frames
with a motion model, in up to three forms (:class:`Variant`): random walk, the histogram
smoother (offline) and the known motion. :func:`choose_by_validation` sets each variant's
likelihood power and noise scale on a validation video of a different seed;
:func:`track_video` runs and evaluates them over one video (:class:`TrackingResult`). The
multi-video rows with angular-velocity and gyro motion models are in :mod:`.tracking_rows`.

The Bingham filter holds one Bingham mode (with its antipode), so it cannot represent the
``|G|`` equally likely modes of a symmetric object's likelihood: for an object with a
non-trivial finite symmetry its rows are reported as not applicable instead of being run;
the particle filter's belief is read modulo the symmetry (:func:`as_symmetric_estimate`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import metrics
from .. import quaternion as quat
from ..distributions.bingham import IsotropicBingham
from ..grids import so3_grid
from ..symmetry import symmetrize
from .components import FILTERS
from .pipeline import Progress, fast_modes
from .tracking_settings import TrackingSettings, noise_concentration, temper

__all__ = ["BINGHAM_NOT_APPLICABLE", "TrackingResult", "ValidationChoice", "Variant", "as_symmetric_estimate",
           "choose_all_by_validation", "choose_by_validation", "error_correlation", "is_symmetric", "lag_frames",
           "make_filter", "run_variant", "track_video", "variants"]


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
    """
    specs = {f.key: f for f in FILTERS}
    if key not in specs:
        raise ValueError(f"unknown filter {key!r}; known: {', '.join(specs)}")
    cls = specs[key].cls
    noise = IsotropicBingham(quat.identity(), kappa)
    if key == "bingham":
        return cls(noise=noise, outlier_weight=settings.outlier_weight)
    if key == "histogram":
        return cls(grid=so3_grid(settings.histogram_level), noise=noise,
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
    return [symmetrize(b, symmetry) for b in beliefs]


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
                smoother: bool = False, known_motion=(),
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


