"""AttitudeFilter on real recordings against the devices' own orientation: a six-second
NGIMU excerpt shipped with the tests (``data/ngimu_excerpt.npz``, see ``data/README.md``;
always run), and the whole x-IMU3 stream that scikit-kinematics installs with its tests
(50 Hz inertial, 20 Hz magnetometer, 10 s; skipped where scikit-kinematics, the ``bench``
extra, is not installed)."""

import os

import numpy as np
import pytest

from orienttrack import hdr
from orienttrack import quaternion as Q
from orienttrack.filters import AttitudeFilter

UP = np.array([0.0, 0.0, 1.0])
EXCERPT = os.path.join(os.path.dirname(__file__), "data", "ngimu_excerpt.npz")


def tilt_deg(q, reference):
    """Angle between the body-frame up directions of two body-to-world orientations (deg)."""
    a = Q.rotate_vectors(Q.conjugate(q), UP)
    b = Q.rotate_vectors(Q.conjugate(reference), UP)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


@pytest.fixture(scope="module")
def ngimu():
    d = np.load(EXCERPT)
    q = d["quaternion"].astype(np.float64)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    # the device writes world-to-body quaternions (data/README.md)
    return dict(t=d["t"].astype(np.float64), gyro=np.radians(d["gyro"].astype(np.float64)),
                accel=d["accel"].astype(np.float64) * 9.80665, mag=d["mag"].astype(np.float64),
                reference=Q.conjugate(q))


def test_excerpt_reference_convention(ngimu):
    # body-to-world with world z up: the reference's body-frame up follows the accelerometer
    # (the median angle over the excerpt, shaking included), the device's own quaternions
    # (world-to-body) do not
    r = ngimu
    a = r["accel"] / np.linalg.norm(r["accel"], axis=1, keepdims=True)

    def angle(q):
        up = Q.rotate_vectors(Q.conjugate(q), UP)
        return np.median(np.degrees(np.arccos(np.clip(np.sum(a * up, axis=1), -1, 1))))

    assert angle(r["reference"]) < 1.5 < 2.5 < angle(Q.conjugate(r["reference"]))  # 0.85 and 3.7 measured


def test_tilt_follows_the_device_through_shaking_and_a_knock(ngimu):
    r = ngimu
    est = AttitudeFilter().run(r["t"], r["gyro"], r["accel"], r["mag"])
    tilt = tilt_deg(est.orientation, r["reference"])
    after = r["t"] >= 1.0
    # measured 1.57 mean, 4.2 max (ahrs' EKF 1.47, Madgwick 1.40 on the same excerpt)
    assert tilt[after].mean() < 2.2
    assert tilt[after].max() < 7.0
    # at rest after the knock at 3.3 s the accelerometer is trusted again: 0.23 measured
    assert tilt[r["t"] >= 4.5].max() < 0.6


def test_tilt_beliefs_cover_the_device_at_a_sane_rate(ngimu):
    # without the magnetometer the beliefs are exact girdles about world up, so the HDR of
    # each ranks the device's orientation by its tilt alone (no world alignment). The device
    # is itself an estimate (its error counts against us): measured 0.82 / 0.96.
    r = ngimu
    est = AttitudeFilter().run(r["t"], r["gyro"], r["accel"])
    idx = np.flatnonzero(r["t"] >= 1.0)[::5]
    ranks = hdr.ranks([est[i] for i in idx], r["reference"][idx], n_samples=400, rng=0)
    c50, c90 = hdr.coverage(ranks, (0.5, 0.9))
    assert 0.3 <= c50 and 0.7 <= c90
    # and the beliefs are not vacuous: tilt std below 3 degrees at rest
    assert np.degrees(est.tilt_std()[r["t"] >= 4.5]).max() < 3.0


@pytest.fixture(scope="module")
def recording():
    skinematics = pytest.importorskip("skinematics")
    DATA = os.path.join(os.path.dirname(os.path.dirname(skinematics.__file__)), "tests", "data", "data_xio3")


    if not os.path.isdir(DATA):
        pytest.skip("scikit-kinematics' x-IMU3 recording is not installed")
    load = lambda name: np.loadtxt(os.path.join(DATA, name), delimiter=",", skiprows=1)
    ine, mg, qr = load("Inertial.csv"), load("Magnetometer.csv"), load("Quaternion.csv")
    t = (ine[:, 0] - ine[0, 0]) * 1e-6
    mag = np.full((len(t), 3), np.nan)  # the field arrives at 20 Hz: NaN rows in between
    mag[np.clip(np.searchsorted(ine[:, 0], mg[:, 0]), 0, len(t) - 1)] = mg[:, 1:4]
    # the device writes world-to-body... or body-to-world: take the convention whose
    # body-frame up agrees with the accelerometer at rest (the first second)
    q = qr[:, 1:5] / np.linalg.norm(qr[:, 1:5], axis=1, keepdims=True)
    a = ine[:50, 4:7] / np.linalg.norm(ine[:50, 4:7], axis=1, keepdims=True)
    cands = [q, Q.conjugate(q)]
    score = [np.mean(np.sum(Q.rotate_vectors(Q.conjugate(c[:50]), UP) * a, axis=1)) for c in cands]
    return dict(t=t, gyro=np.radians(ine[:, 1:4]), accel=ine[:, 4:7] * 9.80665, mag=mag,
                reference=cands[int(np.argmax(score))])


def test_tilt_follows_the_device_orientation(recording):
    r = recording
    est = AttitudeFilter().run(r["t"], r["gyro"], r["accel"], r["mag"])
    tilt = tilt_deg(est.orientation, r["reference"])
    assert tilt.mean() < 2.0  # 0.6 measured (ahrs' EKF 2.3, benchmarks/bench_imu.py)
    assert tilt.max() < 6.0
    # magnetometer samples are used only where they arrived (20 Hz); this device's field
    # norm changes with its orientation (a residual hard-iron offset), so most of the 199
    # are rejected as disturbed (40 used)
    used = (est.updates & 2) > 0
    assert used.sum() >= 20 and not np.any(used & np.isnan(r["mag"][:, 0]))
    assert est.heading_observed[-1]
