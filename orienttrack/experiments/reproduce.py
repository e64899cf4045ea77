"""``orienttrack reproduce``: the paper's evaluation on orienttrack's synthetic world.

For every object of a profile (grouped, like the paper, into non-symmetric and symmetric
objects) the pipeline

1. renders training, estimator-fitting and test images (:func:`orienttrack.data.make_dataset`);
2. trains the base pose estimator (:func:`.pipeline.base_estimator`, cached) to convergence
   on held-out images and records its point-estimate error;
3. fits every estimator of the paper (:data:`.components.PAPER_METHODS`, plus the marked
   additions) on the base estimator's outputs, as the paper trains them: the training frames
   resampled to a uniform coverage of a coarse grid (about 26 degrees, ``so3_grid(1)`` in the
   full profile), the losses and every histogram method on the full grid
   (``so3_grid(2)``, 3,240 vertices, in the full profile); neural estimators stop on
   validation patience or a maximum of epochs, never on wall clock unless a budget is asked for;
4. evaluates every method on the test images (:func:`orienttrack.metrics.evaluate`): clipped
   log-likelihood of the truth, symmetric angular error of the mode and its AUC, ADD / ADD-S
   AUC of the mode, confidence filtering and HDR calibration;
5. runs the filters over a rendered video of the first non-symmetric and the first
   symmetric object (:mod:`.tracking`);
6. writes a report folder: ``report.md`` (tables laid out like the paper's, a point-by-point
   comparison with the paper's claims), ``figures/`` and ``results.json`` (every number).

Objects run ``jobs`` at a time (default 2), one spawned process each; every object has its
own seeds, so the numbers do not depend on ``jobs``.

Profiles: ``quick`` (four objects, one seed, 4,800 training images of 40 px; under ten minutes
on two CPU cores with every cache cold; coarser grids and narrower networks, listed in the
report's deviations), ``full``
(all ten objects, three seeds with mean and standard error, 48-pixel images, the paper's grids;
about a day on two cores, dominated by the learned comparison on 3,240 vertices, about 100 s
per epoch and object on one core: ``device="cuda"`` is the practical way) and ``tiny`` (a smoke test of the pipeline in about two minutes; its
numbers are meaningless). The report lists every departure from the paper with its reason.

No number is made up: if torch or matplotlib is missing the run stops before any work,
naming it (:class:`~orienttrack.errors.MissingDependencyError`, :func:`preflight`).
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import data, grids, learn, metrics
from ..errors import missing_dependency
from ..learn.resampling import resample_uniform_coverage
from .components import PAPER_METHODS, get_method
from .pipeline import (BaseEstimatorSettings, Progress, base_estimator, estimator_inputs, evaluate_method,
                       fit_method, grid_features, predict_method, scene_settings, torch_threads)
from .report import Report, markdown_table
from .reproduce_claims import PAPER_CLAIMS, THRESHOLD_TOLERANCE_DEG
from .reproduce_profiles import (ABLATION_LONG, FILTERING_THRESHOLDS, PROFILES, TABLE1_ORDER, Profile, deviations,
                                 method_options)
from .reproduce_report import write_report
from .tracking import default_method, track_video

__all__ = ["Profile", "PROFILES", "ObjectResult", "preflight", "method_options", "run_object", "run_reproduce",
           "PAPER_CLAIMS", "TABLE1_ORDER", "FILTERING_THRESHOLDS", "THRESHOLD_TOLERANCE_DEG", "deviations"]


def preflight(methods) -> None:
    """Load the optional dependencies a run needs before it does any work.

    torch (the base pose estimator and every method's estimator class, loaded through
    :meth:`.components.Method.load`) and matplotlib (the report's figures).

    Raises
    ------
    MissingDependencyError
        Naming the first missing package and what needs it.
    """
    for m in methods:
        m.load()
    with missing_dependency("orienttrack reproduce (the report's figures)"):
        import matplotlib  # noqa: F401


@dataclass
class ObjectResult:
    """Everything measured on one object.

    Attributes
    ----------
    name : str
    group : str
        ``"non-symmetric"`` or ``"symmetric"``.
    base : dict
        Base estimator information and its point-estimate error on the test images.
    methods : dict
        ``method key -> MethodResult``.
    fitted : dict
        ``method key -> fitted estimator`` (kept for the tracking section and figures).
    net : PoseNet
    grid_features_eval : GridFeatures or None
    test : EstimatorInputs
    time_s : float
        Wall time of :func:`run_object`, seconds.
    cpu_time_s : float
        Processor time of :func:`run_object` (all threads of its process), seconds.
    seed : int
        The seed this object's base estimator and data were made with.
    ablations : dict
        Extra fits that explain the orderings (Bingham Regression trained longer, :data:`.reproduce_profiles.ABLATION_LONG`).
    """

    name: str
    group: str
    base: dict
    methods: dict = field(default_factory=dict)
    fitted: dict = field(default_factory=dict)
    net: object = None
    grid_features_eval: object = None
    test: object = None
    time_s: float = 0.0
    cpu_time_s: float = 0.0
    seed: int = 0
    ablations: dict = field(default_factory=dict)


def run_object(name: str, group: str, profile: Profile, methods, *, seed: int = 0, cache: bool = True,
               progress: Progress | None = None, device=None) -> ObjectResult:
    """Train the base estimator, fit and evaluate every method on one object.

    The fitting images are split 80% / 20% into training and validation frames; the training
    frames are resampled to a uniform coverage of ``so3_grid(profile.resample_grid_level)``
    (the paper's scheme); every histogram method works on ``so3_grid(profile.eval_grid_level)``.
    """
    log = progress or Progress(False)
    obj = data.get_object(name)
    t0, cpu0 = time.perf_counter(), time.process_time()
    base = BaseEstimatorSettings(**{**profile.base.as_dict(), "seed": seed})
    net, info = base_estimator(name, base, cache=cache, progress=log, device=device)
    size = base.image_size
    log(f"{name}: rendering {profile.n_fit} fitting and {profile.n_test} test images")
    scene = scene_settings(base.scene)
    fit_ds = data.make_dataset(name, profile.n_fit, seed=seed + 1, size=size, progress=False, cache=cache,
                               settings=scene)
    test_ds = data.make_dataset(name, profile.n_test, seed=seed + 2, size=size, progress=False, cache=cache,
                                settings=scene)
    fit_rec = estimator_inputs(net, fit_ds.images, fit_ds.quaternions, mc_dropout=profile.mc_dropout, seed=seed)
    test = estimator_inputs(net, test_ds.images, test_ds.quaternions, mc_dropout=profile.mc_dropout, seed=seed + 1)
    n_val = max(1, len(fit_rec) // 5)
    train, val = fit_rec[: len(fit_rec) - n_val], fit_rec[len(fit_rec) - n_val:]
    train = resample_uniform_coverage(train, grids.so3_grid(profile.resample_grid_level), seed=seed)
    point_err = np.degrees(metrics.symmetric_angular_error(test.point, test.truth, obj))
    info = {**info, "test_point_error_median_deg": float(np.median(point_err)),
            "test_point_error_mean_deg": float(np.mean(point_err)),
            "test_point_acc30": float(np.mean(point_err < 30))}
    log(f"{name}: base estimator median error {info['test_point_error_median_deg']:.1f} deg on the test images "
        f"({info['epochs']} epochs, stopped by {info['stopped_by']})")
    gf_eval = None
    if any(m.needs_grid_features for m in methods):
        log(f"{name}: rendering so3_grid({profile.eval_grid_level})")
        gf_eval = grid_features(net, name, profile.eval_grid_level, size)
    res = ObjectResult(name, group, info, net=net, grid_features_eval=gf_eval, test=test, seed=seed)
    for m in methods:
        est, fit_time = fit_method(m, train, val, grid_features_train=gf_eval, time_budget_s=profile.fit_budget_s,
                                   epochs=profile.epochs, seed=seed, options=method_options(m, profile, device))
        r = evaluate_method(m, est, test, obj, grid_features_eval=gf_eval, hdr_samples=profile.hdr_samples,
                            fit_time_s=fit_time, seed=seed)
        res.methods[m.key] = r
        res.fitted[m.key] = est
        log(f"{name}: {m.long_label:<22} loglik {r.summary['mean_log_likelihood']:7.2f}  "
            f"mode err {r.summary['median_mode_error_deg']:6.1f} deg  (fit {fit_time:.1f} s, "
            f"{r.summary['epochs']} epochs, {r.summary['stopped_by']})")
    if "bingham_regression" in res.fitted:
        res.ablations = _training_ablation(train, val, test, profile, seed, device)
        log(f"{name}: ablation, Bingham Regression trained longer (lr 3e-4, patience 20): loglik "
            f"{res.ablations['bingham_regression_long']['mean_log_likelihood']:.2f}")
    res.time_s = time.perf_counter() - t0
    res.cpu_time_s = time.process_time() - cpu0
    return res


def _training_ablation(train, val, test, profile: Profile, seed: int, device=None) -> dict:
    """Bingham Regression trained longer (:data:`ABLATION_LONG`, up to 3x the epochs)."""
    est = learn.IsotropicBinghamRegression(**ABLATION_LONG, **({"device": device} if device is not None else {}))
    est.fit(train, val, epochs=3 * profile.epochs, seed=seed, progress=False,
            time_budget_s=profile.fit_budget_s)
    return {"bingham_regression_long": {"mean_log_likelihood": est.mean_log_likelihood(test),
                                        **est.training_summary(), **ABLATION_LONG}}



def _tracking_picks(tasks) -> set:
    """Indices of the tasks whose object is filmed: the first of each group in the first seed."""
    picks = set()
    first_seed = tasks[0][2] if tasks else None
    for group in ("non-symmetric", "symmetric"):
        for i, (_, g, sd) in enumerate(tasks):
            if g == group and sd == first_seed:
                picks.add(i)
                break
    return picks


def _track_object(r: ObjectResult, profile: Profile, seed: int, cache: bool, log: Progress):
    """The filters over one rendered video of an object (``None`` if its default method was not fitted)."""
    obj = data.get_object(r.name)
    key = default_method(obj)
    if key not in r.fitted:
        return None
    method = get_method(key)
    log(f"{r.name}: rendering a {profile.video_frames}-frame video for the filters")
    video = data.make_video(r.name, n_frames=profile.video_frames, seed=seed + 100, size=profile.base.image_size,
                            occlusion_events=1 if profile.video_frames >= 20 else 0,
                            settings=scene_settings(profile.base.scene), cache=cache)
    rec = estimator_inputs(r.net, video.frames, mc_dropout=0, seed=seed)
    dists = predict_method(method, r.fitted[key], rec, grid_features_eval=r.grid_features_eval)
    return track_video(video, dists, obj, method=key, settings=profile.tracking, seed=seed, progress=log)


def _object_task(name, group, profile, seed, track_seed, cache, progress, device, threads, t0):
    """One object of a run, in this process or a worker: ``(ObjectResult, tracking result or None)``.

    ``track_seed`` is the run's seed when the object is filmed for the tracking section, else
    ``None``; ``t0`` makes a worker's timestamps count from the start of the run.
    """
    with torch_threads(threads):
        log = Progress(progress)
        log.t0 = t0
        res = run_object(name, group, profile, list(PAPER_METHODS), seed=seed, cache=cache, progress=log,
                         device=device)
        tracked = None
        if track_seed is not None and profile.video_frames > 0:
            tracked = _track_object(res, profile, track_seed, cache, log)
    return res, tracked


#: Seeds of a profile's runs are ``seed + SEED_STRIDE * offset``, so their data never overlap
#: (each run uses ``seed``, ``seed + 1`` and ``seed + 2`` for its images).
SEED_STRIDE = 1000


def run_reproduce(profile: str = "quick", out=None, objects=None, seed: int = 0, progress: bool = True,
                  cache: bool = True, threads: int | None = 1, seeds: int | None = None, device=None,
                  jobs: int = 2) -> dict:
    """Run the paper's evaluation on the synthetic world and write the report folder.

    Parameters
    ----------
    profile : {"quick", "full", "tiny"}
    out : path, optional
        Report folder (default ``./orienttrack-report`` or ``./orienttrack-report-<profile>``).
    objects : sequence of str, optional
        Override the profile's objects (grouped by their symmetry).
    seed : int
        First seed; run ``i`` uses ``seed + 1000 i``.
    progress : bool
    cache : bool
    threads : int or None
        Torch intra-op threads (:func:`~.pipeline.torch_threads`; default 1).
    seeds : int, optional
        Number of seeds (default the profile's: 1 for quick and tiny, 3 for full).
    device : str, optional
        Torch device of the base estimator and the neural estimators (default the CPU).
    jobs : int
        Objects evaluated at once, one spawned process each (default 2, for two cores; 1 runs
        them one after the other in this process). Every object has its own seeds and data, so
        the numbers do not depend on ``jobs``; with ``device="cuda"`` the workers share the GPU.

    Returns
    -------
    dict
        The contents of ``results.json``.
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1):
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive int, got {jobs!r}")
    with torch_threads(threads):
        return _run_reproduce(profile, out, objects, seed, progress, cache, seeds, device, jobs, threads)


def _run_reproduce(profile, out, objects, seed, progress, cache, n_seeds, device, jobs, threads) -> dict:
    prof = PROFILES[profile]
    if n_seeds is not None:
        prof = Profile(**{**prof.__dict__, "seeds": tuple(range(n_seeds))})
    if objects:
        nonsym, sym_ = [], []
        for name in objects:
            o = data.get_object(name)
            (nonsym if getattr(o.symmetry, "order", None) == 1 else sym_).append(o.name)
        prof = Profile(**{**prof.__dict__, "non_symmetric": tuple(nonsym), "symmetric": tuple(sym_)})
    out = Path(out) if out is not None else Path("orienttrack-report" + ("" if profile == "full" else f"-{profile}"))
    methods = list(PAPER_METHODS)
    log = Progress(progress)
    preflight(methods)
    log(f"reproduce ({prof.name}): {len(prof.objects)} objects x {len(methods)} methods x {len(prof.seeds)} seeds; "
        f"report -> {out}")
    t0 = time.perf_counter()
    tasks = [(name, group, seed + SEED_STRIDE * int(offset)) for offset in prof.seeds
             for group, names in (("non-symmetric", prof.non_symmetric), ("symmetric", prof.symmetric))
             for name in names]
    picks = _tracking_picks(tasks)
    args = [(name, group, prof, sd, seed if i in picks else None, cache, progress, device, threads, t0)
            for i, (name, group, sd) in enumerate(tasks)]
    n_jobs = min(int(jobs), len(args))
    if n_jobs <= 1:
        done = [_object_task(*a) for a in args]
    else:
        # spawned workers (fresh interpreters): no torch, renderer or thread state is inherited;
        # the largest objects are not known in advance, so the pool hands out one at a time
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx) as pool:
            done = list(pool.map(_object_task, *zip(*args)))
    results = [r for r, _ in done]
    tracking_results = [done[i][1] for i in sorted(picks, key=lambda i: tasks[i][1] != "non-symmetric")
                        if done[i][1] is not None]
    wall = time.perf_counter() - t0
    report = Report(out, f"orienttrack reproduce: the paper's evaluation on synthetic objects ({prof.name})")
    write_report(report, prof, results, methods, tracking_results, seed, wall)
    path = report.write()
    ll = report.results["grouped"]["mean_log_likelihood"]
    label = {m.key: m.label for m in methods}
    print(markdown_table(["group"] + [label[m.key] for m in methods],
                         [[g] + [ll[g][m.key] for m in methods] for g in ll]))
    print(f"reproduce ({prof.name}) finished in {wall / 60:.1f} min; report: {path}")
    return report.results
