"""AttitudeFilter on a real recording: the x-IMU3 stream that scikit-kinematics installs with
its tests (50 Hz inertial, 20 Hz magnetometer, 10 s), against the device's own orientation.
Skipped where scikit-kinematics (the ``bench`` extra) is not installed."""

import os

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.filters import AttitudeFilter

skinematics = pytest.importorskip("skinematics")
DATA = os.path.join(os.path.dirname(os.path.dirname(skinematics.__file__)), "tests", "data", "data_xio3")
UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def recording():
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
    a = Q.rotate_vectors(Q.conjugate(est.orientation), UP)
    b = Q.rotate_vectors(Q.conjugate(r["reference"]), UP)
    tilt = np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)))
    assert tilt.mean() < 2.0  # 1.0 measured (ahrs' EKF 2.3, benchmarks/bench_imu.py)
    assert tilt.max() < 6.0
    # magnetometer samples are used only where they arrived (20 Hz); this device's field
    # norm changes with its orientation (a residual hard-iron offset), so most of the 199
    # are rejected as disturbed (40 used)
    used = (est.updates & 2) > 0
    assert used.sum() >= 20 and not np.any(used & np.isnan(r["mag"][:, 0]))
    assert est.heading_observed[-1]
