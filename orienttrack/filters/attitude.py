"""Inertial attitude filter: orientation and gyro bias from a gyroscope, an accelerometer and
optionally a magnetometer, with beliefs as Bingham distributions.

Choice of estimator
-------------------
A multiplicative error-state Kalman filter (MEKF) over the body-to-world orientation ``q`` and
the gyro bias ``b``, with a 6 x 6 covariance of the error ``(δθ, δb)``,
``q_true = exp(δθ) ⊗ q`` (``δθ`` a world-frame rotation vector). Why this one: between two
IMU samples the orientation moves by a fraction of a degree and every measurement is a
near-linear function of a small ``δθ``, so the tangent Gaussian is accurate where the
filter runs, it carries the orientation–bias correlation that a Rao-Blackwellised particle
filter would need hundreds of particles for, and one step is a few hundred floating-point
operations — a compiled loop runs a sample in 1.5-12 µs (``benchmarks/bench_imu.py``),
where a Bingham–Gauss filter would need a normaliser and a moment fit per step. The
Bingham enters where its exactness matters: each belief is returned as the Bingham whose
log density matches the tangent Gaussian near the mode (:meth:`Bingham.from_information`),
and without a magnetometer the heading has zero information, so the belief is an exact
girdle about world up (flat in heading) rather than a made-up heading.

Model
-----
* **Prediction** with gyro sample ``i`` over ``dt = t[i] - t[i-1]``:
  ``q ← q ⊗ exp((ω_i - b) dt)``; the covariance grows by ``gyro_noise² dt`` (rad²) per
  axis and the bias by ``bias_noise² dt`` ((rad/s)²), with the exact discrete cross terms of
  the bias random walk. Noise *densities* make the prediction right for any ``dt``.
* **Accelerometer** (world up ``ẑ``): the measured direction ``a/|a|`` is a direction
  measurement of up (the girdle of :meth:`Bingham.from_direction`, linearised):
  innovation ``ẑ - R(q) a/|a|``, per-sample direction variance
  ``(accel_noise² + max(s², e²)) / g²``: ``accel_noise`` is the sensor's own error (noise
  and residual offset, a datasheet figure) and the linear acceleration is measured from the
  data: ``e = |a| - g`` is its component along gravity in this sample and ``s`` its level,
  ``s² = (π/2) m²`` with ``m`` the running mean of ``|e|`` (clipped at the rejection limit)
  over ``accel_correlation_time``, taken as the per-axis level of an isotropic linear
  acceleration. At rest the accelerometer is trusted to its sensor error, so the tilt
  recovers within a fraction of a second after motion; in motion it is down-weighted by
  the motion's own size. Samples with ``| |a| - g | > accel_reject g`` are skipped; samples whose
  innovation exceeds ``gate`` standard deviations get their variance inflated by the excess
  (a heavy-tailed, self-recovering down-weighting of undetected linear acceleration).
* **Magnetometer** (world x toward magnetic north): only the heading of the field is used
  (innovation ``-atan2(m_y, m_x)`` of the world-frame field, exact Jacobian including the tilt
  coupling), variance ``(mag_noise² + Δn² + Δd²) / cos²(dip)`` where ``Δn`` and ``Δd`` are the
  changes of the field norm (fraction) and dip (rad) from their slow running reference; a
  change beyond ``mag_reject`` skips the sample, a large innovation inflates as above.
* **Time-correlated errors.** Accelerometer errors in motion (linear acceleration) and
  magnetometer errors (nearby iron) are correlated over a time ``τ`` far longer than a sample:
  treated as independent, the belief narrows with the sample rate. Each sample's variance is
  multiplied by ``max(1, 2 τ / dt)``, the white noise of the same low-frequency power as an
  error with correlation time ``τ`` (a Gauss–Markov error of variance ``s²`` has spectral
  density ``2 s² τ``). The information gathered per second is then independent of the rate:
  the same belief at 100 Hz and at 1 kHz (see the tests). ``accel_correlation_time`` and
  ``mag_correlation_time`` are in seconds (0: white errors).

Frames: body-to-world quaternions (``v_world = q ⊗ v_body ⊗ q*``), world z up, world x toward
magnetic north in the horizontal plane when a magnetometer is used; without one, the heading
of the first sample is that of the shortest rotation taking the measured up onto world up,
and it is not observed afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array
from ..distributions.bingham import Bingham

__all__ = ["AttitudeFilter", "AttitudeEstimates"]

GRAVITY = 9.80665


def _kernels():
    # imported on first use: `import orienttrack` loads no numba kernel
    from .._kernels import attitude

    return attitude


def _real(x, name, *, positive=False, allow_none=False):
    if x is None and allow_none:
        return None
    if isinstance(x, bool):
        raise TypeError(f"{name} must be a real number, got bool")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}") from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} must be finite and {'>' if positive else '>='} 0, got {v}")
    return v


def _belief(q, cov, heading_observed) -> Bingham:
    """Bingham of a world-frame rotation-vector covariance.

    With the heading unobserved its information is zero and the tilt information is made
    isotropic, ``2 / (P_xx + P_yy)`` per axis: the marginal over a uniformly unknown heading
    averages the tilt covariance over all rotations about up, and only an isotropic tilt
    term gives an exact girdle (a density invariant under every rotation about world up).
    """
    if heading_observed:
        info = np.linalg.inv(cov)
    else:
        info = np.zeros((3, 3))
        lam = 2.0 / (cov[0, 0] + cov[1, 1])
        info[0, 0] = info[1, 1] = lam
    return Bingham.from_information(q, 0.5 * (info + info.T), frame="world")


class AttitudeEstimates(Sequence):
    """The filter's estimate after each sample; item ``i`` is the belief as a Bingham.

    Beliefs are built on access from the stored per-sample parameters, so a long run stays
    cheap. Indexing with a slice returns another ``AttitudeEstimates``.

    Attributes
    ----------
    t : (n,) seconds
    orientation : (n, 4) body-to-world quaternion estimate (canonical sign). Without a
        magnetometer its heading is the gyro-integrated one relative to the start
        (unobserved; the beliefs are flat in it).
    covariance : (n, 3, 3) covariance of the world-frame rotation-vector error, rad²
    bias : (n, 3) gyro bias estimate, rad/s
    bias_std : (n, 3) its standard deviation, rad/s
    heading_observed : (n,) bool, a magnetometer sample has been used by then
    updates : (n,) int bit mask of the updates used at each sample (1 accelerometer,
        2 magnetometer)
    """

    def __init__(self, t, orientation, covariance, bias, bias_std, heading_observed, updates):
        self.t = t
        self.orientation = orientation
        self.covariance = covariance
        self.bias = bias
        self.bias_std = bias_std
        self.heading_observed = heading_observed
        self.updates = updates

    def __len__(self) -> int:
        return len(self.t)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return AttitudeEstimates(self.t[i], self.orientation[i], self.covariance[i], self.bias[i],
                                     self.bias_std[i], self.heading_observed[i], self.updates[i])
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"index must be an integer or a slice, got {type(i).__name__}")
        n = len(self.t)
        if not -n <= i < n:
            raise IndexError(f"index {i} out of range for {n} estimates")
        return _belief(self.orientation[i], self.covariance[i], bool(self.heading_observed[i]))

    def tilt_std(self) -> np.ndarray:
        """Per-axis standard deviation of the tilt (world x and y rotation errors), rad, (n,)."""
        return np.sqrt(0.5 * (self.covariance[:, 0, 0] + self.covariance[:, 1, 1]))

    def heading_std(self) -> np.ndarray:
        """Standard deviation of the heading (world z rotation error), rad, (n,); inf where
        the heading is unobserved."""
        return np.where(self.heading_observed, np.sqrt(self.covariance[:, 2, 2]), np.inf)

    def __repr__(self) -> str:
        return f"AttitudeEstimates(n={len(self)}, heading_observed={bool(np.any(self.heading_observed))})"


class AttitudeFilter:
    """Orientation and gyro-bias filter for IMU streams (see the module notes for the model).

    The defaults suit a consumer MEMS IMU carried by hand: the gyro noise covers
    scale-factor and misalignment errors under fast motion, not just the sensor's white noise
    (it was chosen on the real recordings of ``benchmarks/bench_imu.py``); the accelerometer
    noise is a calibrated consumer accelerometer's residual offset and noise (about 8 mg),
    the linear acceleration on top of it is measured from the data.

    Parameters
    ----------
    gyro_noise : float
        Gyro white-noise density, rad/s/√Hz (> 0).
    bias_noise : float
        Bias random-walk density, rad/s²/√Hz (>= 0).
    accel_noise : float
        Standard deviation of the accelerometer's own error per sample and axis, m/s² (> 0):
        sensor noise and residual offset (a datasheet figure). Linear acceleration is not
        part of it: its level is measured from the accelerometer's norm (module notes).
    mag_noise : float, optional
        Per-sample standard deviation of the magnetometer, as a fraction of the field (> 0);
        ``None`` is 0.05. Used only when magnetometer samples are given.
    accel_correlation_time, mag_correlation_time : float
        Correlation times (s, >= 0) of the accelerometer and magnetometer errors (module
        notes); defaults 0.25 s and 1.0 s.
    gravity : float
        Gravity, m/s².
    gate : float
        Innovation size in standard deviations beyond which a sample's variance is inflated
        by the excess (0 disables).
    accel_reject : float
        Accelerometer samples with ``| |a| - g | > accel_reject g`` are skipped.
    mag_reject : float
        Magnetometer samples whose norm (fraction) or dip (rad) differ from the running
        reference by more than this are skipped.
    mag_reference_time : float
        Time constant (s) of the running average of the field's norm and dip.
    initial_bias_std : float
        Prior standard deviation of each bias component, rad/s.

    Examples
    --------
    >>> f = AttitudeFilter(gyro_noise=0.002, bias_noise=1e-4, accel_noise=0.2, mag_noise=0.02)
    >>> est = f.run(t, gyro, accel, mag)                  # doctest: +SKIP
    >>> est[-1].mode(), f.bias                            # doctest: +SKIP
    """

    def __init__(self, gyro_noise: float = 0.02, bias_noise: float = 2e-4, accel_noise: float = 0.08,
                 mag_noise: float | None = None, *, accel_correlation_time: float = 0.25,
                 mag_correlation_time: float = 1.0, gravity: float = GRAVITY, gate: float = 3.0,
                 accel_reject: float = 0.5, mag_reject: float = 0.3, mag_reference_time: float = 10.0,
                 initial_bias_std: float = 0.02):
        self.gyro_noise = _real(gyro_noise, "gyro_noise", positive=True)
        self.bias_noise = _real(bias_noise, "bias_noise")
        self.accel_noise = _real(accel_noise, "accel_noise", positive=True)
        mag_noise = _real(mag_noise, "mag_noise", positive=True, allow_none=True)
        self.mag_noise = 0.05 if mag_noise is None else mag_noise
        self.accel_correlation_time = _real(accel_correlation_time, "accel_correlation_time")
        self.mag_correlation_time = _real(mag_correlation_time, "mag_correlation_time")
        self.gravity = _real(gravity, "gravity", positive=True)
        self.gate = _real(gate, "gate")
        self.accel_reject = _real(accel_reject, "accel_reject", positive=True)
        self.mag_reject = _real(mag_reject, "mag_reject", positive=True)
        self.mag_reference_time = _real(mag_reference_time, "mag_reference_time", positive=True)
        self.initial_bias_std = _real(initial_bias_std, "initial_bias_std")
        p = np.zeros(12)
        p[:] = [self.gyro_noise, self.bias_noise, self.accel_noise, self.accel_correlation_time, self.mag_noise,
                self.mag_correlation_time, self.gravity, self.gate, self.mag_reject, self.mag_reference_time,
                self.initial_bias_std, self.accel_reject]
        self._p = p
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the state: the next accelerometer sample initialises the orientation."""
        self._q = np.array([1.0, 0.0, 0.0, 0.0])
        self._b = np.zeros(3)
        self._P = np.zeros((6, 6))
        self._ref = np.zeros(4)  # field norm, dip, set; accelerometer motion level
        self._state = np.zeros(2)  # [initialised, t_last]
        self._dt = 0.0
        self._heading_observed = False
        self._work = np.empty((2, 4))

    @property
    def initialised(self) -> bool:
        """Whether an accelerometer sample has set the orientation."""
        return bool(self._state[0])

    @property
    def bias(self) -> np.ndarray:
        """Current gyro-bias estimate, rad/s, shape (3,) (a copy)."""
        return self._b.copy()

    @property
    def orientation(self) -> np.ndarray:
        """Current body-to-world quaternion estimate, shape (4,), canonical sign."""
        return Q.canonical(self._q)

    @property
    def covariance(self) -> np.ndarray:
        """Covariance (6, 6) of the error ``(δθ world-frame rotation vector, δb)`` (a copy)."""
        return self._P.copy()

    @property
    def heading_observed(self) -> bool:
        """Whether a magnetometer sample has been used."""
        return self._heading_observed

    @property
    def belief(self) -> Bingham:
        """The current belief over the orientation (girdle in heading without a magnetometer)."""
        self._check_initialised()
        return _belief(self._q, self._P[:3, :3], self._heading_observed)

    def _check_initialised(self):
        if not self._state[0]:
            raise RuntimeError("the filter has no orientation yet: call update_accel (or run) first")

    # ------------------------------------------------------------- step-wise
    def predict(self, gyro, dt) -> None:
        """Propagate with one gyro sample ``gyro`` (3,) rad/s over ``dt`` seconds (> 0)."""
        g = as_finite_array(gyro, "gyro")
        if g.shape != (3,):
            raise ValueError(f"gyro must have shape (3,), got {g.shape}")
        dt = _real(dt, "dt", positive=True)
        self._check_initialised()
        _kernels().predict(self._q, self._b, self._P, g, dt, self._p, self._work)
        self._dt = dt
        self._state[1] += dt

    def update_accel(self, accel) -> bool:
        """Update with one accelerometer sample (3,) m/s² (body frame); the first one
        initialises the orientation. Returns whether the sample was used."""
        a = self._vector(accel, "accel")
        k = _kernels()
        if not self._state[0]:
            ok = bool(k.initialise(self._q, self._b, self._P, a, np.zeros(3), False, self._p, self._ref))
            self._state[0] = float(ok)
            return ok
        return bool(k.update_accel(self._q, self._b, self._P, a, self._dt, self._p, self._ref))

    def update_mag(self, mag) -> bool:
        """Update the heading with one magnetometer sample (3,) (any unit, body frame).
        Returns whether the sample was used."""
        m = self._vector(mag, "mag")
        self._check_initialised()
        used = bool(_kernels().update_mag(self._q, self._b, self._P, m, self._dt, self._p, self._ref))
        self._heading_observed |= used
        return used

    @staticmethod
    def _vector(v, name):
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a numeric array, got {type(v).__name__}") from None
        if a.shape != (3,):
            raise ValueError(f"{name} must have shape (3,), got {a.shape}")
        return np.ascontiguousarray(a)

    # ------------------------------------------------------------------ run
    def run(self, t, gyro, accel, mag=None) -> AttitudeEstimates:
        """Filter a whole stream (continuing from the current state).

        Parameters
        ----------
        t : array_like of shape (n,)
            Sample times, seconds, strictly increasing (and after the last sample of a
            previous run).
        gyro : array_like of shape (n, 3)
            Angular velocity, rad/s, body frame; sample ``i`` is the rate over
            ``[t[i-1], t[i]]``.
        accel : array_like of shape (n, 3)
            Specific force, m/s², body frame (reads up at rest). Rows with NaN are skipped.
        mag : array_like of shape (n, 3), optional
            Magnetic field, any unit, body frame. Rows with NaN are skipped.

        Returns
        -------
        AttitudeEstimates
            One belief per sample (after its updates).
        """
        t = np.ascontiguousarray(as_finite_array(t, "t"))
        if t.ndim != 1 or len(t) == 0:
            raise ValueError(f"t must have shape (n,) with n >= 1, got {t.shape}")
        n = len(t)
        if n > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("t must be strictly increasing")
        if self._state[0] and t[0] <= self._state[1]:
            raise ValueError(f"t must start after the last filtered time {self._state[1]:.6g}")
        gyro = as_finite_array(gyro, "gyro")
        if gyro.shape != (n, 3):
            raise ValueError(f"gyro must have shape ({n}, 3), got {gyro.shape}")
        accel = self._stream(accel, "accel", n)
        use_mag = mag is not None
        mag = self._stream(mag, "mag", n) if use_mag else accel
        q_out = np.empty((n, 4))
        cov_out = np.empty((n, 3, 3))
        bias_out = np.empty((n, 3))
        used = np.zeros(n, dtype=np.int64)
        P_bias = np.empty((n, 3))
        _kernels().run(t, np.ascontiguousarray(gyro), accel, mag, use_mag, self._p, self._q, self._b, self._P,
                       self._ref, self._state, q_out, cov_out, bias_out, used, P_bias)
        heading = np.logical_or.accumulate((used & 2) > 0) | self._heading_observed
        self._heading_observed = bool(heading[-1])
        if n > 1:
            self._dt = float(t[-1] - t[-2])
        return AttitudeEstimates(t, Q.canonical(q_out), cov_out, bias_out, np.sqrt(P_bias), heading, used)

    @staticmethod
    def _stream(x, name, n):
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a numeric array, got {type(x).__name__}") from None
        if a.shape != (n, 3):
            raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
        if np.any(np.isinf(a)):
            raise ValueError(f"{name} must not contain inf (NaN rows mark missing samples)")
        return np.ascontiguousarray(a)

    def __repr__(self) -> str:
        return (f"AttitudeFilter(gyro_noise={self.gyro_noise:g}, bias_noise={self.bias_noise:g}, "
                f"accel_noise={self.accel_noise:g}, mag_noise={self.mag_noise:g})")
