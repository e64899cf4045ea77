"""Filters and smoothers fusing per-frame orientation distributions with a motion model.

Every filter shares one interface (:class:`~orienttrack.filters.base.Filter`):
``predict(delta=None, noise=..., frame="body"|"world")``, ``update(measurement,
outlier_weight=None)``, ``belief`` and ``run(measurements, deltas=None)``.

* :class:`BinghamFilter` -- Bingham Kalman filter, batched over ``B`` tracks;
* :class:`HistogramFilter` -- grid Bayes filter with a forward-backward smoother and the
  MAP (Viterbi) path;
* :class:`ParticleFilter` -- particle filter with ESS-triggered resampling and roughening;
* motion models (:mod:`~orienttrack.filters.motion`): :class:`RandomWalk`,
  :class:`ConstantVelocity` (angular-velocity state), :class:`Gyro` (measured rate with noise
  and a bias state); :class:`ParticleFilter` carries their state per particle (``motion=``) and
  :func:`run_with_steps` hands a :class:`StepEstimator`'s steps to the other filters;
* :func:`fit_settings` -- a filter's settings (likelihood power, noise, belief inflation)
  chosen on validation sequences by held-out log-likelihood, comparing calibration methods;
* :func:`fuse_views` -- multi-view fusion of calibrated cameras;
* :class:`GtsamSmoother` -- batch factor-graph smoother over ``Rot3`` (imports gtsam
  when first accessed, never at ``import orienttrack.filters``);
* :class:`AttitudeFilter` -- inertial attitude (orientation and gyro bias) from a gyroscope,
  an accelerometer and optionally a magnetometer, with Bingham beliefs (girdles without a
  heading reference); :func:`simulate_imu` simulates such a stream with known truth;
* :func:`simulate_sequence` -- the seeded simulator of tracking sequences, with the
  evaluation helpers of :mod:`orienttrack.filters.evaluation`.
"""

from .attitude import AttitudeEstimates, AttitudeFilter
from .base import Filter
from .bingham_filter import BinghamFilter
from .evaluation import hdr_coverage, mean_angular_error, mean_log_likelihood, point_estimates
from .fusion import fuse_views
from .histogram_filter import HistogramFilter
from .motion import ConstantVelocity, Gyro, MotionModel, RandomWalk, StepEstimator, run_with_steps
from .settings import (
    CoverageCalibration,
    FittedSettings,
    ValidationSequence,
    calibrate_coverage,
    fit_settings,
    integrated_autocorrelation,
    tempered,
)
from .particle_filter import ParticleFilter
from .imu_simulation import IMURecording, simulate_imu
from .simulate import SimulatedSequence, simulate_sequence

__all__ = [
    "Filter",
    "AttitudeFilter",
    "AttitudeEstimates",
    "IMURecording",
    "simulate_imu",
    "BinghamFilter",
    "HistogramFilter",
    "ParticleFilter",
    "MotionModel",
    "RandomWalk",
    "ConstantVelocity",
    "Gyro",
    "StepEstimator",
    "run_with_steps",
    "fit_settings",
    "calibrate_coverage",
    "CoverageCalibration",
    "FittedSettings",
    "ValidationSequence",
    "integrated_autocorrelation",
    "tempered",
    "GtsamSmoother",
    "fuse_views",
    "simulate_sequence",
    "SimulatedSequence",
    "mean_angular_error",
    "mean_log_likelihood",
    "hdr_coverage",
    "point_estimates",
]


def __getattr__(name):
    if name == "GtsamSmoother":
        from .gtsam_smoother import GtsamSmoother

        return GtsamSmoother
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
