"""Tests of the torch Bingham normalisers and log-likelihoods."""

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from orienttrack.distributions.normalizer import (  # noqa: E402
    bingham_log_normalizer,
    bingham_moments,
    isotropic_bingham_log_normalizer,
)
from orienttrack.learn.bingham_loss import (  # noqa: E402
    bingham_log_likelihood,
    bingham_log_normalizer_torch,
    isotropic_bingham_log_likelihood,
    isotropic_bingham_log_normalizer_torch,
)

Z_CASES = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [0.3, -1.0, -2.0, -3.0],
    [5.0, -100.0, -1e3, -1e4],
    [-3000.0, -2.0, -1.0, 0.0],
    [0.0, -1e4, -1e4, -1e4],
    [2.0, 2.0, 7.0, -0.5],
])


def _rand_quat(n, seed):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_full_normaliser_agrees_with_numpy_float64():
    Z = torch.tensor(Z_CASES, dtype=torch.float64)
    got = bingham_log_normalizer_torch(Z)
    assert got.dtype == torch.float64 and got.shape == (len(Z_CASES),)
    np.testing.assert_allclose(got.numpy(), bingham_log_normalizer(Z_CASES), rtol=1e-10, atol=1e-10)


def test_full_normaliser_gradient_is_moments():
    Z = torch.tensor(Z_CASES, dtype=torch.float64, requires_grad=True)
    bingham_log_normalizer_torch(Z).sum().backward()
    np.testing.assert_allclose(Z.grad.numpy(), bingham_moments(Z_CASES)[1], atol=1e-14)


def test_full_normaliser_gradcheck_and_gradgradcheck():
    Z = torch.tensor(Z_CASES[[1, 5]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(bingham_log_normalizer_torch, (Z,), eps=1e-6, atol=1e-7)
    assert torch.autograd.gradgradcheck(bingham_log_normalizer_torch, (Z,), eps=1e-6, atol=1e-6)
    Zc = torch.tensor(Z_CASES[[2, 3]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(bingham_log_normalizer_torch, (Zc,), eps=1e-4, atol=1e-7)


def test_full_normaliser_float32():
    Z64 = torch.tensor(Z_CASES, dtype=torch.float64)
    Z32 = Z64.float().requires_grad_()
    out = bingham_log_normalizer_torch(Z32)
    assert out.dtype == torch.float32
    ref = bingham_log_normalizer(Z64.float().double().numpy())
    np.testing.assert_allclose(out.detach().double().numpy(), ref, rtol=1e-6, atol=1e-6)
    out.sum().backward()
    assert Z32.grad.dtype == torch.float32 and torch.isfinite(Z32.grad).all()
    np.testing.assert_allclose(Z32.grad.double().numpy(), bingham_moments(Z64.float().double().numpy())[1],
                               rtol=1e-5, atol=1e-7)


def test_full_normaliser_batched_shapes():
    Z = torch.zeros(2, 3, 4, dtype=torch.float64)
    assert bingham_log_normalizer_torch(Z).shape == (2, 3)
    np.testing.assert_allclose(bingham_log_normalizer_torch(Z).numpy(), math.log(2 * math.pi**2), atol=1e-14)


KAPPAS = [-30.0, -1e-3, 0.0, 1e-3, 0.5, 10.0, 199.0, 401.0, 1e3, 1e4, 1e5]


def test_isotropic_agrees_with_numpy_and_general():
    k = torch.tensor(KAPPAS, dtype=torch.float64)
    got = isotropic_bingham_log_normalizer_torch(k).numpy()
    np.testing.assert_allclose(got, isotropic_bingham_log_normalizer(np.array(KAPPAS)), rtol=1e-13, atol=1e-13)
    Z = np.zeros((len(KAPPAS), 4))
    Z[:, 0] = KAPPAS
    np.testing.assert_allclose(got, bingham_log_normalizer(Z), rtol=1e-12, atol=1e-12)


def test_isotropic_gradcheck_and_gradgradcheck():
    k = torch.tensor([-30.0, -0.4, 0.0, 0.7, 25.0, 450.0], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(isotropic_bingham_log_normalizer_torch, (k,), eps=1e-6, atol=1e-8)
    assert torch.autograd.gradgradcheck(isotropic_bingham_log_normalizer_torch, (k,), eps=1e-6, atol=1e-7)


def test_isotropic_gradient_matches_finite_differences_at_large_kappa():
    for kappa in (1e3, 1e4, 1e5):
        k = torch.tensor(kappa, dtype=torch.float64, requires_grad=True)
        isotropic_bingham_log_normalizer_torch(k).backward()
        h = 1e-3 * kappa
        fd = (isotropic_bingham_log_normalizer(kappa + h) - isotropic_bingham_log_normalizer(kappa - h)) / (2 * h)
        assert k.grad.item() == pytest.approx(float(fd), rel=1e-8)
        assert 1 - k.grad.item() == pytest.approx(1.5 / kappa, rel=0.01)  # 1 - m ~ 3/(2 kappa)


def test_isotropic_float32_stable():
    kappa = torch.logspace(-3, 4, 50, dtype=torch.float32).requires_grad_()
    out = isotropic_bingham_log_normalizer_torch(kappa)
    assert out.dtype == torch.float32 and torch.isfinite(out).all()
    ref = isotropic_bingham_log_normalizer(kappa.detach().double().numpy())
    np.testing.assert_allclose(out.detach().double().numpy(), ref, rtol=1e-6, atol=1e-6)
    out.sum().backward()
    g = kappa.grad.double().numpy()
    assert np.all(np.isfinite(g)) and np.all(np.diff(g) > 0) and g[0] > 0.25 and g[-1] < 1
    # likelihood and its gradient in float32 stay finite
    q = torch.tensor(_rand_quat(50, 0), dtype=torch.float32)
    mean = torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(50, 4)
    k2 = kappa.detach().clone().requires_grad_()
    ll = isotropic_bingham_log_likelihood(q, mean, k2)
    ll.sum().backward()
    assert torch.isfinite(ll).all() and torch.isfinite(k2.grad).all()


def test_bingham_log_likelihood_value_and_gradients():
    rng = np.random.default_rng(3)
    q = torch.tensor(_rand_quat(5, 1), dtype=torch.float64, requires_grad=True)
    M = torch.tensor(np.linalg.qr(rng.normal(size=(5, 4, 4)))[0], requires_grad=True)
    Z = torch.tensor(rng.uniform(-20, 0, size=(5, 4)), requires_grad=True)
    ll = bingham_log_likelihood(q, M, Z)
    Mn, Zn, qn = M.detach().numpy(), Z.detach().numpy(), q.detach().numpy()
    A = np.einsum("bij,bj,bkj->bik", Mn, Zn, Mn)
    expo = np.einsum("bi,bik,bk->b", qn, A, qn)
    np.testing.assert_allclose(ll.detach().numpy(), math.log(2) + expo - bingham_log_normalizer(Zn), atol=1e-12)
    assert torch.autograd.gradcheck(bingham_log_likelihood, (q, M, Z), eps=1e-6, atol=1e-6)


def test_likelihood_uniform_and_isotropic_consistency():
    q = torch.tensor(_rand_quat(7, 2), dtype=torch.float64)
    # uniform: -log(pi^2) = -2.2895
    ll = bingham_log_likelihood(q, torch.eye(4, dtype=torch.float64), torch.zeros(4, dtype=torch.float64))
    np.testing.assert_allclose(ll.numpy(), -math.log(math.pi**2), atol=1e-14)
    mean = torch.tensor(_rand_quat(1, 5)[0])
    M = torch.tensor(np.linalg.qr(np.column_stack([mean.numpy(), np.random.default_rng(1).normal(size=(4, 3))]))[0])
    kappa = torch.tensor(37.0, dtype=torch.float64)
    iso = isotropic_bingham_log_likelihood(q, mean, kappa)
    full = bingham_log_likelihood(q, M, torch.tensor([37.0, 0, 0, 0], dtype=torch.float64))
    np.testing.assert_allclose(iso.numpy(), full.numpy(), atol=1e-12)
    # either sign of q
    np.testing.assert_allclose(isotropic_bingham_log_likelihood(-q, mean, kappa).numpy(), iso.numpy(), atol=1e-14)


def test_isotropic_likelihood_gradcheck():
    q = torch.tensor(_rand_quat(4, 3), requires_grad=True)
    mean = torch.tensor(_rand_quat(4, 4), requires_grad=True)
    kappa = torch.tensor([0.0, 1.0, 30.0, 500.0], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(isotropic_bingham_log_likelihood, (q, mean, kappa), eps=1e-6, atol=1e-6)


def test_likelihood_is_normalised():
    # Monte Carlo: E_uniform[exp(ll)] = 1 for the density w.r.t. the volume-pi^2 measure
    q = torch.tensor(_rand_quat(200000, 9))
    mean = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64)
    ll = isotropic_bingham_log_likelihood(q, mean, torch.tensor(4.0, dtype=torch.float64))
    est = torch.exp(ll + math.log(math.pi**2)).mean().item()  # E_uniform[p / (1/pi^2)]
    assert est == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize(
    "fn, args, exc, match",
    [
        (bingham_log_normalizer_torch, (torch.zeros(3),), ValueError, r"Z must have shape \(\.\.\., 4\)"),
        (bingham_log_normalizer_torch, (np.zeros(4),), TypeError, "torch.Tensor"),
        (bingham_log_normalizer_torch, (torch.zeros(4, dtype=torch.int64),), TypeError, "floating"),
        (bingham_log_normalizer_torch, (torch.tensor([0.0, float("nan"), 0, 0]),), ValueError, "finite"),
        (isotropic_bingham_log_normalizer_torch, (torch.tensor(float("inf")),), ValueError, "finite"),
        (bingham_log_likelihood, (torch.zeros(4), torch.eye(3), torch.zeros(4)), ValueError, r"M must have shape"),
        (isotropic_bingham_log_likelihood, (torch.zeros(4), torch.zeros(3), torch.tensor(1.0)), ValueError, "mean"),
    ],
)
def test_rejects_bad_input(fn, args, exc, match):
    with pytest.raises(exc, match=match):
        fn(*args)


def test_normalisers_follow_the_device_and_dtype_of_their_input():
    # the torch normalisers have no device argument of their own: they run where their input lives
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for dev in devices:
        for dtype in (torch.float32, torch.float64):
            Z = torch.tensor([[-3.0, -2.0, -1.0, 0.0]], dtype=dtype, device=dev, requires_grad=True)
            out = bingham_log_normalizer_torch(Z)
            assert out.device.type == dev and out.dtype == dtype
            out.sum().backward()
            assert Z.grad.device.type == dev
            k = torch.tensor([0.5, 50.0], dtype=dtype, device=dev)
            iso = isotropic_bingham_log_normalizer_torch(k)
            assert iso.device.type == dev and iso.dtype == dtype
