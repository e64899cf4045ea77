"""Tests of orienttrack.experiments.tracking on simulated measurements (no rendering, no training)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from orienttrack import quaternion as quat
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.experiments import tracking as T
from orienttrack.trajectory import random_trajectory


def test_noise_concentration_closed_form():
    # sigma = scale * speed / sqrt(8/pi); kappa = 2 / sigma^2
    speed, scale = 0.05, 2.0
    sigma = scale * speed / math.sqrt(8 / math.pi)
    assert T.noise_concentration(speed, scale) == pytest.approx(2 / sigma**2)
    with pytest.raises(ValueError, match="must be positive"):
        T.noise_concentration(0.0)


def test_make_filter_rejects_unknown_kind():
    with pytest.raises(ValueError, match="unknown filter 'kalman'; known: bingham, histogram, particle"):
        T.make_filter("kalman", 100.0, T.TrackingSettings())


def _simulated(n_frames=40, kappa_meas=150.0, seed=0):
    rng = np.random.default_rng(seed)
    traj = random_trajectory(n_frames, rng, angular_speed=0.05)
    # measurement = truth perturbed by a draw of the measurement noise, with that noise's density
    noise = IsotropicBingham(quat.identity(), kappa_meas).sample(n_frames, rng=rng)
    means = quat.multiply(traj.quaternions, noise)
    meas = [IsotropicBingham(m, kappa_meas) for m in means]
    video = SimpleNamespace(quaternions=traj.quaternions, occluded=np.zeros(n_frames, bool),
                            params={"angular_speed": 0.05})
    obj = SimpleNamespace(name="sim", symmetry=None, model_points=rng.normal(size=(50, 3)) * 0.05)
    return video, meas, obj


def test_filters_reduce_error_of_noisy_per_frame_binghams():
    video, meas, obj = _simulated()
    settings = T.TrackingSettings(histogram_level=2, n_particles=1000, hdr_samples=100)
    res = T.track_video(video, meas, obj, method="simulated", filters=("bingham", "particle"), settings=settings,
                        seed=1)
    s = res.summary()
    assert set(s) == {"per-frame", "bingham", "particle"}
    per_frame = s["per-frame"]["mean_mode_error_deg"]
    # averaging ~many frames of independent noise must beat single frames after the start
    assert s["bingham"]["mean_mode_error_deg"] < 0.8 * per_frame
    assert s["particle"]["mean_mode_error_deg"] < per_frame
    assert s["bingham"]["mean_log_likelihood"] > s["per-frame"]["mean_log_likelihood"]
    # the per-frame measurements are exactly calibrated (truth drawn from them)
    assert abs(s["per-frame"]["hdr_90"] - 0.9) < 0.15
    table = T.tracking_table([res])
    assert "| sim | simulated |" in table and "bingham filter" in table


def test_track_video_checks_lengths():
    video, meas, obj = _simulated(n_frames=5)
    with pytest.raises(ValueError, match="measurements has 4 frames, the video 5"):
        T.track_video(video, meas[:4], obj, method="m", filters=())


def test_temper_raises_likelihoods_to_a_power():
    from orienttrack.distributions.bingham import Bingham
    from orienttrack.distributions.uniform import Uniform
    from orienttrack.grids import so3_grid

    q = quat.random(6, rng=3)
    iso = IsotropicBingham(quat.random(rng=4), 40.0)
    full = Bingham(quat.left_matrix(quat.random(rng=5)), np.array([-30.0, -8.0, -2.0, 0.0]))
    for d in (iso, full):
        t = T.temper(d, 0.25)
        # log p_a(q) - log p_a(q0) = a (log p(q) - log p(q0)): same shape, flattened
        np.testing.assert_allclose(t.log_prob(q) - t.log_prob(q[0]), 0.25 * (d.log_prob(q) - d.log_prob(q[0])),
                                   atol=1e-9)
    h = iso.to_histogram(so3_grid(1)).rotate(left=quat.random(rng=6))
    th = T.temper(h, 0.5)
    v = quat.multiply(h.left, h.grid.vertices[:5])
    np.testing.assert_allclose(th.log_prob(v) - th.log_prob(v[0]), 0.5 * (h.log_prob(v) - h.log_prob(v[0])),
                               atol=1e-9)
    assert T.temper(iso, 1.0) is iso
    with pytest.raises(TypeError, match="temper supports Bingham and GridHistogram"):
        T.temper(Uniform(), 0.5)
    with pytest.raises(ValueError, match="likelihood_power must be in"):
        T.TrackingSettings(likelihood_power=0.0)
