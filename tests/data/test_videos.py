"""Tests of synthetic videos."""

import numpy as np
import pytest

from orienttrack import quaternion as quat
from orienttrack.data import RenderSettings, make_video, render
from orienttrack.data.videos import occlusion_schedule


def test_video_follows_the_trajectory_model():
    v = make_video("mug", 30, seed=2, size=24, occlusion_events=0)
    assert v.frames.shape == (30, 24, 24, 3) and v.frames.dtype == np.uint8
    np.testing.assert_allclose(quat.multiply(v.quaternions[:-1], v.deltas), v.quaternions[1:], atol=1e-12)
    ang = quat.angle(v.quaternions[:-1], v.quaternions[1:])
    assert 0.01 < ang.mean() < 0.15  # default ~0.05 rad per frame
    assert not v.occluded.any() and (v.visible_fraction == 1).all()
    # static scene: consecutive frames differ far less than unrelated frames
    d_next = np.abs(v.frames[1:].astype(int) - v.frames[:-1]).mean()
    d_far = np.abs(v.frames[15:].astype(int) - v.frames[:15]).mean()
    assert d_next < d_far


@pytest.mark.parametrize("name", ["mug", "block"])
def test_frames_are_dataset_renders_of_the_truth(name):
    """With a pose-independent scene fixed to the clean one, each frame is bit for bit the
    image that the datasets' renderer makes of the frame's ground-truth rotation, so the
    videos and the datasets share the object-to-camera convention (not its inverse)."""
    v = make_video(name, 12, seed=3, size=24, occlusion_events=0, angular_speed=0.3,
                   settings=RenderSettings.clean(), cache=False)
    np.testing.assert_array_equal(v.frames, render(name, v.quaternions, 24, clean=True))
    inverse = render(name, quat.conjugate(v.quaternions), 24, clean=True)
    assert np.abs(v.frames.astype(int) - inverse).mean() > 1.0


def test_occlusion_events_dip_visibility_only_inside_events():
    v = make_video("box", 60, seed=1, size=32, occlusion_events=2, occlusion_length=(10, 15))
    assert 20 <= v.occluded.sum() <= 30
    assert (v.visible_fraction[~v.occluded] == 1).all()
    assert v.visible_fraction[v.occluded].min() < 0.9


def test_video_is_deterministic_and_cached(_private_cache):
    a = make_video("can", 12, seed=5, size=16)
    b = make_video("can", 12, seed=5, size=16)
    c = make_video("can", 12, seed=5, size=16, cache=False)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.frames, c.frames)
    np.testing.assert_array_equal(a.quaternions, c.quaternions)
    assert len(list(_private_cache.glob("data/video-can-*.npz"))) == 1


def test_occlusion_schedule():
    ev = occlusion_schedule(100, 3, (5, 10), np.random.default_rng(0))
    assert len(ev) == 3
    for (s, e), (s2, _) in zip(ev, ev[1:]):
        assert e < s2
    assert all(5 <= e - s <= 10 for s, e in ev)
    with pytest.raises(ValueError, match="occlusion_length"):
        occlusion_schedule(10, 1, (0, 3), np.random.default_rng(0))


def test_bad_input():
    with pytest.raises(ValueError, match="n_frames"):
        make_video("mug", 0)
    with pytest.raises(ValueError, match="occlusion_events"):
        make_video("mug", 5, occlusion_events=-1)


def test_gyro_readings_add_a_constant_bias_and_white_noise():
    import math

    from orienttrack.data import gyro_readings

    omega = np.random.default_rng(0).normal(0, 0.03, (20_000, 3))
    g = gyro_readings(omega, noise_deg=1.0, bias_deg=0.5, seed=3)
    np.testing.assert_allclose(np.abs(g.bias), math.radians(0.5))
    err = g.rates - omega - g.bias
    np.testing.assert_allclose(err.std(axis=0), math.radians(1.0), rtol=0.03)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=5e-4)
    assert g.noise_sigma == pytest.approx(math.radians(1.0))
    np.testing.assert_array_equal(gyro_readings(omega, seed=3).rates, g.rates)  # seeded
    with pytest.raises(ValueError, match="noise_deg must be a finite number >= 0"):
        gyro_readings(omega, noise_deg=-1.0)
    with pytest.raises(ValueError, match="video must be a Video or finite rates"):
        gyro_readings(np.zeros((5, 2)))
