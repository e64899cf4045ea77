"""The data cache: atomic writes, and any unreadable entry is regenerated."""

import numpy as np
import pytest

from orienttrack.data import cache, make_dataset


def _corruptions(path):
    data = path.read_bytes()
    yield "truncated", data[: len(data) // 2]  # zipfile.BadZipFile before the fix
    yield "empty", b""  # EOFError
    yield "garbage", b"PK\x03\x04" + b"\x00" * 64  # a zip signature and nothing valid
    yield "text", b"not an archive at all"


def test_any_unreadable_entry_is_regenerated(_private_cache):
    ds = make_dataset("cube", 3, seed=1, size=16, progress=False)
    (path,) = _private_cache.glob("data/*.npz")
    good = path.read_bytes()
    for label, payload in _corruptions(path):
        path.write_bytes(payload)
        assert cache.load("dataset", "cube", ds.params) is None, label
        again = make_dataset("cube", 3, seed=1, size=16, progress=False)
        np.testing.assert_array_equal(again.images, ds.images)
        assert path.read_bytes() != payload  # replaced by a fresh entry
        assert cache.load("dataset", "cube", ds.params) is not None
    assert len(path.read_bytes()) == len(good)


def test_entry_missing_an_array_is_regenerated(_private_cache):
    ds = make_dataset("cube", 2, seed=2, size=16, progress=False)
    (path,) = _private_cache.glob("data/*.npz")
    np.savez(path.with_suffix(""), images=ds.images)  # overwrite without quaternions
    assert cache.load("dataset", "cube", ds.params, required=("images", "quaternions")) is None
    again = make_dataset("cube", 2, seed=2, size=16, progress=False)
    np.testing.assert_array_equal(again.quaternions, ds.quaternions)


def test_store_is_atomic(_private_cache, monkeypatch):
    path = cache.store("dataset", "x", {"a": 1}, {"v": np.arange(3)})
    before = path.read_bytes()

    def broken(file, **arrays):
        file.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(KeyboardInterrupt):
        cache.store("dataset", "x", {"a": 1}, {"v": np.arange(5)})
    assert path.read_bytes() == before  # the old entry is intact
    assert sorted(p.name for p in path.parent.iterdir()) == sorted([path.name, path.with_suffix(".json").name])


def test_unwritable_cache_folder_raises_oserror(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(blocker / "sub"))
    with pytest.raises(OSError):
        cache.store("dataset", "x", {"a": 1}, {"v": np.arange(3)})
