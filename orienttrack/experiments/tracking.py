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

``orienttrack track`` (:func:`run_track`) evaluates the multi-video rows of
:mod:`.tracking_rows` (motion models without knowledge of the motion, with a gyro, with the
true motion; settings from :func:`orienttrack.filters.fit_settings` on validation videos) over
``N`` held-out videos and writes ``results.json`` with ``{"rows": [...]}`` (mean and standard
error over the videos of every metric), a report, a Mollweide figure of the beliefs and a figure
of error and log-likelihood over time. The single-video rows above (:func:`track_video`) serve
``orienttrack reproduce``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import data, plot, plot_beliefs
from .components import FILTERS, get_method
from .pipeline import Progress, torch_threads
from .report import Report
from .tracking_settings import (VALIDATION_SEED_OFFSET, VIDEO_SEED_OFFSET, TrackingSettings, track_size,
                                default_method, noise_concentration, per_frame_distributions,
                                prepare_estimator, render_video, temper)
from .tracking_variants import (BINGHAM_NOT_APPLICABLE, TrackingResult, ValidationChoice, Variant,
                                as_symmetric_estimate, choose_all_by_validation, choose_by_validation,
                                error_correlation, is_symmetric, lag_frames, make_filter, run_variant, track_video,
                                variants)
from .report import markdown_table
from .tracking_rows import (GYRO_BIAS_DEG, GYRO_NOISE_DEG, VideoRecord, differences, evaluate_rows, fit_rows,
                            point_estimates, rows_for, summarise)

__all__ = [
    "BINGHAM_NOT_APPLICABLE",
    "VALIDATION_SEED_OFFSET",
    "VIDEO_SEED_OFFSET",
    "TrackingResult",
    "TrackingSettings",
    "ValidationChoice",
    "Variant",
    "as_symmetric_estimate",
    "choose_all_by_validation",
    "choose_by_validation",
    "ObjectEvaluation",
    "belief_figure",
    "default_method",
    "differences_text",
    "error_figure",
    "evaluate_object",
    "rows_table",
    "video_records",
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


def _check_counts(videos, validation_videos, frames):
    for name, v, lo in (("videos", videos, 1), ("validation_videos", validation_videos, 1), ("frames", frames, 2)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v:
            raise ValueError(f"{name} must be an int >= {lo}, got {v!r}")
    if videos > MAX_VIDEOS or validation_videos > MAX_VIDEOS:
        raise ValueError(f"videos and validation_videos must be at most {MAX_VIDEOS} (distinct seed ranges), "
                         f"got {videos} and {validation_videos}")


#: Largest number of evaluated (and of validation) videos: their seeds lie in disjoint ranges of this width.
MAX_VIDEOS = 100


def video_records(obj_name: str, n_videos: int, n_frames: int, size, net, estimator, method_key: str, *,
                  grid_features_eval=None, seed: int = 0, validation: bool = False, cache: bool = True) -> list:
    """Render ``n_videos`` videos, estimate a distribution per frame and simulate a gyro on each.

    Video ``k`` has seed ``seed + k + 100`` (evaluated) or ``seed + k + 200`` (validation;
    :func:`render_video`), so for ``k < 100`` the two sets never share a trajectory, a scene
    or noise. The gyro (:func:`orienttrack.data.gyro_readings`, white noise
    :data:`~.tracking_rows.GYRO_NOISE_DEG` and bias :data:`~.tracking_rows.GYRO_BIAS_DEG`
    degrees per frame) is seeded by the video's seed.

    Returns
    -------
    list of VideoRecord
    """
    out = []
    for k in range(int(n_videos)):
        video, dists = render_video(obj_name, n_frames, size, net, estimator, method_key,
                                    grid_features_eval=grid_features_eval, seed=seed + k, validation=validation,
                                    cache=cache)
        gyro = data.gyro_readings(video, GYRO_NOISE_DEG, GYRO_BIAS_DEG, seed=int(video.params["seed"]))
        out.append(VideoRecord(dists, np.asarray(video.quaternions), np.asarray(video.angular_velocities),
                               gyro.rates, float(video.params["angular_speed"]), np.asarray(video.occluded),
                               int(video.params["seed"])))
    return out


@dataclass
class ObjectEvaluation:
    """The rows of one object over many videos (:func:`evaluate_object`).

    Attributes
    ----------
    object_name, method : str
    rows : list of dict
        :func:`~.tracking_rows.summarise` (the ``rows`` of ``results.json``).
    differences : list of dict
        :func:`~.tracking_rows.differences` of the mean error against the per-frame row.
    per_video : dict
        ``name -> list of per-video metrics`` (with per-frame error series).
    beliefs : dict
        ``name -> beliefs of the first evaluated video``.
    first_video : VideoRecord
    info : dict
        Training information and timings.
    """

    object_name: str
    method: str
    rows: list
    differences: list
    per_video: dict
    beliefs: dict
    first_video: object
    info: dict = field(default_factory=dict)


def evaluate_object(obj_name: str, *, method: str | None = None, size=None, videos: int = 3,
                    validation_videos: int = 3, frames: int = 100, rows=None, seed: int = 0, cache: bool = True,
                    progress=None) -> ObjectEvaluation:
    """Fit every row on validation videos and evaluate it on ``videos`` held-out videos of one object.

    Parameters
    ----------
    obj_name : str
    method : str, optional
        Per-frame estimator key (default :func:`default_method`).
    size : TrackSize, optional
        Data, training and filter sizes (default those of ``orienttrack track``).
    videos, validation_videos, frames : int
    rows : sequence of str, optional
        Row names (default every row that applies, :func:`~.tracking_rows.rows_for`).
    seed : int
    cache : bool
    progress : Progress, optional

    Returns
    -------
    ObjectEvaluation
    """
    _check_counts(videos, validation_videos, frames)
    o = data.get_object(obj_name)
    log = progress or Progress(False)
    size = size or track_size(False, seed)
    method = method or default_method(o)
    row_list = rows_for(o, rows)
    t0 = time.perf_counter()
    net, est, gf_eval, info = prepare_estimator(o.name, method, size, seed=seed, cache=cache, progress=log)
    log(f"{o.name}: rendering {validation_videos} validation and {videos} evaluated videos of {frames} frames")
    val = video_records(o.name, validation_videos, frames, size, net, est, method, grid_features_eval=gf_eval,
                        seed=seed, validation=True, cache=cache)
    test = video_records(o.name, videos, frames, size, net, est, method, grid_features_eval=gf_eval, seed=seed,
                         cache=cache)
    t1 = time.perf_counter()
    fitted = fit_rows(row_list, val, settings=size.settings, seed=seed, symmetry=o.symmetry,
                      progress=_prefixed(log, o.name))
    t2 = time.perf_counter()
    per_video = evaluate_rows(row_list, fitted, test, o, settings=size.settings, seed=seed,
                              progress=_prefixed(log, o.name), keep_beliefs=1)
    t3 = time.perf_counter()
    beliefs = {k: v[0] for k, v in per_video.pop("_beliefs").items() if v}
    summary = summarise(row_list, per_video, fitted)
    info = {**info, "render_s": t1 - t0, "fit_settings_s": t2 - t1, "evaluate_s": t3 - t2}
    return ObjectEvaluation(o.name, method, summary, differences(summary, per_video), per_video, beliefs, test[0],
                            info)


def _prefixed(log, name):
    return lambda text: log(f"{name}: {text}")


#: The columns of :func:`rows_table`.
ROW_COLUMNS = ("mean_error_deg", "median_error_deg", "mean_log_likelihood", "hdr_50", "hdr_90", "lag_frames")


def _calibration_cell(settings: dict) -> str:
    """The calibration column: the fitting method, the output power and the uniform part."""
    c = settings.get("calibration")
    text = f"{settings['method']}, power {settings['inflation']:g}"
    if c is not None and c.get("outlier_weight", 0.0) > 0:
        text += f", uniform {c['outlier_weight']:g}"
    return text


def rows_table(evaluations) -> str:
    """Markdown table of :class:`ObjectEvaluation` rows: each metric as ``mean ± SE`` over videos."""
    header = ["object", "estimate", "causal", "motion", "mean err (deg)", "median err (deg)", "mean loglik",
              "HDR 50%", "HDR 90%", "lag (frames)", "calibration"]
    lines = []
    for ev in evaluations:
        for r in ev.rows:
            cells = [ev.object_name, r["name"], "yes" if r["causal"] else "no (offline)", r["motion"]]
            for m in ROW_COLUMNS:
                digits = 1 if m in ("mean_error_deg", "median_error_deg", "lag_frames") else 2
                cells.append(f"{r[m]:.{digits}f} ± {r[m + '_se']:.{digits}f}")
            s = r.get("settings")
            cells.append("-" if s is None else _calibration_cell(s))
            lines.append(cells)
    return markdown_table(header, lines)


def differences_text(evaluations) -> str:
    """Which rows' mean error differs from the per-frame row's by more than its standard error."""
    parts = []
    for ev in evaluations:
        sig = [d for d in ev.differences if d["exceeds_se"]]
        not_sig = [d for d in ev.differences if not d["exceeds_se"]]
        text = (f"{ev.object_name} ({len(ev.per_video['per-frame'])} videos): ")
        text += ("differences from per-frame that exceed their standard error: "
                 + ", ".join(f"{d['name']} {d['difference']:+.1f} ± {d['se']:.1f} deg" for d in sig)
                 if sig else "no difference from per-frame exceeds its standard error")
        if not_sig:
            text += "; within one standard error: " + ", ".join(
                f"{d['name']} {d['difference']:+.1f} ± {d['se']:.1f}" for d in not_sig)
        parts.append(text)
    return ("Paired differences of the mean error (row minus per-frame, over the same videos): "
            + ". ".join(parts) + ".")


#: The rows drawn in the belief figure, in order of preference per motion.
FIGURE_ROWS = ("bingham", "histogram", "particle velocity", "bingham gyro", "histogram gyro")


def belief_figure(ev: ObjectEvaluation, path, frame: int | None = None) -> Path:
    """Mollweide panels of the per-frame belief and two fused beliefs at one frame of the first video."""
    o = data.get_object(ev.object_name)
    rec = ev.first_video
    t = _pick_frame(rec.occluded, len(rec.truth)) if frame is None else int(frame)
    shown, modes = {}, {}
    names = ["per-frame"] + [n for n in FIGURE_ROWS if n in ev.beliefs][:2]
    for n in names:
        label = f"{n}, frame {t}"
        shown[label] = ev.beliefs[n][t]
        modes[label] = point_estimates([ev.beliefs[n][t]])[0]
    fig = plot_beliefs.belief_panels(shown, rec.truth[t], modes=modes, symmetry=o,
                                     title=f"{ev.object_name}: beliefs at frame {t} (rings: truth and its "
                                           "symmetric copies; crosses: point estimates)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def _pick_frame(occluded, n: int) -> int:
    occ = np.nonzero(occluded)[0]
    return int(occ[len(occ) // 2]) if occ.size else n // 2


def error_figure(ev: ObjectEvaluation, path) -> Path:
    """Error and log-likelihood over time on the first evaluated video, one line per row."""
    names = ["per-frame"] + [n for n in ev.per_video if n != "per-frame"]
    errors = {n: ev.per_video[n][0]["errors_deg"] for n in names}
    lls = {n: ev.per_video[n][0]["log_likelihoods"] for n in names}
    fig = plot.tracking(errors={n: np.radians(e) for n, e in errors.items()}, log_likelihoods=lls,
                        title=f"{ev.object_name}: per-frame and fused estimates on the first evaluated video")
    occ = np.nonzero(ev.first_video.occluded)[0]
    if occ.size:
        for ax in fig.axes:
            ax.axvspan(occ.min(), occ.max(), color="0.85", zorder=0)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return path


ROWS_TEXT = ("Rows: motion none = nothing known about the motion (the Bingham and histogram filters predict with "
             "a random walk; the particle filter carries an angular velocity per particle, constant with a "
             "random-walk angular acceleration; the histogram smoother is offline, forward-backward over the "
             f"whole video); motion gyro = a simulated gyroscope with white noise {GYRO_NOISE_DEG:g} deg/frame per "
             f"axis and a constant bias of {GYRO_BIAS_DEG:g} deg/frame per axis unknown to the filters (the "
             "filters estimate it from the innovations, the particle filter per particle); motion true = the "
             "generator's angular velocity (an oracle). Every row's likelihood power, noise and gains were chosen "
             "by orienttrack.filters.fit_settings on validation videos of other seeds (leave-one-out choice among "
             "a flat power, a flat power with output inflation, and a power set from the measured error "
             "autocorrelation), and so was the way its beliefs are reported (calibration column: an output power "
             "and a uniform part whose 50 % / 90 % regions held the validation truths at those rates; the "
             "per-frame row is calibrated the same way). Each cell is the mean over the evaluated videos ± its standard "
             "error.")


def run_track(obj: str = "box", videos: int = 3, frames: int | None = None, out=None, method: str | None = None,
              filters=None, tiny: bool = False, seed: int = 0, progress: bool = True, cache: bool = True,
              threads: int | None = 1, validation_videos: int = 3) -> dict:
    """``orienttrack track``: every row over ``videos`` held-out rendered videos of one object.

    Parameters
    ----------
    obj : str
        Object name.
    videos : int
        Evaluated videos (seeds ``seed + 100 ...``), at most :data:`MAX_VIDEOS`.
    frames : int, optional
        Frames per video (default 100; 8 with ``tiny``).
    out : path, optional
        Output folder (default ``./orienttrack-track-<obj>``); receives ``results.json``
        (``{"rows": [...], ...}``), ``report.md`` and ``figures/``.
    method : str, optional
        Per-frame estimator key (default :func:`default_method`).
    filters : sequence of str, optional
        Keep only the rows of these filters (``bingham``, ``histogram``, ``particle``).
    tiny : bool
        Tiny data and models (a smoke run; numbers are meaningless).
    seed : int
    progress, cache : bool
    threads : int or None
        Torch intra-op threads (:func:`~.pipeline.torch_threads`).
    validation_videos : int
        Validation videos (seeds ``seed + 200 ...``) on which every row's settings are fitted.

    Returns
    -------
    dict
        The contents of ``results.json``.
    """
    with torch_threads(threads):
        return _run_track(obj, videos, frames, out, method, filters, tiny, seed, progress, cache, validation_videos)


def _run_track(obj, videos, frames, out, method, filters, tiny, seed, progress, cache, validation_videos) -> dict:
    o = data.get_object(obj)
    log = Progress(progress)
    size = track_size(tiny, seed)
    n_frames = int(frames) if frames is not None else size.frames
    _check_counts(videos, validation_videos, n_frames)
    known = {f.key for f in FILTERS}
    if filters is not None and any(f not in known for f in filters):
        raise ValueError(f"filters must be among {sorted(known)}, got {list(filters)!r}")
    names = None if filters is None else [r.name for r in rows_for(o) if r.filter in set(filters)]
    out = Path(out) if out is not None else Path(f"orienttrack-track-{o.name}")
    ev = evaluate_object(o.name, method=method, size=size, videos=videos, validation_videos=validation_videos,
                         frames=n_frames, rows=names, seed=seed, cache=cache, progress=log)
    report = Report(out, f"Tracking {o.name} over {videos} videos of {n_frames} frames")
    report.text(f"Per-frame estimator: {get_method(ev.method).long_label}. " + ROWS_TEXT + " " + METRICS_TEXT
                + (" **Tiny run: the numbers are meaningless.**" if tiny else ""))
    table = rows_table([ev])
    report.table(table)
    report.text(differences_text([ev]))
    fig1 = belief_figure(ev, report.figure_dir / f"beliefs-{o.name}.png")
    report.figure(fig1, f"{o.name}: per-frame and fused beliefs (Mollweide view)")
    fig2 = error_figure(ev, report.figure_dir / f"tracking-{o.name}.png")
    report.figure(fig2, f"{o.name}: error and log-likelihood over time")
    report.results = {"object": o.name, "method": ev.method, "videos": int(videos),
                      "validation_videos": int(validation_videos), "frames": n_frames, "seed": int(seed),
                      "tiny": bool(tiny), "rows": ev.rows, "differences": ev.differences,
                      "base_estimator": ev.info}
    path = report.write()
    print(table)
    print(f"wrote {path}, {fig1} and {fig2}")
    return report.results
