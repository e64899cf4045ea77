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

Profiles: ``quick`` (four objects, one seed, about ten minutes on two CPU cores with a warm
data cache; coarser grids and narrower networks, listed in the report's deviations), ``full``
(all ten objects, three seeds with mean and standard error, 48-pixel images, the paper's grids;
about a day on two cores, dominated by the learned comparison on 3,240 vertices, about 100 s
per epoch and object on one core: ``device="cuda"`` is the practical way) and ``tiny`` (a smoke test of the pipeline in about two minutes; its
numbers are meaningless). The report lists every departure from the paper with its reason.

No number is made up: if a part of the library is missing the run stops before any work,
naming it (:class:`.components.MissingComponentError`).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import data, grids, metrics
from ..learn.resampling import resample_uniform_coverage
from .components import FILTERS, PAPER_METHODS, get_method, require
from .figures import filtering_figure, grouped_bar_figure, heatmap_figure
from .pipeline import (BaseEstimatorSettings, Progress, base_estimator, estimator_inputs, evaluate_method,
                       fit_method, grid_features, scene_settings, torch_threads)
from .report import Report, markdown_table, score_table
from .tracking import TrackingSettings, default_method, track_video, tracking_figure, tracking_table

__all__ = ["Profile", "PROFILES", "ObjectResult", "preflight", "method_options", "run_object", "run_reproduce",
           "PAPER_CLAIMS", "TABLE1_ORDER", "FILTERING_THRESHOLDS", "THRESHOLD_TOLERANCE_DEG", "deviations"]


@dataclass(frozen=True)
class Profile:
    """Sizes of one reproduction run.

    Attributes
    ----------
    name : str
    non_symmetric, symmetric : tuple of str
        Object names of the two groups.
    base : BaseEstimatorSettings
        Base pose estimator training (to convergence on held-out images).
    n_fit : int
        Images on which the distribution estimators are fitted (80%) and validated (20%).
    n_test : int
        Test images per object.
    epochs : int
        Maximum epochs of the neural estimators.
    patience : int
        Epochs without a better validation log-likelihood after which a neural estimator stops.
    mc_dropout : int
        MC-dropout passes per image (the paper uses 50).
    resample_grid_level : int
        The coarse grid ``so3_grid(level)`` on which the training frames are resampled to a
        uniform coverage (:func:`~orienttrack.learn.resample_uniform_coverage`; the paper's
        is about 26 degrees, level 1). It chooses the training frames only.
    eval_grid_level : int
        The grid of every histogram method: the comparison's loss sums over it, histogram
        regression and the confusion matrix predict on it, and all are evaluated on it (the
        paper's scheme, level 2 as the paper's).
    comparison_hidden, histogram_hidden : int
        Hidden widths of the learned comparison and of histogram regression (the paper: 4096).
    hdr_samples : int
        Draws per distribution for the HDR coverage.
    video_frames : int
        Length of the tracking videos (0 skips the tracking section).
    tracking : TrackingSettings
    expected_minutes : float
        Stated wall time on two CPU cores (a guide, not a guarantee).
    seeds : tuple of int
        Offsets added to the run's seed; each trains its own base estimators on its own data,
        and the report gives the mean and standard error over them.
    fit_budget_s : float, optional
        Explicit opt-in wall-clock budget of each neural estimator (default none).
    """

    name: str
    non_symmetric: tuple
    symmetric: tuple
    base: BaseEstimatorSettings
    n_fit: int
    n_test: int
    epochs: int
    patience: int
    mc_dropout: int
    resample_grid_level: int
    eval_grid_level: int
    comparison_hidden: int
    histogram_hidden: int
    hdr_samples: int
    video_frames: int
    tracking: TrackingSettings
    expected_minutes: float
    seeds: tuple = (0,)
    fit_budget_s: float | None = None

    @property
    def objects(self) -> tuple:
        """Non-symmetric objects, then symmetric ones."""
        return tuple(self.non_symmetric) + tuple(self.symmetric)


PROFILES = {
    "tiny": Profile("tiny", ("mug",), ("block",),
                    BaseEstimatorSettings(n_train=96, image_size=32, epochs=2, width=8, feature_dim=32, patience=None),
                    n_fit=120, n_test=40, epochs=3, patience=2, mc_dropout=8, resample_grid_level=0,
                    eval_grid_level=1, comparison_hidden=32, histogram_hidden=32, hdr_samples=30, video_frames=8,
                    tracking=TrackingSettings(histogram_level=1, n_particles=200, hdr_samples=30),
                    expected_minutes=1.5),
    "quick": Profile("quick", ("mug", "box"), ("block", "can"),
                     BaseEstimatorSettings(n_train=2400, image_size=32, epochs=20, patience=6, width=16,
                                           feature_dim=128, scene="simple", residual=True),
                     n_fit=800, n_test=200, epochs=60, patience=6, mc_dropout=20, resample_grid_level=0,
                     eval_grid_level=1, comparison_hidden=128, histogram_hidden=256, hdr_samples=100,
                     video_frames=40,
                     tracking=TrackingSettings(histogram_level=1, n_particles=1000, hdr_samples=100,
                                               likelihood_power=0.1),
                     expected_minutes=10.0),
    "full": Profile("full", ("mug", "box"),
                    ("block", "can", "bowl", "tetrahedron", "cube", "icosahedron", "cone", "cylinder"),
                    BaseEstimatorSettings(n_train=6000, image_size=48, epochs=60, patience=6, width=16,
                                          feature_dim=256, scene="simple", residual=True),
                    n_fit=2000, n_test=500, epochs=100, patience=10, mc_dropout=50, resample_grid_level=1,
                    eval_grid_level=2, comparison_hidden=256, histogram_hidden=256, hdr_samples=300,
                    video_frames=100,
                    tracking=TrackingSettings(histogram_level=2, n_particles=2000, hdr_samples=300,
                                              likelihood_power=0.1),
                    expected_minutes=1500.0, seeds=(0, 1, 2)),
}
"""Named profiles of :func:`run_reproduce`."""

#: Column order of the paper's Table I (its two methods first, then the baselines).
TABLE1_ORDER = ("bingham_regression", "comparison", "fixed_bingham", "bingham_mixture", "dropout", "confusion",
                "cosine", "full_bingham", "histogram_regression", "cosine_tempered")

#: Confidence-filtering thresholds of the paper's Table III, by (method, group).
FILTERING_THRESHOLDS = {
    ("comparison", "non-symmetric"): (None, 1.0, 10.0, 50.0, 100.0, 200.0),
    ("bingham_regression", "non-symmetric"): (None, 1.0, 50.0, 250.0, 1e3, 2e3),
    ("comparison", "symmetric"): (None, 1.0, 2.0, 5.0, 15.0),
    ("bingham_regression", "symmetric"): (None, 1.0, 2.0, 5.0, 15.0),
}

#: Log-likelihood differences below this are reported as ties in the comparison with the paper.
_MARGIN = 0.1

#: The paper's claims checked by the report (its words, shortened).
PAPER_CLAIMS = {
    "uniform": "A uniform distribution obtains a log-likelihood of -2.29.",
    "bingham_nonsym": "Isotropic Bingham Regression performs best for non-symmetric objects "
                      "(DenseFusion features; with PoseCNN features MC-Dropout is best, Bingham Regression "
                      "close).",
    "comparison_sym": "The Learned Comparison histogram has the best log-likelihood for symmetric objects "
                      "(PoseCNN features).",
    "comparison_all": "Overall, the Learned Comparison method best captures the uncertainty across all objects "
                      "(PoseCNN features: 1.74, best in the All row).",
    "sym_lower": "Log-likelihoods of symmetric objects are lower than those of non-symmetric objects.",
    "below_uniform": "Some distributions perform worse than the uniform distribution (over-confident, "
                     "concentrated on a wrong mode).",
    "full_vs_iso": "Full Bingham Regression performs similarly to the isotropic version, with little benefit.",
    "comparison_vs_regression": "Direct Histogram Regression is significantly worse than the Learned Comparison.",
    "thresholds": "Raising the likelihood threshold lowers the angular error of the kept estimates, at an "
                  "increasing rejection rate (Table III).",
    "learned_vs_fixed": "Image-dependent uncertainty (Bingham Regression) does significantly better than one "
                        "fixed concentration for all images (Fixed Bingham).",
    "bingham_family": "On non-symmetric objects Bingham Regression is the best of the Bingham-based methods "
                      "(DenseFusion features).",
    "comparison_vs_confusion": "On symmetric objects the Learned Comparison beats the Confusion Matrix.",
    "comparison_vs_cosine": "Learning the comparison function beats the cosine distance it replaces (the "
                            "paper's ablation), on symmetric objects.",
}


def preflight(methods, filters, need_tracking: bool) -> None:
    """Import every part the run needs; raise :class:`MissingComponentError` naming the first missing one."""
    require("orienttrack.data:make_dataset", "orienttrack reproduce (the training and test images)")
    require("orienttrack.data:render_grid", "orienttrack reproduce (the comparison methods' grid renders)")
    require("orienttrack.data.pose_net:train_pose_net", "orienttrack reproduce (the base pose estimator)")
    require("orienttrack.learn.record:EstimatorInputs", "orienttrack reproduce (the estimators' inputs)")
    for m in methods:
        m.load()
    require("orienttrack.plot:axis_angle_heatmap", "orienttrack reproduce (the heat-map figures)")
    if need_tracking:
        require("orienttrack.data:make_video", "the tracking section of orienttrack reproduce")
        for f in filters:
            f.load()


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
    seed : int
        The seed this object's base estimator and data were made with.
    ablations : dict
        Extra fits that explain the orderings (:func:`_training_ablation`).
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
    seed: int = 0
    ablations: dict = field(default_factory=dict)


def method_options(method, profile: Profile, device=None) -> dict:
    """Constructor arguments of one method under a profile (grids, widths, patience, device)."""
    opts = {}
    if method.neural:
        opts["patience"] = profile.patience
        if device is not None:
            opts["device"] = device
    if method.key == "comparison":
        opts["hidden"] = profile.comparison_hidden
    elif method.key == "histogram_regression":
        opts["hidden"] = profile.histogram_hidden
        opts["grid"] = grids.so3_grid(profile.eval_grid_level)
    elif method.key == "confusion":
        opts["grid"] = grids.so3_grid(profile.eval_grid_level)
    return opts


def run_object(name: str, group: str, profile: Profile, methods, *, seed: int = 0, cache: bool = True,
               progress: Progress | None = None, device=None) -> ObjectResult:
    """Train the base estimator, fit and evaluate every method on one object.

    The fitting images are split 80% / 20% into training and validation frames; the training
    frames are resampled to a uniform coverage of ``so3_grid(profile.resample_grid_level)``
    (the paper's scheme); every histogram method works on ``so3_grid(profile.eval_grid_level)``.
    """
    log = progress or Progress(False)
    obj = data.get_object(name)
    t0 = time.perf_counter()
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
    return res


#: The ablation of :func:`_training_ablation`: Bingham Regression with a lower learning rate and
#: a longer patience, to tell under-training from what an isotropic Bingham cannot represent.
ABLATION_LONG = {"lr": 3e-4, "patience": 20}


def _training_ablation(train, val, test, profile: Profile, seed: int, device=None) -> dict:
    """Bingham Regression trained longer (:data:`ABLATION_LONG`, up to 3x the epochs)."""
    cls = require("orienttrack.learn.bingham_regression:IsotropicBinghamRegression", "the training ablation")
    est = cls(**ABLATION_LONG, **({"device": device} if device is not None else {}))
    est.fit(train, val, epochs=3 * profile.epochs, seed=seed, progress=False,
            time_budget_s=profile.fit_budget_s)
    return {"bingham_regression_long": {"mean_log_likelihood": est.mean_log_likelihood(test),
                                        **est.training_summary(), **ABLATION_LONG}}


# ------------------------------------------------------------------ aggregation


def _pooled(results, group: str | None, key: str, attr: str) -> np.ndarray:
    arrays = [getattr(r.methods[key].evaluation, attr) for r in results
              if (group is None or r.group == group) and key in r.methods]
    return np.concatenate(arrays) if arrays else np.zeros(0)


def _group_mean_loglik(results, group, key, field: str = "mean_log_likelihood") -> float:
    """Mean over objects of the per-object mean log-likelihood (the paper averages per object)."""
    vals = [r.methods[key].summary[field] for r in results
            if (group is None or r.group == group) and key in r.methods]
    return float(np.mean(vals)) if vals else float("nan")


def _seed_tables(results, groups, keys, field: str = "mean_log_likelihood") -> list:
    """One ``{group: {key: group mean}}`` table per seed, in seed order."""
    seeds = sorted({r.seed for r in results})
    return [{g: {k: _group_mean_loglik([r for r in results if r.seed == sd], gk, k, field) for k in keys}
             for g, gk in groups} for sd in seeds]


def _mean_se(tables: list) -> tuple[dict, dict]:
    """Mean and standard error (``std / sqrt(n)``, NaN for one seed) over per-seed tables."""
    mean, se = {}, {}
    for g in tables[0]:
        mean[g], se[g] = {}, {}
        for k in tables[0][g]:
            v = np.array([t[g][k] for t in tables], dtype=np.float64)
            mean[g][k] = float(np.mean(v))
            se[g][k] = float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
    return mean, se


def _group_auc(results, group, key, attr: str, max_threshold: float) -> float:
    e = _pooled(results, group, key, attr)
    return 100.0 * metrics.auc(e, max_threshold) if e.size else float("nan")


def _distance_pooled(results, group, key) -> np.ndarray:
    parts = []
    for r in results:
        if (group is None or r.group == group) and key in r.methods:
            ev = r.methods[key].evaluation
            parts.append(ev.add_s if ev.symmetric else ev.add)
    return np.concatenate(parts) if parts else np.zeros(0)


def _filtering(results, group, key, multiples):
    """Confidence filtering over the pooled test frames of a group (point estimate errors)."""
    ld, ang, dist = [], [], []
    for r in results:
        if r.group != group or key not in r.methods:
            continue
        ev = r.methods[key].evaluation
        obj = data.get_object(r.name)
        ld.append(ev.point_log_density)
        ang.append(np.degrees(ev.point_error))
        d = (metrics.add_s if ev.symmetric else metrics.add)(r.test.point, r.test.truth, obj)
        dist.append(d)
    if not ld:
        return []
    return metrics.confidence_filtering(np.concatenate(ld), {"angle_deg": np.concatenate(ang),
                                                             "distance_m": np.concatenate(dist)}, multiples)


#: A confidence-filtering curve counts as falling if no step up a threshold raises the error of
#: the kept estimates by more than this many degrees (and the last kept row is below the first).
THRESHOLD_TOLERANCE_DEG = 1.0

#: Bingham Regression must beat the fixed Bingham by this many nats on non-symmetric objects.
LEARNED_VS_FIXED_NATS = 0.3


def _usable_rows(rows):
    """Confidence-filtering rows that keep a usable sample: at least 10 frames and 5% of them."""
    n = rows[0].kept if rows and rows[0].multiple is None else max((r.kept for r in rows), default=0)
    return [r for r in rows if r.kept >= max(10, 0.05 * n)]


def _monotone(errors, tol: float) -> bool:
    """True when no step raises the error by more than ``tol`` and the last is below the first."""
    e = [float(x) for x in errors]
    return len(e) >= 2 and all(b <= a + tol for a, b in zip(e, e[1:])) and e[-1] < e[0]


def _claims(tables: dict, filtering: dict, methods, per_seed: list | None = None) -> list:
    """Point-by-point comparison with the paper: list of dicts (id, paper, here, verdict, counted, every_seed).

    ``tables["loglik_grouped"]`` holds the (seed-mean) group log-likelihoods; ``per_seed`` the
    same table for every seed, from which ``every_seed`` says whether an ordering claim holds
    in each seed (``None`` for a single seed or a claim that is not an ordering). A claim
    that is true by construction has ``counted=False`` and the verdict ``"by construction"``.
    """
    keys = [m.key for m in methods]
    ll = tables["loglik_grouped"]
    seeds = per_seed if per_seed and len(per_seed) > 1 else None
    out = []
    label = {m.key: m.long_label for m in methods}
    # rankings compare the paper's methods; additions (the tempered cosine) are shown, not ranked
    ranked = [m.key for m in methods if m.key != "uniform" and not getattr(m, "addition", False)]

    def order_of(row: dict):
        vals = {k: row[k] for k in ranked if k in row and np.isfinite(row[k])}
        return sorted(vals, key=lambda k: -vals[k])

    def add(cid, here, verdict, counted=True, holds=None):
        every = None if holds is None or seeds is None else bool(all(holds(t) for t in seeds))
        if every is not None:
            here = here + (" Holds in every seed." if every else
                           f" Holds in {sum(bool(holds(t)) for t in seeds)} of {len(seeds)} seeds.")
        out.append({"id": cid, "paper": PAPER_CLAIMS[cid], "here": here, "verdict": verdict, "counted": counted,
                    "every_seed": every})

    if "uniform" in keys:
        u = ll["All"]["uniform"]
        add("uniform", f"Uniform mean log-likelihood {u:.4f} (exactly -log(pi^2) = -2.2895).",
            "by construction" if abs(u - metrics.LOG_UNIFORM_DENSITY) < 1e-9 else "differs", counted=False)
    for cid, group, key in (("bingham_nonsym", "Non-Symmetric", "bingham_regression"),
                            ("comparison_sym", "Symmetric", "comparison"),
                            ("comparison_all", "All", "comparison")):
        if key not in keys or group not in ll:
            continue
        order = order_of(ll[group])
        rank = order.index(key) + 1 if key in order else None
        best = order[0] if order else None
        here = (f"{label[key]} ranks {rank} of {len(order)} in the {group} row "
                f"({ll[group][key]:.2f}); best is {label.get(best, best)} ({ll[group][best]:.2f}).")
        add(cid, here, "agrees" if rank == 1 else ("partly (second)" if rank == 2 else "differs"),
            holds=lambda t, g=group, k=key: (order_of(t[g]) or [None])[0] == k)
    if "Non-Symmetric" in ll and {"bingham_regression", "fixed_bingham"} <= set(keys):
        d = ll["Non-Symmetric"]["bingham_regression"] - ll["Non-Symmetric"]["fixed_bingham"]
        add("learned_vs_fixed", f"Bingham Regression minus Fixed Bingham, Non-Symmetric row: {d:+.2f} nats "
                                f"(target here: at least +{LEARNED_VS_FIXED_NATS:g}).",
            "agrees" if d >= LEARNED_VS_FIXED_NATS else ("partly (better, by less)" if d > 0 else "differs"),
            holds=lambda t: t["Non-Symmetric"]["bingham_regression"] > t["Non-Symmetric"]["fixed_bingham"])
        family = [m.key for m in methods if m.family == "bingham" and m.key in ranked]
        fam = {k: ll["Non-Symmetric"][k] for k in family if np.isfinite(ll["Non-Symmetric"][k])}
        top = max(fam, key=fam.get) if fam else None
        add("bingham_family", f"Best of the Bingham family on non-symmetric objects: {label.get(top, top)} "
                              f"({fam.get(top, float('nan')):.2f}).",
            "agrees" if top == "bingham_regression" else "differs",
            holds=lambda t: max(family, key=lambda k: t["Non-Symmetric"][k]) == "bingham_regression")
    for cid, other in (("comparison_vs_confusion", "confusion"), ("comparison_vs_cosine", "cosine")):
        if "Symmetric" in ll and {"comparison", other} <= set(keys):
            d = ll["Symmetric"]["comparison"] - ll["Symmetric"][other]
            add(cid, f"Learned Comparison minus {label[other]}, Symmetric row: {d:+.2f}.",
                "agrees" if d > _MARGIN else ("differs" if d < -_MARGIN else f"inconclusive (within {_MARGIN:g})"),
                holds=lambda t, o=other: t["Symmetric"]["comparison"] > t["Symmetric"][o])
    if "Non-Symmetric" in ll and "Symmetric" in ll:
        cand = [k for k in ranked if k in keys]
        lower = [k for k in cand if ll["Symmetric"][k] < ll["Non-Symmetric"][k]]
        add("sym_lower", f"{len(lower)} of {len(cand)} methods score lower on symmetric objects "
                         f"({', '.join(label[k] for k in cand if k not in lower) or 'none'} do not).",
            "agrees" if len(lower) == len(cand) else ("mostly" if len(lower) >= len(cand) / 2 else "differs"))
    below = [k for k in ranked if k in keys and ll["All"][k] < metrics.LOG_UNIFORM_DENSITY - _MARGIN]
    add("below_uniform", "Below uniform in the All row: " + (", ".join(f"{label[k]} ({ll['All'][k]:.2f})"
                                                                    for k in below) or "none") + ".",
        "agrees" if below else "differs (no method is below uniform)")
    if "full_bingham" in keys and "bingham_regression" in keys:
        d = ll["All"]["full_bingham"] - ll["All"]["bingham_regression"]
        add("full_vs_iso", f"Full minus isotropic Bingham Regression, All row: {d:+.2f}.",
            "agrees" if abs(d) < 0.5 else ("differs (full is better)" if d > 0 else "differs (full is worse)"))
    if "histogram_regression" in keys and "comparison" in keys:
        d = ll["All"]["comparison"] - ll["All"]["histogram_regression"]
        add("comparison_vs_regression", f"Learned Comparison minus Histogram Regression, All row: {d:+.2f}.",
            "agrees" if d > _MARGIN else ("differs" if d < -_MARGIN else f"inconclusive (within {_MARGIN:g})"),
            holds=lambda t: t["All"]["comparison"] > t["All"]["histogram_regression"])
    curves = []
    for (key, group), rows in filtering.items():
        kept = _usable_rows(rows)
        if len(kept) < 2 or kept[-1].rejection == 0.0:
            continue
        errs = [r.errors["angle_deg"] for r in kept]
        curves.append((key, group, errs, kept[-1].multiple, 100 * kept[-1].rejection,
                       _monotone(errs, THRESHOLD_TOLERANCE_DEG)))
    if curves:
        falling = [c for c in curves if c[5]]
        here = "; ".join(f"{label[k]} ({g}): {e[0]:.1f} -> {e[-1]:.1f} deg at {m:g}x uniform, {rj:.1f}% rejected, "
                         + ("falls" if mono else "not monotone: " + " -> ".join(f"{x:.1f}" for x in e))
                         for k, g, e, m, rj, mono in curves)
        add("thresholds", here + f" (monotone: no step up by more than {THRESHOLD_TOLERANCE_DEG:g} deg).",
            "agrees" if len(falling) == len(curves) else ("partly" if falling else "differs"))
    elif filtering:
        add("thresholds", "No threshold rejected some estimates while keeping at least 5% (and 10) of them.",
            "inconclusive")
    return out


# ------------------------------------------------------------------ report


def _claims_markdown(claims) -> str:
    multi = any(c.get("every_seed") is not None for c in claims)
    rows = [[c["paper"], c["here"], c["verdict"] + ("" if c.get("counted", True) else " (not counted)")]
            + ([{True: "yes", False: "no", None: "-"}[c.get("every_seed")]] if multi else []) for c in claims]
    return markdown_table(["paper's claim", "here", "verdict"] + (["every seed"] if multi else []), rows)


def _claims_tally(claims) -> str:
    counted = [c for c in claims if c.get("counted", True)]
    agree = [c for c in counted if c["verdict"] == "agrees"]
    skipped = [c for c in claims if not c.get("counted", True)]
    return (f"Agreement in {len(agree)} of {len(counted)} counted claims"
            + (f"; {len(skipped)} claim true by construction is listed but not counted" if skipped else "") + ".")


#: Grid levels: vertices and the paper's name for them.
_GRID_NOTE = {0: "60 vertices", 1: "420 vertices, about 26 deg to the nearest vertex",
              2: "3,240 vertices, about 10 deg"}


def deviations(profile: Profile) -> list:
    """Every way a profile's run departs from the paper's experiment: ``(what, paper, here, reason)`` rows."""
    rows = [
        ("Data", "YCB-Video, real images of 21 objects", "synthetic renders of orienttrack's objects "
         f"({profile.base.scene} scenes)", "no data set is downloaded; the renderer gives exact ground truth and "
         "exact symmetries"),
        ("Base estimator", "PoseCNN / DenseFusion, pretrained", f"a small CNN ({'residual, ' if profile.base.residual else ''}"
         f"width {profile.base.width}, {profile.base.feature_dim} features{', augmented' if profile.base.augment else ''})"
         f" trained here on {profile.base.n_train} images of {profile.base.image_size} px to convergence",
         "CPU budget; one feature set is used for every method (the paper uses the DenseFusion local feature for "
         "Bingham Regression and the global one for the histograms)"),
        ("Learned comparison width", "4096 per hidden layer", str(profile.comparison_hidden),
         "CPU budget: the comparison runs its hidden layers on every (frame, vertex) pair; "
         "`benchmarks/bench_learn.py --device cuda` trains the 4096-wide network"),
        ("Histogram regression width", "4096 per hidden layer", str(profile.histogram_hidden), "CPU budget"),
    ]
    if profile.eval_grid_level != 2:
        rows.append(("Histogram grid", "Straub grid subdivided twice (3,885 vertices, about 10 deg)",
                     f"so3_grid({profile.eval_grid_level}) ({_GRID_NOTE.get(profile.eval_grid_level, '')}) for every "
                     "histogram method", "CPU budget: the comparison's loss sums over the whole grid"))
    else:
        rows.append(("Histogram grid", "Straub grid subdivided twice (3,885 vertices)",
                     "so3_grid(2) (3,240 vertices: the rotations of the subdivided 600-cell, antipodes merged)",
                     "the same construction counted as rotations"))
    if profile.resample_grid_level != 1:
        rows.append(("Resampling grid", "about 26 deg to the nearest bin centre",
                     f"so3_grid({profile.resample_grid_level}) ({_GRID_NOTE.get(profile.resample_grid_level, '')})",
                     "one level coarser than the histogram grid, as the paper's"))
    if profile.mc_dropout != 50:
        rows.append(("MC-dropout passes", "50", str(profile.mc_dropout), "CPU budget"))
    rows.append(("Tempered cosine (Cosine T*)", "not in the paper", "an added column: exp(cos / T), T fitted on "
                 "validation", "shows how much of the learned comparison's gain a single fitted temperature gives; "
                 "the paper's Cosine column is the raw cosine"))
    rows.append(("Training stop", "not stated", f"patience {profile.patience} epochs on the validation "
                 f"log-likelihood, at most {profile.epochs} epochs"
                 + (f", budget {profile.fit_budget_s:g} s" if profile.fit_budget_s is not None else ", no time budget"),
                 "convergence, not wall clock, decides"))
    if len(profile.seeds) == 1:
        rows.append(("Seeds", "one run", "one seed", "the quick profile; the full profile runs three"))
    return rows


def _write_report(report: Report, profile: Profile, results, methods, tracking_results, seed: int,
                  wall: float) -> None:
    keys = [m.key for m in methods]
    label = {m.key: m.label for m in methods}
    long_label = {m.key: m.long_label for m in methods}
    groups = [("Non-Symmetric", "non-symmetric"), ("Symmetric", "symmetric"), ("All", None)]
    groups = [(g, k) for g, k in groups if k is None or any(r.group == k for r in results)]
    seeds = sorted({r.seed for r in results})
    per_seed = _seed_tables(results, groups, keys)
    ll_grouped, ll_se = _mean_se(per_seed)
    ll_unclipped, ll_unclipped_se = _mean_se(_seed_tables(results, groups, keys, "mean_log_likelihood_unclipped"))
    ang_auc = {g: {k: _group_auc(results, gk, k, "mode_error", metrics.ANGLE_MAX_THRESHOLD) for k in keys}
               for g, gk in groups}
    dist_auc = {}
    for g, gk in groups:
        dist_auc[g] = {}
        for k in keys:
            e = _distance_pooled(results, gk, k)
            dist_auc[g][k] = 100.0 * metrics.add_auc(e) if e.size else float("nan")
    hdr = {g: {} for g, _ in groups}
    for g, gk in groups:
        for k in keys:
            ranks = [r.methods[k].evaluation.hdr.ranks for r in results
                     if (gk is None or r.group == gk) and k in r.methods and r.methods[k].evaluation.hdr is not None]
            if ranks:
                rr = np.concatenate(ranks)
                hdr[g][k] = [float(np.mean(rr < 0.5)), float(np.mean(rr < 0.9))]
            else:
                hdr[g][k] = [float("nan"), float("nan")]
    filtering = {}
    for (key, group), mult in FILTERING_THRESHOLDS.items():
        if key in keys and any(r.group == group for r in results):
            filtering[(key, group)] = _filtering(results, group, key, mult)
    tables = {"loglik_grouped": ll_grouped}
    claims = _claims(tables, filtering, methods, per_seed)
    multi = len(seeds) > 1
    spread = (f"mean ± standard error over {len(seeds)} seeds ({', '.join(map(str, seeds))})" if multi
              else f"one seed ({seeds[0]})")

    report.text(
        f"Profile **{profile.name}**: non-symmetric objects {', '.join(profile.non_symmetric)}; symmetric objects "
        f"{', '.join(profile.symmetric)}. Seeds {', '.join(str(sd) for sd in seeds)}. Wall time {wall / 60:.1f} min "
        f"on {platform.machine()} ({_cores()} cores) (stated for this profile: about "
        f"{profile.expected_minutes:g} min on 2 cores). Base estimator: {profile.base.n_train} images of "
        f"{profile.base.image_size} px ({profile.base.scene} scenes), at most {profile.base.epochs} epochs"
        + (f", patience {profile.base.patience} on held-out images" if profile.base.patience is not None else "")
        + f"; distribution estimators fitted on {profile.n_fit} further images (20% validation; the training "
        f"part resampled to a uniform coverage of so3_grid({profile.resample_grid_level})) and tested on "
        f"{profile.n_test} images per object; neural estimators stop after {profile.patience} epochs without a "
        f"better validation log-likelihood or after {profile.epochs} epochs"
        + (f" or {profile.fit_budget_s:g} s" if profile.fit_budget_s is not None else " (no time budget)")
        + f"; MC-dropout with {profile.mc_dropout} passes; every histogram method on "
        f"so3_grid({profile.eval_grid_level}) (the comparison's loss sums over all of it)."
        + (" **Tiny profile: a smoke test, the numbers are meaningless.**" if profile.name == "tiny" else ""))
    report.text("Densities are w.r.t. the rotation measure of volume pi^2 (uniform: 1/pi^2 = 0.101, log -2.29). "
                "Log-likelihoods are clipped at a density of 1e-6, as in the paper (the unclipped means are in "
                "their own table). Group rows average the per-object means (log-likelihood) or pool the test "
                f"frames (AUC, coverage). Log-likelihood tables: {spread}.")

    report.heading("Where this run departs from the paper")
    report.table(markdown_table(["what", "paper", "here", "why"], [list(r) for r in deviations(profile)]),
                 "Columns marked * are additions, not in the paper, and are not ranked in the claims.")

    report.heading("Base pose estimator")
    report.table(markdown_table(
        ["object", "group", "seed", "median error (deg)", "mean error (deg)", "< 30 deg", "epochs", "stopped by",
         "train time (s)", "cached"],
        [[r.name, r.group, r.seed, r.base["test_point_error_median_deg"], r.base["test_point_error_mean_deg"],
          r.base["test_point_acc30"], r.base.get("epochs"), r.base.get("stopped_by"), r.base.get("train_time_s"),
          str(r.base.get("cached"))] for r in results]),
        "Symmetric rotation angle of the point estimate on the test images. Training stops when the loss on a "
        "held-out 10% of the training images has not fallen for the patience, or after the maximum of epochs "
        "(the learning rate anneals over them).")

    report.heading("Mean log-likelihood of the ground-truth orientation (Table I)")
    order = [k for k in TABLE1_ORDER if k in keys]
    report.table(score_table([g for g, _ in groups], [long_label[k] for k in order],
                             [[ll_grouped[g][k] for k in order] for g, _ in groups], corner="Objects",
                             errors=[[ll_se[g][k] for k in order] for g, _ in groups] if multi else None),
                 "Best per row in bold, second best in italics (the paper's Table I layout, one feature set; "
                 f"{spread}). * marks an addition, not in the paper.")
    report.heading("Unclipped mean log-likelihood", 3)
    report.table(score_table([g for g, _ in groups], [long_label[k] for k in order],
                             [[ll_unclipped[g][k] for k in order] for g, _ in groups], corner="Objects",
                             errors=[[ll_unclipped_se[g][k] for k in order] for g, _ in groups] if multi else None),
                 "The same means without the paper's clip at a density of 1e-6: a method far below its clipped "
                 "value puts almost no density on some truths.")
    if multi:
        report.heading("Orderings in every seed", 3)
        report.table(markdown_table(["claim", "holds in the mean", "holds in every seed"],
                                    [[c["paper"], c["verdict"], "yes" if c["every_seed"] else "no"]
                                     for c in claims if c.get("every_seed") is not None]))
    report.heading("Mean log-likelihood per object", 3)
    rows, vals = [], []
    for name in dict.fromkeys(r.name for r in results):
        mine = [r for r in results if r.name == name]
        rows.append(name)
        vals.append([float(np.mean([r.methods[k].summary["mean_log_likelihood"] for r in mine if k in r.methods]))
                     if any(k in r.methods for r in mine) else np.nan for k in keys])
    rows.append("All")
    vals.append([ll_grouped["All"][k] for k in keys])
    report.table(score_table(rows, [label[k] for k in keys], vals, corner="Objects"),
                 "Mean over seeds." if multi else None)
    fig = grouped_bar_figure([g for g, _ in groups], [label[k] for k in keys],
                             [[ll_grouped[g][k] for k in keys] for g, _ in groups],
                             report.figure_dir / "loglik.png", "mean log-likelihood",
                             "Mean log-likelihood of the truth", reference=metrics.LOG_UNIFORM_DENSITY,
                             reference_label="uniform (-2.29)")
    report.figure(fig, "Mean log-likelihood by group")

    report.heading("How each fit stopped")
    report.table(markdown_table(
        ["object", "seed"] + [label[k] for k in keys],
        [[r.name, r.seed] + [_stop_cell(r.methods[k].summary) if k in r.methods else None for k in keys]
         for r in results]),
        "Epochs run and why training ended: patience (no better validation log-likelihood for "
        f"{profile.patience} epochs), epochs (the maximum, {profile.epochs}), budget (an explicit time budget) or "
        "closed form (no training: a formula or a one-parameter search).")

    report.heading("AUC of symmetric angular error of the distribution mode")
    report.table(score_table([g for g, _ in groups], [label[k] for k in keys],
                             [[ang_auc[g][k] for k in keys] for g, _ in groups], corner="Objects"),
                 "Percent; thresholds 0 to 180 degrees of symmetric rotation angle (the paper does not state "
                 "its range).")
    report.heading("AUC of ADD (non-symmetric) and ADD-S (symmetric) of the distribution mode")
    rows, vals = [], []
    for r in results:
        rows.append(f"{r.name} ({'ADD-S' if r.group == 'symmetric' else 'ADD'})")
        vals.append([r.methods[k].summary.get("distance_auc", np.nan) if k in r.methods else np.nan for k in keys])
    for g, _ in groups:
        rows.append(g)
        vals.append([dist_auc[g][k] for k in keys])
    report.table(score_table(rows, [label[k] for k in keys], vals, corner="Objects"),
                 "Percent; thresholds 0 to 0.1 m as in PoseCNN; orientation only (true translation).")

    report.heading("Confidence filtering (Table III)")
    report.text("Estimates whose density at the base estimator's point estimate is below a multiple of the "
                "uniform density are rejected; errors are those of the kept point estimates (symmetric angle; "
                "ADD for non-symmetric, ADD-S for symmetric objects), pooled over the group's test frames.")
    curves = {}
    for (key, group), rows_f in filtering.items():
        dist_name = "ADD-S (m)" if group == "symmetric" else "ADD (m)"
        report.table(markdown_table(
            ["Threshold", "Ang Error (deg)", dist_name, "Reject (%)"],
            [["-" if r.multiple is None else ("Uniform" if r.multiple == 1 else f"{r.multiple:g}x Uniform"),
              r.errors["angle_deg"], f"{r.errors['distance_m']:.4f}" if r.kept else None, 100 * r.rejection]
             for r in rows_f]), f"{long_label[key]}, {group} objects")
        curves[f"{label[key]} ({group})"] = rows_f
    if curves:
        fig = filtering_figure(curves, report.figure_dir / "filtering.png", "Confidence filtering")
        report.figure(fig, "Error of the kept estimates and rejection rate against the threshold")

    report.heading("Calibration of highest-density regions")
    report.text("Fraction of test frames whose truth lies in the estimate's own 50% / 90% highest-density region "
                "(estimated from the distribution's samples). A calibrated estimator scores 0.50 / 0.90; lower "
                "means over-confident, higher under-confident. The paper does not report this.")
    report.table(markdown_table(["method"] + [f"{g} {a}" for g, _ in groups for a in ("50%", "90%")],
                                [[long_label[k]] + [v for g, _ in groups for v in hdr[g][k]] for k in keys]))

    shown = _heatmap_example(results, report)
    if shown:
        report.figure(shown[0], shown[1])

    if tracking_results:
        report.heading("Filters on videos")
        report.text("Per-frame distributions of the learned estimator (Bingham Regression for the non-symmetric "
                    "object, Learned Comparison for the symmetric one) fused by each filter with a random-walk "
                    "motion model (process noise from the video's mean angular speed, outlier weight "
                    f"{profile.tracking.outlier_weight:g}, each frame's likelihood raised to the power "
                    f"{profile.tracking.likelihood_power:g} because consecutive frames' errors are correlated). "
                    "Errors are symmetric rotation angles of the mode. " + _video_caveat(results, tracking_results))
        report.table(tracking_table(tracking_results))
        for tr in tracking_results:
            fig = tracking_figure(tr, report.figure_dir / f"tracking-{tr.object_name}.png")
            report.figure(fig, f"{tr.object_name}: error and log-likelihood over time")

    report.heading("Comparison with the paper's claims")
    report.text("The paper evaluates on YCB-Video with PoseCNN and DenseFusion features; here every object, image "
                "and feature is synthetic and the base estimator is small, so absolute values differ. Each row "
                "states the paper's claim, what this run measured, and whether they agree.")
    report.table(_claims_markdown(claims), _claims_tally(claims))
    report.text(_caveats(results, ll_grouped, keys))
    breakdown = _ordering_breakdown(results, keys)
    if breakdown:
        report.heading("The learned-vs-fixed orderings object by object", 3)
        report.table(breakdown, "Differences of mean log-likelihood per object (and seed), beside the base "
                                "estimator's median error: where an ordering fails in a group, this shows which "
                                "objects carry it. Bingham Regression can only add information where the base "
                                "estimator's features say how wrong its point estimate is.")
    ablation = _ablation_table(results)
    if ablation:
        report.heading("Ablation: is Bingham Regression under-trained?", 3)
        report.table(ablation, f"Mean test log-likelihood per object. 'longer' trains Bingham Regression with "
                               f"learning rate {ABLATION_LONG['lr']:g} and patience {ABLATION_LONG['patience']} "
                               f"(up to {3 * profile.epochs} epochs). If it stays below Full Bingham, the gap is what "
                               "an isotropic Bingham cannot represent (errors spread along one axis, as the mug's "
                               "flips), not training.")

    objects = {}
    for r in results:
        entry = objects.setdefault(r.name, {"group": r.group, "seeds": {}})
        entry["seeds"][str(r.seed)] = {
            "base_estimator": r.base, "time_s": r.time_s, "ablations": r.ablations,
            "methods": {k: {"summary": m.summary, "filtering": [f.as_dict() for f in m.filtering]}
                        for k, m in r.methods.items()}}
    report.results = {
        "profile": profile.name, "seed": seed, "seeds": seeds, "wall_time_s": wall,
        "settings": {"base": profile.base.as_dict(), "n_fit": profile.n_fit, "n_test": profile.n_test,
                     "epochs": profile.epochs, "patience": profile.patience, "fit_budget_s": profile.fit_budget_s,
                     "mc_dropout": profile.mc_dropout, "resample_grid_level": profile.resample_grid_level,
                     "eval_grid_level": profile.eval_grid_level, "comparison_hidden": profile.comparison_hidden,
                     "histogram_hidden": profile.histogram_hidden, "hdr_samples": profile.hdr_samples,
                     "video_frames": profile.video_frames},
        "deviations": [dict(zip(("what", "paper", "here", "why"), d)) for d in deviations(profile)],
        "objects": objects,
        "grouped": {"mean_log_likelihood": ll_grouped, "mean_log_likelihood_se": ll_se,
                    "mean_log_likelihood_unclipped": ll_unclipped, "per_seed_mean_log_likelihood": per_seed,
                    "angular_auc": ang_auc, "distance_auc": dist_auc, "hdr_coverage": hdr},
        "confidence_filtering": {f"{k}/{g}": [r.as_dict() for r in rows_f] for (k, g), rows_f in filtering.items()},
        "tracking": {tr.object_name: {"method": tr.method, "summary": tr.summary()} for tr in tracking_results},
        "claims": claims,
    }


def _ordering_breakdown(results, keys) -> str | None:
    """Per-object differences behind the target orderings (markdown), or None without the methods."""
    pairs = [("bingham_regression", "fixed_bingham", "Reg Iso - Fixed"), ("comparison", "confusion", "Comp - Conf"),
             ("comparison", "cosine", "Comp - Cosine"), ("comparison", "histogram_regression", "Comp - Reg")]
    pairs = [p for p in pairs if p[0] in keys and p[1] in keys]
    if not pairs:
        return None
    rows = []
    for r in results:
        ll = {k: m.summary["mean_log_likelihood"] for k, m in r.methods.items()}
        rows.append([r.name, r.group, r.seed, r.base["test_point_error_median_deg"]]
                    + [ll[a] - ll[b] if a in ll and b in ll else None for a, b, _ in pairs])
    return markdown_table(["object", "group", "seed", "base median error (deg)"] + [p[2] for p in pairs], rows)


def _ablation_table(results) -> str | None:
    rows = []
    for r in results:
        ab = r.ablations.get("bingham_regression_long")
        if ab is None:
            continue
        ll = {k: m.summary["mean_log_likelihood"] for k, m in r.methods.items()}
        rows.append([r.name, r.seed, ll.get("fixed_bingham"), ll.get("bingham_regression"),
                     ab["mean_log_likelihood"], f"{ab['epochs']} ({ab['stopped_by']})", ll.get("full_bingham")])
    if not rows:
        return None
    return markdown_table(["object", "seed", "Fixed", "Reg Iso", "Reg Iso, longer", "longer: epochs", "Reg Full"], rows)


def _stop_cell(summary: dict) -> str:
    """``"12 (patience)"`` for a trained fit, ``"closed form"`` otherwise."""
    if summary.get("stopped_by") == "closed_form":
        return "closed form"
    return f"{summary.get('epochs')} ({summary.get('stopped_by')})"


def _caveats(results, ll_grouped, keys) -> str:
    """Plain statements of where this run cannot support the paper's comparisons."""
    notes = []
    weak = [r for r in results if r.base["test_point_error_median_deg"] > 45.0]
    if weak:
        notes.append("The base pose estimator is weak on " + ", ".join(
            f"{r.name} (median error {r.base['test_point_error_median_deg']:.0f} deg)" for r in weak)
            + ": the methods that centre a distribution on its point estimate (the Bingham family) cannot do "
              "much better than uniform there, whatever their merit on a good base estimator. Larger profiles "
              "train it longer.")
    near = [k for k in keys if k != "uniform" and abs(ll_grouped["All"][k] - metrics.LOG_UNIFORM_DENSITY) < _MARGIN]
    if near:
        notes.append(f"Methods within {_MARGIN:g} of the uniform log-likelihood in the All row: {len(near)} of "
                     f"{len(keys) - 1}.")
    notes.append("The paper's numbers come from YCB-Video with PoseCNN / DenseFusion features; these come from "
                 "synthetic renders and a small CNN trained here, so only the direction of each comparison, not "
                 "its size, can be compared.")
    return "**Where this run differs from the paper's setting.** " + " ".join(notes)


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _heatmap_example(results, report: Report):
    """Heat maps of one symmetric test frame: Learned Comparison vs Bingham Regression (the paper's Fig. 4)."""
    for r in results:
        if r.group != "symmetric" or "comparison" not in r.methods or "bingham_regression" not in r.methods:
            continue
        i = 0
        test_one = r.test[i]
        comp = r.fitted["comparison"].predict(test_one, grid_features=r.grid_features_eval)[0]
        bing = r.fitted["bingham_regression"].predict(test_one)[0]
        path = heatmap_figure({"Learned Comparison": comp, "Bingham Regression": bing}, r.test.truth[i],
                              report.figure_dir / f"heatmap-{r.name}.png",
                              f"{r.name}, test frame {i}: axis-angle heat maps (red ring: truth)")
        return path, f"{r.name}: a multi-modal histogram against a uni-modal Bingham on the same frame"
    return None


def _held_out_median(results, name: str) -> float:
    """The base estimator's median test-image error of one object, degrees (NaN if absent)."""
    for r in results:
        if r.name == name:
            return float(r.base.get("test_point_error_median_deg", float("nan")))
    return float("nan")


def _video_caveat(results, tracking_results) -> str:
    """Why one video's per-frame error need not match the held-out error."""
    held = ", ".join(f"{tr.object_name} {_held_out_median(results, tr.object_name):.0f} deg median"
                     for tr in tracking_results)
    mug = (" (for the mug, side views with the handle hidden behind the body, where its top and bottom are "
           "hard to tell apart at this image size)") if any(tr.object_name == "mug" for tr in tracking_results) else ""
    return ("One video's frames are a single correlated walk through a small region of orientations, so its "
            f"per-frame error can lie far from the held-out error over uniform orientations (here {held}): a "
            f"video that passes through views where the estimator is weak{mug} scores worse than the test images, "
            "while over many videos the per-frame error matches the held-out one, since every frame of a "
            "trajectory with a uniform start is itself uniformly distributed.")


def _tracking_section(results, profile: Profile, seed: int, cache: bool, log: Progress) -> list:
    from .pipeline import predict_method

    out = []
    picks = []
    for group in ("non-symmetric", "symmetric"):
        for r in results:
            if r.group == group:
                picks.append(r)
                break
    for r in picks:
        obj = data.get_object(r.name)
        key = default_method(obj)
        if key not in r.fitted:
            continue
        method = get_method(key)
        log(f"{r.name}: rendering a {profile.video_frames}-frame video for the filters")
        video = data.make_video(r.name, n_frames=profile.video_frames, seed=seed + 100, size=profile.base.image_size,
                                occlusion_events=1 if profile.video_frames >= 20 else 0,
                                settings=scene_settings(profile.base.scene), cache=cache)
        rec = estimator_inputs(r.net, video.frames, mc_dropout=0, seed=seed)
        dists = predict_method(method, r.fitted[key], rec, grid_features_eval=r.grid_features_eval)
        out.append(track_video(video, dists, obj, method=key, settings=profile.tracking, seed=seed, progress=log))
    return out


#: Seeds of a profile's runs are ``seed + SEED_STRIDE * offset``, so their data never overlap
#: (each run uses ``seed``, ``seed + 1`` and ``seed + 2`` for its images).
SEED_STRIDE = 1000


def run_reproduce(profile: str = "quick", out=None, objects=None, seed: int = 0, progress: bool = True,
                  cache: bool = True, threads: int | None = 1, seeds: int | None = None, device=None) -> dict:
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

    Returns
    -------
    dict
        The contents of ``results.json``.
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1):
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    with torch_threads(threads):
        return _run_reproduce(profile, out, objects, seed, progress, cache, seeds, device)


def _run_reproduce(profile, out, objects, seed, progress, cache, n_seeds=None, device=None) -> dict:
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
    preflight(methods, FILTERS, prof.video_frames > 0)
    log(f"reproduce ({prof.name}): {len(prof.objects)} objects x {len(methods)} methods x {len(prof.seeds)} seeds; "
        f"report -> {out}")
    t0 = time.perf_counter()
    results = []
    for offset in prof.seeds:
        sd = seed + SEED_STRIDE * int(offset)
        for group, names in (("non-symmetric", prof.non_symmetric), ("symmetric", prof.symmetric)):
            for name in names:
                results.append(run_object(name, group, prof, methods, seed=sd, cache=cache, progress=log,
                                          device=device))
    first = [r for r in results if r.seed == seed + SEED_STRIDE * int(prof.seeds[0])]
    tracking_results = _tracking_section(first, prof, seed, cache, log) if prof.video_frames > 0 else []
    wall = time.perf_counter() - t0
    report = Report(out, f"orienttrack reproduce: the paper's evaluation on synthetic objects ({prof.name})")
    _write_report(report, prof, results, methods, tracking_results, seed, wall)
    path = report.write()
    ll = report.results["grouped"]["mean_log_likelihood"]
    label = {m.key: m.label for m in methods}
    print(markdown_table(["group"] + [label[m.key] for m in methods],
                         [[g] + [ll[g][m.key] for m in methods] for g in ll]))
    print(f"reproduce ({prof.name}) finished in {wall / 60:.1f} min; report: {path}")
    return report.results
