"""Fixtures of the data tests: a private cache folder per test."""

import pytest


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    yield tmp_path / "cache"
