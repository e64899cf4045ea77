"""The report folder of ``orienttrack reproduce``: ``report.md``, ``figures/``, ``results.json``.

:func:`write_report` lays out the paper's tables (Table I log-likelihoods, angular and
ADD / ADD-S AUCs, Table III confidence filtering, HDR calibration, the filters on videos),
the departures from the paper (:func:`.reproduce_profiles.deviations`) and the verdicts on
the paper's claims (:mod:`.reproduce_claims`) into a :class:`.report.Report`, and stores
every number in its ``results``. Angles are reported in degrees, log-likelihoods in nats.
"""

from __future__ import annotations

import os
import platform

import numpy as np

from .. import data, metrics, plot_beliefs
from .figures import filtering_figure, grouped_bar_figure
from .report import Report, markdown_table, score_table
from .reproduce_claims import MARGIN, check_claims, claims_markdown, claims_tally
from .reproduce_profiles import ABLATION_LONG, FILTERING_THRESHOLDS, TABLE1_ORDER, Profile, deviations
from .reproduce_scores import distance_pooled, group_auc, group_filtering, mean_se, seed_tables
from .tracking import tracking_figure, tracking_table

__all__ = ["write_report"]


def write_report(report: Report, profile: Profile, results, methods, tracking_results, seed: int,
                 wall: float) -> None:
    """Fill ``report`` (text, tables, figures and ``report.results``) from a finished run.

    Parameters
    ----------
    report : Report
        The report folder being written (its ``figure_dir`` receives the PNGs).
    profile : Profile
    results : list of ObjectResult
        Every object and seed of the run.
    methods : sequence of Method
        The paper's methods, in table order.
    tracking_results : list
        The filters' runs over videos (empty when the profile skips tracking).
    seed : int
        The run's first seed.
    wall : float
        Wall time of the run, seconds.
    """
    keys = [m.key for m in methods]
    label = {m.key: m.label for m in methods}
    long_label = {m.key: m.long_label for m in methods}
    groups = [("Non-Symmetric", "non-symmetric"), ("Symmetric", "symmetric"), ("All", None)]
    groups = [(g, k) for g, k in groups if k is None or any(r.group == k for r in results)]
    seeds = sorted({r.seed for r in results})
    per_seed = seed_tables(results, groups, keys)
    ll_grouped, ll_se = mean_se(per_seed)
    ll_unclipped, ll_unclipped_se = mean_se(seed_tables(results, groups, keys, "mean_log_likelihood_unclipped"))
    ang_auc = {g: {k: group_auc(results, gk, k, "mode_error", metrics.ANGLE_MAX_THRESHOLD) for k in keys}
               for g, gk in groups}
    dist_auc = {}
    for g, gk in groups:
        dist_auc[g] = {}
        for k in keys:
            e = distance_pooled(results, gk, k)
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
            filtering[(key, group)] = group_filtering(results, group, key, mult)
    tables = {"loglik_grouped": ll_grouped}
    claims = check_claims(tables, filtering, methods, per_seed)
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
    report.table(claims_markdown(claims), claims_tally(claims))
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
            "base_estimator": r.base, "time_s": r.time_s, "cpu_time_s": r.cpu_time_s, "ablations": r.ablations,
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
    """The training ablation per object (markdown), or None without it."""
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
    near = [k for k in keys if k != "uniform" and abs(ll_grouped["All"][k] - metrics.LOG_UNIFORM_DENSITY) < MARGIN]
    if near:
        notes.append(f"Methods within {MARGIN:g} of the uniform log-likelihood in the All row: {len(near)} of "
                     f"{len(keys) - 1}.")
    notes.append("The paper's numbers come from YCB-Video with PoseCNN / DenseFusion features; these come from "
                 "synthetic renders and a small CNN trained here, so only the direction of each comparison, not "
                 "its size, can be compared.")
    return "**Where this run differs from the paper's setting.** " + " ".join(notes)


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _heatmap_example(results, report: Report):
    """Beliefs of one symmetric test frame: Learned Comparison vs Bingham Regression (the paper's Fig. 4).

    Drawn as Mollweide panels (:func:`orienttrack.plot_beliefs.belief_panels`): the rotation
    axis's direction on the map, the angle about it as colour, the truth and its symmetric
    copies as rings, each belief's mode as crosses.
    """
    for r in results:
        if r.group != "symmetric" or "comparison" not in r.methods or "bingham_regression" not in r.methods:
            continue
        i = 0
        test_one = r.test[i]
        comp = r.fitted["comparison"].predict(test_one, grid_features=r.grid_features_eval)[0]
        bing = r.fitted["bingham_regression"].predict(test_one)[0]
        fig = plot_beliefs.belief_panels({"Learned Comparison": comp, "Bingham Regression": bing}, r.test.truth[i],
                                         symmetry=data.get_object(r.name),
                                         title=f"{r.name}, test frame {i} (rings: truth and its symmetric copies; "
                                               "crosses: modes)")
        path = report.figure_dir / f"beliefs-{r.name}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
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
