"""The K-nearest search: exact against brute force, ties by lowest index, and a function
of the query alone (batch, history and thread count do not matter)."""

import concurrent.futures

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from orienttrack import quaternion as quat
from orienttrack.grids import Grid, healpix_so3_grid, so3_grid
from orienttrack.grids.index import NearestIndex, brute_force_nearest


def hard_queries(grid, n, rng):
    """Uniform rotations, vertices, edge midpoints (exact ties), w ~ 0, face boundaries, -q."""
    v = grid.vertices
    q = quat.random(n, rng=rng)
    m = n // 8
    q[:m] = v[rng.integers(0, len(v), m)]
    a, b = rng.integers(0, len(v), (2, m))
    near = np.abs(np.sum(v[a] * v[b], axis=1)) > 0.8
    mid = v[a] + np.sign(np.sum(v[a] * v[b], axis=1))[:, None] * v[b]
    q[m : 2 * m][near] = mid[near] / np.linalg.norm(mid[near], axis=1, keepdims=True)
    q[2 * m : 3 * m, 0] = rng.normal(size=m) * 1e-9
    q[3 * m : 4 * m, 1] = q[3 * m : 4 * m, 0]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[4 * m : 5 * m] *= -1.0
    return q


@pytest.mark.parametrize(
    "make, level, k",
    [(so3_grid, 0, 1), (so3_grid, 1, 4), (so3_grid, 2, 1), (so3_grid, 2, 4), (so3_grid, 3, 4),
     (healpix_so3_grid, 1, 8), (so3_grid, 0, 60), (so3_grid, 1, 200)],
)
def test_nearest_is_the_brute_force_ranking(make, level, k):
    grid = make(level)
    rng = np.random.default_rng(level + 10 * k)
    q = hard_queries(grid, 2000, rng)
    idx, ang = grid.nearest(q, k=k)
    ref_idx, ref_ang = brute_force_nearest(grid.vertices, q, k)
    np.testing.assert_array_equal(idx, ref_idx)
    np.testing.assert_allclose(ang, ref_ang, rtol=0, atol=1e-12)
    assert np.all(np.diff(ang, axis=1) >= 0)


def test_nearest_agrees_with_scipy_kd_tree():
    grid = so3_grid(2)
    q = quat.random(5000, rng=4)
    idx, ang = grid.nearest(q, k=4)
    chord, ref = cKDTree(np.concatenate([grid.vertices, -grid.vertices])).query(q, k=4)
    np.testing.assert_array_equal(idx, ref % len(grid))  # random queries: no ties
    np.testing.assert_allclose(ang, 4.0 * np.arcsin(chord / 2.0), atol=1e-12)


def test_equidistant_vertices_go_to_the_lowest_index():
    # axis rotations: the query (1, 1, 0, 0)/sqrt 2 is exactly equidistant from e0 and e1,
    # and (1, 1, 1, 1)/2 from all four; whatever the order of the vertices, the lower
    # index comes first
    axes = np.eye(4)
    rng = np.random.default_rng(0)
    for _ in range(6):
        perm = rng.permutation(4)
        grid = Grid(axes[perm], "axes", 0)
        for query, tied in ((np.array([1.0, 1.0, 0.0, 0.0]) / np.sqrt(2.0), (0, 1)), (np.full(4, 0.5), (0, 1, 2, 3))):
            idx, ang = grid.nearest(query, k=len(tied))
            expected = sorted(int(np.flatnonzero(perm == t)[0]) for t in tied)
            assert list(idx) == expected
            assert np.all(ang == ang[0])


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 300), st.integers(1, 12), st.integers(0, 2**31))
def test_random_custom_grids_match_brute_force(n, k, seed):
    rng = np.random.default_rng(seed)
    grid = Grid(quat.random(n, rng=rng), "random", 0)
    k = min(k, n)
    q = quat.random(200, rng=rng)
    idx, ang = grid.nearest(q, k=k)
    ref_idx, ref_ang = brute_force_nearest(grid.vertices, q, k)
    np.testing.assert_array_equal(idx, ref_idx)
    np.testing.assert_allclose(ang, ref_ang, atol=1e-12)


def test_answers_do_not_depend_on_batch_or_history():
    grid = Grid(so3_grid(3).vertices, "fresh", 3)  # a grid with no index yet
    q = hard_queries(grid, 6000, np.random.default_rng(1))
    first = grid.nearest(q[:10], k=4)
    for _ in range(3):  # many large batches in between (the old code switched paths here)
        grid.nearest(quat.random(200_000, rng=2), k=4)
        grid.nearest(quat.random(50_000, rng=3), k=1)
    whole = grid.nearest(q, k=4)
    parts = [grid.nearest(q[s : s + 777], k=4) for s in range(0, len(q), 777)]
    np.testing.assert_array_equal(whole[0][:10], first[0])
    np.testing.assert_array_equal(whole[1][:10], first[1])
    np.testing.assert_array_equal(whole[0], np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(whole[1], np.concatenate([p[1] for p in parts]))


def test_answers_do_not_depend_on_the_thread_count():
    grid = so3_grid(2)
    q = quat.random(20_000, rng=6)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = grid.nearest(q, k=4)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = grid.nearest(q, k=4)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one[0], many[0])
    np.testing.assert_array_equal(one[1], many[1])


def test_eight_threads_share_a_grid_safely():
    grid = Grid(so3_grid(2).vertices, "shared", 2)  # the index is built under contention
    q = quat.random(3000, rng=7)
    ref = brute_force_nearest(grid.vertices, q, 3)[0]
    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        results = list(pool.map(lambda k: grid.nearest(q, k=k)[0][:, :3], [3, 4, 5, 6, 3, 4, 5, 6]))
    for got in results:
        np.testing.assert_array_equal(got, ref)


def test_index_lists_hold_every_vertex_a_cell_can_need():
    grid = so3_grid(1)
    index = NearestIndex(grid.vertices, 4)
    assert index.starts[-1] == index.entries.size
    assert index.nbytes > 0 and index.starts.size == 4 * index.m**3 + 1
    assert np.all(np.diff(index.starts) >= 4)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 300), st.integers(1, 8), st.integers(0, 2**31))
def test_near_ties_are_ranked_exactly(n, k, seed):
    # queries at vertices, at midpoints of vertex pairs (ties up to rounding) and at points
    # equidistant from the two up to 1e-14: the search's packed keys cannot separate these,
    # so they take the exact ranking
    rng = np.random.default_rng(seed)
    v = quat.random(n, rng=rng)
    grid = Grid(v, "random", 0)
    v = grid.vertices
    k = min(k, n)
    a, b = rng.integers(0, n, (2, 300))
    s = np.sign(np.sum(v[a] * v[b], axis=1) + 0.5)[:, None]
    mid = v[a] + s * v[b] + rng.normal(size=(300, 4)) * 1e-14 * rng.integers(0, 2, (300, 1))
    q = np.concatenate([v[rng.integers(0, n, 50)], mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    q = q[np.linalg.norm(q, axis=1) > 0.5]
    idx, ang = grid.nearest(q, k=k)
    ref_idx, ref_ang = brute_force_nearest(v, q, k)
    np.testing.assert_array_equal(idx, ref_idx)
    np.testing.assert_allclose(ang, ref_ang, atol=1e-12)
    assert np.all(np.diff(ang, axis=1) >= 0)
