"""Batch smoothing of an orientation track with gtsam, next to the recursive filters.

A simulated sequence (``orienttrack.filters.simulate``) gives the ground truth, noisy
odometry ``delta_t`` and one calibrated Bingham measurement per frame, with a few missing
frames and a few outliers (uniformly random estimates reported with full confidence).

* ``BinghamFilter`` runs forward only (each belief uses the past);
* ``GtsamSmoother`` builds a factor graph over ``Rot3`` -- a prior factor per measurement
  (the Bingham's tangent-space Gaussian), a between factor per odometry step -- and solves
  it by Levenberg-Marquardt, with and without a Cauchy robust loss on the measurements;
  the marginal covariances come back as Bingham beliefs;
* ``HistogramFilter.smooth`` is the exact forward-backward smoother on a grid, for reference.

Every method is given the true motion noise and outlier model, so the differences are
those of the inference. The script prints errors and log-likelihoods and writes a plot.

Run: ``python examples/gtsam_smoothing.py`` (about 15 s; ``ORIENTTRACK_FAST=1`` shrinks it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from orienttrack import plot
from orienttrack import quaternion as Q
from orienttrack.filters.bingham_filter import BinghamFilter
from orienttrack.filters.gtsam_smoother import GtsamSmoother
from orienttrack.filters.histogram_filter import HistogramFilter
from orienttrack.filters.simulate import simulate_sequence
from orienttrack.grids import so3_grid

FAST = os.environ.get("ORIENTTRACK_FAST") == "1"
N_FRAMES = 60 if FAST else 150


def main() -> None:
    seq = simulate_sequence(N_FRAMES, rng=3, angular_speed=0.05, kappa_range=(20.0, 200.0),
                            motion_kappa=400.0, missing_rate=0.05, outlier_rate=0.08)
    truth, z, deltas = seq.truth, seq.measurements, seq.deltas
    noise = seq.motion_noise
    print(f"{len(seq)} frames: {int(seq.missing.sum())} missing, {int(seq.outliers.sum())} outliers")

    beliefs = {
        "Bingham filter": BinghamFilter(noise=noise, outlier_weight=0.08).run(z, deltas),
        "gtsam smoother": GtsamSmoother(noise=noise).smooth(z, deltas),
        "gtsam smoother, Cauchy": GtsamSmoother(noise=noise, robust="cauchy").smooth(z, deltas),
    }
    if not FAST:  # the grid smoother at level 3 (25,680 cells) takes a few more seconds
        beliefs["histogram smoother"] = HistogramFilter(grid=so3_grid(3), noise=noise,
                                                        outlier_weight=0.08).smooth(z, deltas)

    print("\n| method | mean error (deg) | max error (deg) | mean log-likelihood of truth |")
    print("| --- | ---: | ---: | ---: |")
    errors = {}
    for name, bs in beliefs.items():
        modes = np.stack([b.mode() for b in bs])
        e = np.degrees(Q.angle(modes, truth))
        ll = np.array([float(b.log_prob(q)) for b, q in zip(bs, truth)])
        errors[name] = e
        print(f"| {name} | {e.mean():.2f} | {e.max():.1f} | {ll.mean():.2f} |")

    # the robust batch smoother uses past and future frames: it beats the causal filter
    assert errors["gtsam smoother, Cauchy"].mean() < errors["Bingham filter"].mean()

    # the gtsam graph speaks Rot3: convert a smoothed belief for code that expects gtsam or scipy
    mid = beliefs["gtsam smoother, Cauchy"][len(seq) // 2]
    rot3 = Q.to_gtsam(mid.mode())
    print(f"\nframe {len(seq) // 2}: gtsam Rot3 ypr (deg) {np.round(np.degrees(rot3.ypr()), 1)}, "
          f"scipy rotvec {np.round(Q.to_scipy(mid.mode()).as_rotvec(), 3)}")

    out = Path(os.environ.get("ORIENTTRACK_OUTPUT", "out/examples"))
    out.mkdir(parents=True, exist_ok=True)
    fig = plot.tracking(posteriors=beliefs, truth=truth, title="filtering vs batch smoothing")
    for ax in fig.axes:
        for t in np.flatnonzero(seq.outliers):
            ax.axvline(t, color="tab:red", alpha=0.25, lw=2, zorder=0)
    fig.savefig(out / "gtsam_smoothing.png", dpi=110)
    print(f"figure in {out}/ (red bars: outlier frames)")


if __name__ == "__main__":
    main()
