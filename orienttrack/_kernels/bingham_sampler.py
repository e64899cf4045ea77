"""Row kernels of the exact Bingham sampler on S^3 (Kent, Ganeiber and Mardia 2013).

:func:`sample_acg` is the rejection sampler from the angular central Gaussian envelope,
drawing from a :class:`numpy.random.Generator`; :func:`envelope_parameter` its envelope's
``b``. The principal-frame eigenvalues are prepared by
:mod:`orienttrack.distributions.bingham_sampling`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["envelope_parameter", "sample_acg"]


@njit(cache=True)
def envelope_parameter(lam):
    """``b`` in ``[1, 4]`` solving ``Σ_i 1/(b + 2 λ_i) = 1`` for ``λ_i >= 0`` with ``min λ = 0``.

    The left side is convex and decreasing in ``b`` and at least 1 at ``b = 1``, so Newton's
    iterates from ``b = 1`` increase monotonically to the root; ``b = 4`` when ``λ = 0``."""
    b = 1.0
    for _ in range(100):
        f = -1.0
        df = 0.0
        for i in range(4):
            r = 1.0 / (b + 2.0 * lam[i])
            f += r
            df -= r * r
        if f <= 0.0:
            break
        nb = b - f / df
        if nb >= 4.0:
            return 4.0
        if nb - b <= 1e-15 * nb:
            b = nb
            break
        b = nb
    return b


@njit(cache=True)
def sample_acg(lam, b, n, rng, out):
    """``n`` exact draws ``∝ exp(-Σ λ_i x_i²)`` on S^3 (principal frame) into ``out`` (n, 4).

    Kent–Ganeiber–Mardia: propose ``x = y/|y|``, ``y ~ N(0, Ω⁻¹)``, ``Ω = I + 2Λ/b``, and
    accept with probability ``e^{-xᵀΛx} (xᵀΩx)² e^{(4-b)/2} (b/4)²`` (at most 1 for any ``b``
    in ``(0, 4]``). Returns the number of proposals.
    """
    sd = np.empty(4)
    for i in range(4):
        sd[i] = 1.0 / math.sqrt(1.0 + 2.0 * lam[i] / b)
    inv_const = math.exp(-0.5 * (4.0 - b) - 2.0 * math.log(b / 4.0))
    y = np.empty(4)
    count = 0
    proposed = 0
    while count < n:
        n2 = 0.0
        quad = 0.0
        for i in range(4):
            y[i] = rng.standard_normal() * sd[i]
            yy = y[i] * y[i]
            n2 += yy
            quad += lam[i] * yy
        proposed += 1
        xlx = quad / n2
        xox = 1.0 + 2.0 * xlx / b
        if rng.random() * inv_const < math.exp(-xlx) * xox * xox:
            inv = 1.0 / math.sqrt(n2)
            for i in range(4):
                out[count, i] = y[i] * inv
            count += 1
    return proposed
