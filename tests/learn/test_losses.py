"""The K-nearest interpolated histogram likelihood and the loss of equation (1)."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack import quaternion as Q
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.grids import so3_grid
from orienttrack.learn.losses import (
    grid_log_likelihood,
    histogram_log_likelihood,
    histogram_log_likelihood_from_logits,
    knn_loss,
    knn_loss_from_logits,
    knn_weights,
)

GRID = so3_grid(0)  # 60 vertices: brute force is cheap


def _brute_force(q, k):
    ang = Q.angle(q[:, None, :], GRID.vertices[None])
    order = np.argsort(ang, axis=1)[:, :k]
    d = np.take_along_axis(ang, order, 1)
    w = 1.0 / d
    return order, w / w.sum(1, keepdims=True)


def test_knn_weights_match_brute_force_inverse_distance():
    q = Q.random(50, rng=0)
    idx, w = knn_weights(GRID, q, 4)
    bi, bw = _brute_force(q, 4)
    np.testing.assert_array_equal(idx, bi)
    np.testing.assert_allclose(w, bw, rtol=1e-9)
    np.testing.assert_allclose(w.sum(1), 1.0)
    # nearer vertices weigh more (inverse, not direct, distance)
    assert np.all(np.diff(w, axis=1) <= 1e-12)


def test_on_vertex_query_puts_all_weight_on_it():
    idx, w = knn_weights(GRID, -GRID.vertices[:3], 4)
    np.testing.assert_array_equal(idx[:, 0], [0, 1, 2])
    np.testing.assert_array_equal(w, np.tile([1.0, 0, 0, 0], (3, 1)))


def test_log_likelihood_equals_grid_histogram_density():
    r = np.random.default_rng(1)
    values = r.random((6, len(GRID))) + 0.01
    q = Q.random(6, rng=2)
    idx, w = knn_weights(GRID, q, 4)
    ll = histogram_log_likelihood(torch.tensor(values), idx, w).numpy()
    ref = np.array([GridHistogram(GRID, v, k=4).log_prob(x) for v, x in zip(values, q)])
    np.testing.assert_allclose(ll, ref, rtol=1e-12)
    np.testing.assert_allclose(grid_log_likelihood(GRID, np.log(values), q), ref, rtol=1e-12)
    # appendix formula written out by hand for the first frame
    N = len(GRID)
    ang = Q.angle(q[0], GRID.vertices)
    near = np.argsort(ang)[:4]
    inv = 1 / ang[near]
    hand = N / (math.pi**2 * values[0].sum()) * (inv * values[0, near]).sum() / inv.sum()
    assert ll[0] == pytest.approx(math.log(hand), rel=1e-12)


def test_uniform_values_give_log_uniform_density():
    q = Q.random(4, rng=3)
    idx, w = knn_weights(GRID, q, 4)
    ll = histogram_log_likelihood(torch.ones(4, len(GRID), dtype=torch.float64), idx, w)
    np.testing.assert_allclose(ll.numpy(), -math.log(math.pi**2), rtol=1e-12)
    assert float(knn_loss_from_logits(torch.full((4, len(GRID)), 3.0, dtype=torch.float64), idx, w)) == pytest.approx(
        math.log(math.pi**2))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-200.0, 60.0))
def test_logit_form_equals_sigmoid_form_and_is_stable(seed, shift):
    r = np.random.default_rng(seed)
    logits = torch.tensor(r.normal(size=(3, len(GRID))) * 5 + shift)
    q = Q.random(3, rng=r)
    idx, w = knn_weights(GRID, q, 4)
    a = histogram_log_likelihood_from_logits(logits, idx, w)
    assert torch.all(torch.isfinite(a))
    if shift > -30:  # sigmoid itself is representable
        b = histogram_log_likelihood(torch.sigmoid(logits), idx, w)
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-9, atol=1e-9)


def test_gradients_match_finite_differences():
    r = np.random.default_rng(4)
    q = Q.random(3, rng=r)
    idx, w = knn_weights(GRID, q, 4)
    logits = torch.tensor(r.normal(size=(3, len(GRID))), requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: knn_loss_from_logits(x, idx, w), (logits,), eps=1e-6, atol=1e-7)
    values = torch.tensor(r.random((3, len(GRID))) + 0.1, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: knn_loss(x, idx, w), (values,), eps=1e-6, atol=1e-7)


def test_gradient_of_loss_in_closed_form():
    # d/df_j [-log p] = 1/Σf - w_j / Σ_k w_k f_k  (for j among the neighbours)
    r = np.random.default_rng(5)
    q = Q.random(1, rng=r)
    idx, w = knn_weights(GRID, q, 4)
    f = torch.tensor(r.random((1, len(GRID))) + 0.1, requires_grad=True)
    knn_loss(f, idx, w).backward()
    fv = f.detach().numpy()[0]
    expected = np.full(len(GRID), 1 / fv.sum())
    expected[idx[0]] -= w[0] / np.dot(w[0], fv[idx[0]])
    np.testing.assert_allclose(f.grad.numpy()[0], expected, rtol=1e-10)


def test_bad_inputs_raise():
    idx, w = knn_weights(GRID, Q.random(2, rng=0), 4)
    with pytest.raises(ValueError, match="shape"):
        histogram_log_likelihood(torch.ones(len(GRID)), idx, w)
    with pytest.raises(ValueError, match="rows"):
        histogram_log_likelihood(torch.ones(3, len(GRID)), idx, w)
    with pytest.raises(ValueError, match=r"index must lie in \[0, 10\)"):
        histogram_log_likelihood(torch.ones(2, 10), idx, w)
    with pytest.raises(ValueError, match="both have shape"):
        histogram_log_likelihood_from_logits(torch.ones(2, len(GRID)), idx, w[:, :2])
    with pytest.raises(ValueError, match="log_values must have shape"):
        grid_log_likelihood(GRID, np.zeros((2, 5)), Q.random(2, rng=0))
    with pytest.raises(ValueError, match="q"):
        knn_weights(GRID, np.ones((2, 4)), 4)
