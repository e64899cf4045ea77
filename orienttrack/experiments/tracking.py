"""Filters on rendered videos: per-frame versus filtered error, log-likelihood and calibration.

For one object, a learned estimator gives an orientation distribution per video frame
(the "per-frame" estimate); each filter of :data:`~.components.FILTERS` fuses those frames
with a random-walk motion model. The motion between frames is treated as unknown (no
odometry): the filters predict with isotropic process noise sized from the video's mean
angular speed, and use an outlier weight so that a wrong frame cannot end a track.

For every frame and every estimate (per-frame and each filter's posterior) the metrics are
those of :func:`orienttrack.metrics.evaluate`: symmetric rotation-angle error of the mode,
clipped log-likelihood of the truth and HDR coverage (50% / 90%).

``orienttrack track`` (:func:`run_track`) runs this for one video and writes a table, a
figure of error and log-likelihood over time, and ``results.json``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import metrics
from .. import quaternion as quat
from .components import FILTERS, MissingComponentError, get_method, require
from .pipeline import (BaseEstimatorSettings, Progress, base_estimator, estimator_inputs, fast_modes, fit_method,
                       grid_features, scene_settings, torch_threads)
from .report import Report, markdown_table

__all__ = ["TrackingSettings", "TrackingResult", "temper", "noise_concentration", "make_filter", "track_video",
           "tracking_table", "tracking_figure", "default_method", "prepare_estimator", "per_frame_distributions",
           "run_track"]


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
    """

    noise_scale: float = 2.0
    outlier_weight: float = 0.05
    histogram_level: int = 2
    n_particles: int = 2000
    hdr_samples: int = 300
    likelihood_power: float = 1.0

    def __post_init__(self):
        if not 0.0 < float(self.likelihood_power) <= 1.0:
            raise ValueError(f"likelihood_power must be in (0, 1], got {self.likelihood_power!r}")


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
        ``name -> list of T distributions``; ``"per-frame"`` and one entry per filter.
    evaluations : dict
        ``name -> orienttrack.metrics.Evaluation``.
    times_s : dict
        ``name -> seconds`` spent running each filter.
    """

    object_name: str
    method: str
    truth: np.ndarray
    occluded: np.ndarray
    estimates: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)
    times_s: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """``name -> dict`` of scalar metrics (see :meth:`orienttrack.metrics.Evaluation.summary`),
        plus the same metrics over the occluded frames only (``occluded_*``)."""
        out = {}
        occ = np.asarray(self.occluded, dtype=bool)
        for name, ev in self.evaluations.items():
            s = ev.summary()
            s["time_s"] = float(self.times_s.get(name, float("nan")))
            if occ.any():
                s["occluded_mean_mode_error_deg"] = float(np.degrees(np.mean(ev.mode_error[occ])))
                s["occluded_mean_log_likelihood"] = float(np.mean(ev.log_likelihood[occ]))
            out[name] = s
        return out


def track_video(video, measurements, obj, *, method: str, filters=("bingham", "histogram", "particle"),
                settings: TrackingSettings | None = None, seed: int = 0, progress: Progress | None = None,
                skip_missing: bool = True) -> TrackingResult:
    """Run the filters over one video's per-frame distributions and evaluate everything.

    Parameters
    ----------
    video : orienttrack.data.Video
        Supplies the truth, the occlusion flags and the angular speed (``params``).
    measurements : sequence of T Distributions
        The per-frame estimates, used as the filters' likelihoods.
    obj : SyntheticObject
        Symmetry and model points for the metrics.
    method : str
        Key of the estimator that produced ``measurements`` (for the record).
    filters : sequence of str
        Filter keys.
    settings : TrackingSettings, optional
    seed : int
    progress : Progress, optional
    skip_missing : bool
        Leave out (with a progress line) a filter that is not available instead of failing.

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
    kappa = noise_concentration(speed, settings.noise_scale)
    res = TrackingResult(obj.name, method, truth, np.asarray(video.occluded, dtype=bool))
    res.estimates["per-frame"] = measurements
    res.times_s["per-frame"] = 0.0
    for key in filters:
        try:
            flt = make_filter(key, kappa, settings, seed=seed)
        except MissingComponentError as exc:
            if not skip_missing:
                raise
            log(f"{obj.name}: skipping the {key} filter: {exc}")
            continue
        t = time.perf_counter()
        likelihoods = [None if z is None else temper(z, settings.likelihood_power) for z in measurements]
        beliefs = flt.run(likelihoods)
        res.times_s[key] = time.perf_counter() - t
        res.estimates[key] = list(beliefs)
        log(f"{obj.name}: {key} filter over {len(measurements)} frames in {res.times_s[key]:.1f} s")
    for name, dists in res.estimates.items():
        res.evaluations[name] = metrics.evaluate(dists, truth, symmetry=obj, hdr_samples=settings.hdr_samples,
                                                 rng=seed, mode=fast_modes(dists))
    return res


def tracking_table(results) -> str:
    """Markdown table: one row per (object, estimate) with error, log-likelihood and HDR coverage.

    Parameters
    ----------
    results : sequence of TrackingResult
    """
    rows = []
    for r in results:
        for name, s in r.summary().items():
            rows.append([r.object_name, r.method if name == "per-frame" else f"{name} filter",
                         s["mean_mode_error_deg"], s["median_mode_error_deg"], s["mean_log_likelihood"],
                         s.get("occluded_mean_mode_error_deg"), s.get("hdr_50"), s.get("hdr_90")])
    return markdown_table(["object", "estimate", "mean err (deg)", "median err (deg)", "mean loglik",
                           "occluded err (deg)", "HDR 50%", "HDR 90%"], rows)


def tracking_figure(result: TrackingResult, path) -> Path:
    """Save error and log-likelihood over time (one line per estimate) to ``path`` (PNG)."""
    plot = require("orienttrack.plot", "the tracking figure")
    errors = {n: ev.mode_error for n, ev in result.evaluations.items()}
    lls = {n: ev.log_likelihood for n, ev in result.evaluations.items()}
    fig = plot.tracking(errors=errors, log_likelihoods=lls,
                        title=f"{result.object_name}: per-frame ({result.method}) vs filtered")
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


def _track_size(tiny: bool, seed: int) -> _TrackSize:
    """Sizes of ``orienttrack track`` and the demo (``tiny``: a seconds-long smoke run)."""
    if tiny:
        return _TrackSize(BaseEstimatorSettings(n_train=64, image_size=32, time_budget_s=1.5, epochs=1, width=8,
                                                feature_dim=32, seed=seed),
                          n_fit=64, fit_budget_s=1.0, frames=8,
                          settings=TrackingSettings(histogram_level=1, n_particles=300, hdr_samples=50),
                          fit_epochs=2)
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
    log(f"{o.name}: rendering a {n_frames}-frame video")
    video = data.make_video(o.name, n_frames=n_frames, seed=seed + 100, size=size.base.image_size,
                            occlusion_events=1 if n_frames >= 20 else 0, settings=scene_settings(size.base.scene),
                            cache=cache)
    dists = per_frame_distributions(net, est, method, video.frames, grid_features_eval=gf_eval, seed=seed)
    res = track_video(video, dists, o, method=method, filters=filters, settings=size.settings, seed=seed,
                      progress=log)
    report = Report(out, f"Tracking {o.name} over {n_frames} frames")
    report.text(f"Per-frame estimator: {get_method(method).long_label}; filters: {', '.join(res.estimates)}. "
                "Errors are symmetric rotation angles of each distribution's mode; log-likelihoods are of the "
                "truth, clipped at 1e-6; HDR columns give the fraction of frames whose truth lies in the "
                "estimate's 50% / 90% highest-density region (calibrated: 0.50 / 0.90).")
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
