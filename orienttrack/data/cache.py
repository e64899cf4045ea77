"""On-disk cache of generated data (npz files).

The folder is ``$ORIENTTRACK_CACHE`` when set, else ``~/.cache/orienttrack``; entries live
in its ``data/`` subfolder as ``<kind>-<object>-<key>.npz`` where ``key`` is a hash of
every generation parameter (including :data:`DATA_VERSION`, bumped whenever generation
changes), next to a ``.json`` file with the parameters in clear.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import atomic_write, read_npz
from ..errors import FormatError

__all__ = ["DATA_VERSION", "cache_dir", "cache_key", "cache_path", "load", "store", "entries", "clear", "CacheEntry"]

DATA_VERSION = 1
"""Version of the generation code; part of every cache key."""


def cache_dir() -> Path:
    """The cache's data folder (created on demand by :func:`store`)."""
    root = os.environ.get("ORIENTTRACK_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "orienttrack"
    return base / "data"


def _canon(obj):
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_canon(v) for v in obj.tolist()]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    return obj


def cache_key(params: dict) -> str:
    """A 16-hex-digit hash of ``params`` (JSON-serialisable, order-independent) and the version."""
    blob = json.dumps({"version": DATA_VERSION, **_canon(params)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cache_path(kind: str, name: str, params: dict) -> Path:
    """Path of the npz entry for these parameters."""
    return cache_dir() / f"{kind}-{name}-{cache_key(params)}.npz"


def load(kind: str, name: str, params: dict, required=()) -> dict | None:
    """The arrays stored for these parameters, or ``None`` when not cached.

    Any unreadable entry (truncated, corrupt, not an archive, or lacking one of the
    ``required`` arrays) counts as not cached, so the caller regenerates it and
    :func:`store` replaces it.
    """
    path = cache_path(kind, name, params)
    if not path.exists():
        return None
    try:
        arrays = read_npz(path)
    except (FormatError, OSError):
        return None
    if any(k not in arrays for k in required):
        return None
    return arrays


def store(kind: str, name: str, params: dict, arrays: dict) -> Path:
    """Write ``arrays`` (name -> ndarray) and the parameters as JSON, each atomically; return the path.

    Both files are written under temporary names and renamed into place, so an interrupted
    write never leaves a partial entry behind.

    Raises
    ------
    OSError
        If the cache folder cannot be created or written (e.g. ``ORIENTTRACK_CACHE`` points
        somewhere read-only).
    """
    path = cache_path(kind, name, params)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write_npz(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    atomic_write(path, write_npz)
    meta = {"kind": kind, "object": name, "version": DATA_VERSION, "params": _canon(params)}
    text = json.dumps(meta, indent=1, sort_keys=True, default=str)
    atomic_write(path.with_suffix(".json"), lambda tmp: Path(tmp).write_text(text))
    return path


@dataclass(frozen=True)
class CacheEntry:
    """One cached file: ``path``, ``kind``, ``object``, ``size_bytes`` and its ``params``."""

    path: Path
    kind: str
    object: str
    size_bytes: int
    params: dict


def entries() -> list[CacheEntry]:
    """All cache entries, sorted by path."""
    out = []
    d = cache_dir()
    if not d.exists():
        return out
    for p in sorted(d.glob("*.npz")):
        meta_path = p.with_suffix(".json")
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError):
            meta = {}
        kind, _, rest = p.stem.partition("-")
        out.append(CacheEntry(p, meta.get("kind", kind), meta.get("object", rest.rsplit("-", 1)[0]),
                              p.stat().st_size, meta.get("params", {})))
    return out


def clear(kind: str | None = None, name: str | None = None) -> int:
    """Delete cache entries (all, or those of one ``kind`` and/or object ``name``); return the count."""
    n = 0
    for e in entries():
        if (kind is None or e.kind == kind) and (name is None or e.object == name):
            e.path.unlink(missing_ok=True)
            e.path.with_suffix(".json").unlink(missing_ok=True)
            n += 1
    return n
