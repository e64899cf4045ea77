import math

import numpy as np
import pytest
from scipy.integrate import quad

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.histogram import diffusion_kernel
from orienttrack.distributions.grid_noise import grid_matched_noise, kernel_mean_squared_angle, mean_squared_angle
from orienttrack.grids import so3_grid


def _quad_mean_squared_angle(kappa):
    dens = lambda t: math.sin(t / 2) ** 2 * math.exp(-kappa * math.sin(t / 2) ** 2)  # noqa: E731
    pts = [min(math.pi, 10.0 / math.sqrt(max(kappa, 1e-9)))]
    num = quad(lambda t: t * t * dens(t), 0, math.pi, points=pts, limit=200)[0]
    return num / quad(dens, 0, math.pi, points=pts, limit=200)[0]


@pytest.mark.parametrize("kappa", [0.0, 1.0, 30.0, 400.0, 1e4])
def test_mean_squared_angle_matches_quadrature_and_samples(kappa):
    assert mean_squared_angle(kappa) == pytest.approx(_quad_mean_squared_angle(kappa), rel=1e-8)
    x = IsotropicBingham(Q.identity(), kappa).sample(40_000, rng=1)
    th2 = Q.angle(x, Q.identity()) ** 2
    # Monte Carlo within 5 standard errors
    assert abs(th2.mean() - mean_squared_angle(kappa)) < 5 * th2.std() / math.sqrt(th2.size)


def _kernel_spread(grid, noise):
    """Mean squared step angle of the real diffusion kernel over every column."""
    T = diffusion_kernel(grid, noise).tocoo()
    ang = Q.angle(grid.vertices[T.row], grid.vertices[T.col])
    return float(np.bincount(T.col, T.data * ang**2, minlength=len(grid)).mean())


@pytest.mark.parametrize("kappa", [150.0, 400.0, 2000.0])
def test_matched_kernel_keeps_the_noise_spread(kappa):
    grid = so3_grid(2)
    noise = IsotropicBingham(Q.identity(), kappa)
    matched = grid_matched_noise(grid, noise)
    assert isinstance(matched, IsotropicBingham) and matched.kappa < kappa
    target = mean_squared_angle(kappa)
    assert _kernel_spread(grid, noise) < 0.6 * target  # the point-sampled kernel is too narrow
    assert _kernel_spread(grid, matched) == pytest.approx(target, rel=0.03)
    assert kernel_mean_squared_angle(grid, matched.kappa) == pytest.approx(target, rel=1e-4)


def test_resolved_and_other_noise_unchanged():
    grid = so3_grid(2)
    broad = IsotropicBingham(Q.identity(), 20.0)
    assert grid_matched_noise(grid, broad) is broad
    off = IsotropicBingham(Q.from_rotvec([0.1, 0.0, 0.0]), 400.0)
    assert grid_matched_noise(grid, off) is off
    full = Bingham(np.eye(4), np.array([-400.0, -300.0, -200.0, 0.0]))
    assert grid_matched_noise(grid, full) is full


def test_bad_input():
    with pytest.raises(ValueError, match="kappa"):
        mean_squared_angle(-1.0)
    with pytest.raises(TypeError, match="grid"):
        grid_matched_noise("level 2", IsotropicBingham(Q.identity(), 10.0))
