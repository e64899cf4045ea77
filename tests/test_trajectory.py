"""Tests of the smooth trajectory model (body-frame AR(1) angular velocity)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack import quaternion as quat
from orienttrack.trajectory import integrate_angular_velocities, random_trajectory, speed_to_sigma


def test_shapes_and_unit_norm():
    tr = random_trajectory(50, rng=0)
    assert tr.quaternions.shape == (50, 4)
    assert tr.deltas.shape == (49, 4)
    assert tr.angular_velocities.shape == (49, 3)
    assert len(tr) == tr.n_frames == 50
    np.testing.assert_allclose(np.linalg.norm(tr.quaternions, axis=1), 1.0, atol=1e-12)


def test_body_frame_recursion_holds_exactly():
    tr = random_trajectory(40, rng=1)
    np.testing.assert_allclose(quat.multiply(tr.quaternions[:-1], tr.deltas), tr.quaternions[1:], atol=1e-12)
    # deltas are the exponential of the body-frame angular velocities
    np.testing.assert_allclose(quat.to_rotvec(tr.deltas), tr.angular_velocities, atol=1e-12)


def test_same_seed_same_trajectory_and_start():
    a = random_trajectory(20, rng=5)
    b = random_trajectory(20, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.quaternions, b.quaternions)
    start = quat.from_axis_angle([0, 0, 1], 0.3)
    c = random_trajectory(10, rng=2, start=start)
    np.testing.assert_allclose(c.quaternions[0], start)


def test_mean_speed_and_ar1_correlation_match_the_model():
    """Against the closed forms: E|w| = sigma sqrt(8/pi), corr(w_t, w_t+1) = rho."""
    tr = random_trajectory(40001, rng=3, angular_speed=0.05, smoothness=0.8)
    w = tr.angular_velocities
    assert np.mean(np.linalg.norm(w, axis=1)) == pytest.approx(0.05, rel=0.05)
    assert np.std(w) == pytest.approx(speed_to_sigma(0.05), rel=0.05)
    rho = np.mean([np.corrcoef(w[:-1, i], w[1:, i])[0, 1] for i in range(3)])
    assert rho == pytest.approx(0.8, abs=0.02)
    # the rotation angle between consecutive frames is |w_t|
    ang = quat.angle(tr.quaternions[:-1], tr.quaternions[1:])
    np.testing.assert_allclose(ang, np.linalg.norm(w, axis=1), atol=1e-9)


def test_every_frame_is_uniformly_distributed_with_a_random_start():
    """Against the Haar moments E[q q^T] = I/4 and E[R] = 0: a video's frames, taken
    over trajectories, are uniform orientations like the datasets' images."""
    last = np.stack([random_trajectory(12, rng=s, angular_speed=0.3).quaternions[-1] for s in range(3000)])
    np.testing.assert_allclose(np.einsum("ni,nj->ij", last, last) / len(last), np.eye(4) / 4, atol=0.03)
    np.testing.assert_allclose(quat.to_matrix(last).mean(axis=0), np.zeros((3, 3)), atol=0.06)


def test_zero_speed_is_constant():
    tr = random_trajectory(5, rng=0, angular_speed=0.0)
    np.testing.assert_allclose(tr.quaternions, np.broadcast_to(tr.quaternions[0], (5, 4)))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-0.5, 0.5)] * 3), min_size=1, max_size=8))
def test_integration_matches_rotation_matrix_products(omegas):
    w = np.array(omegas)
    q0 = quat.from_axis_angle([1, 2, 3], 0.7)
    qs, _ = integrate_angular_velocities(q0, w)
    R = quat.to_matrix(q0)
    for t in range(len(w)):
        R = R @ quat.to_matrix(quat.from_rotvec(w[t]))
        np.testing.assert_allclose(quat.to_matrix(qs[t + 1]), R, atol=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    ({"n_frames": 0}, "n_frames"),
    ({"n_frames": 5, "angular_speed": -1.0}, "angular_speed"),
    ({"n_frames": 5, "smoothness": 1.0}, "smoothness"),
    ({"n_frames": 5, "start": [1.0, 0, 0]}, "start"),
])
def test_bad_input_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        random_trajectory(**kwargs)


def test_bad_types_raise():
    with pytest.raises(TypeError, match="n_frames"):
        random_trajectory(2.5)
    with pytest.raises(ValueError, match="angular_velocities"):
        integrate_angular_velocities([1, 0, 0, 0], np.zeros((3, 2)))
