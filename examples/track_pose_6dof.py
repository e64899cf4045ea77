"""Track a 6-DoF pose: filterpy's Kalman filter for the translation, orienttrack for the rotation.

A pose estimator gives, for every camera frame, a noisy position of the object (metres) and a
distribution over its orientation (here an isotropic Bingham about a noisy rotation, as a learned
estimator such as Bingham Regression outputs). A robot wants a smooth pose at every frame:

* the **translation** is tracked by ``filterpy.kalman.KalmanFilter`` with a constant-velocity
  model (state: position and velocity, 6-D; measurement: position, 3-D);
* the **rotation** is tracked by :class:`orienttrack.filters.BinghamFilter` with a
  constant-angular-velocity model: a :class:`orienttrack.filters.StepEstimator` keeps a
  body-frame angular-velocity estimate, hands it to ``predict`` as a known step with its
  uncertainty, and corrects it from each update's innovation.

Both filters run in one loop over the frames, predict then update, as they would on a robot.
The script prints the per-frame and filtered errors of both halves of the pose and exits
non-zero if filtering does not improve them.

Run: ``python examples/track_pose_6dof.py`` (a few seconds; ``ORIENTTRACK_FAST=1`` shortens it).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
from filterpy.kalman import KalmanFilter

from orienttrack import quaternion as Q
from orienttrack.distributions import IsotropicBingham
from orienttrack.filters import BinghamFilter, ConstantVelocity, StepEstimator
from orienttrack.filters.motion import sigma_to_kappa
from orienttrack.trajectory import random_trajectory

FAST = os.environ.get("ORIENTTRACK_FAST") == "1"
N_FRAMES = 60 if FAST else 200
DT = 1.0 / 30.0                      # seconds per frame
POSITION_STD = 0.02                  # metres, per axis, of the per-frame position estimate
ROTATION_STD = math.radians(8.0)     # radians, per axis, of the per-frame rotation estimate


def simulate(rng):
    """True poses (smooth rotation, constant-velocity translation with small accelerations) and
    per-frame pose estimates (position with Gaussian noise, rotation as an isotropic Bingham)."""
    traj = random_trajectory(N_FRAMES, rng, angular_speed=0.04, smoothness=0.97)
    accel = rng.normal(0.0, 0.05, (N_FRAMES, 3))           # m/s^2
    velocity = np.array([0.3, -0.1, 0.05]) + np.cumsum(accel, axis=0) * DT
    position = np.cumsum(velocity, axis=0) * DT + np.array([0.0, 0.0, 1.0])
    measured_position = position + rng.normal(0.0, POSITION_STD, position.shape)
    noisy = Q.multiply(traj.quaternions, Q.from_rotvec(rng.normal(0.0, ROTATION_STD, (N_FRAMES, 3))))
    rotation_estimates = [IsotropicBingham(q, sigma_to_kappa(ROTATION_STD)) for q in noisy]
    return traj.quaternions, position, measured_position, rotation_estimates


def translation_filter() -> KalmanFilter:
    """Constant-velocity Kalman filter: x = (p, v) in metres and metres per second."""
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.F = np.eye(6)
    kf.F[:3, 3:] = DT * np.eye(3)
    kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
    kf.R = POSITION_STD**2 * np.eye(3)
    q = 0.05**2  # white acceleration (m/s^2)^2: discrete process noise of the constant-velocity model
    block = np.array([[DT**4 / 4, DT**3 / 2], [DT**3 / 2, DT**2]]) * q
    kf.Q = np.kron(block, np.eye(3))  # (p, v) blocks of 3: [[dt^4/4, dt^3/2], [dt^3/2, dt^2]] q per axis
    kf.P = np.diag([POSITION_STD**2] * 3 + [1.0] * 3)
    return kf


def main() -> int:
    rng = np.random.default_rng(7)
    truth_q, truth_p, meas_p, meas_q = simulate(rng)

    kf = translation_filter()
    kf.x = np.concatenate([meas_p[0], np.zeros(3)])
    rotation = BinghamFilter()                                    # uniform prior
    velocity = StepEstimator(ConstantVelocity(accel_sigma=0.002, sigma=0.04), gain=0.1, state_sigma=0.005)

    est_p, est_q = [], []
    for t in range(N_FRAMES):
        if t > 0:
            kf.predict()
            delta, sigma = velocity.prediction()                  # step and its per-axis std, radians
            rotation.predict(delta, noise=IsotropicBingham(Q.identity(), sigma_to_kappa(sigma)))
            predicted = rotation.belief.mode()
        kf.update(meas_p[t])
        rotation.update(meas_q[t])
        belief = rotation.belief
        if t > 0:
            velocity.correct(predicted, belief.mode())
        est_p.append(kf.x[:3].copy())
        est_q.append(belief.mode())

    est_p, est_q = np.array(est_p), np.array(est_q)
    skip = N_FRAMES // 5  # both filters start from nothing: score after the first fifth
    pos_meas = np.linalg.norm(meas_p - truth_p, axis=1)[skip:].mean() * 100
    pos_filt = np.linalg.norm(est_p - truth_p, axis=1)[skip:].mean() * 100
    rot_meas = np.degrees(Q.angle(np.stack([m.mode() for m in meas_q]), truth_q))[skip:].mean()
    rot_filt = np.degrees(Q.angle(est_q, truth_q))[skip:].mean()
    print(f"{N_FRAMES} frames at {1 / DT:.0f} Hz")
    print("| pose part | per-frame error | filtered error |")
    print("|---|---|---|")
    print(f"| translation (cm) | {pos_meas:.2f} | {pos_filt:.2f} |")
    print(f"| rotation (deg) | {rot_meas:.2f} | {rot_filt:.2f} |")
    print("angular velocity estimate (deg/frame):", np.round(np.degrees(velocity.state), 2))
    ok = pos_filt < 0.8 * pos_meas and rot_filt < 0.8 * rot_meas
    print("filtering improves both halves of the pose" if ok else "FAILED: filtering did not improve the pose")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
