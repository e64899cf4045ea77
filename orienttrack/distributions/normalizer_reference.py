"""Deliberately simple numpy version of the Bingham normaliser and moments (test reference).

Not used by the library: it is the readable statement of the method that the compiled
kernel (:mod:`orienttrack._kernels.bingham_normaliser`) is tested against, as roma keeps
``procrustes_naive`` beside its fast Procrustes. It differs from the kernel where it can
without losing accuracy: the integral is taken in ``θ`` (``v = sin²θ``) instead of
``w = sinθ``, and the Bessel functions are scipy's.

With ``z1 >= z2 >= z3 >= z4``, ``a = (z1 - z2)/2``, ``c = (z3 - z4)/2``, ``d = z1 - z3``::

    F(Z) = 2 pi² e^{z1} ∫_0^{π/2} 2 sinθ cosθ e^{-v d} i0e(u a) i0e(v c) dθ,   u = cos²θ,

truncated where ``e^{-v d} < e^{-36}`` and mapped by ``θ = Θ sinh(μ s)/sinh(μ)`` onto the
peak of width ``~1/sqrt(c)`` at ``θ = 0`` (48 Gauss–Legendre nodes in ``s``). The moments
differentiate under the integral (``I0' = I1``); ``e^{-x}(I0 - I1)`` is a direct difference,
so the smallest moments lose about ``log10(x)`` digits at high concentration.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import i0e, i1e

__all__ = ["log_normalizer_reference", "moments_reference"]


def _nodes(Z):
    z = -np.sort(-np.asarray(Z, dtype=float).reshape(-1, 4), axis=1)
    x, wt = np.polynomial.legendre.leggauss(48)
    s, wt = 0.5 * (x + 1.0), 0.5 * wt
    a = 0.5 * (z[:, 0] - z[:, 1])[:, None]
    c = 0.5 * (z[:, 2] - z[:, 3])[:, None]
    d = (z[:, 0] - z[:, 2])[:, None]
    theta_max = np.arcsin(np.sqrt(36.0 / np.maximum(d, 36.0)))
    mu = np.maximum(np.arcsinh(theta_max * np.sqrt(c) / 2.5), 0.05)
    theta = theta_max * np.sinh(mu * s) / np.sinh(mu)
    dtheta = theta_max * mu * np.cosh(mu * s) / np.sinh(mu)
    u, v = np.cos(theta) ** 2, np.sin(theta) ** 2
    weight = 2.0 * wt * np.sin(theta) * np.cos(theta) * dtheta * np.exp(-v * d)
    return z, a, c, u, v, weight


def log_normalizer_reference(Z) -> np.ndarray:
    """``log F`` of each row of ``Z`` (..., 4); returns shape (...)."""
    z, a, c, u, v, weight = _nodes(Z)
    J = np.sum(weight * i0e(u * a) * i0e(v * c), axis=1)
    return (math.log(2.0 * math.pi**2) + z[:, 0] + np.log(J)).reshape(np.shape(Z)[:-1])


def moments_reference(Z) -> np.ndarray:
    """``E[q_i²]`` of each row of ``Z`` (..., 4), in the order of ``Z``."""
    z, a, c, u, v, weight = _nodes(Z)
    A0, A1, C0, C1 = i0e(u * a), i1e(u * a), i0e(v * c), i1e(v * c)
    terms = [0.5 * u * (A0 + A1) * C0, 0.5 * u * (A0 - A1) * C0, 0.5 * v * (C0 + C1) * A0, 0.5 * v * (C0 - C1) * A0]
    J = np.sum(weight * A0 * C0, axis=1)
    m_sorted = np.stack([np.sum(weight * t, axis=1) for t in terms], axis=1) / J[:, None]
    flat = np.asarray(Z, dtype=float).reshape(-1, 4)
    order = np.argsort(-flat, axis=1, kind="stable")
    m = np.empty_like(m_sorted)
    np.put_along_axis(m, order, m_sorted, axis=1)
    return m.reshape(np.shape(Z))
