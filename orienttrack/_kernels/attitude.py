"""Compiled kernels of the inertial attitude filter (:mod:`orienttrack.filters.attitude`).

A multiplicative (error-state) Kalman filter over orientation and gyro bias. The state is the
body-to-world quaternion ``q`` (scalar first), the gyro bias ``b`` (rad/s, body frame) and the
6 x 6 covariance ``P`` of the error ``(δθ, δb)`` with ``q_true = exp(δθ) ⊗ q`` (``δθ`` a
world-frame rotation vector) and ``b_true = b + δb``. See the facade module for the model;
these functions assume validated float64 input and write into the arrays they are given.

Parameter vector ``p`` (float64, see :data:`N_PARAMS`):

====  ============================================================================
0     gyro noise density (rad/s/√Hz)
1     bias random-walk density (rad/s²/√Hz)
2     accelerometer noise, per-sample standard deviation (m/s²)
3     accelerometer error correlation time (s)
4     magnetometer noise, per-sample standard deviation (fraction of the field)
5     magnetometer error correlation time (s)
6     gravity (m/s²)
7     innovation gate (Mahalanobis distance beyond which the noise is inflated)
8     magnetometer rejection: largest accepted norm (fraction) or dip (rad) change
9     time constant of the magnetic reference (norm and dip) average (s)
10    initial bias standard deviation (rad/s)
11    accelerometer rejection: largest accepted | |a| - g | / g
====  ============================================================================

Running references ``ref`` (float64, 4): ``[norm, dip, set, motion]``: the magnetic field's
norm and dip (``set`` 0 until the first accepted magnetometer sample) and the running mean
of the accelerometer's norm deviation ``| |a| - g |`` (m/s², clipped at the rejection limit)
over the accelerometer correlation time, the data's own measure of the linear acceleration
(:func:`update_accel`). Per-sample diagnostics are not kept; the kernel's outputs are the
orientation, the rotation-vector covariance and the bias after each sample.
"""

from __future__ import annotations

import math

import numba
import numpy as np

N_PARAMS = 12


@numba.njit(cache=True)
def _rotmat(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True)
def _normalise(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@numba.njit(cache=True)
def _rotvec_quat(vx, vy, vz, out):
    """Unit quaternion of the rotation vector (vx, vy, vz) into out (4,)."""
    th = math.sqrt(vx * vx + vy * vy + vz * vz)
    if th < 1e-8:
        s = 0.5 - th * th / 48.0
        out[0] = 1.0 - th * th / 8.0
    else:
        s = math.sin(0.5 * th) / th
        out[0] = math.cos(0.5 * th)
    out[1] = vx * s
    out[2] = vy * s
    out[3] = vz * s


@numba.njit(cache=True)
def _mul(a, b, out):
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw


@numba.njit(cache=True)
def correlation_factor(tau, dt):
    """Per-sample variance inflation of an error correlated over ``tau`` seconds, sampled
    every ``dt``: ``(1 + ρ) / (1 - ρ)`` with ``ρ = exp(-dt / tau)``, the sum of the
    Gauss-Markov autocorrelations ``Σ_k ρ^|k|`` (the white noise of equal low-frequency
    power): ``2 tau / dt`` when ``dt << tau``, 1 when ``dt >> tau``."""
    if dt <= 0.0 or tau <= 0.0:
        return 1.0
    x = dt / tau
    if x > 40.0:
        return 1.0
    rho = math.exp(-x)
    return (1.0 + rho) / (-math.expm1(-x))


@numba.njit(cache=True)
def _excess(d2, expected):
    """Part of a squared deviation beyond 4x its expected value under the nominal noise
    (counted as a disturbance of that size)."""
    e = d2 - 4.0 * expected
    return e if e > 0.0 else 0.0


@numba.njit(cache=True)
def predict(q, b, P, gyro, dt, p, work):
    """Propagate with one gyro sample (rad/s) over ``dt`` seconds (body-frame increment)."""
    dq = work[0, :4]
    tmp = work[1, :4]
    wx = gyro[0] - b[0]
    wy = gyro[1] - b[1]
    wz = gyro[2] - b[2]
    _rotvec_quat(wx * dt, wy * dt, wz * dt, dq)
    _mul(q, dq, tmp)
    for i in range(4):
        q[i] = tmp[i]
    _normalise(q)
    R = np.empty((3, 3))
    _rotmat(q, R)
    # F = [[I, -R dt], [0, I]];  P <- F P F^T + Q
    sg2 = p[0] * p[0]
    sb2 = p[1] * p[1]
    # A = F P: rows 0..2 = P[0:3] - dt R P[3:6]
    A = np.empty((6, 6))
    for i in range(3):
        for j in range(6):
            s = P[i, j]
            for k in range(3):
                s -= dt * R[i, k] * P[3 + k, j]
            A[i, j] = s
            A[3 + i, j] = P[3 + i, j]
    # P = A F^T: columns 0..2 = A[:, 0:3] - dt A[:, 3:6] R^T
    for i in range(6):
        for j in range(3):
            s = A[i, j]
            for k in range(3):
                s -= dt * A[i, 3 + k] * R[j, k]
            P[i, j] = s
            P[i, 3 + j] = A[i, 3 + j]
    for i in range(3):
        P[i, i] += sg2 * dt + sb2 * dt * dt * dt / 3.0
        P[3 + i, 3 + i] += sb2 * dt
        for j in range(3):
            c = -0.5 * sb2 * dt * dt * R[i, j]
            P[i, 3 + j] += c
            P[3 + j, i] += c
    for i in range(6):
        for j in range(i + 1, 6):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s


@numba.njit(cache=True)
def _kalman(q, b, P, H, y, r, k):
    """Update with a k-dimensional measurement y = H x + v, Cov v = r I (k = 1 or 2):
    Joseph-form covariance update, then the error state is injected into ``q`` and ``b``."""
    PHt = np.empty((6, 3))
    for i in range(6):
        for j in range(k):
            s = 0.0
            for m in range(6):
                s += P[i, m] * H[j, m]
            PHt[i, j] = s
    S = np.zeros((3, 3))
    for i in range(k):
        for j in range(k):
            s = 0.0
            for m in range(6):
                s += H[i, m] * PHt[m, j]
            S[i, j] = s
        S[i, i] += r
    Si = np.zeros((3, 3))
    if k == 1:
        Si[0, 0] = 1.0 / S[0, 0]
    else:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        Si[0, 0] = S[1, 1] / det
        Si[1, 1] = S[0, 0] / det
        Si[0, 1] = -S[0, 1] / det
        Si[1, 0] = -S[1, 0] / det
    K = np.zeros((6, 3))
    for i in range(6):
        for j in range(k):
            s = 0.0
            for m in range(k):
                s += PHt[i, m] * Si[m, j]
            K[i, j] = s
    dx = np.zeros(6)
    for i in range(6):
        s = 0.0
        for j in range(k):
            s += K[i, j] * y[j]
        dx[i] = s
    # Joseph form: P = (I - K H) P (I - K H)^T + r K K^T
    IKH = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            s = 0.0
            for m in range(k):
                s -= K[i, m] * H[m, j]
            IKH[i, j] = s
        IKH[i, i] += 1.0
    T = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            s = 0.0
            for m in range(6):
                s += IKH[i, m] * P[m, j]
            T[i, j] = s
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for m in range(6):
                s += T[i, m] * IKH[j, m]
            for m in range(k):
                s += r * K[i, m] * K[j, m]
            P[i, j] = s
            P[j, i] = s
    # inject: q <- exp(δθ) ⊗ q, b <- b + δb
    dq = np.empty(4)
    tmp = np.empty(4)
    _rotvec_quat(dx[0], dx[1], dx[2], dq)
    _mul(dq, q, tmp)
    for i in range(4):
        q[i] = tmp[i]
    _normalise(q)
    for i in range(3):
        b[i] += dx[3 + i]


@numba.njit(cache=True)
def _mahalanobis(P, H, y, r, k):
    """yᵀ (H P Hᵀ + r I)⁻¹ y for k = 1 or 2."""
    S = np.zeros((3, 3))
    for i in range(k):
        for j in range(k):
            s = 0.0
            for m in range(6):
                for n in range(6):
                    s += H[i, m] * P[m, n] * H[j, n]
            S[i, j] = s
        S[i, i] += r
    if k == 1:
        return y[0] * y[0] / S[0, 0]
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    return (S[1, 1] * y[0] * y[0] - 2.0 * S[0, 1] * y[0] * y[1] + S[0, 0] * y[1] * y[1]) / det


@numba.njit(cache=True)
def _smoothing(dt, tau):
    """Weight of a new sample in a running mean of time constant ``tau`` (1 when tau <= 0)."""
    if tau <= 0.0 or dt <= 0.0:
        return 1.0
    return -math.expm1(-dt / tau)


@numba.njit(cache=True)
def update_accel(q, b, P, accel, dt, p, ref):
    """Accelerometer update (a direction measurement of world up). Returns 1 if used, 0 if
    skipped (missing, zero or rejected sample).

    The direction variance of the sample is ``(accel_noise² + max(s², e²)) / g²`` with
    ``e = |a| - g`` and ``s² = (π/2) m²``, ``m`` the running mean of ``min(|e|, accel_reject g)``
    over the correlation time (``ref[3]``, updated here, rejected samples included): the
    linear acceleration along gravity, measured by the norm, taken as the per-axis level of
    an isotropic linear acceleration; the current sample's own deviation counts at once.
    At rest the level falls to the sensor's own error; in motion it follows the motion.
    """
    g = p[6]
    ax, ay, az = accel[0], accel[1], accel[2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if not (na > 0.0) or not math.isfinite(na):
        return 0
    e = abs(na - g)
    R = np.empty((3, 3))
    _rotmat(q, R)
    u = np.empty(3)
    for i in range(3):
        u[i] = (R[i, 0] * ax + R[i, 1] * ay + R[i, 2] * az) / na
    # running mean of the norm deviation (clipped at the rejection limit, so that one
    # impact does not dominate it); for a Gaussian error, E|e| = σ √(2/π)
    ref[3] += _smoothing(dt, p[3]) * (min(e, p[11] * g) - ref[3])
    level2 = 0.5 * math.pi * ref[3] * ref[3]
    if e > p[11] * g:
        return 0
    e2 = e * e
    # up - u = δθ × u ≈ δθ × up to first order: the horizontal components measure the
    # tilt, y = (δθ_y, -δθ_x). The Jacobian at up (not at the noisy u) has no heading
    # column, so an unobserved heading gains no spurious information.
    y = np.zeros(3)
    y[0] = -u[0]
    y[1] = -u[1]
    H = np.zeros((3, 6))
    H[0, 1] = 1.0
    H[1, 0] = -1.0
    # single-sample direction variance (rad^2): the accelerometer's own error plus the
    # linear acceleration measured by the norm
    r0 = (p[2] * p[2] + max(level2, e2)) / (g * g)
    d2 = _mahalanobis(P, H, y, r0, 2)
    gate = p[7]
    infl = 1.0
    if gate > 0.0 and d2 > 2.0 * gate * gate:
        infl = d2 / (2.0 * gate * gate)
    r = r0 * infl * correlation_factor(p[3], dt)
    _kalman(q, b, P, H, y, r, 2)
    return 1


@numba.njit(cache=True)
def update_mag(q, b, P, mag, dt, p, ref):
    """Magnetometer update of the heading (world x toward magnetic north). Returns 1 if used,
    0 if skipped (missing sample, or a norm / dip change beyond the rejection limit)."""
    mx, my, mz = mag[0], mag[1], mag[2]
    nm = math.sqrt(mx * mx + my * my + mz * mz)
    if not (nm > 0.0) or not math.isfinite(nm):
        return 0
    R = np.empty((3, 3))
    _rotmat(q, R)
    m = np.empty(3)
    for i in range(3):
        m[i] = (R[i, 0] * mx + R[i, 1] * my + R[i, 2] * mz) / nm
    h2 = m[0] * m[0] + m[1] * m[1]
    if h2 < 1e-6:
        return 0
    h = math.sqrt(h2)
    dip = math.atan2(-m[2], h)
    psi = math.atan2(m[1], m[0])
    if ref[2] == 0.0:
        # first field sample after a gravity-only start: turn the estimate about world up
        # so that the field points north, and restart the heading's covariance from it
        ref[0] = nm
        ref[1] = dip
        ref[2] = 1.0
        dq = np.empty(4)
        tmp = np.empty(4)
        _rotvec_quat(0.0, 0.0, -psi, dq)
        _mul(dq, q, tmp)
        for i in range(4):
            q[i] = tmp[i]
        _normalise(q)
        for i in range(6):
            P[2, i] = 0.0
            P[i, 2] = 0.0
        cd = math.cos(dip)
        P[2, 2] = (p[4] * p[4] + P[0, 0] + P[1, 1]) / (cd * cd)
        return 1
    dn = nm / ref[0] - 1.0
    dd = dip - ref[1]
    if abs(dn) > p[8] or abs(dd) > p[8]:
        return 0
    y = np.zeros(3)
    y[0] = -psi
    H = np.zeros((3, 6))
    # dψ = δθ_z - (m_x m_z δθ_x + m_y m_z δθ_y) / h²
    H[0, 0] = -m[0] * m[2] / h2
    H[0, 1] = -m[1] * m[2] / h2
    H[0, 2] = 1.0
    cd = math.cos(ref[1])
    r0 = (p[4] * p[4] + _excess(dn * dn + dd * dd, 2.0 * p[4] * p[4])) / (cd * cd)
    d2 = _mahalanobis(P, H, y, r0, 1)
    gate = p[7]
    infl = 1.0
    if gate > 0.0 and d2 > gate * gate:
        infl = d2 / (gate * gate)
    r = r0 * infl * correlation_factor(p[5], dt)
    _kalman(q, b, P, H, y, r, 1)
    # slow average of the reference norm and dip over accepted samples
    a = dt / p[9] if p[9] > dt else 1.0
    ref[0] += a * (nm - ref[0])
    ref[1] += a * dd
    return 1


@numba.njit(cache=True)
def initialise(q, b, P, accel, mag, use_mag, p, ref):
    """Orientation from one accelerometer (and magnetometer) sample (TRIAD), bias zero.
    Without a magnetometer the heading is that of the shortest rotation taking the measured
    up onto world up, which defines world x (heading variance 0). Returns 1 on success, 0 if the
    accelerometer sample is unusable."""
    ax, ay, az = accel[0], accel[1], accel[2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if not (na > 0.0) or not math.isfinite(na):
        return 0
    u = np.array([ax / na, ay / na, az / na])  # body up
    have_mag = False
    if use_mag:
        mx, my, mz = mag[0], mag[1], mag[2]
        nm = math.sqrt(mx * mx + my * my + mz * mz)
        if nm > 0.0 and math.isfinite(nm):
            # world y = up x north = west: w = up x m (body frame), north = w x up
            ex = u[1] * mz - u[2] * my
            ey = u[2] * mx - u[0] * mz
            ez = u[0] * my - u[1] * mx
            ne = math.sqrt(ex * ex + ey * ey + ez * ez)
            if ne > 1e-6 * nm:
                have_mag = True
                e = np.array([ex / ne, ey / ne, ez / ne])
                n = np.array([e[1] * u[2] - e[2] * u[1], e[2] * u[0] - e[0] * u[2], e[0] * u[1] - e[1] * u[0]])
                # world-from-body matrix: rows are the body components of world x, y, z
                M = np.empty((3, 3))
                for j in range(3):
                    M[0, j] = n[j]
                    M[1, j] = e[j]
                    M[2, j] = u[j]
                tr = M[0, 0] + M[1, 1] + M[2, 2]
                if tr > 0:
                    s = 0.5 / math.sqrt(tr + 1.0)
                    q[0] = 0.25 / s
                    q[1] = (M[2, 1] - M[1, 2]) * s
                    q[2] = (M[0, 2] - M[2, 0]) * s
                    q[3] = (M[1, 0] - M[0, 1]) * s
                elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
                    s = 2.0 * math.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
                    q[0] = (M[2, 1] - M[1, 2]) / s
                    q[1] = 0.25 * s
                    q[2] = (M[0, 1] + M[1, 0]) / s
                    q[3] = (M[0, 2] + M[2, 0]) / s
                elif M[1, 1] > M[2, 2]:
                    s = 2.0 * math.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
                    q[0] = (M[0, 2] - M[2, 0]) / s
                    q[1] = (M[0, 1] + M[1, 0]) / s
                    q[2] = 0.25 * s
                    q[3] = (M[1, 2] + M[2, 1]) / s
                else:
                    s = 2.0 * math.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
                    q[0] = (M[1, 0] - M[0, 1]) / s
                    q[1] = (M[0, 2] + M[2, 0]) / s
                    q[2] = (M[1, 2] + M[2, 1]) / s
                    q[3] = 0.25 * s
                _normalise(q)
                mu = (u[0] * mx + u[1] * my + u[2] * mz) / nm
                ref[0] = nm
                ref[1] = math.atan2(-mu, math.sqrt(max(0.0, 1.0 - mu * mu)))
                ref[2] = 1.0
    if not have_mag:
        # shortest rotation taking body up u onto world z: axis u x z, angle acos(u_z)
        c = u[2]
        if c < -1.0 + 1e-12:
            q[0], q[1], q[2], q[3] = 0.0, 1.0, 0.0, 0.0
        else:
            s = math.sqrt(2.0 * (1.0 + c))
            q[0] = 0.5 * s
            q[1] = u[1] / s
            q[2] = -u[0] / s
            q[3] = 0.0
            _normalise(q)
    for i in range(6):
        for j in range(6):
            P[i, j] = 0.0
    e = min(abs(na - p[6]), p[11] * p[6])
    ref[3] = e
    s2 = (p[2] * p[2] + e * e) / (p[6] * p[6])
    for i in range(2):
        P[i, i] = s2
    if have_mag:
        cd = math.cos(ref[1])
        P[2, 2] = (p[4] * p[4] + s2) / (cd * cd)
    else:
        # no heading reference: the world x axis is defined by the first sample's heading,
        # known exactly then (a wide variance would make the linearised bias-to-tilt
        # coupling -R(q) δb wrong by the heading error); the belief is flat in heading anyway
        P[2, 2] = 0.0
    for i in range(3, 6):
        P[i, i] = p[10] * p[10]
    for i in range(3):
        b[i] = 0.0
    if not have_mag:
        ref[2] = 0.0
    return 1


@numba.njit(cache=True)
def run(t, gyro, accel, mag, use_mag, p, q, b, P, ref, state, q_out, cov_out, bias_out, used_out, bias_var_out):
    """Filter every sample in turn.

    ``state`` (float64, 2) is ``[initialised, t_last]``; the filter is initialised from the
    first usable accelerometer sample when ``state[0] == 0``. Sample ``i`` is predicted from
    ``t_last`` (or ``t[i-1]``) to ``t[i]`` with ``gyro[i]``, then updated with ``accel[i]``
    and ``mag[i]`` (rows with NaN are skipped). Writes the orientation (n, 4), the
    world-frame rotation-vector covariance (n, 3, 3), the bias (n, 3) and a bit mask of the
    updates used (n,: 1 accelerometer, 2 magnetometer) and the bias variances (n, 3) after
    each sample.
    """
    n = t.shape[0]
    work = np.empty((2, 4))
    for i in range(n):
        used = 0
        if state[0] == 0.0:
            ok = initialise(q, b, P, accel[i], mag[i], use_mag, p, ref)
            if ok == 1:
                state[0] = 1.0
                used = 1 + (2 if ref[2] == 1.0 else 0)
        else:
            dt = t[i] - state[1]
            if dt > 0.0:
                predict(q, b, P, gyro[i], dt, p, work)
            used += update_accel(q, b, P, accel[i], dt, p, ref)
            if use_mag:
                used += 2 * update_mag(q, b, P, mag[i], dt, p, ref)
        state[1] = t[i]
        for k in range(4):
            q_out[i, k] = q[k]
        for j in range(3):
            bias_out[i, j] = b[j]
            bias_var_out[i, j] = P[3 + j, 3 + j]
            for k in range(3):
                cov_out[i, j, k] = P[j, k]
        used_out[i] = used
