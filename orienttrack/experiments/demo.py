"""``orienttrack demo``: render, estimate, track and plot a non-symmetric and a symmetric object.

The embedded default scene, sized to run in a few minutes on two CPU cores (less on a
second run, which reuses the cached data and base estimators). The two objects share nothing
but the caches, so they are evaluated side by side, one process each (``jobs``):

1. for the **box** (no symmetry: six distinct face colours) and the **block** (a square-section
   wooden block, dihedral symmetry D4: eight indistinguishable orientations), train the small
   base pose estimator on rendered images (:func:`~.pipeline.base_estimator`, cached);
2. fit a per-frame distribution estimator on its outputs: the paper's **Bingham
   Regression** for the box and its **Learned Comparison** histogram for the block
   (the method the paper recommends for each kind of object);
3. render validation videos and held-out videos of each object along smooth random
   trajectories with one occlusion event, estimate a distribution per frame and fuse the
   frames with the rows of :mod:`.tracking_rows`: filters with no knowledge of the motion
   (random walk; angular velocity per particle), the offline histogram smoother, filters fed
   by a simulated gyro (noise and an unknown bias) and the true motion (an oracle). Every row's
   settings are fitted on the validation videos (:func:`orienttrack.filters.fit_settings`);
   the Bingham rows are left out for the symmetric block;
4. print a table of mean ± standard error over the held-out videos, say which differences
   from the per-frame estimate exceed their standard errors, and write Mollweide figures of
   the beliefs and figures of error / log-likelihood over time.

``--tiny`` runs the same steps with tiny data and networks in seconds (a smoke test; its
numbers mean nothing).
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from .. import data
from .components import get_method
from .pipeline import Progress, torch_threads
from .report import Report
from .tracking import (
    METRICS_TEXT,
    ROWS_TEXT,
    belief_figure,
    differences_text,
    error_figure,
    evaluate_object,
    rows_table,
)
from .tracking_settings import track_size, TrackSize

__all__ = ["DEMO_COMPARISON_HIDDEN", "DEMO_OBJECTS", "DEMO_ROWS", "DEMO_VIDEOS", "READING_TEXT", "demo_size", "run_demo"]

#: (object, per-frame estimator) pairs of the demo: a non-symmetric and a symmetric object.
DEMO_OBJECTS = (("box", "bingham_regression"), ("block", "comparison"))


#: The rows of the demo per object (a subset of :data:`~.tracking_rows.ROWS`, to fit its time budget).
DEMO_ROWS = {"box": ("bingham", "particle velocity", "histogram smoother", "bingham gyro", "bingham true"),
             "block": ("histogram", "particle velocity", "histogram gyro")}

#: What the table can and cannot show (report text).
READING_TEXT = (
    "How to read it. A learned estimator's error on a video is mostly view-dependent: consecutive frames look "
    "alike and share their error, so averaging neighbouring frames removes only part of it, and a filter that "
    "multiplies them as if independent becomes over-confident; the settings fitted on the validation videos "
    "(likelihood power, output power and uniform part of the reported belief) correct for that, and the HDR "
    "columns show how well. A gyro aligns "
    "different views, which is what removes view-dependent errors; its bias is estimated from the frames. "
    "The true-motion rows are an oracle that bounds what a better motion model could give. With a few videos "
    "the standard errors are wide: only the differences named below exceed them.")


#: Hidden width of the demo's learned comparison network. Its training cost grows with the
#: square of the width (every frame meets every vertex of the 420-vertex training grid): at 128
#: it trains to convergence (patience 10 on the validation log-likelihood) 3.4x faster than at
#: the estimator's default 256, and its per-frame error and log-likelihood on the demo's block
#: videos are within run-to-run noise of the wider network's (15.8 deg / 0.88 against
#: 16.2 deg / 0.86 on 3 held-out videos).
DEMO_COMPARISON_HIDDEN = 128


def demo_size(tiny: bool = False, seed: int = 0) -> TrackSize:
    """Data, training and filter sizes of the demo (``tiny``: a seconds-long smoke run).

    The same base estimator and training data as ``orienttrack track`` (so the two share the
    cache), with 60-frame videos (8 with ``tiny``), 3 validation and 3 held-out videos per
    object (2 each with ``tiny``), 1,000 particles, the first two candidates of each row
    setting (``row_candidates=2``; ``orienttrack track`` searches the whole grid) and the
    learned comparison with :data:`DEMO_COMPARISON_HIDDEN` hidden units (``track``: the
    estimator's default 256).
    """
    size = track_size(tiny, seed)
    settings = replace(size.settings, n_particles=300 if tiny else 1000,
                       row_candidates=1 if tiny else 2)
    options = {**size.fit_options, "comparison": {**size.fit_options.get("comparison", {}),
                                                  "hidden": DEMO_COMPARISON_HIDDEN}}
    return replace(size, frames=8 if tiny else 60, validation_frames=8 if tiny else 60, settings=settings,
                   fit_options=options)


#: Held-out and validation videos per object of the demo (full size, tiny).
DEMO_VIDEOS = (3, 2)


def run_demo(out="orienttrack-demo", frames: int | None = None, tiny: bool = False, seed: int = 0,
             progress: bool = True, cache: bool = True, threads: int | None = 1, videos: int | None = None,
             jobs: int = 2) -> dict:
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
    videos : int, optional
        Held-out (and validation) videos per object (default 3; 2 with ``tiny``).
    jobs : int
        Objects evaluated at once, each in its own process with ``threads`` torch threads
        (default 2: the box and the block side by side on two cores; 1 runs them one after
        the other in this process). The objects share nothing but the caches, so the results
        do not depend on ``jobs``.

    Returns
    -------
    dict
        The contents of ``results.json``.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive int, got {jobs!r}")
    with torch_threads(threads):
        return _run_demo(out, frames, tiny, seed, progress, cache, videos, jobs, threads)


def _demo_object(obj_name, method_key, size, n_videos, n_frames, seed, cache, progress, figure_dir, threads,
                 t0=None):
    """Evaluate one demo object and draw its figures: ``(ObjectEvaluation, beliefs figure, tracking figure)``.

    The returned evaluation holds no beliefs and no video (the figures are drawn here), so that
    it is small to send back from a worker process; its ``info`` gains ``cpu_time_s``, the
    processor time this object took (all threads of this process).
    """
    cpu0 = time.process_time()
    with torch_threads(threads):
        log = Progress(progress)
        if t0 is not None:  # a worker's timestamps count from the start of the demo
            log.t0 = t0
        obj = data.get_object(obj_name)
        log(f"{obj_name}: symmetry {obj.symmetry!r}; per-frame estimator {get_method(method_key).long_label}")
        ev = evaluate_object(obj_name, method=method_key, size=size, videos=n_videos, validation_videos=n_videos,
                             frames=n_frames, rows=DEMO_ROWS[obj_name], seed=seed, cache=cache, progress=log)
        log(f"{obj_name}: drawing figures")
        beliefs = belief_figure(ev, Path(figure_dir) / f"beliefs-{obj_name}.png")
        tracking = error_figure(ev, Path(figure_dir) / f"tracking-{obj_name}.png")
    info = {**ev.info, "cpu_time_s": time.process_time() - cpu0}
    return replace(ev, beliefs={}, first_video=None, info=info), beliefs, tracking


def _run_demo(out, frames, tiny, seed, progress, cache, videos, jobs, threads) -> dict:
    size = demo_size(tiny, seed)
    n_frames = int(frames) if frames is not None else size.frames
    n_videos = int(videos) if videos is not None else DEMO_VIDEOS[1 if tiny else 0]
    out = Path(out)
    report = Report(out, "orienttrack demo")
    t0 = time.perf_counter()
    tasks = [(obj_name, method_key, size, n_videos, n_frames, seed, cache, progress, report.figure_dir, threads)
             for obj_name, method_key in DEMO_OBJECTS]
    n_jobs = min(int(jobs), len(tasks))
    if n_jobs == 1:
        done = [_demo_object(*task, t0=t0) for task in tasks]
    else:
        # spawned workers (fresh interpreters): no torch, renderer or thread state is inherited;
        # perf_counter is system-wide on the platforms we run on, so the workers' timestamps
        # count from t0 too
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx) as pool:
            done = list(pool.map(_demo_object, *zip(*tasks), [t0] * len(tasks)))
    evaluations = [ev for ev, _, _ in done]
    figures = [(ev.object_name, b, t) for ev, b, t in done]
    wall = time.perf_counter() - t0

    table = rows_table(evaluations)
    report.text(
        "A non-symmetric object (box) and a symmetric one (block, 8 indistinguishable orientations), "
        f"{n_videos} held-out videos of {n_frames} frames each with one occlusion event, and {n_videos} "
        "validation videos of other seeds. Per-frame distributions come from the paper's Bingham Regression "
        "(box) and Learned Comparison histogram (block) on a small base pose estimator trained here. "
        + ROWS_TEXT + " " + METRICS_TEXT + (" **Tiny run: the numbers are meaningless.**" if tiny else ""))
    report.table(table)
    report.text(READING_TEXT + " " + differences_text(evaluations))
    for name, beliefs, tracking in figures:
        report.figure(beliefs, f"{name}: per-frame and fused beliefs at one frame (Mollweide view)")
        report.figure(tracking, f"{name}: error and log-likelihood over time on the first held-out video")
    report.results = {
        "tiny": tiny, "frames": n_frames, "videos": n_videos, "validation_videos": n_videos, "seed": seed,
        "wall_time_s": wall, "jobs": n_jobs,
        "objects": {ev.object_name: {"method": ev.method, "base_estimator": ev.info, "rows": ev.rows,
                                     "differences": ev.differences} for ev in evaluations},
    }
    path = report.write()
    print(table)
    print(differences_text(evaluations))
    print(f"demo finished in {wall:.0f} s; report: {path}; figures: {report.figure_dir}")
    return report.results
