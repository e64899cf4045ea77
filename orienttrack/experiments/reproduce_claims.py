"""The paper's claims and the verdicts of ``orienttrack reproduce`` on them.

* :data:`PAPER_CLAIMS` -- the paper's claims checked by the report (its words, shortened);
* :func:`check_claims` -- the point-by-point comparison: one verdict per claim, from the
  group log-likelihood tables (nats) and the confidence-filtering rows, with whether each
  ordering holds in every seed;
* :func:`claims_markdown`, :func:`claims_tally` -- the report's table and its one-line tally;
* :func:`usable_rows`, :func:`monotone` and the tolerances :data:`MARGIN`,
  :data:`THRESHOLD_TOLERANCE_DEG`, :data:`LEARNED_VS_FIXED_NATS` that decide the verdicts.
"""

from __future__ import annotations

import numpy as np

from .. import metrics
from .report import markdown_table

__all__ = ["PAPER_CLAIMS", "MARGIN", "THRESHOLD_TOLERANCE_DEG", "LEARNED_VS_FIXED_NATS", "usable_rows", "monotone",
           "check_claims", "claims_markdown", "claims_tally"]

#: Log-likelihood differences below this are reported as ties in the comparison with the paper.
MARGIN = 0.1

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

#: A confidence-filtering curve counts as falling if no step up a threshold raises the error of
#: the kept estimates by more than this many degrees (and the last kept row is below the first).
THRESHOLD_TOLERANCE_DEG = 1.0

#: Bingham Regression must beat the fixed Bingham by this many nats on non-symmetric objects.
LEARNED_VS_FIXED_NATS = 0.3


def usable_rows(rows):
    """Confidence-filtering rows that keep a usable sample: at least 10 frames and 5% of them."""
    n = rows[0].kept if rows and rows[0].multiple is None else max((r.kept for r in rows), default=0)
    return [r for r in rows if r.kept >= max(10, 0.05 * n)]


def monotone(errors, tol: float) -> bool:
    """True when no step raises the error by more than ``tol`` and the last is below the first."""
    e = [float(x) for x in errors]
    return len(e) >= 2 and all(b <= a + tol for a, b in zip(e, e[1:])) and e[-1] < e[0]


def check_claims(tables: dict, filtering: dict, methods, per_seed: list | None = None) -> list:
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
                "agrees" if d > MARGIN else ("differs" if d < -MARGIN else f"inconclusive (within {MARGIN:g})"),
                holds=lambda t, o=other: t["Symmetric"]["comparison"] > t["Symmetric"][o])
    if "Non-Symmetric" in ll and "Symmetric" in ll:
        cand = [k for k in ranked if k in keys]
        lower = [k for k in cand if ll["Symmetric"][k] < ll["Non-Symmetric"][k]]
        add("sym_lower", f"{len(lower)} of {len(cand)} methods score lower on symmetric objects "
                         f"({', '.join(label[k] for k in cand if k not in lower) or 'none'} do not).",
            "agrees" if len(lower) == len(cand) else ("mostly" if len(lower) >= len(cand) / 2 else "differs"))
    below = [k for k in ranked if k in keys and ll["All"][k] < metrics.LOG_UNIFORM_DENSITY - MARGIN]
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
            "agrees" if d > MARGIN else ("differs" if d < -MARGIN else f"inconclusive (within {MARGIN:g})"),
            holds=lambda t: t["All"]["comparison"] > t["All"]["histogram_regression"])
    curves = []
    for (key, group), rows in filtering.items():
        kept = usable_rows(rows)
        if len(kept) < 2 or kept[-1].rejection == 0.0:
            continue
        errs = [r.errors["angle_deg"] for r in kept]
        curves.append((key, group, errs, kept[-1].multiple, 100 * kept[-1].rejection,
                       monotone(errs, THRESHOLD_TOLERANCE_DEG)))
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



def claims_markdown(claims) -> str:
    """The claims of :func:`check_claims` as a markdown table (paper, here, verdict, every seed)."""
    multi = any(c.get("every_seed") is not None for c in claims)
    rows = [[c["paper"], c["here"], c["verdict"] + ("" if c.get("counted", True) else " (not counted)")]
            + ([{True: "yes", False: "no", None: "-"}[c.get("every_seed")]] if multi else []) for c in claims]
    return markdown_table(["paper's claim", "here", "verdict"] + (["every seed"] if multi else []), rows)


def claims_tally(claims) -> str:
    """One sentence: how many counted claims agree."""
    counted = [c for c in claims if c.get("counted", True)]
    agree = [c for c in counted if c["verdict"] == "agrees"]
    skipped = [c for c in claims if not c.get("counted", True)]
    return (f"Agreement in {len(agree)} of {len(counted)} counted claims"
            + (f"; {len(skipped)} claim true by construction is listed but not counted" if skipped else "") + ".")
