import math

import numpy as np
import pytest
from scipy.integrate import quad

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.diffusion_kernel import diffusion_kernel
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


def test_repeated_matching_returns_the_cached_noise():
    # a filter step looks the matched noise up: the same object, equal to a fresh match
    from orienttrack.distributions.grid_noise import MATCHED_NOISE_CACHE

    grid = so3_grid(2)
    noise = IsotropicBingham(Q.identity(), 700.0)
    first = grid_matched_noise(grid, noise)
    assert grid_matched_noise(grid, IsotropicBingham(Q.identity(), 700.0)) is first
    MATCHED_NOISE_CACHE.clear()
    fresh = grid_matched_noise(grid, noise)
    assert fresh is not first and fresh.kappa == first.kappa < 700.0
    np.testing.assert_array_equal(first.mean(), Q.identity())


def test_bad_input():
    with pytest.raises(ValueError, match="kappa"):
        mean_squared_angle(-1.0)
    with pytest.raises(TypeError, match="grid"):
        grid_matched_noise("level 2", IsotropicBingham(Q.identity(), 10.0))


# ------------------------------------------------------- caches (issue 12 reliability)
def test_matched_noise_is_keyed_by_grid_content_not_name():
    from orienttrack.grids import Grid

    noise = IsotropicBingham(Q.identity(), 400.0)
    coarse = Grid(so3_grid(0).vertices, "mine", 0)
    fine = Grid(so3_grid(2).vertices, "mine", 0)  # same name and level, other vertices
    k_coarse = grid_matched_noise(coarse, noise).kappa
    k_fine = grid_matched_noise(fine, noise).kappa
    assert k_fine == grid_matched_noise(so3_grid(2), noise).kappa
    assert k_coarse < 0.5 * k_fine


def test_caches_do_not_keep_grids_alive_and_stay_bounded():
    import gc
    import tracemalloc
    import weakref

    from orienttrack.distributions import grid_noise as gn
    from orienttrack.distributions.diffusion_kernel import KERNEL_CACHE
    from orienttrack.distributions.histogram import GridHistogram
    from orienttrack.grids import Grid

    noise = IsotropicBingham(Q.identity(), 200.0)
    refs = []
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for seed in range(12):
            g = Grid(Q.random(3000, rng=seed), "custom", 0)
            h = GridHistogram(g, np.ones(len(g)))
            h.compose(noise).prob(Q.random(20_000, rng=seed))  # kernel, matched noise, index
            refs.append(weakref.ref(g))
            del g, h
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert all(r() is None for r in refs)  # no cache pins a grid
    assert KERNEL_CACHE.total_bytes <= KERNEL_CACHE.max_bytes
    assert gn.STENCIL_CACHE.total_bytes <= gn.STENCIL_CACHE.max_bytes
    assert grown < KERNEL_CACHE.max_bytes + gn.STENCIL_CACHE.max_bytes + (8 << 20)


def test_kernel_cache_is_safe_under_eight_threads():
    import concurrent.futures

    from orienttrack.distributions.diffusion_kernel import clear_diffusion_kernel_cache
    from orienttrack.grids import so3_grid as grid_of

    g = grid_of(1)
    kappas = [50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
    ref = {k: diffusion_kernel(g, IsotropicBingham(Q.identity(), k)).toarray() for k in kappas}
    clear_diffusion_kernel_cache()

    def work(i):
        out = []
        for j in range(30):  # more keys than fit at once in a small budget: constant eviction
            k = kappas[(i + j) % len(kappas)]
            out.append((k, diffusion_kernel(g, IsotropicBingham(Q.identity(), k))))
        return out

    from orienttrack.distributions import diffusion_kernel as hm

    budget = hm.KERNEL_CACHE.max_bytes

    def nbytes(K):  # the buffers of a CSR matrix
        return K.data.nbytes + K.indices.nbytes + K.indptr.nbytes

    one = max(nbytes(diffusion_kernel(g, IsotropicBingham(Q.identity(), k))) for k in kappas)
    clear_diffusion_kernel_cache()
    hm.KERNEL_CACHE.max_bytes = int(2.5 * one)  # two kernels at most: constant eviction
    try:
        with concurrent.futures.ThreadPoolExecutor(8) as pool:
            results = [r for part in pool.map(work, range(8)) for r in part]
    finally:
        hm.KERNEL_CACHE.max_bytes = budget
    for k, K in results:
        np.testing.assert_array_equal(K.toarray(), ref[k])
