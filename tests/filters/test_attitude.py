"""AttitudeFilter on simulated IMU streams with known truth: accuracy, bias, calibration at
100 Hz and 1 kHz, girdles without a magnetometer, down-weighting, the step-wise interface."""

import math
import subprocess
import sys

import numpy as np
import pytest

import orienttrack
from orienttrack import hdr
from orienttrack import quaternion as Q
from orienttrack.distributions import AmbiguousModeWarning, Bingham
from orienttrack.filters import AttitudeFilter, simulate_imu

UP = np.array([0.0, 0.0, 1.0])


def matched_filter(**kw):
    """Filter settings matching simulate_imu's defaults: the noise densities, the std and
    correlation time of the slowly varying magnetometer error, the correlation time of the
    linear acceleration (its level the filter measures from the data) and the filter's
    default accelerometer noise (the white parts carry negligible information at these
    rates)."""
    base = dict(gyro_noise=0.001, bias_noise=1e-4, accel_noise=0.08, mag_noise=0.02,
                accel_correlation_time=0.2, mag_correlation_time=1.0)
    base.update(kw)
    return AttitudeFilter(**base)


def tilt_error(q_est, q_true):
    """Angle (rad) between the true and estimated up directions seen from the body."""
    a = Q.rotate_vectors(Q.conjugate(q_est), UP)
    b = Q.rotate_vectors(Q.conjugate(q_true), UP)
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))


def heading_error(q_est, q_true):
    """|world-z component| of the world-frame rotation error (rad)."""
    return np.abs(Q.to_rotvec(Q.multiply(q_true, Q.conjugate(q_est)))[..., 2])


def simulated_runs(rate, seeds, duration=30.0):
    out = []
    for seed in seeds:
        sim = simulate_imu(duration, rate, rng=seed)
        out.append((sim, matched_filter().run(sim.t, sim.gyro, sim.accel, sim.mag)))
    return out


def pooled_coverage(out, rate):
    """HDR coverage at 50% and 90% of the returned Bingham beliefs, every 0.5 s, pooled."""
    ranks = []
    for k, (sim, est) in enumerate(out):
        idx = np.arange(rate // 2, len(sim.t), rate // 2)
        ranks.append(hdr.ranks([est[i] for i in idx], sim.orientation[idx], n_samples=400, rng=k))
    return hdr.coverage(np.concatenate(ranks), (0.5, 0.9))


@pytest.fixture(scope="module", params=[100, 1000], ids=["100Hz", "1kHz"])
def runs(request):
    rate = request.param
    return rate, simulated_runs(rate, range(1000, 1008))


def test_simulated_accuracy_targets(runs):
    rate, out = runs
    bias, z = [], []
    for sim, est in out:
        assert np.degrees(tilt_error(est.orientation, sim.orientation)).mean() <= 1.0
        assert np.degrees(heading_error(est.orientation, sim.orientation)).mean() <= 3.0
        late = sim.t >= 29.0
        err = np.abs(est.bias[late] - sim.bias[late]).mean(axis=0)
        bias.append(np.degrees(err).max())
        z.append(err / est.bias_std[late].mean(axis=0))
    # bias within 0.1 deg/s on each axis after 30 s: in the median run. Not in every run:
    # 30 s of this IMU bound each bias component to about 0.05 deg/s (the filter's own
    # std), so 0.1 deg/s is two standard deviations. Over 32 runs the worst axis is
    # 0.062 / 0.065 deg/s in the median run at 100 Hz / 1 kHz, within 0.1 in 30 / 26 of 32,
    # and the per-axis errors are within two of the filter's standard deviations in 99% /
    # 96% of cases: the misses are the information limit, not a filter error.
    assert np.median(bias) <= 0.1
    assert np.mean(np.concatenate(z) <= 2.0) >= 0.9


def test_beliefs_are_calibrated_at_any_rate(runs):
    # 8 runs of 30 s: groups of 8 runs spread by about +-0.1 around the 32-run coverage,
    # hence the wider band here; the slow test checks +-0.08 on 32 runs
    rate, out = runs
    np.testing.assert_allclose(pooled_coverage(out, rate), [0.5, 0.9], atol=0.12)


@pytest.mark.slow
@pytest.mark.parametrize("rate", [100, 1000])
def test_beliefs_are_calibrated_at_any_rate_32_runs(rate):
    out = simulated_runs(rate, range(1000, 1032))
    np.testing.assert_allclose(pooled_coverage(out, rate), [0.5, 0.9], atol=0.08)


def test_without_magnetometer_the_belief_is_a_heading_girdle():
    sims = [simulate_imu(20.0, 100, rng=seed) for seed in range(1000, 1008)]
    ests = [matched_filter().run(sim.t, sim.gyro, sim.accel) for sim in sims]
    sim, est = sims[0], ests[0]
    assert not est.heading_observed.any()
    b = est[-1]
    assert isinstance(b, Bingham)
    np.testing.assert_allclose(b.Z[-2:], 0.0, atol=1e-9)
    q = b.sample(5, rng=0)
    yaw = Q.from_axis_angle(UP, np.linspace(-3.0, 3.0, 5))
    np.testing.assert_allclose(b.log_prob(Q.multiply(yaw, q)), b.log_prob(q), atol=1e-8)
    with pytest.warns(AmbiguousModeWarning):
        m = b.mode()
    assert np.degrees(tilt_error(m, sim.orientation[-1])) < 2.0
    assert np.all(np.isinf(est.heading_std()))
    # tilt coverage holds on its own (the heading carries no information); 8 runs: +-0.12
    idx = np.arange(50, len(sim.t), 50)
    ranks = [hdr.ranks([e[i] for i in idx], s.orientation[idx], n_samples=400, rng=1) for s, e in zip(sims, ests)]
    np.testing.assert_allclose(hdr.coverage(np.concatenate(ranks)), [0.5, 0.9], atol=0.12)


def test_belief_width_does_not_shrink_with_the_sample_rate():
    std = {}
    for rate in (100, 1000):
        sim = simulate_imu(20.0, rate, rng=2, bursts=0, disturbance=None)
        est = matched_filter().run(sim.t, sim.gyro, sim.accel, sim.mag)
        std[rate] = np.median(est.tilt_std()[sim.t > 10.0])
    assert std[1000] == pytest.approx(std[100], rel=0.15)
    # treating every sample as independent narrows the belief by about sqrt(10)
    sim = simulate_imu(20.0, 1000, rng=2, bursts=0, disturbance=None)
    naive = matched_filter(accel_correlation_time=0.0, mag_correlation_time=0.0).run(sim.t, sim.gyro, sim.accel, sim.mag)
    assert np.median(naive.tilt_std()[sim.t > 10.0]) < 0.5 * std[1000]


def test_linear_acceleration_bursts_are_down_weighted():
    ours, trusting = [], []
    for seed in range(7, 11):
        sim = simulate_imu(30.0, 100, rng=seed, bursts=4, burst_accel=8.0, burst_duration=3.0, disturbance=None)
        b = sim.accel_burst
        for out, kw in ((ours, {}), (trusting, dict(gate=0.0, accel_reject=10.0))):
            est = matched_filter(**kw).run(sim.t, sim.gyro, sim.accel, sim.mag)
            out.append(tilt_error(est.orientation[b], sim.orientation[b]).mean())
        # samples with a norm far from g were skipped
        strong = np.abs(np.linalg.norm(sim.accel, axis=1) - 9.80665) > 0.55 * 9.80665
        assert np.all((est.updates[strong] & 1) == 1)  # the trusting filter used them
    assert np.mean(ours) < 0.8 * np.mean(trusting)
    assert np.degrees(max(ours)) < 1.5


def test_magnetic_disturbance_is_down_weighted():
    ours, trusting = [], []
    for seed in range(3, 7):
        sim = simulate_imu(40.0, 100, rng=seed, disturbance=(0.3, 15.0, 1.0))
        d = sim.mag_disturbed
        for out, kw in ((ours, {}), (trusting, dict(gate=0.0, mag_reject=10.0))):
            est = matched_filter(**kw).run(sim.t, sim.gyro, sim.accel, sim.mag)
            out.append(heading_error(est.orientation[d], sim.orientation[d]).mean())
            if not kw:
                # samples whose field norm changed by more than the rejection limit are skipped
                far = np.abs(np.linalg.norm(sim.mag, axis=1) - 1.0) > 0.4
                assert np.all((est.updates[far] & 2) == 0)
    assert np.mean(ours) < np.mean(trusting)
    assert np.degrees(max(ours)) < 3.0


def test_stepwise_interface_equals_run():
    sim = simulate_imu(3.0, 100, rng=4)
    est = matched_filter().run(sim.t, sim.gyro, sim.accel, sim.mag)
    f = matched_filter()
    f.update_accel(sim.accel[0])
    for i in range(1, len(sim.t)):
        f.predict(sim.gyro[i], sim.t[i] - sim.t[i - 1])
        f.update_accel(sim.accel[i])
        f.update_mag(sim.mag[i])
    # the run initialises its heading from the first magnetometer sample, the steps from
    # gravity alone then the magnetometer: compare after convergence
    assert Q.angle(f.orientation, est.orientation[-1]) < math.radians(0.5)
    np.testing.assert_allclose(f.bias, est.bias[-1], atol=math.radians(0.2))
    assert f.heading_observed and isinstance(f.belief, Bingham)


def test_run_continues_and_skips_missing_rows():
    sim = simulate_imu(4.0, 100, rng=6)
    whole = matched_filter().run(sim.t, sim.gyro, sim.accel, sim.mag)
    f = matched_filter()
    first = f.run(sim.t[:200], sim.gyro[:200], sim.accel[:200], sim.mag[:200])
    second = f.run(sim.t[200:], sim.gyro[200:], sim.accel[200:], sim.mag[200:])
    np.testing.assert_allclose(np.r_[first.orientation, second.orientation], whole.orientation, atol=1e-12)
    accel = sim.accel.copy()
    accel[100:150] = np.nan
    est = matched_filter().run(sim.t, sim.gyro, accel, sim.mag)
    assert np.all((est.updates[100:150] & 1) == 0) and np.all((est.updates[150:] & 1) == 1)
    assert len(est[10:20]) == 10 and isinstance(est[-1], Bingham)


def test_bad_input_raises_clear_errors():
    t = np.arange(5) * 0.01
    g = np.zeros((5, 3))
    a = np.tile([0.0, 0.0, 9.8], (5, 1))
    with pytest.raises(ValueError, match="gyro_noise"):
        AttitudeFilter(gyro_noise=0.0)
    with pytest.raises(TypeError, match="accel_noise"):
        AttitudeFilter(accel_noise="high")
    with pytest.raises(ValueError, match="mag_noise"):
        AttitudeFilter(mag_noise=-1.0)
    f = AttitudeFilter()
    with pytest.raises(ValueError, match="strictly increasing"):
        f.run(t[::-1], g, a)
    with pytest.raises(ValueError, match=r"gyro must have shape \(5, 3\)"):
        f.run(t, g[:4], a)
    with pytest.raises(ValueError, match=r"accel must have shape \(5, 3\)"):
        f.run(t, g, a[:, :2])
    with pytest.raises(ValueError, match="gyro must be finite"):
        f.run(t, np.full((5, 3), np.nan), a)
    with pytest.raises(RuntimeError, match="no orientation yet"):
        f.predict([0.0, 0.0, 0.0], 0.01)
    with pytest.raises(ValueError, match="dt"):
        f.update_accel([0.0, 0.0, 9.8])
        f.predict([0.0, 0.0, 0.0], -0.01)
    f.run(t + 1.0, g, a)
    with pytest.raises(ValueError, match="start after"):
        f.run(t, g, a)


def test_import_does_not_load_the_attitude_kernel():
    code = "import sys, orienttrack; print('orienttrack._kernels.attitude' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert orienttrack.AttitudeFilter is AttitudeFilter
