"""Causal fixed-lag smoother on gtsam over ``Rot3`` orientations and angular velocities.

One orientation ``R_t`` (``gtsam.Rot3``) and one body-frame angular velocity ``w_t``
(``gtsam.Point3``, radians per frame) per frame, linked by

* a motion factor ``Log((R_t Exp(w_t))⁻¹ R_{t+1})`` with per-axis standard deviation
  ``rotation_sigma`` (a ``gtsam.CustomFactor`` with analytic Jacobians, below);
* a velocity factor ``w_{t+1} - w_t ~ N(0, accel_sigma² I)`` (``BetweenFactorPoint3``): the
  constant angular velocity with random-walk angular acceleration of
  :class:`~orienttrack.filters.motion.ConstantVelocity`;
* a measurement factor per frame, ``PriorFactorRot3`` at the frame's mode with the tangent
  covariance of its Bingham (:func:`~orienttrack.filters.gtsam_smoother.bingham_tangent_covariance`),
  divided by ``power`` (a tempered likelihood), behind a Huber M-estimator so that a wrong
  frame is down-weighted instead of dragging the track.

``gtsam.IncrementalFixedLagSmoother`` (iSAM2) keeps the last ``lag`` frames as variables and
marginalises older ones. :meth:`FixedLagSmoother.run` adds each frame in turn and reads the
estimate and marginal covariance of the newest orientation, so the belief at frame ``t``
uses frames ``0..t`` only (a causal tracker); the lag lets the last frames be relinearised.
The belief is converted back to a Bingham with
:func:`~orienttrack.filters.gtsam_smoother.covariance_to_bingham` (``full=True``).

Jacobians of the motion factor (right perturbations ``R exp(d)``, gtsam's convention; with
``D = (R_t E)⁻¹ R_{t+1}``, ``E = Exp(w)``, ``e = Log(D)``):
``de/dR_{t+1} = Jr⁻¹(e)``, ``de/dR_t = -Jr⁻¹(e) R_{t+1}ᵀ R_t`` and
``de/dw = -Jr⁻¹(e) D⁻¹ Jr(w)``, with the right Jacobians of SO(3) from ``gtsam.Rot3``'s
``LogmapDerivative`` / ``ExpmapDerivative``.

gtsam is imported when a smoother is built, never by ``import orienttrack``; without it,
building one raises :class:`~orienttrack.errors.MissingDependencyError`.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from ..errors import missing_dependency
from .._validation import as_positive_int
from ..distributions.bingham import Bingham
from .gtsam_smoother import bingham_tangent_covariance, covariance_to_bingham

__all__ = ["FixedLagSmoother"]


def _positive(x, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}")
    v = float(x)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return v


class FixedLagSmoother:
    """Causal fixed-lag smoother over orientation and angular velocity (see the module notes).

    Parameters
    ----------
    rotation_sigma : float
        Per-axis standard deviation of the motion factor (radians per frame).
    accel_sigma : float
        Per-axis standard deviation of the angular-velocity change per frame.
    initial_velocity_sigma : float
        Per-axis standard deviation of the prior on ``w_0``.
    lag : int
        Frames kept as variables (at least 2).
    power : float
        Likelihood power in ``(0, 1]``: each frame's covariance is divided by it.
    robust_scale : float
        Huber threshold in whitened units (standard deviations).
    """

    def __init__(self, rotation_sigma: float, accel_sigma: float, initial_velocity_sigma: float = 0.05,
                 lag: int = 10, power: float = 1.0, robust_scale: float = 2.0):
        with missing_dependency("orienttrack.filters.gtsam_fixed_lag.FixedLagSmoother"):  # fail early
            import gtsam  # noqa: F401

        self.rotation_sigma = _positive(rotation_sigma, "rotation_sigma")
        self.accel_sigma = _positive(accel_sigma, "accel_sigma")
        self.initial_velocity_sigma = _positive(initial_velocity_sigma, "initial_velocity_sigma")
        self.lag = as_positive_int(lag, "lag")
        if self.lag < 2:
            raise ValueError(f"lag must be at least 2 frames, got {lag!r}")
        p = _positive(power, "power")
        if p > 1.0:
            raise ValueError(f"power must lie in (0, 1], got {power!r}")
        self.power = p
        self.robust_scale = _positive(robust_scale, "robust_scale")

    def _motion_factor(self, kx, kw, kx1):
        import gtsam

        model = gtsam.noiseModel.Isotropic.Sigma(3, self.rotation_sigma)

        def error(this, values, jacobians):
            r0 = values.atRot3(this.keys()[0])
            w = np.asarray(values.atPoint3(this.keys()[1]), dtype=float)
            r1 = values.atRot3(this.keys()[2])
            E = gtsam.Rot3.Expmap(w)
            D = E.inverse().compose(r0.inverse()).compose(r1)
            e = gtsam.Rot3.Logmap(D)
            if jacobians is not None:
                jinv = gtsam.Rot3.LogmapDerivative(e)
                jacobians[0] = -jinv @ (r1.matrix().T @ r0.matrix())
                jacobians[1] = -jinv @ D.matrix().T @ gtsam.Rot3.ExpmapDerivative(w)
                jacobians[2] = jinv
            return e

        return gtsam.CustomFactor(model, [kx, kw, kx1], error)

    def _measurement(self, key, z):
        import gtsam

        mode, cov = bingham_tangent_covariance(z)
        cov = 0.5 * (cov + cov.T) / self.power
        base = gtsam.noiseModel.Gaussian.Covariance(cov)
        robust = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self.robust_scale), base)
        return gtsam.PriorFactorRot3(key, gtsam.Rot3.Quaternion(*(float(v) for v in mode)), robust), mode

    def run(self, measurements) -> list:
        """Track a sequence; returns the causal belief (a Bingham) after each frame.

        Parameters
        ----------
        measurements : sequence of T Bingham or None
            Per-frame likelihoods (``None``: a missing frame, carried by the motion model);
            the first frame must have one.

        Returns
        -------
        list of T Bingham
        """
        import gtsam

        ms = list(measurements)
        if not ms or ms[0] is None:
            raise ValueError("measurements must start with a measured frame")
        for i, z in enumerate(ms):
            if z is not None and not isinstance(z, Bingham):
                raise TypeError(f"measurements[{i}] must be a Bingham or None, got {type(z).__name__}")
        X = lambda t: gtsam.symbol("x", t)  # noqa: E731
        W = lambda t: gtsam.symbol("w", t)  # noqa: E731
        params = gtsam.ISAM2Params()
        smoother = gtsam.IncrementalFixedLagSmoother(float(self.lag), params)
        accel = gtsam.noiseModel.Isotropic.Sigma(3, self.accel_sigma)
        out = []
        r_prev = w_prev = None
        for t, z in enumerate(ms):
            graph = gtsam.NonlinearFactorGraph()
            values = gtsam.Values()
            stamps = {}
            if t == 0:
                factor, mode = self._measurement(X(0), z)
                graph.add(factor)
                graph.add(gtsam.PriorFactorPoint3(W(0), gtsam.Point3(0.0, 0.0, 0.0),
                                                  gtsam.noiseModel.Isotropic.Sigma(3, self.initial_velocity_sigma)))
                values.insert(X(0), gtsam.Rot3.Quaternion(*(float(v) for v in mode)))
                values.insert(W(0), gtsam.Point3(0.0, 0.0, 0.0))
            else:
                graph.add(self._motion_factor(X(t - 1), W(t - 1), X(t)))
                graph.add(gtsam.BetweenFactorPoint3(W(t - 1), W(t), gtsam.Point3(0.0, 0.0, 0.0), accel))
                if z is not None:
                    graph.add(self._measurement(X(t), z)[0])
                values.insert(X(t), r_prev.compose(gtsam.Rot3.Expmap(w_prev)))
                values.insert(W(t), gtsam.Point3(*w_prev))
            stamps[X(t)] = float(t)
            stamps[W(t)] = float(t)
            ts = gtsam.FixedLagSmootherKeyTimestampMap()
            for k, v in stamps.items():
                ts.insert((k, v))
            smoother.update(graph, values, ts)
            est = smoother.calculateEstimate()
            r_prev = est.atRot3(X(t))
            w_prev = np.asarray(est.atPoint3(W(t)), dtype=float)
            cov = smoother.marginalCovariance(X(t))
            q = r_prev.toQuaternion()
            mode = Q.canonical(np.array([q.w(), q.x(), q.y(), q.z()]))
            out.append(covariance_to_bingham(mode, cov, full=True))
        return out

    def __repr__(self) -> str:
        return (f"FixedLagSmoother(rotation_sigma={self.rotation_sigma:g}, accel_sigma={self.accel_sigma:g}, "
                f"lag={self.lag})")
