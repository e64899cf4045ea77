"""``orienttrack demo``: render, estimate, track and plot a non-symmetric and a symmetric object.

The embedded default scene, sized to run in about three minutes on two CPU cores (less on a
second run, which reuses the cached data and base estimators):

1. for the **box** (no symmetry: six distinct face colours) and the **block** (a square-section wooden block, dihedral
   symmetry D4: eight indistinguishable orientations), train the small base pose
   estimator on rendered images (:func:`~.pipeline.base_estimator`, cached);
2. fit a per-frame distribution estimator on its outputs: the paper's **Bingham
   Regression** for the box and its **Learned Comparison** histogram for the block
   (the method the paper recommends for each kind of object);
3. render a short video of each object along a smooth random trajectory with one
   occlusion event, estimate a distribution per frame and fuse the frames
   (:mod:`.tracking`) with the Bingham, histogram and particle filters under a random-walk
   model, the histogram filter's forward-backward smoother (offline), and the Bingham and
   histogram filters given the known motion (the generator's angular velocity). Each
   row's likelihood power and process noise are chosen on a validation video of another
   seed (:func:`~.tracking.choose_by_validation`), never on the evaluated one; the Bingham
   filter is reported as not applicable to the symmetric block;
4. print a compact table (error, lag, log-likelihood, HDR coverage per estimate) and write
   figures to the output folder: the paper's axis-angle heat map of a per-frame and a
   filtered distribution for each object, and error / log-likelihood over time.

``--tiny`` runs the same steps with tiny data and networks in seconds (a smoke test; its
numbers mean nothing).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .components import get_method, require
from .figures import heatmap_figure
from .pipeline import Progress, torch_threads
from .report import Report
from .tracking_settings import _track_size, _TrackSize
from .tracking import (
    KNOWN_MOTION_FILTERS,
    METRICS_TEXT,
    method_text,
    prepare_estimator,
    render_video,
    track_video,
    tracking_figure,
    tracking_table,
)

__all__ = ["DEMO_OBJECTS", "READING_TEXT", "demo_size", "evidence_text", "run_demo"]

#: (object, per-frame estimator) pairs of the demo: a non-symmetric and a symmetric object.
DEMO_OBJECTS = (("box", "bingham_regression"), ("block", "comparison"))


#: What the table can and cannot show (report text).
READING_TEXT = (
    "How to read it. A learned estimator's error on a video is mostly view-dependent: consecutive frames look "
    "alike and share their error, so it persists over many frames and averaging the frames cannot remove it. "
    "Without the motion, a filter can only trade lag against noise: a long memory (small likelihood power, "
    "narrow process noise) trails the moving object by several frames and carries old errors forward, a short "
    "one stays close to the per-frame estimate. So a random-walk filter cannot do much better than a good "
    "per-frame estimator; it damps isolated failures of single frames (spikes in the error plot) and can "
    "still lose a few degrees to lag. The smoother also uses later frames and cuts the lag. Given the known "
    "motion a filter aligns the frames and averages different views: that helps where the per-frame error "
    "changes with the view, not where the estimator has a persistent bias, and a process noise narrower than "
    "the histogram grid's spacing leaves that filter unable to move off a wrong cell. One 60-frame video is a "
    "single correlated walk, and the base estimator is retrained within a time budget, so these rows move "
    "by several degrees from one fresh run to the next; the error correlation below is the stable "
    "part of the picture.")


def evidence_text(results) -> str:
    """One sentence of measured evidence for :data:`READING_TEXT`: error correlation and lags.

    Parameters
    ----------
    results : sequence of TrackingResult
    """
    parts = []
    for r in results:
        s = r.summary()
        per_frame = s["per-frame"]
        corr = per_frame.get("error_correlation_5")
        lags = {n: v["lag_frames"] for n, v in s.items() if n != "per-frame" and "lag_frames" in v}
        text = f"{r.object_name}: per-frame error correlation between frames 5 apart "
        text += "-" if corr is None else f"{corr:.2f}"
        if lags:
            text += "; lag in frames: " + ", ".join(f"{r.labels.get(n, n)} {k}" for n, k in lags.items())
        parts.append(text)
    return "Measured here: " + "; ".join(parts) + "."


def demo_size(tiny: bool = False, seed: int = 0) -> _TrackSize:
    """Data, training and filter sizes of the demo (``tiny``: a seconds-long smoke run).

    The same base estimator and estimator settings as ``orienttrack track`` (so the two share
    the cache), with 60-frame videos and validation videos of the same length (8 each with
    ``tiny``): the choice of :func:`~.tracking.choose_by_validation` is a noisy estimate from one
    correlated walk, and a validation video as long as the evaluated one gives it as many frames.
    """
    size = _track_size(tiny, seed)
    return replace(size, frames=8 if tiny else 60, validation_frames=8 if tiny else 60)


@dataclass
class _ObjectRun:
    name: str
    method: str
    result: object
    info: dict
    heatmap: Path
    tracking: Path


def _pick_frame(result) -> int:
    """A frame to draw: the middle of the occlusion if there is one, else the middle frame."""
    occ = np.nonzero(result.occluded)[0]
    return int(occ[len(occ) // 2]) if occ.size else len(result.truth) // 2


def run_demo(out="orienttrack-demo", frames: int | None = None, tiny: bool = False, seed: int = 0,
             progress: bool = True, cache: bool = True, threads: int | None = 1) -> dict:
    """Run the demo and write its outputs to ``out``.

    Parameters
    ----------
    out : path
        Output folder (created); it receives ``report.md``, ``results.json`` and
        ``figures/``.
    frames : int, optional
        Frames per video (default 60; 8 with ``tiny``).
    tiny : bool
        Tiny data and networks (seconds; numbers are meaningless).
    seed : int
    progress : bool
        Progress lines on standard error.
    cache : bool
        Reuse cached data and base estimators.
    threads : int or None
        Torch intra-op threads during the run (:func:`~.pipeline.torch_threads`; default 1,
        robust on busy machines; ``None`` keeps torch's setting).

    Returns
    -------
    dict
        The contents of ``results.json``.
    """
    with torch_threads(threads):
        return _run_demo(out, frames, tiny, seed, progress, cache)


def _run_demo(out, frames, tiny, seed, progress, cache) -> dict:
    data = require("orienttrack.data", "orienttrack demo")
    log = Progress(progress)
    size = demo_size(tiny, seed)
    n_frames = int(frames) if frames is not None else size.frames
    out = Path(out)
    report = Report(out, "orienttrack demo")
    runs = []
    t0 = time.perf_counter()
    for obj_name, method_key in DEMO_OBJECTS:
        obj = data.get_object(obj_name)
        method = get_method(method_key)
        log(f"{obj_name}: symmetry {obj.symmetry!r}; per-frame estimator {method.long_label}")
        net, est, gf_eval, info = prepare_estimator(obj_name, method_key, size, seed=seed, cache=cache,
                                                    progress=log)
        log(f"{obj_name}: rendering a {n_frames}-frame video and a {size.validation_frames}-frame validation "
            "video (another seed)")
        video, dists = render_video(obj_name, n_frames, size, net, est, method_key, grid_features_eval=gf_eval,
                                    seed=seed, cache=cache)
        validation = render_video(obj_name, size.validation_frames, size, net, est, method_key,
                                  grid_features_eval=gf_eval, seed=seed, validation=True, cache=cache)
        log(f"{obj_name}: tracking (settings chosen on the validation video)")
        res = track_video(video, dists, obj, method=method_key, settings=size.settings, seed=seed, progress=log,
                          smoother=True, known_motion=KNOWN_MOTION_FILTERS, validation=validation)
        t = _pick_frame(res)
        shown = {f"per-frame ({method.label}), frame {t}": res.estimates["per-frame"][t]}
        for name in ("histogram", "bingham", "particle"):
            if name in res.estimates:
                shown[f"{name} filter, frame {t}"] = res.estimates[name][t]
                break
        log(f"{obj_name}: drawing figures")
        hm = heatmap_figure(shown, res.truth[t], report.figure_dir / f"heatmap-{obj_name}.png",
                            f"{obj_name}: axis-angle heat map (red ring: truth)",
                            level=1 if tiny else 2)
        tr = tracking_figure(res, report.figure_dir / f"tracking-{obj_name}.png")
        runs.append(_ObjectRun(obj_name, method_key, res, info, hm, tr))
    wall = time.perf_counter() - t0

    table = tracking_table([r.result for r in runs])
    report.text(
        "A non-symmetric object (box) and a symmetric one (block, 8 indistinguishable orientations) "
        f"filmed for {n_frames} frames with one occlusion event. Per-frame distributions come from the "
        "paper's Bingham Regression (box) and Learned Comparison histogram (block) on a small base pose "
        "estimator trained here. " + method_text(size.validation_frames) + " " + METRICS_TEXT
        + (" **Tiny run: the numbers are meaningless.**" if tiny else ""))
    report.table(table)
    report.text(READING_TEXT + " " + evidence_text([r.result for r in runs]))
    for r in runs:
        report.figure(r.heatmap, f"{r.name}: axis-angle heat maps of a per-frame and a filtered distribution")
        report.figure(r.tracking, f"{r.name}: error and log-likelihood over time")
    report.results = {
        "tiny": tiny, "frames": n_frames, "validation_frames": size.validation_frames, "seed": seed,
        "wall_time_s": wall,
        "objects": {r.name: {"method": r.method, "base_estimator": r.info, "summary": r.result.summary()}
                    for r in runs},
    }
    path = report.write()
    print(table)
    print(f"demo finished in {wall:.0f} s; report: {path}; figures: {report.figure_dir}")
    return report.results
