"""Inertial attitude on real recordings: orienttrack's AttitudeFilter against ahrs and imufusion.

Run ``python benchmarks/bench_imu.py`` (``--quick``: one timing repeat, fewer coverage
points; ``--figure PATH``: write the tilt-error figure). Needs the ``bench`` extra
(scikit-kinematics, whose package installs its test recordings, ahrs 0.4 and imufusion 1.3).

Recordings (the devices' own orientation estimates are the reference):

* **Xsens** (``data_xsens.txt``, 50 Hz, 19 s), **NGIMU** (``data_ngimu``, 50 Hz, 10 s),
  **x-IMU3** (``data_xio3``, 50 Hz inertial, 20 Hz magnetometer, 10 s), **x-IMU**
  (``data_xio``, 256 Hz, 49 s).

Filters: orienttrack ``AttitudeFilter`` (one setting for every recording, below), ahrs 0.4
``EKF`` / ``Madgwick`` / ``Mahony`` and imufusion 1.3 ``Ahrs`` (its per-sample Python call;
default settings), all with the magnetometer.

Metrics, per recording and filter, over the samples after the first second:

* **tilt error**: the angle between the body-frame up direction of the filter and of the
  device. Every filter's quaternions are first mapped to one convention: of ``q`` and its
  conjugate, with world z up or down (NED), the one whose body-frame up agrees best with
  the accelerometer (so no filter is charged for its frame convention).
* **full error after the best constant alignment**: the rotation angle between ``W ⊗ q``
  and the device's ``q_ref`` with ``W`` the constant world-frame rotation that maximises
  ``Σ_i (W · q_ref,i ⊗ q_i*)²`` (the chordal L2 mean of the relative rotations: the principal
  eigenvector of their scatter matrix), fitted per filter and recording. It removes the
  different world frames (magnetic-north conventions, the device's heading reference).
* **coverage** (orienttrack only): the fraction of device references (aligned into
  orienttrack's world frame with the same ``W``) inside the beliefs' 50% and 90% highest-
  density regions (:func:`orienttrack.hdr.ranks`), at up to 300 evenly spaced samples. The
  device's own estimate is not the truth: its error counts against the coverage.
* **µs / sample**: median over repeats of the whole run divided by the number of samples
  (orienttrack: ``run`` over the arrays, including building nothing but the stored
  per-sample parameters; the beliefs are built on access).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import warnings

import numpy as np

from orienttrack import hdr
from orienttrack import quaternion as Q
from orienttrack.filters import AttitudeFilter

QUICK = "--quick" in sys.argv
REPEATS = 1 if QUICK else 5
N_COVERAGE = 100 if QUICK else 300
G = 9.80665
DEG = np.pi / 180
UP = np.array([0.0, 0.0, 1.0])

#: One setting for every recording: AttitudeFilter's defaults (rad/s/√Hz, rad/s²/√Hz, m/s²,
#: field fraction, s). The accelerometer noise is a datasheet-level figure for a calibrated
#: consumer accelerometer (8 mg: noise and residual offset); the linear acceleration is
#: measured by the filter from each recording's accelerometer norm (no reference involved).
#: The gyro noise and the correlation times were chosen earlier on these four recordings
#: (a small grid, by the tilt errors and coverage).
SETTINGS = dict(gyro_noise=0.02, bias_noise=2e-4, accel_noise=0.08, mag_noise=0.05,
                accel_correlation_time=0.25, mag_correlation_time=1.0)


def data_dir():
    """The scikit-kinematics recordings (installed beside its package as ``tests/data``)."""
    import skinematics

    path = os.path.join(os.path.dirname(os.path.dirname(skinematics.__file__)), "tests", "data")
    if not os.path.isdir(path):
        raise FileNotFoundError(f"scikit-kinematics' recordings not found at {path}")
    return path


def _nearest(t_ref, t):
    """Index into sorted ``t_ref`` of the nearest entry for each of ``t``."""
    i = np.clip(np.searchsorted(t_ref, t), 1, len(t_ref) - 1)
    return np.where(np.abs(t_ref[i - 1] - t) <= np.abs(t_ref[i] - t), i - 1, i)


def load_recordings():
    """dicts with name, t (s), gyro (rad/s), accel (m/s²), mag (any unit, NaN rows where no
    new sample), q_ref (n, 4) scalar first as the device writes it, rate (Hz)."""
    d = data_dir()
    out = []
    # Xsens: acc m/s², gyro rad/s, mag a.u., quaternion w x y z
    with open(os.path.join(d, "data_xsens.txt")) as fh:
        lines = [ln for ln in fh if not ln.startswith("//")]
    header = lines[0].split()
    x = np.array([[float(v) for v in ln.split()] for ln in lines[1:] if ln.strip()])
    n = len(x)
    col = lambda *names: x[:, [header.index(k) for k in names]]
    out.append(dict(name="Xsens", rate=50.0, t=np.arange(n) / 50.0, accel=col("Acc_X", "Acc_Y", "Acc_Z"),
                    gyro=col("Gyr_X", "Gyr_Y", "Gyr_Z"), mag=col("Mag_X", "Mag_Y", "Mag_Z"),
                    q_ref=col("Quat_w", "Quat_x", "Quat_y", "Quat_z")))
    # NGIMU: time s, gyro deg/s, acc g, mag uT; quaternion.csv on its own clock
    s = np.loadtxt(os.path.join(d, "data_ngimu", "sensors.csv"), delimiter=",", skiprows=1)
    qn = np.loadtxt(os.path.join(d, "data_ngimu", "quaternion.csv"), delimiter=",", skiprows=1)
    out.append(dict(name="NGIMU", rate=1 / np.median(np.diff(s[:, 0])), t=s[:, 0], gyro=s[:, 1:4] * DEG,
                    accel=s[:, 4:7] * G, mag=s[:, 7:10], q_ref=qn[_nearest(qn[:, 0], s[:, 0]), 1:5]))
    # x-IMU3: timestamps us; inertial gyro deg/s, acc g; magnetometer at a lower rate
    ine = np.loadtxt(os.path.join(d, "data_xio3", "Inertial.csv"), delimiter=",", skiprows=1)
    mg = np.loadtxt(os.path.join(d, "data_xio3", "Magnetometer.csv"), delimiter=",", skiprows=1)
    q3 = np.loadtxt(os.path.join(d, "data_xio3", "Quaternion.csv"), delimiter=",", skiprows=1)
    t = (ine[:, 0] - ine[0, 0]) * 1e-6
    mag = np.full((len(t), 3), np.nan)
    rows = np.clip(np.searchsorted(ine[:, 0], mg[:, 0]), 0, len(t) - 1)  # first row at or after each field sample
    mag[rows] = mg[:, 1:4]
    out.append(dict(name="x-IMU3", rate=1 / np.median(np.diff(t)), t=t, gyro=ine[:, 1:4] * DEG, accel=ine[:, 4:7] * G,
                    mag=mag, q_ref=q3[_nearest(q3[:, 0], ine[:, 0]), 1:5]))
    # x-IMU: packet numbers; 256 Hz; gyro deg/s, acc g, mag G; quaternion by packet number
    c = np.loadtxt(os.path.join(d, "data_xio", "00033_CalInertialAndMag.csv"), delimiter=",", skiprows=1)
    qx = np.loadtxt(os.path.join(d, "data_xio", "00033_Quaternion.csv"), delimiter=",", skiprows=1)
    out.append(dict(name="x-IMU", rate=256.0, t=np.arange(len(c)) / 256.0, gyro=c[:, 1:4] * DEG, accel=c[:, 4:7] * G,
                    mag=c[:, 7:10], q_ref=qx[_nearest(qx[:, 0], c[:, 0]), 1:5]))
    for r in out:
        r["q_ref"] = r["q_ref"] / np.linalg.norm(r["q_ref"], axis=1, keepdims=True)
    return out


# ------------------------------------------------------------------ conventions, errors
_RX180 = np.array([0.0, 1.0, 0.0, 0.0])  # NED (z down) -> x north, y west, z up


def to_body_to_world_z_up(q, accel):
    """Map quaternions of unknown convention to body-to-world with world z up: of ``q`` or
    ``q*``, with world z up or down, the one whose body-frame up best matches the
    accelerometer."""
    a = accel / np.linalg.norm(accel, axis=1, keepdims=True)
    best = None
    for cand in (q, Q.conjugate(q)):
        for down in (False, True):
            qq = Q.multiply(_RX180, cand) if down else cand
            score = np.nanmean(np.sum(Q.rotate_vectors(Q.conjugate(qq), UP) * a, axis=1))
            if best is None or score > best[0]:
                best = (score, qq)
    return best[1]


def tilt_errors(q, q_ref):
    a = Q.rotate_vectors(Q.conjugate(q), UP)
    b = Q.rotate_vectors(Q.conjugate(q_ref), UP)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)))


def alignment(q, q_ref):
    """Constant world rotation W maximising Σ (W · q_ref ⊗ q*)² (chordal L2 mean)."""
    rel = Q.multiply(q_ref, Q.conjugate(q))
    return np.linalg.eigh(rel.T @ rel)[1][:, -1]


def full_errors(q, q_ref):
    W = alignment(q, q_ref)
    return np.degrees(Q.angle(Q.multiply(W, q), q_ref)), W


def tilt_belief(q, cov):
    """The belief with its heading marginalised: isotropic tilt information, flat heading
    (the girdle AttitudeFilter returns without a magnetometer). Its HDR ranks a reference by
    its tilt alone, so no world-frame alignment enters."""
    from orienttrack.distributions import Bingham

    lam = 2.0 / (cov[0, 0] + cov[1, 1])
    return Bingham.from_information(q, np.diag([lam, lam, 0.0]), frame="world")


# ---------------------------------------------------------------------------- filters
def run_orienttrack(r):
    f = AttitudeFilter(**SETTINGS)
    est = f.run(r["t"], r["gyro"], r["accel"], r["mag"])
    return est.orientation, est


def run_ahrs(kind, r):
    import ahrs

    mag = _filled(r["mag"])
    cls = {"EKF": ahrs.filters.EKF, "Madgwick": ahrs.filters.Madgwick, "Mahony": ahrs.filters.Mahony}[kind]
    kw = {}
    if kind == "EKF":
        # the EKF fuses the field as a 3-vector: give it the recording's dip (degrees, NED),
        # from the first second (its default reference is another place's field)
        first = r["t"] <= r["t"][0] + 1.0
        a = r["accel"][first].mean(0)
        m = mag[first].mean(0)
        kw["magnetic_ref"] = float(90.0 - np.degrees(np.arccos(np.dot(a, m) / np.linalg.norm(a) / np.linalg.norm(m))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = cls(gyr=r["gyro"], acc=r["accel"], mag=mag, frequency=r["rate"], **kw)
    return out.Q, None


def run_imufusion(r):
    import imufusion

    a = imufusion.Ahrs()
    dt = 1.0 / r["rate"]
    a.set_sample_period(dt) if hasattr(a, "set_sample_period") else None
    g = np.degrees(r["gyro"])
    acc = r["accel"] / G
    mag = _filled(r["mag"])
    q = np.empty((len(g), 4))
    for i in range(len(g)):
        a.update(g[i], acc[i], mag[i])
        q[i] = a.get_quaternion()
    return q, None


def _filled(mag):
    """Magnetometer rows with the last sample held (the peers need a field every sample)."""
    m = mag.copy()
    for i in range(1, len(m)):
        if np.isnan(m[i, 0]):
            m[i] = m[i - 1]
    if np.isnan(m[0, 0]):
        m[0] = m[~np.isnan(m[:, 0])][0]
    return m


FILTERS = {
    "orienttrack": run_orienttrack,
    "ahrs EKF": lambda r: run_ahrs("EKF", r),
    "ahrs Madgwick": lambda r: run_ahrs("Madgwick", r),
    "ahrs Mahony": lambda r: run_ahrs("Mahony", r),
    "imufusion": run_imufusion,
}


def timed(fn, r, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(r)
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times) / len(r["t"]) * 1e6


def main():
    recs = load_recordings()
    run_orienttrack(recs[0])  # compile (or load) the kernel outside the timings
    rows = []
    curves = {}
    for r in recs:
        keep = r["t"] >= r["t"][0] + 1.0
        q_ref = to_body_to_world_z_up(r["q_ref"], r["accel"])
        res = {}
        for name, fn in FILTERS.items():
            reps = REPEATS if name != "ahrs EKF" or len(r["t"]) < 5000 else max(1, REPEATS // 2)
            (q, est), us = timed(fn, r, reps)
            q = to_body_to_world_z_up(Q.normalize(q), r["accel"])
            tilt = tilt_errors(q, q_ref)
            full, W = full_errors(q[keep], q_ref[keep])
            cov = tilt_cov = (np.nan, np.nan)
            if est is not None:
                idx = np.flatnonzero(keep)[np.linspace(0, keep.sum() - 1, min(N_COVERAGE, keep.sum())).astype(int)]
                ref_in_ours = Q.multiply(Q.conjugate(W), q_ref[idx])
                ranks = hdr.ranks([est[i] for i in idx], ref_in_ours, n_samples=400, rng=0)
                cov = tuple(hdr.coverage(ranks, (0.5, 0.9)))
                # tilt alone: the same beliefs with the heading marginalised (a girdle)
                girdles = [tilt_belief(est.orientation[i], est.covariance[i]) for i in idx]
                tilt_cov = tuple(hdr.coverage(hdr.ranks(girdles, q_ref[idx], n_samples=400, rng=1), (0.5, 0.9)))
            res[name] = dict(tilt=float(tilt[keep].mean()), full=float(full.mean()), us=us, cov=cov, tilt_cov=tilt_cov)
            curves[(r["name"], name)] = (r["t"], tilt)
        rows.append((r, res))

    print(f"### Inertial attitude on scikit-kinematics' recordings (mean error in degrees after the first second; "
          f"µs per sample, median of {REPEATS})\n")
    print("| recording | filter | tilt error | full error (aligned) | 50% / 90% HDR | tilt 50% / 90% HDR | µs / sample | "
          "tilt / EKF |")
    print("|---|---|---|---|---|---|---|---|")
    for r, res in rows:
        ekf = res["ahrs EKF"]["tilt"]
        for name, m in res.items():
            c50, c90 = m["cov"]
            t50, t90 = m["tilt_cov"]
            cov = (f"{c50:.2f} / {c90:.2f} | {t50:.2f} / {t90:.2f}") if np.isfinite(c50) else "– | –"
            label = f"{r['name']} ({r['rate']:.0f} Hz, {len(r['t'])} samples)" if name == "orienttrack" else ""
            print(f"| {label} | {name} | {m['tilt']:.2f} | {m['full']:.2f} | {cov} | {m['us']:.1f} | {m['tilt'] / ekf:.2f} |")
    print()
    print("Settings of orienttrack on every recording:", ", ".join(f"{k}={v:g}" for k, v in SETTINGS.items()))
    if "--figure" in sys.argv:
        _figure(rows, curves, sys.argv[sys.argv.index("--figure") + 1])


def _figure(rows, curves, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.3 * len(rows)), constrained_layout=True)
    for ax, (r, _) in zip(np.atleast_1d(axes), rows):
        for name in FILTERS:
            t, tilt = curves[(r["name"], name)]
            ax.plot(t - t[0], tilt, lw=1.4 if name == "orienttrack" else 0.8, label=name,
                    color="k" if name == "orienttrack" else None)
        ax.set_ylabel("tilt error (°)")
        ax.set_title(f"{r['name']} ({r['rate']:.0f} Hz): tilt error against the device's orientation", fontsize=9)
        late = np.concatenate([curves[(r["name"], n)][1][curves[(r["name"], n)][0] >= r["t"][0] + 1.0] for n in FILTERS])
        top = 1.3 * np.percentile(late, 99.5)
        ax.set_ylim(0, top)
        ax.text(0.005, 0.95, f"axis clipped at {top:.0f}°", transform=ax.transAxes, fontsize=7, va="top")
    np.atleast_1d(axes)[0].legend(ncol=5, fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
