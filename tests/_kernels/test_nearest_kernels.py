"""The nearest-vertex kernels' pieces against references: the arcsine polynomial against
mpmath, and the list pruning against brute force over sampled points of every cell."""

import mpmath
import numpy as np
import pytest

from orienttrack._kernels import nearest as kernels
from orienttrack.grids import so3_grid
from orienttrack.grids.index import NearestIndex, brute_force_nearest


def test_asin_is_within_one_ulp_of_the_correctly_rounded_arcsine():
    x = np.concatenate([np.linspace(0.0, 0.25, 4001), np.linspace(0.25, 1.0, 301), [1e-300, 1e-8, 0.2499999999]])
    got = np.array([kernels.asin(v) for v in x])
    with mpmath.workdps(40):
        ref = np.array([float(mpmath.asin(mpmath.mpf(float(v)))) for v in x])
    ulps = np.abs(got - ref) / np.spacing(np.maximum(ref, 1e-300))
    assert ulps.max() <= 1.0
    assert kernels.asin(1.0 + 1e-15) == kernels.asin(1.0) == pytest.approx(np.pi / 2, abs=0)


def test_pruned_lists_hold_the_k_nearest_of_every_point_of_their_cell():
    grid = so3_grid(1)
    v = grid.vertices
    rng = np.random.default_rng(3)
    for k in (1, 4):
        index = NearestIndex(v, k)
        m = index.m
        cells = rng.choice(4 * m**3, 60, replace=False)
        for c in cells:
            f, r = divmod(int(c), m**3)
            lo = -1.0 + np.array([r // (m * m), (r // m) % m, r % m]) * (2.0 / m)
            corners = np.array([[a, b, d] for a in (0, 1) for b in (0, 1) for d in (0, 1)], float)
            y = lo + np.concatenate([rng.random((400, 3)), corners]) * (2.0 / m)
            x = np.zeros((len(y), 4))
            x[:, f] = 1.0
            x[:, [j for j in range(4) if j != f]] = y
            x /= np.linalg.norm(x, axis=1, keepdims=True)
            listed = set(index.original[index.entries[index.starts[c]:index.starts[c + 1]]].tolist())
            needed = set(brute_force_nearest(v, x, k)[0].ravel().tolist())
            assert needed <= listed
        # the triangle bound alone lists 3.5 (k = 1) and 13.9 (k = 4) on average here
        assert np.mean(np.diff(index.starts)) < (2.5 if k == 1 else 8.6)


def test_prune_drops_only_what_k_others_beat_over_the_whole_cell():
    # cell 7 of m = 2: face 0, y = x[1:] / x[0] in [0, 1]^3. (1, 0.1, 0, 0) is at least as near
    # as (1, -0.1, 0, 0) there, tied on y1 = 0, so both stay for k = 1; (0, -1, 0, 0) loses to
    # the first everywhere: dropped for k = 1, kept for k = 2
    v = np.array([[1.0, 0.1, 0.0, 0.0], [1.0, -0.1, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    starts = np.array([0] * 8 + [3] * 25)
    entries = np.array([0, 1, 2], dtype=np.int32)
    keep = np.empty(3, dtype=np.bool_)
    kernels.prune(v, 2, starts, entries, 1, 1e-9, keep)
    assert keep.tolist() == [True, True, False]
    kernels.prune(v, 2, starts, entries, 2, 1e-9, keep)
    assert keep.tolist() == [True, True, True]
