"""Differentiable Bingham normalisers and log-likelihoods in torch.

The exact normaliser of the full Bingham comes from the numpy quadrature of
:mod:`orienttrack.distributions.normalizer` (run in float64 on the CPU) wrapped in a custom
autograd function whose gradient is the exact moment vector ``∂ log F/∂z_i = E[q_i²]`` and
whose second derivative is the exact covariance ``Cov(q_i², q_j²)``. The isotropic normaliser
is a closed form in torch (any device). Densities are w.r.t. the volume-``pi**2`` rotation
measure, so ``log p(q) = log 2 + qᵀ M diag(Z) Mᵀ q - log F(Z)`` with ``F(0) = 2 pi**2``;
quaternions are scalar-first ``(w, x, y, z)``, either sign.

All functions compute internally in float64 and return the input dtype, so float32 inputs
are stable for concentrations up to 1e4 and beyond.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .._kernels.bingham_normaliser import asymptotic_coefficients
from ..distributions.normalizer import (
    bingham_log_normalizer,
    bingham_moment_hessian,
    bingham_moments,
)

__all__ = [
    "bingham_log_normalizer_torch",
    "isotropic_bingham_log_normalizer_torch",
    "bingham_log_likelihood",
    "isotropic_bingham_log_likelihood",
]

_LOG2 = math.log(2.0)
_LOG_2PI2 = math.log(2.0 * math.pi**2)
_ASYMPTOTIC_FROM = 200.0


def _to_numpy64(t: torch.Tensor) -> np.ndarray:
    return t.detach().to(device="cpu", dtype=torch.float64).numpy()


def _like(a: np.ndarray, ref: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(a, dtype=ref.dtype, device=ref.device)


# ------------------------------------------------------------------ full Bingham
class _BinghamMoments(torch.autograd.Function):
    """``Z (..., 4) -> E[q_i²] (..., 4)``; backward through the exact Hessian."""

    @staticmethod
    def forward(ctx, Z):
        _, m = bingham_moments(_to_numpy64(Z))
        ctx.save_for_backward(Z)
        return _like(m, Z)

    @staticmethod
    def backward(ctx, grad_m):
        (Z,) = ctx.saved_tensors
        _, _, H = bingham_moment_hessian(_to_numpy64(Z))
        H = _like(H, Z)
        return torch.einsum("...i,...ij->...j", grad_m, H)


class _BinghamLogNormalizer(torch.autograd.Function):
    """``Z (..., 4) -> log F(Z) (...)``; gradient ``E[q_i²]`` (itself differentiable)."""

    @staticmethod
    def forward(ctx, Z):
        ctx.save_for_backward(Z)
        return _like(bingham_log_normalizer(_to_numpy64(Z)), Z)

    @staticmethod
    def backward(ctx, grad):
        (Z,) = ctx.saved_tensors
        return grad.unsqueeze(-1) * _BinghamMoments.apply(Z)


def _check_tensor(x, name: str, last_dim: int | None = None) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if not torch.is_floating_point(x):
        raise TypeError(f"{name} must be a floating-point tensor, got {x.dtype}")
    if last_dim is not None and (x.ndim == 0 or x.shape[-1] != last_dim):
        raise ValueError(f"{name} must have shape (..., {last_dim}), got {tuple(x.shape)}")
    if not bool(torch.isfinite(x).all()):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return x


def bingham_log_normalizer_torch(Z: torch.Tensor) -> torch.Tensor:
    """Exact, differentiable ``log F(Z)`` of the Bingham on S^3 (``F(0) = 2 pi**2``).

    Parameters
    ----------
    Z : torch.Tensor of shape (..., 4)
        Concentrations, any finite real values in any order (float32 or float64, any device).

    Returns
    -------
    torch.Tensor of shape (...)
        Same dtype and device as ``Z``. The gradient is ``E[q_i²]`` and the second derivative
        ``Cov(q_i², q_j²)``, both from the same quadrature (computed in float64 on the CPU).
    """
    Z = _check_tensor(Z, "Z", 4)
    return _BinghamLogNormalizer.apply(Z)


# ------------------------------------------------------------- isotropic Bingham
def _asym(x: torch.Tensor, nu_weights: tuple) -> torch.Tensor:
    b = asymptotic_coefficients(nu_weights, 12)
    inv = 1.0 / x
    acc = torch.full_like(x, float(b[-1]))
    for coef in b[-2::-1]:
        acc = acc * inv + float(coef)
    return acc / torch.sqrt(2.0 * math.pi * x)


def _iso_G(y: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
    """``e^{-2y}(I0 - I1)(y)`` for ``x = y >= 0`` and ``(i0e + i1e)(y)`` for ``x = -y < 0``."""
    A0 = torch.special.i0e(y)
    A1 = torch.special.i1e(y)
    big = y > _ASYMPTOTIC_FROM
    minus = torch.where(big, _asym(torch.clamp(y, min=_ASYMPTOTIC_FROM), ((0, 1.0), (1, -1.0))), A0 - A1)
    return torch.where(pos, minus, A0 + A1), A1


def _i1e_over(y: torch.Tensor, A1: torch.Tensor) -> torch.Tensor:
    small = y < 1e-6
    safe = torch.where(small, torch.ones_like(y), y)
    return torch.where(small, 0.5 - 0.5 * y, A1 / safe)


def _iso_moment_and_var(kappa: torch.Tensor):
    """float64 ``E[(mu·q)²]`` and ``Var((mu·q)²)`` of ``exp(kappa (mu·q)²)`` (no autograd)."""
    x = 0.5 * kappa
    y = x.abs()
    pos = x >= 0
    G, A1 = _iso_G(y, pos)
    G1 = _i1e_over(y, A1)
    # I2(y)/y = (I1 - 2 I2... ) via I2 = I0 - 2 I1 / y; series for small y
    small = y < 1e-2
    safe = torch.where(small, torch.ones_like(y), y)
    i2 = torch.special.i0e(safe) - 2.0 * torch.special.i1e(safe) / safe
    i2_over = torch.where(small, torch.exp(-y) * (y / 8.0 + y**3 / 96.0), i2 / safe)
    G2 = G1 + torch.where(pos, i2_over, -i2_over)
    r1 = G1 / G
    return 0.5 * r1, torch.clamp(0.25 * (G2 / G - r1 * r1), min=0.0)


class _IsoMoment(torch.autograd.Function):
    @staticmethod
    def forward(ctx, kappa):
        ctx.save_for_backward(kappa)
        m, _ = _iso_moment_and_var(kappa.detach().double())
        return m.to(kappa.dtype)

    @staticmethod
    def backward(ctx, grad):
        (kappa,) = ctx.saved_tensors
        _, var = _iso_moment_and_var(kappa.detach().double())
        return grad * var.to(kappa.dtype)


class _IsoLogNormalizer(torch.autograd.Function):
    @staticmethod
    def forward(ctx, kappa):
        ctx.save_for_backward(kappa)
        k = kappa.detach().double()
        x = 0.5 * k
        y = x.abs()
        G, _ = _iso_G(y, x >= 0)
        return (_LOG_2PI2 + x + y + torch.log(G)).to(kappa.dtype)

    @staticmethod
    def backward(ctx, grad):
        (kappa,) = ctx.saved_tensors
        return grad * _IsoMoment.apply(kappa)


def isotropic_bingham_log_normalizer_torch(kappa: torch.Tensor) -> torch.Tensor:
    """Closed-form, differentiable ``log F`` of the isotropic Bingham ``exp(kappa (mu·q)²)``.

    ``F(kappa) = 2 pi² e^{kappa/2} (I0(kappa/2) - I1(kappa/2))`` (``Z = (kappa, 0, 0, 0)``),
    evaluated with exponentially scaled Bessel functions and, for ``kappa > 400``, their
    asymptotic series (no cancellation), in float64.

    Parameters
    ----------
    kappa : torch.Tensor of shape (...)
        Concentration(s), any finite real values (negative values are girdle-like).

    Returns
    -------
    torch.Tensor of shape (...)
        Same dtype/device as ``kappa``. Gradient ``E[(mu·q)²]``, second derivative
        ``Var((mu·q)²)``, both in closed form.
    """
    kappa = _check_tensor(kappa, "kappa")
    return _IsoLogNormalizer.apply(kappa)


# ---------------------------------------------------------------- log-likelihoods
def bingham_log_likelihood(q: torch.Tensor, M: torch.Tensor, Z: torch.Tensor) -> torch.Tensor:
    """Log density ``log 2 + Σ_i z_i (M_iᵀ q)² - log F(Z)`` w.r.t. the volume-``pi**2`` measure.

    Parameters
    ----------
    q : torch.Tensor of shape (..., 4)
        Unit quaternions ``(w, x, y, z)``, either sign (not renormalised).
    M : torch.Tensor of shape (..., 4, 4)
        Orthogonal matrices whose columns are the principal axes (not checked, so that
        parameterisations such as a quaternion-product matrix can be used directly).
    Z : torch.Tensor of shape (..., 4)
        Concentrations, any real values.

    Returns
    -------
    torch.Tensor of shape (...)
        Broadcast over the batch dimensions; differentiable in ``q``, ``M`` and ``Z``.
    """
    q = _check_tensor(q, "q", 4)
    M = _check_tensor(M, "M")
    if M.ndim < 2 or M.shape[-2:] != (4, 4):
        raise ValueError(f"M must have shape (..., 4, 4), got {tuple(M.shape)}")
    Z = _check_tensor(Z, "Z", 4)
    proj = torch.einsum("...ji,...j->...i", M, q)
    return _LOG2 + (proj * proj * Z).sum(-1) - bingham_log_normalizer_torch(Z)


def isotropic_bingham_log_likelihood(q: torch.Tensor, mean: torch.Tensor, kappa: torch.Tensor) -> torch.Tensor:
    """Log density ``log 2 + kappa (mean·q)² - log F(kappa)`` of the isotropic Bingham.

    Parameters
    ----------
    q : torch.Tensor of shape (..., 4)
        Unit quaternions, either sign (not renormalised).
    mean : torch.Tensor of shape (..., 4)
        Unit mode quaternions, either sign (not renormalised: normalise a network output
        before passing it).
    kappa : torch.Tensor of shape (...)
        Concentrations.

    Returns
    -------
    torch.Tensor of shape (...)
        w.r.t. the volume-``pi**2`` rotation measure (uniform: ``-log(pi²) = -2.2895``).
    """
    q = _check_tensor(q, "q", 4)
    mean = _check_tensor(mean, "mean", 4)
    kappa = _check_tensor(kappa, "kappa")
    dot = (q * mean).sum(-1)
    return _LOG2 + kappa * dot * dot - isotropic_bingham_log_normalizer_torch(kappa)
