"""Grid identity by content and the array-like Grid."""

import pickle
import weakref

import numpy as np
import pytest

from orienttrack import IsotropicBingham
from orienttrack import quaternion as quat
from orienttrack.grids import Grid, so3_grid


def test_grids_are_identified_by_their_vertices_not_their_names():
    a = Grid(so3_grid(0).vertices, "mine", 0)
    b = Grid(so3_grid(2).vertices, "mine", 0)
    assert a != b and hash(a) != hash(b) and a.fingerprint != b.fingerprint
    same = Grid(so3_grid(2).vertices, "other", 7)
    assert same == so3_grid(2) and hash(same) == hash(so3_grid(2))
    assert same.fingerprint == so3_grid(2).fingerprint
    # one rounding step in one coordinate is another grid
    v = np.array(so3_grid(1).vertices)
    v[3, 1] = np.nextafter(v[3, 1], 1.0)
    assert Grid(v, "so3", 1) != so3_grid(1)
    # the same rotations in another order are another grid (indices mean other vertices)
    assert Grid(so3_grid(1).vertices[::-1], "so3", 1) != so3_grid(1)


def test_fingerprint_survives_pickling_and_names_the_grid():
    g = Grid(quat.random(30, rng=1), "custom", 2)
    assert pickle.loads(pickle.dumps(g)).fingerprint == g.fingerprint
    assert len(g.fingerprint) == 64
    assert "custom level 2 (30 vertices" in g.describe()


def test_grid_is_array_like():
    g = so3_grid(2)
    assert np.asarray(g) is g.vertices
    assert np.asarray(g, dtype=np.float32).dtype == np.float32
    assert len(g) == 3240 and g.shape == (3240, 4)
    np.testing.assert_array_equal(g[5], g.vertices[5])
    np.testing.assert_array_equal(g[[1, 2]], g.vertices[[1, 2]])
    assert sum(1 for _ in g) == 3240
    dist = IsotropicBingham(quat.identity(), 5.0)
    np.testing.assert_array_equal(dist.prob(g), dist.prob(g.vertices))
    np.testing.assert_array_equal(g.nearest(so3_grid(1))[0], g.nearest(so3_grid(1).vertices)[0])
    assert not np.asarray(g).flags.writeable


def test_grid_is_weakly_referenceable():
    g = Grid(quat.random(10, rng=2), "tmp", 0)
    ref = weakref.ref(g)
    g.nearest(quat.random(5, rng=3))
    del g
    assert ref() is None


@pytest.mark.parametrize("k, exc, match", [(0, ValueError, "k must be between"), (1.5, TypeError, "k must be an integer")])
def test_nearest_validates_k(k, exc, match):
    with pytest.raises(exc, match=match):
        so3_grid(0).nearest(quat.identity(), k=k)
