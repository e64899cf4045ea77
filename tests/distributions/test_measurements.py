"""Measurement constructors: direction girdles, Wahba products, tangent Gaussians, from_std."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from orienttrack import quaternion as Q
from orienttrack.distributions import Bingham, IsotropicBingham
from orienttrack.distributions.measurements import davenport_matrix
from quadrature import rotation_quadrature


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_davenport_quadratic_form_is_the_rotated_dot_product(seed):
    rng = np.random.default_rng(seed)
    b, w = unit(rng.normal(size=3)), unit(rng.normal(size=3))
    q = Q.random(20, rng)
    K = davenport_matrix(b, w)
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", q, K, q), Q.rotate_vectors(q, b) @ w, atol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvalsh(K), [-1, -1, 1, 1], atol=1e-12)


def test_direction_girdle_is_the_exact_von_mises_fisher_likelihood():
    rng = np.random.default_rng(1)
    b, w, std = unit([0.3, -0.2, 0.9]), np.array([0.0, 0.0, 1.0]), 0.2
    d = Bingham.from_direction(b, w, std)
    kappa = 1 / std**2
    np.testing.assert_allclose(d.Z, [-2 * kappa, -2 * kappa, 0, 0], rtol=1e-12)
    # normalised by brute-force quadrature of exp(kappa w·R(q)b) over rotations
    qn, wn = rotation_quadrature(n_radial=120, n_polar=64, n_azimuth=128)
    lik = lambda q: np.exp(kappa * (Q.rotate_vectors(q, b) @ w - 1))
    total = float(np.sum(wn * lik(qn)))
    q = Q.random(30, rng)
    np.testing.assert_allclose(d.prob(q), lik(q) / total, rtol=1e-6, atol=1e-300)
    # flat along rotations about the world vector
    about_w = Q.from_axis_angle(w, rng.uniform(-np.pi, np.pi, 30))
    np.testing.assert_allclose(d.log_prob(Q.multiply(about_w, q)), d.log_prob(q), atol=1e-9)


@pytest.mark.parametrize("std", [0.05, 0.3])
def test_direction_samples_follow_the_von_mises_fisher_on_the_sphere(std):
    # q ~ girdle pushes b to v = R(q) b ~ vMF(w, kappa): E[w·v] = coth(kappa) - 1/kappa exactly
    b, w = unit([1.0, 2.0, -0.5]), unit([0.2, 0.1, 1.0])
    kappa = 1 / std**2
    v = Q.rotate_vectors(Bingham.from_direction(b, w, std).sample(40000, rng=3), b)
    expected = 1 / math.tanh(kappa) - 1 / kappa
    np.testing.assert_allclose(np.mean(v @ w), expected, atol=4 * np.std(v @ w) / 200)
    # tangent std of the direction ~ std
    tangent = v - (v @ w)[:, None] * w
    assert abs(np.sqrt(np.mean(np.sum(tangent**2, 1)) / 2) - std) < 0.05 * std


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_wahba_product_adds_the_exponents_and_its_mode_solves_wahba(seed):
    rng = np.random.default_rng(seed)
    truth = Q.random(rng=rng)
    body = unit(rng.normal(size=(3, 3)))
    world = Q.rotate_vectors(truth, body) + 0.05 * rng.normal(size=(3, 3))
    world = unit(world)
    std = np.array([0.05, 0.1, 0.2])
    d = Bingham.from_directions(body, world, std)
    q = Q.random(10, rng)
    ref = np.sum((Q.rotate_vectors(q[:, None], body) * world).sum(-1) / std**2, axis=1)
    np.testing.assert_allclose(d.log_prob(q) - d.log_prob(q[:1]), ref - ref[0], rtol=1e-9, atol=1e-7)
    # scipy's Wahba solver (rotation mapping body onto world), weights 1/std^2
    rot, _ = Rotation.align_vectors(world, body, weights=1 / std**2)
    assert Q.angle(d.mode(), Q.from_scipy(rot)) < 1e-6
    # the product of the single girdles is the same distribution
    prod = Bingham.from_direction(body[0], world[0], std[0])
    for i in (1, 2):
        prod = prod.multiply(Bingham.from_direction(body[i], world[i], std[i]))
    np.testing.assert_allclose(prod.log_prob(q), d.log_prob(q), rtol=1e-9)


def test_isotropic_from_std_matches_the_rotation_vector_spread():
    mean = Q.from_axis_angle([0.2, 1.0, -0.4], 1.1)
    std = 0.05
    d = IsotropicBingham.from_std(mean, std)
    assert d.kappa == pytest.approx(2 / std**2)
    err = Q.to_rotvec(Q.multiply(Q.conjugate(mean), d.sample(40000, rng=5)))
    np.testing.assert_allclose(err.std(axis=0), std, rtol=0.03)
    np.testing.assert_allclose(err.mean(axis=0), 0, atol=4 * std / 200)


@pytest.mark.parametrize("frame", ["world", "body"])
def test_tangent_bingham_matches_the_covariance_by_sampling(frame):
    rng = np.random.default_rng(7)
    mode = Q.random(rng=rng)
    A = rng.normal(size=(3, 3))
    C = (A @ A.T + 0.5 * np.eye(3)) * 1e-3
    d = Bingham.from_covariance(mode, C, frame=frame)
    assert Q.angle(d.mode(), mode) < 1e-12
    s = d.sample(40000, rng=8)
    rel = Q.multiply(s, Q.conjugate(mode)) if frame == "world" else Q.multiply(Q.conjugate(mode), s)
    err = Q.to_rotvec(rel)
    np.testing.assert_allclose(np.cov(err.T), C, atol=0.05 * np.abs(C).max())


def test_tangent_information_with_a_zero_eigenvalue_is_a_girdle():
    mode = Q.from_axis_angle([1.0, 0.0, 0.0], 0.3)
    d = Bingham.from_information(mode, np.diag([400.0, 400.0, 0.0]))  # heading flat
    yaw = Q.from_axis_angle([0, 0, 1], np.linspace(-3, 3, 13))
    np.testing.assert_allclose(d.log_prob(Q.multiply(yaw, mode)), d.log_prob(mode), atol=1e-9)
    np.testing.assert_allclose(d.Z[-2:], 0.0)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="body must be unit"):
        Bingham.from_direction([1.0, 1.0, 0.0], [0, 0, 1], 0.1)
    with pytest.raises(ValueError, match="world must be unit"):
        Bingham.from_direction([1.0, 0.0, 0.0], [0, 0, 2], 0.1)
    with pytest.raises(ValueError, match="std must be positive"):
        Bingham.from_direction([1.0, 0.0, 0.0], [0, 0, 1], 0.0)
    with pytest.raises(ValueError, match="std must be"):
        Bingham.from_directions(np.eye(3), np.eye(3), [0.1, 0.2])
    with pytest.raises(ValueError, match="std must be finite and > 0"):
        IsotropicBingham.from_std(Q.identity(), -1.0)
    with pytest.raises(TypeError, match="std must be a real number"):
        IsotropicBingham.from_std(Q.identity(), "wide")
    with pytest.raises(ValueError, match="positive definite"):
        Bingham.from_covariance(Q.identity(), np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="positive semi-definite"):
        Bingham.from_information(Q.identity(), np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="frame"):
        Bingham.from_information(Q.identity(), np.eye(3), frame="camera")
