"""A simulated inertial measurement unit with known truth, for tests, examples and the
visual-inertial tools.

:func:`simulate_imu` draws a smooth random rotation, integrates it exactly, and writes what a
gyroscope (with a random-walk bias and white noise), an accelerometer (gravity plus a smooth
linear acceleration and bursts of strong acceleration, plus white noise) and a magnetometer
(the Earth field plus a temporary magnetic disturbance, plus white noise) would read.

Conventions: the orientation is body-to-world (``v_world = q ⊗ v_body ⊗ q*``, scalar-first),
world z up and world x toward magnetic north (the field lies in the x-z plane with dip
``dip`` below the horizon). The gyro sample ``i`` is the rate over ``[t[i-1], t[i]]``:
``q[i] = q[i-1] ⊗ exp((gyro[i] - bias[i] - noise[i]) dt)``. The accelerometer reads the
specific force ``R(q)ᵀ (g ẑ + a_linear)`` (up at rest), the magnetometer ``R(q)ᵀ field`` with
the field of norm 1 (units of the undisturbed field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from .. import quaternion as Q
from .._validation import as_rng

__all__ = ["IMURecording", "simulate_imu"]

GRAVITY = 9.80665


@dataclass(frozen=True)
class IMURecording:
    """A simulated IMU stream with its truth.

    Attributes
    ----------
    t : (n,) seconds
    gyro : (n, 3) rad/s, body frame
    accel : (n, 3) m/s², body frame (specific force)
    mag : (n, 3) units of the undisturbed field, body frame
    orientation : (n, 4) true body-to-world quaternions (canonical sign)
    bias : (n, 3) true gyro bias, rad/s
    linear_acceleration : (n, 3) true world-frame linear acceleration, m/s²
    accel_burst : (n,) bool, inside a burst of strong linear acceleration
    mag_disturbed : (n,) bool, inside the magnetic disturbance
    field : (3,) the undisturbed world-frame field (unit)
    """

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    orientation: np.ndarray
    bias: np.ndarray
    linear_acceleration: np.ndarray
    accel_burst: np.ndarray
    mag_disturbed: np.ndarray
    field: np.ndarray


def _positive(x, name, allow_zero=True):
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise ValueError(f"{name} must be finite and {'>=' if allow_zero else '>'} 0, got {x}")
    return x


def _smooth_rates(t, rms, rng, n_terms=6):
    """Body angular velocity (n, 3): sums of sinusoids of 0.03-0.6 Hz with the given rms per axis."""
    f = rng.uniform(0.03, 0.6, (3, n_terms))
    phase = rng.uniform(0, 2 * np.pi, (3, n_terms))
    amp = rng.normal(size=(3, n_terms))
    amp *= rms * math.sqrt(2.0) / np.sqrt(np.sum(amp**2, axis=1, keepdims=True))
    return np.einsum("ak,nak->na", amp, np.sin(2 * np.pi * f[None] * t[:, None, None] + phase[None]))


def _hamilton(p, q):
    """Normalised Hamilton product of two quaternions (4,) (the integration step)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    r = np.array([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                  pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw])
    return r / math.sqrt(r @ r)


def _gauss_markov(n, dt, std, tau, gen):
    """(n, 3) first-order Gauss-Markov process, stationary std ``std``, correlation time ``tau``."""
    a = math.exp(-dt / tau)
    drive = gen.normal(scale=std * math.sqrt(1 - a * a), size=(n, 3))
    drive[0] = gen.normal(scale=std, size=3)
    return lfilter([1.0], [1.0, -a], drive, axis=0)


def _window(t, start, length):
    """Hann window of the given length starting at ``start`` (0 outside)."""
    x = (t - start) / length
    w = np.where((x > 0) & (x < 1), np.sin(np.pi * np.clip(x, 0, 1)) ** 2, 0.0)
    return w


def simulate_imu(duration: float = 60.0, rate: float = 100.0, *, angular_rate: float = 0.8,
                 gyro_noise: float = 0.001, initial_bias_std: float = 0.02, bias_noise: float = 1e-4,
                 accel_noise: float = 0.03, motion_accel: float = 0.15, motion_accel_time: float = 0.2,
                 bursts: int = 3, burst_accel: float = 4.0, burst_duration: float = 1.0,
                 mag_noise: float = 0.005, mag_error: float = 0.02, mag_error_time: float = 1.0,
                 dip: float = math.radians(60.0),
                 disturbance: tuple | None = (0.55, 5.0, 0.5), rng=None) -> IMURecording:
    """Simulate an IMU at ``rate`` Hz for ``duration`` seconds.

    Parameters
    ----------
    duration, rate : float
        Seconds and samples per second (``n = round(duration * rate) + 1`` samples from 0).
    angular_rate : float
        RMS of each body angular-velocity component, rad/s (smooth random motion).
    gyro_noise : float
        White gyro noise density, rad/s/√Hz (per-sample std ``gyro_noise / sqrt(dt)``).
    initial_bias_std, bias_noise : float
        Initial bias std (rad/s, per axis) and its random-walk density (rad/s²/√Hz).
    accel_noise : float
        White accelerometer noise per sample, m/s².
    motion_accel, motion_accel_time : float
        Ordinary linear acceleration: a world-frame Gauss-Markov process with this std per
        axis (m/s²) and correlation time (s); a rate-independent error of the gravity
        direction.
    bursts, burst_accel, burst_duration : int, float, float
        Number of bursts of strong linear acceleration (random 3-D direction, peak
        ``burst_accel`` m/s², Hann-shaped over ``burst_duration`` s), after the first 5 s.
    mag_noise : float
        White magnetometer noise per sample and axis, fraction of the field.
    mag_error, mag_error_time : float
        Slowly varying error of the field (the local field's variation as the device moves):
        a world-frame Gauss-Markov process with this std per axis (fraction of the field)
        and correlation time (s).
    dip : float
        Inclination of the field below the horizon, radians.
    disturbance : (start_fraction, length_s, strength) or None
        A world-fixed extra field of ``strength`` (fraction of the field, random direction),
        Hann-ramped over ``length_s`` seconds from ``start_fraction * duration``.
    rng : None, int or numpy.random.Generator

    Returns
    -------
    IMURecording
    """
    duration = _positive(duration, "duration", allow_zero=False)
    rate = _positive(rate, "rate", allow_zero=False)
    for name, v in (("angular_rate", angular_rate), ("gyro_noise", gyro_noise), ("initial_bias_std", initial_bias_std),
                    ("bias_noise", bias_noise), ("accel_noise", accel_noise), ("motion_accel", motion_accel),
                    ("burst_accel", burst_accel), ("mag_noise", mag_noise)):
        _positive(v, name)
    motion_accel_time = _positive(motion_accel_time, "motion_accel_time", allow_zero=False)
    mag_error = _positive(mag_error, "mag_error")
    mag_error_time = _positive(mag_error_time, "mag_error_time", allow_zero=False)
    burst_duration = _positive(burst_duration, "burst_duration", allow_zero=False)
    if isinstance(bursts, bool) or not isinstance(bursts, (int, np.integer)) or bursts < 0:
        raise ValueError(f"bursts must be a non-negative integer, got {bursts!r}")
    gen = as_rng(rng)
    n = int(round(duration * rate)) + 1
    dt = 1.0 / rate
    t = np.arange(n) * dt

    omega = _smooth_rates(t, angular_rate, gen)
    q = np.empty((n, 4))
    q[0] = Q.random(rng=gen)
    steps = Q.from_rotvec(omega[1:] * dt)
    for i in range(1, n):
        q[i] = _hamilton(q[i - 1], steps[i - 1])

    bias = gen.normal(scale=initial_bias_std, size=3) + np.concatenate(
        [np.zeros((1, 3)), np.cumsum(gen.normal(scale=bias_noise * math.sqrt(dt), size=(n - 1, 3)), axis=0)])
    gyro = omega + bias + gen.normal(scale=gyro_noise / math.sqrt(dt), size=(n, 3))
    gyro[0] = bias[0] + gen.normal(scale=gyro_noise / math.sqrt(dt), size=3)

    # linear acceleration: Gauss-Markov motion plus bursts
    lin = _gauss_markov(n, dt, motion_accel, motion_accel_time, gen)
    burst = np.zeros(n, dtype=bool)
    if bursts and duration > 5.0 + burst_duration:
        starts = gen.uniform(5.0, duration - burst_duration, bursts)
        for s0 in starts:
            d = gen.normal(size=3)
            w = _window(t, s0, burst_duration)
            lin += burst_accel * (d / np.linalg.norm(d))[None] * w[:, None]
            burst |= w > 0
    R = Q.to_matrix(q)
    up = np.array([0.0, 0.0, GRAVITY])
    accel = np.einsum("nji,nj->ni", R, up + lin) + gen.normal(scale=accel_noise, size=(n, 3))

    field = np.array([math.cos(dip), 0.0, -math.sin(dip)])
    extra = _gauss_markov(n, dt, mag_error, mag_error_time, gen)
    disturbed = np.zeros(n, dtype=bool)
    if disturbance is not None:
        start_fraction, length, strength = disturbance
        d = gen.normal(size=3)
        w = _window(t, float(start_fraction) * duration, float(length))
        extra += float(strength) * (d / np.linalg.norm(d))[None] * w[:, None]
        disturbed = w > 0
    mag = np.einsum("nji,nj->ni", R, field + extra) + gen.normal(scale=mag_noise, size=(n, 3))
    return IMURecording(t=t, gyro=gyro, accel=accel, mag=mag, orientation=Q.canonical(q), bias=bias,
                        linear_acceleration=lin, accel_burst=burst, mag_disturbed=disturbed, field=field)
