"""Scores of ``orienttrack reproduce`` pooled over objects and seeds.

Every function takes the run's list of :class:`~.reproduce.ObjectResult` and a group
(``"non-symmetric"``, ``"symmetric"`` or ``None`` for all objects):

* :func:`group_mean_loglik`, :func:`seed_tables`, :func:`mean_se` -- the paper's group rows:
  the mean over objects of the per-object mean log-likelihood, one table per seed, and the
  mean and standard error over seeds;
* :func:`pooled`, :func:`distance_pooled`, :func:`group_auc` -- per-frame errors pooled over
  a group's test frames (radians; ADD / ADD-S in metres) and the AUC of an angular error;
* :func:`group_filtering` -- confidence filtering over a group's pooled test frames.
"""

from __future__ import annotations

import numpy as np

from .. import data, metrics

__all__ = ["pooled", "group_mean_loglik", "seed_tables", "mean_se", "group_auc", "distance_pooled",
           "group_filtering"]


def pooled(results, group: str | None, key: str, attr: str) -> np.ndarray:
    """One per-frame array of the evaluations (``attr``, e.g. ``"mode_error"``) over a group's test frames."""
    arrays = [getattr(r.methods[key].evaluation, attr) for r in results
              if (group is None or r.group == group) and key in r.methods]
    return np.concatenate(arrays) if arrays else np.zeros(0)


def group_mean_loglik(results, group, key, field: str = "mean_log_likelihood") -> float:
    """Mean over objects of the per-object mean log-likelihood (the paper averages per object)."""
    vals = [r.methods[key].summary[field] for r in results
            if (group is None or r.group == group) and key in r.methods]
    return float(np.mean(vals)) if vals else float("nan")


def seed_tables(results, groups, keys, field: str = "mean_log_likelihood") -> list:
    """One ``{group: {key: group mean}}`` table per seed, in seed order."""
    seeds = sorted({r.seed for r in results})
    return [{g: {k: group_mean_loglik([r for r in results if r.seed == sd], gk, k, field) for k in keys}
             for g, gk in groups} for sd in seeds]


def mean_se(tables: list) -> tuple[dict, dict]:
    """Mean and standard error (``std / sqrt(n)``, NaN for one seed) over per-seed tables."""
    mean, se = {}, {}
    for g in tables[0]:
        mean[g], se[g] = {}, {}
        for k in tables[0][g]:
            v = np.array([t[g][k] for t in tables], dtype=np.float64)
            mean[g][k] = float(np.mean(v))
            se[g][k] = float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
    return mean, se


def group_auc(results, group, key, attr: str, max_threshold: float) -> float:
    """AUC (percent) of a pooled per-frame error up to ``max_threshold`` (NaN without frames)."""
    e = pooled(results, group, key, attr)
    return 100.0 * metrics.auc(e, max_threshold) if e.size else float("nan")


def distance_pooled(results, group, key) -> np.ndarray:
    """ADD (non-symmetric) or ADD-S (symmetric) of the mode over a group's test frames, metres."""
    parts = []
    for r in results:
        if (group is None or r.group == group) and key in r.methods:
            ev = r.methods[key].evaluation
            parts.append(ev.add_s if ev.symmetric else ev.add)
    return np.concatenate(parts) if parts else np.zeros(0)


def group_filtering(results, group, key, multiples):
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
