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

from pathlib import Path

import numpy as np

from .components import FILTERS, get_method, require
from .pipeline import Progress, torch_threads
from .report import Report
from .tracking_settings import (VALIDATION_SEED_OFFSET, VIDEO_SEED_OFFSET, TrackingSettings, _track_size,
                                default_method, noise_concentration, per_frame_distributions,
                                prepare_estimator, render_video, temper)
from .tracking_variants import (BINGHAM_NOT_APPLICABLE, TrackingResult, ValidationChoice, Variant,
                                as_symmetric_estimate, choose_all_by_validation, choose_by_validation,
                                error_correlation, is_symmetric, lag_frames, make_filter, run_variant, track_video,
                                variants)
from .report import markdown_table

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

