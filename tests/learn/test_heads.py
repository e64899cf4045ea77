"""Network heads and the Cayley parameterisation, against numpy references."""

import numpy as np
import pytest
import torch

from orienttrack import quaternion as Q
from orienttrack.learn.heads import (
    ComparisonNet,
    ConcentrationHead,
    FullBinghamHead,
    HistogramNet,
    cayley_matrix,
    centered_bingham_axes,
    mlp,
    quaternion_left_matrix,
    quaternion_multiply,
    quaternion_right_matrix,
    quaternion_to_matrix,
)


def _t(x):
    return torch.tensor(np.asarray(x), dtype=torch.float64)


def test_quaternion_matrices_match_numpy():
    p, q = Q.random(7, rng=0), Q.random(7, rng=1)
    np.testing.assert_allclose(quaternion_left_matrix(_t(p)).numpy(), Q.left_matrix(p), atol=1e-15)
    np.testing.assert_allclose(quaternion_right_matrix(_t(q)).numpy(), Q.right_matrix(q), atol=1e-15)
    np.testing.assert_allclose(quaternion_multiply(_t(p), _t(q)).numpy(), Q.multiply(p, q), atol=1e-15)
    np.testing.assert_allclose(quaternion_to_matrix(_t(p)).numpy(), Q.to_matrix(p), atol=1e-14)


def test_cayley_matrix_is_the_appendix_product():
    qL, qR = Q.random(5, rng=2), Q.random(5, rng=3)
    M = cayley_matrix(_t(qL), _t(qR)).numpy()
    a, b, c, d = qL[0]
    p, q, r, s = qR[0]
    left = np.array([[a, -b, -c, -d], [b, a, -d, c], [c, d, a, -b], [d, -c, b, a]])
    right = np.array([[p, -q, -r, -s], [q, p, s, -r], [r, -s, p, q], [s, r, -q, p]])
    np.testing.assert_allclose(M[0], left @ right, atol=1e-15)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", M, M), np.broadcast_to(np.eye(4), M.shape), atol=1e-14)
    # M x = qL ⊗ x ⊗ qR
    x = Q.random(5, rng=4)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", M, x), Q.multiply(Q.multiply(qL, x), qR), atol=1e-14)


def test_centered_axes_put_the_mean_first_and_rotate_the_rest():
    mean, qp = Q.random(4, rng=5), Q.random(4, rng=6)
    M = centered_bingham_axes(_t(mean), _t(qp)).numpy()
    np.testing.assert_allclose(M[:, :, 0], mean, atol=1e-14)
    block = np.zeros((4, 4, 4))
    block[:, 0, 0] = 1.0
    block[:, 1:, 1:] = Q.to_matrix(qp)
    np.testing.assert_allclose(M, Q.left_matrix(mean) @ block, atol=1e-14)


def test_full_bingham_head_outputs_valid_parameters():
    torch.manual_seed(0)
    for centered in (True, False):
        head = FullBinghamHead(5, (8,), scale=3.0, centered=centered).double()
        point = _t(Q.random(6, rng=7))
        with torch.no_grad():
            M, Z = head.parameters_from_raw(head(torch.randn(6, 5, dtype=torch.float64)), point)
        assert M.shape == (6, 4, 4) and Z.shape == (6, 4)
        np.testing.assert_allclose((M.transpose(1, 2) @ M).numpy(), np.broadcast_to(np.eye(4), (6, 4, 4)), atol=1e-12)
        assert torch.all(Z[:, 0] == 0) and torch.all(Z[:, 1:] <= 0)
        if centered:
            np.testing.assert_allclose(M[:, :, 0].numpy(), point.numpy(), atol=1e-14)


def test_concentration_head_is_positive_and_starts_at_scale():
    torch.manual_seed(0)
    for link in ("softplus", "exp"):
        head = ConcentrationHead(4, (16, 8), scale=50.0, link=link)
        with torch.no_grad():
            k = head(torch.zeros(3, 4))
        np.testing.assert_allclose(k.numpy(), 50.0, rtol=0.2)
        with torch.no_grad():
            assert torch.all(head(100 * torch.randn(100, 4)) >= 0)
    with pytest.raises(ValueError, match="link"):
        ConcentrationHead(4, link="relu")


def test_split_first_layer_equals_concatenated_mlp():
    torch.manual_seed(1)
    net = ComparisonNet(3, 5, hidden=16, dropout=0.0).double().eval()
    frames, verts = torch.randn(4, 3, dtype=torch.float64), torch.randn(7, 5, dtype=torch.float64)
    W = torch.cat([net.frame_layer.weight, net.vertex_layer.weight], dim=1)
    x = torch.cat([frames[:, None, :].expand(4, 7, 3), verts[None].expand(4, 7, 5)], dim=2)
    h = torch.relu(x @ W.T + net.vertex_layer.bias)
    ref = net.out(torch.relu(net.layer2(h))).squeeze(-1)
    with torch.no_grad():
        np.testing.assert_allclose(net(frames, verts).numpy(), ref.detach().numpy(), atol=1e-13)
        np.testing.assert_allclose(net(frames, verts, chunk=3).numpy(), ref.detach().numpy(), atol=1e-13)


def test_histogram_net_and_mlp_shapes():
    net = HistogramNet(6, 42, hidden=8)
    assert net(torch.randn(5, 6)).shape == (5, 42)
    assert mlp(3, (4, 4), 2)(torch.randn(2, 3)).shape == (2, 2)
    with pytest.raises(ValueError, match="hidden widths"):
        mlp(3, (4, 0), 2)
    with pytest.raises(ValueError, match="hidden"):
        ComparisonNet(3, 3, hidden=0)
