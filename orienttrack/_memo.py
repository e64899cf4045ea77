"""A thread-safe, byte-bounded least-recently-used cache (internal API).

Shared by the modules that memoise results computed over a grid (diffusion kernels,
grid-matched noise, sampling radii). Keys are plain values (a grid's
:attr:`~orienttrack.grids.Grid.fingerprint`, floats), never the grid objects, so a cache
neither confuses two grids nor keeps one alive.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

__all__ = ["BoundedCache", "nbytes"]


def nbytes(value) -> int:
    """Approximate memory held by ``value``: arrays and sparse matrices by their buffers,
    tuples by their items, anything else 64 bytes."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if sp.issparse(value):
        return int(sum(getattr(value, a).nbytes for a in ("data", "indices", "indptr") if hasattr(value, a)))
    if isinstance(value, tuple):
        return sum(nbytes(v) for v in value) + 64
    return 64


class BoundedCache:
    """Least-recently-used mapping holding at most ``max_bytes`` of values (by :func:`nbytes`).

    Every operation takes the cache's lock. A value larger than ``max_bytes`` is returned
    to the caller but not kept. ``get_or_build`` builds outside the lock (two threads may
    both build a missing value; both get equal results and one is kept).

    Parameters
    ----------
    max_bytes : int
        Budget of the values held.
    """

    def __init__(self, max_bytes: int):
        self.max_bytes = int(max_bytes)
        self._items: OrderedDict = OrderedDict()
        self._sizes: dict = {}
        self._total = 0
        self._lock = threading.Lock()

    def get(self, key, default=None):
        """The value for ``key`` (marked most recently used), or ``default``."""
        with self._lock:
            if key not in self._items:
                return default
            self._items.move_to_end(key)
            return self._items[key]

    def put(self, key, value) -> None:
        """Keep ``value`` under ``key``, evicting the least recently used beyond the budget."""
        size = nbytes(value)
        with self._lock:
            if key in self._items:
                self._total -= self._sizes.pop(key)
                del self._items[key]
            if size > self.max_bytes:
                return
            self._items[key] = value
            self._sizes[key] = size
            self._total += size
            while self._total > self.max_bytes:
                old, _ = self._items.popitem(last=False)
                self._total -= self._sizes.pop(old)

    def get_or_build(self, key, build):
        """The value for ``key``, built by ``build()`` and kept if missing."""
        missing = object()
        value = self.get(key, missing)
        if value is missing:
            value = build()
            self.put(key, value)
        return value

    def clear(self) -> None:
        """Drop every entry."""
        with self._lock:
            self._items.clear()
            self._sizes.clear()
            self._total = 0

    @property
    def total_bytes(self) -> int:
        """Bytes of the values held now."""
        return self._total

    def __len__(self) -> int:
        return len(self._items)
