"""Process noise matched to a grid: the diffusion kernel keeps the noise's spread.

A grid histogram composed with a noise (``GridHistogram.compose``, a histogram filter's
predict) diffuses its cell masses with the kernel ``T[i, j] ∝ p_w(v_j⁻¹ ⊗ v_i)``
(:func:`~orienttrack.distributions.diffusion_kernel.diffusion_kernel`), the noise density sampled
at the grid's vertices. When the noise is narrow against the grid spacing, that point-sampled
kernel is far too narrow: on the level-2 grid (spacing about 13 degrees) an isotropic Bingham
noise of ``kappa = 150`` (``E[theta²]`` = 133 deg²) gives a kernel whose mean squared step is
67 deg², and ``kappa = 400`` (49 deg²) a kernel that moves almost no mass at all (0.1 deg²).
A filter predicting with it is then increasingly overconfident over a sequence.

:func:`grid_matched_noise` returns the isotropic noise whose *kernel on the grid* has the
noise's mean squared rotation angle ``E[theta²]``: its concentration ``kappa_eff <= kappa``
solves ``E_T[theta²](kappa_eff) = E_w[theta²](kappa)``, the left side measured over the
kernel's columns at a fixed, evenly spread set of source vertices, the right side by a 1-D
quadrature of the angle's density ``∝ sin²(theta/2) exp(kappa cos²(theta/2))`` on
``[0, pi]``. Over many steps the belief's spread then grows like the true random walk's
(second moments of independent steps add). A noise the grid resolves is returned unchanged.

Quaternions are scalar-first; densities are w.r.t. the rotation measure of volume ``pi**2``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .. import quaternion as Q
from .._memo import BoundedCache
from .._validation import as_real_number
from ..grids import Grid
from .bingham import IsotropicBingham

__all__ = ["grid_matched_noise", "mean_squared_angle", "kernel_mean_squared_angle", "STENCIL_CACHE",
           "MATCHED_NOISE_CACHE"]

#: Source vertices at which the kernel's spread is measured.
_N_SOURCES = 96
#: Grids up to this size are measured against every vertex; larger ones against the
#: ``_NEAREST`` nearest vertices of each source (about 50 degrees around it at level 4).
_DENSE_UP_TO = 40_000
_NEAREST = 4096
#: Relative truncation of the kernel weights (as the filters' kernels, 1e-6).
_TOL = 1e-6
#: A kernel within this relative spread of the noise's keeps the noise's own concentration.
_RESOLVED = 0.02


def mean_squared_angle(kappa: float) -> float:
    """``E[theta²]`` (radians²) of the rotation angle of ``IsotropicBingham(identity, kappa)``.

    Parameters
    ----------
    kappa : float
        Concentration, ``>= 0``.

    Returns
    -------
    float
        ``∫ theta² p(theta) dtheta`` with ``p(theta) ∝ sin²(theta/2) exp(kappa cos²(theta/2))``
        on ``[0, pi]`` (Gauss-Legendre quadrature on the part of the range that carries the
        mass; ``pi²/3 + 1/2`` for ``kappa = 0``).
    """
    kappa = as_real_number(kappa, "kappa", minimum=0.0)
    top = math.pi if kappa < 100.0 else min(math.pi, 2.0 * math.asin(min(1.0, math.sqrt(60.0 / kappa))))
    x, w = np.polynomial.legendre.leggauss(200)
    theta = 0.5 * top * (x + 1.0)
    s2 = np.sin(0.5 * theta) ** 2
    dens = s2 * np.exp(-kappa * s2)  # ∝ sin² exp(kappa (cos² - 1))
    return float(np.sum(w * dens * theta**2) / np.sum(w * dens))


#: Stencils of :func:`kernel_mean_squared_angle` by grid fingerprint (thread-safe, at most
#: 64 MiB; they hold no grid).
STENCIL_CACHE = BoundedCache(64 << 20)
#: Matched noises of :func:`grid_matched_noise` by (grid fingerprint, kappa): the
#: ``IsotropicBingham`` to diffuse with, or ``None`` when the grid resolves the noise (a few
#: hundred bytes each, 4,096 at most).
MATCHED_NOISE_CACHE = BoundedCache(1 << 18)


def _stencils(grid: Grid):
    """``(s2, theta2)`` (S, M) from fixed source vertices, rows sorted by ``s2 = sin²(theta/2)``."""
    return STENCIL_CACHE.get_or_build(grid.fingerprint, lambda: _build_stencils(grid))


def _build_stencils(grid: Grid):
    v = grid.vertices
    src = v[np.linspace(0, len(v) - 1, min(_N_SOURCES, len(v))).astype(int)]
    if len(v) <= _DENSE_UP_TO:
        ang = Q.angle(src[:, None, :], v[None, :, :])
    else:  # finer grids: the nearest vertices only
        ang = grid.nearest(src, k=_NEAREST)[1]
    ang = np.sort(ang, axis=1)
    s2 = np.sin(0.5 * ang) ** 2
    return s2, ang * ang


def kernel_mean_squared_angle(grid: Grid, kappa: float) -> float:
    """Mean squared rotation angle (radians²) of one step of the point-sampled kernel.

    The kernel of an isotropic Bingham about the identity on ``grid``, ``T[i, j] ∝
    exp(kappa (cos²(theta_ij/2) - 1))`` truncated below 1e-6 of each column's peak and
    normalised per column, averaged over a fixed set of evenly spread source vertices ``j``.

    Parameters
    ----------
    grid : Grid
    kappa : float
        Concentration, ``>= 0``.

    Returns
    -------
    float
    """
    kappa = as_real_number(kappa, "kappa", minimum=0.0)
    s2, theta2 = _stencils(grid)
    cut = -math.log(_TOL) / kappa if kappa > 0 else math.inf
    width = max(int(np.searchsorted(row, cut, side="right")) for row in s2)
    s2, theta2 = s2[:, :width], theta2[:, :width]
    w = np.exp(-kappa * s2)
    w[s2 > cut] = 0.0
    return float(np.mean(np.sum(w * theta2, axis=1) / np.sum(w, axis=1)))


def grid_matched_noise(grid: Grid, noise):
    """The process noise whose diffusion kernel on ``grid`` keeps the noise's spread.

    Parameters
    ----------
    grid : Grid
    noise : Distribution
        Process noise. Only an :class:`~orienttrack.distributions.IsotropicBingham` about the
        identity is matched; any other distribution is returned as it is.

    Returns
    -------
    Distribution
        ``IsotropicBingham(identity, kappa_eff)`` with ``kappa_eff <= kappa`` such that the
        kernel's mean squared step angle (:func:`kernel_mean_squared_angle`) equals the
        noise's ``E[theta²]`` (:func:`mean_squared_angle`), or ``noise`` itself when the grid
        already resolves it (within 2%).

    Notes
    -----
    Results are cached by the grid's content (its fingerprint) and ``kappa``, in caches
    that take a lock, are bounded in bytes and hold no reference to the grid; a repeated
    call is one look-up and returns the same (immutable) matched noise object.
    """
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be an orienttrack.grids.Grid, got {type(grid).__name__}")
    if not (isinstance(noise, IsotropicBingham) and abs(abs(float(noise.mean()[0])) - 1.0) < 1e-15):
        return noise
    kappa = float(noise.kappa)
    matched = MATCHED_NOISE_CACHE.get_or_build((grid.fingerprint, kappa), lambda: _matched_noise(grid, kappa))
    return noise if matched is None else matched


def _matched_noise(grid: Grid, kappa: float):
    kappa_eff = _matched_kappa(grid, kappa)
    return None if kappa_eff == kappa else IsotropicBingham(Q.identity(), kappa_eff)


def _matched_kappa(grid: Grid, kappa: float) -> float:
    target = mean_squared_angle(kappa)
    if kappa <= 0.0 or kernel_mean_squared_angle(grid, kappa) >= (1.0 - _RESOLVED) * target:
        return kappa

    def gap(log_k):
        return kernel_mean_squared_angle(grid, math.exp(log_k)) - target

    lo = math.log(kappa)
    while gap(lo) < 0.0 and lo > math.log(1e-6):  # widen until the kernel is broad enough
        lo -= 1.0
    if gap(lo) < 0.0:
        return kappa
    return float(math.exp(brentq(gap, lo, math.log(kappa), xtol=1e-6)))
