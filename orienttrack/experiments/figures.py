"""Figures of the experiment reports (matplotlib, saved as PNG; no pyplot, no display needed).

* :func:`grouped_bar_figure` -- a score per method for each object group (e.g. mean
  log-likelihood for non-symmetric / symmetric objects), with a reference line;
* :func:`filtering_figure` -- error and rejection rate against the likelihood threshold
  (confidence filtering).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import plot

__all__ = ["grouped_bar_figure", "filtering_figure"]


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return path


def grouped_bar_figure(groups, labels, values, path, ylabel: str, title: str, reference: float | None = None,
                       reference_label: str = "uniform") -> Path:
    """Bars of one score per method, grouped by object group.

    Parameters
    ----------
    groups : sequence of str, length G
    labels : sequence of str, length M
        Method names.
    values : array_like of shape (G, M)
        NaN bars are left out.
    path : path
    ylabel, title : str
    reference : float, optional
        A dashed horizontal line (e.g. the uniform log-likelihood -2.29).
    reference_label : str
    """
    from matplotlib.figure import Figure

    v = np.asarray(values, dtype=float)
    fig = Figure(figsize=(max(6.0, 0.7 * len(labels) * len(groups)), 4.0))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(1, len(groups))
    x = np.arange(len(labels))
    for g, name in enumerate(groups):
        ax.bar(x + (g - (len(groups) - 1) / 2) * width, np.nan_to_num(v[g], nan=0.0), width, label=name)
    if reference is not None:
        ax.axhline(reference, color="0.3", ls="--", lw=1, label=reference_label)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=30, ha="right")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def filtering_figure(curves: dict, path, title: str) -> Path:
    """Mean error and rejection rate against the threshold (multiples of the uniform density).

    Parameters
    ----------
    curves : dict
        ``label -> list of FilterRow`` (from :func:`orienttrack.metrics.confidence_filtering`);
        the error drawn is ``errors["angle_deg"]``. The no-threshold row is drawn at 0.1.
    path : path
    title : str
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.6))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for label, rows in curves.items():
        x = np.array([0.1 if r.multiple is None else r.multiple for r in rows])
        err = np.array([r.errors.get("angle_deg", np.nan) for r in rows])
        rej = np.array([100.0 * r.rejection for r in rows])
        ax1.plot(x, err, marker="o", label=label)
        ax2.plot(x, rej, marker="o", label=label)
    for ax, yl in ((ax1, "mean angular error of kept (deg)"), (ax2, "rejected (%)")):
        ax.set_xscale("log")
        ax.set_xlabel("threshold (x uniform density; 0.1 = none)")
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)
