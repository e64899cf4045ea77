"""Tests of datasets, grid renders and the cache."""

import json

import numpy as np
import pytest

from orienttrack import grids
from orienttrack.data import (PoseDataset, make_dataset, render, render_grid, stratified_orientations)
from orienttrack.data import cache


def test_dataset_is_seeded_cached_and_reloaded(_private_cache):
    ds = make_dataset("mug", 6, seed=3, size=24, progress=False)
    assert isinstance(ds, PoseDataset) and len(ds) == 6 and ds.size == 24
    assert ds.images.shape == (6, 24, 24, 3) and ds.quaternions.shape == (6, 4)
    assert (ds.quaternions[:, 0] >= 0).all()
    files = list(_private_cache.glob("data/*.npz"))
    assert len(files) == 1
    meta = json.loads(files[0].with_suffix(".json").read_text())
    assert meta["params"]["n"] == 6 and meta["params"]["seed"] == 3
    again = make_dataset("mug", 6, seed=3, size=24, progress=False)
    np.testing.assert_array_equal(again.images, ds.images)
    fresh = make_dataset("mug", 6, seed=3, size=24, progress=False, cache=False)
    np.testing.assert_array_equal(fresh.images, ds.images)
    np.testing.assert_array_equal(fresh.quaternions, ds.quaternions)
    other = make_dataset("mug", 6, seed=4, size=24, progress=False)
    assert not np.array_equal(other.quaternions, ds.quaternions)


def test_dataset_images_are_renders_of_its_quaternions():
    ds = make_dataset("box", 4, seed=0, size=24, clean=True, progress=False, cache=False)
    np.testing.assert_array_equal(ds.images, render("box", ds.quaternions, size=24, clean=True))


def test_split_and_subset():
    ds = make_dataset("cube", 10, seed=0, size=16, progress=False, cache=False)
    tr, te = ds.split(0.3)
    assert len(tr) == 7 and len(te) == 3
    np.testing.assert_array_equal(te.quaternions, ds.quaternions[7:])
    with pytest.raises(ValueError, match="test_fraction"):
        ds.split(1.5)


def test_stratified_orientations_fill_every_cell_equally():
    g = grids.so3_grid(0)
    q = stratified_orientations(130, rng=0, grid_level=0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1)
    counts = np.bincount(g.nearest(q)[0][:, 0], minlength=len(g))
    assert counts.min() == 2 and counts.max() == 3 and counts.sum() == 130
    np.testing.assert_array_equal(q, stratified_orientations(130, rng=0, grid_level=0))


def test_stratified_dataset():
    ds = make_dataset("block", 60, seed=1, size=16, orientations="stratified", grid_level=0,
                      progress=False, cache=False)
    counts = np.bincount(grids.so3_grid(0).nearest(ds.quaternions)[0][:, 0], minlength=60)
    assert (counts == 1).all()


def test_grid_renders_are_clean_renders_of_the_vertices(_private_cache):
    g = render_grid("can", level=0, size=16, progress=False)
    assert len(g) == 60 and g.images.shape == (60, 16, 16, 3)
    np.testing.assert_array_equal(g.quaternions, grids.so3_grid(0).vertices)
    np.testing.assert_array_equal(g.images, render("can", g.quaternions, size=16, clean=True))
    again = render_grid("can", level=0, size=16, progress=False)
    np.testing.assert_array_equal(again.images, g.images)
    assert len(cache.entries()) == 1


def test_cache_key_depends_on_every_parameter():
    base = {"object": "mug", "n": 10, "seed": 0, "size": 64, "settings": {"noise": 0.02}}
    k = cache.cache_key(base)
    assert k == cache.cache_key(dict(reversed(list(base.items()))))
    for change in ({"n": 11}, {"seed": 1}, {"size": 128}, {"object": "box"}, {"settings": {"noise": 0.0}}):
        assert cache.cache_key({**base, **change}) != k


def test_cache_folder_env_and_clear(_private_cache, monkeypatch):
    assert cache.cache_dir() == _private_cache / "data"
    make_dataset("cube", 2, seed=0, size=16, progress=False)
    make_dataset("tetrahedron", 2, seed=0, size=16, progress=False)
    assert len(cache.entries()) == 2
    assert cache.clear(name="cube") == 1
    assert [e.object for e in cache.entries()] == ["tetrahedron"]
    assert cache.clear() == 1 and cache.entries() == []
    monkeypatch.delenv("ORIENTTRACK_CACHE")
    assert str(cache.cache_dir()).endswith(".cache/orienttrack/data")


def test_truncated_cache_file_is_regenerated(_private_cache):
    ds = make_dataset("cube", 2, seed=0, size=16, progress=False)
    path = cache.entries()[0].path
    path.write_bytes(b"not a zip")
    again = make_dataset("cube", 2, seed=0, size=16, progress=False)
    np.testing.assert_array_equal(again.images, ds.images)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(n=0), ValueError, "n must"),
    (dict(orientations="grid"), ValueError, "orientations"),
    (dict(seed=1.5), TypeError, "seed"),
])
def test_make_dataset_bad_input(kwargs, exc, match):
    args = dict(n=2, size=16, progress=False)
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        make_dataset("mug", **args)


def test_render_grid_bad_grid():
    with pytest.raises(ValueError, match="grid must be"):
        render_grid("mug", 0, 16, grid="hex", progress=False)
