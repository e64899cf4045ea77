"""IMU attitude with a belief at every sample: gyro, accelerometer and magnetometer fused by
``orienttrack.AttitudeFilter``, checked against the truth of a simulated IMU.

The simulated device turns smoothly while its gyro drifts (a random-walk bias), it is
shaken by bursts of linear acceleration and passes a magnet (a temporary field disturbance).
The filter estimates orientation and bias; every sample's belief is a Bingham distribution
(``est[i]``) whose highest-density regions should hold the truth as often as they claim.
Without a magnetometer the heading is unobservable, and the belief says so: a girdle, flat
in heading.

Run: ``python examples/imu_attitude.py`` (about 10 s; ``ORIENTTRACK_FAST=1`` shrinks it).
Writes ``imu_attitude.png`` into ``$ORIENTTRACK_OUTPUT`` (default ``out/examples``).
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import numpy as np

from orienttrack import AttitudeFilter, hdr, simulate_imu
from orienttrack import quaternion as Q
from orienttrack.distributions import AmbiguousModeWarning

FAST = os.environ.get("ORIENTTRACK_FAST") == "1"
DURATION = 30.0 if FAST else 60.0
RATE = 100.0
UP = np.array([0.0, 0.0, 1.0])


def output_dir() -> Path:
    path = Path(os.environ.get("ORIENTTRACK_OUTPUT", "out/examples"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def tilt_error(q, truth):
    a = Q.rotate_vectors(Q.conjugate(q), UP)
    b = Q.rotate_vectors(Q.conjugate(truth), UP)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)))


def main() -> int:
    sim = simulate_imu(DURATION, RATE, rng=1)
    # the simulator's noise densities and slowly varying errors (the filter's defaults are
    # set for real hand-held IMUs, which are noisier)
    settings = dict(gyro_noise=0.001, bias_noise=1e-4, accel_noise=0.08, accel_correlation_time=0.2,
                    mag_noise=0.02, mag_correlation_time=1.0)
    f = AttitudeFilter(**settings)
    est = f.run(sim.t, sim.gyro, sim.accel, sim.mag)

    err = Q.to_rotvec(Q.multiply(sim.orientation, Q.conjugate(est.orientation)))  # world frame
    tilt = tilt_error(est.orientation, sim.orientation)
    heading = np.degrees(np.abs(err[:, 2]))
    late = sim.t >= sim.t[-1] - 5.0
    bias_err = np.degrees(np.abs(est.bias[late] - sim.bias[late])).mean(axis=0)
    idx = np.arange(int(RATE) // 2, len(sim.t), int(RATE) // 2)
    cover = hdr.coverage(hdr.ranks([est[i] for i in idx], sim.orientation[idx], n_samples=400, rng=0))

    # without the magnetometer: a heading girdle
    est_nomag = AttitudeFilter(**settings).run(sim.t, sim.gyro, sim.accel)
    girdle = est_nomag[-1]
    yaw = Q.from_axis_angle(UP, 1.0)
    flat = abs(float(girdle.log_prob(Q.multiply(yaw, est_nomag.orientation[-1]))
                     - girdle.log_prob(est_nomag.orientation[-1])))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        girdle.mode()
    warned = any(issubclass(w.category, AmbiguousModeWarning) for w in caught)

    print(f"{len(sim.t)} samples at {RATE:.0f} Hz, run in one call")
    print(f"mean tilt error      {tilt.mean():.2f} deg   (belief tilt std {np.degrees(est.tilt_std()).mean():.2f} deg)")
    print(f"mean heading error   {heading.mean():.2f} deg   (belief heading std "
          f"{np.degrees(est.heading_std()).mean():.2f} deg)")
    print(f"bias error, last 5 s {np.round(bias_err, 3).tolist()} deg/s per axis")
    print(f"truth inside the 50% / 90% highest-density regions: {cover[0]:.2f} / {cover[1]:.2f}")
    print(f"without magnetometer: tilt error {tilt_error(est_nomag.orientation, sim.orientation).mean():.2f} deg, "
          f"belief flat in heading (log-density change over 57 deg of yaw: {flat:.1e}), "
          f"mode() warns: {warned}")

    _figure(sim, est, err, output_dir() / "imu_attitude.png")

    # one 30-60 s run holds only about ten independent errors (they are correlated over
    # seconds), so its coverage is checked to about two binomial standard deviations; the
    # pooled calibration over many runs is checked in tests/filters/test_attitude.py
    ok = (tilt.mean() <= 1.0 and heading.mean() <= 3.0 and np.all(bias_err <= 0.15)
          and abs(cover[0] - 0.5) <= 0.4 and cover[1] >= 0.7 and flat < 1e-8 and warned)
    print("checks passed" if ok else "CHECKS FAILED")
    return 0 if ok else 1


def _figure(sim, est, err, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = sim.t
    sd = np.sqrt(np.stack([est.covariance[:, i, i] for i in range(3)], axis=1))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, constrained_layout=True)
    names = ("rotation about world x (tilt)", "rotation about world y (tilt)", "rotation about world z (heading)")
    colours = ("tab:blue", "tab:orange", "tab:green")
    ax = axes[0]
    for i in range(3):
        ax.fill_between(t, -1.645 * np.degrees(sd[:, i]) + 3 * i, 1.645 * np.degrees(sd[:, i]) + 3 * i,
                        color=colours[i], alpha=0.25, lw=0)
        ax.plot(t, np.degrees(err[:, i]) + 3 * i, color=colours[i], lw=0.8, label=names[i])
    ax.set_ylabel("error (deg), offset by 3")
    ax.set_title("Error of the estimate (line) and the belief's 90% interval per axis (band)", fontsize=10)
    ax.legend(fontsize=7, loc="upper right", ncol=3)
    for mask, label, colour in ((sim.accel_burst, "linear-acceleration burst", "k"),
                                (sim.mag_disturbed, "magnetic disturbance", "tab:red")):
        for a in axes[:2]:
            a.fill_between(t, 0, 1, where=mask, transform=a.get_xaxis_transform(), color=colour, alpha=0.08, lw=0,
                           label=label if a is axes[1] else None)
    ax = axes[1]
    ax.plot(t, np.degrees(est.tilt_std()), color="tab:blue", label="tilt std")
    ax.plot(t, np.degrees(est.heading_std()), color="tab:green", label="heading std")
    ax.set_ylabel("belief std (deg)")
    ax.set_ylim(0, None)
    ax.legend(fontsize=7, loc="upper right", ncol=4)
    ax.set_title("Belief width: narrows as gravity and the field are seen, widens while they are down-weighted",
                 fontsize=10)
    ax = axes[2]
    for i in range(3):
        ax.plot(t, np.degrees(sim.bias[:, i]), color=colours[i], lw=2.0, alpha=0.35)
        ax.plot(t, np.degrees(est.bias[:, i]), color=colours[i], lw=0.9, label=f"bias {'xyz'[i]}")
        ax.fill_between(t, np.degrees(est.bias[:, i] - 2 * est.bias_std[:, i]),
                        np.degrees(est.bias[:, i] + 2 * est.bias_std[:, i]), color=colours[i], alpha=0.12, lw=0)
    ax.set_ylabel("gyro bias (deg/s)")
    ax.set_xlabel("time (s)")
    ax.set_title("Gyro bias: estimate ± 2 std (thin, bands) against the truth (thick)", fontsize=10)
    ax.legend(fontsize=7, loc="upper right", ncol=3)
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    sys.exit(main())
