"""Resampling the training frames to a uniform coverage of a coarse grid."""

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.grids import so3_grid
from orienttrack.learn.record import EstimatorInputs
from orienttrack.learn.resampling import resample_uniform_coverage


def _record(truth):
    n = len(truth)
    return EstimatorInputs(features=np.arange(n, dtype=float)[:, None], point=truth, truth=truth)


def test_every_occupied_cell_gets_the_same_share():
    grid = so3_grid(0)
    rng = np.random.default_rng(0)
    # a skewed record: half the frames near one rotation, half uniform
    small = np.concatenate([np.ones((300, 1)), 0.05 * rng.standard_normal((300, 3))], axis=1)
    near = Q.multiply(np.array(np.broadcast_to(grid.vertices[0], (300, 4))), Q.normalize(small))
    truth = np.concatenate([Q.normalize(near), Q.random(300, rng=2)])
    rec = _record(truth)
    out = resample_uniform_coverage(rec, grid, seed=3)
    cells = grid.nearest(out.truth, 1)[0][:, 0]
    occupied = np.unique(grid.nearest(truth, 1)[0][:, 0])
    counts = np.bincount(cells, minlength=len(grid))[occupied]
    assert np.all(counts == counts[0]) and counts[0] == round(600 / len(occupied))
    # frames are copied whole: each output row is an input row
    idx = out.features[:, 0].astype(int)
    np.testing.assert_allclose(out.truth, rec.truth[idx], atol=1e-12)
    # a cell keeps distinct frames before it repeats any
    for c in occupied:
        members = np.flatnonzero(grid.nearest(truth, 1)[0][:, 0] == c)
        got = idx[cells == c]
        assert len(set(got)) == min(len(members), len(got))
    # seeded
    again = resample_uniform_coverage(rec, grid, seed=3)
    np.testing.assert_array_equal(again.features, out.features)


def test_bad_input_raises():
    grid = so3_grid(0)
    rec = _record(Q.random(10, rng=0))
    with pytest.raises(TypeError, match="record"):
        resample_uniform_coverage(rec.truth, grid)
    with pytest.raises(TypeError, match="grid"):
        resample_uniform_coverage(rec, "so3")
    with pytest.raises(ValueError, match="n must be"):
        resample_uniform_coverage(rec, grid, n=0)
    with pytest.raises(ValueError, match="truth"):
        resample_uniform_coverage(EstimatorInputs(features=rec.features, point=rec.point), grid)
