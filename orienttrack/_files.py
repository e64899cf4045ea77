"""Reading and writing the library's files: one place for safe loading and clear errors.

Internal API shared by every loader (distributions, estimator records, learned
estimators, pose networks, the data cache). Nothing here unpickles: ``.npz`` archives are
read with ``allow_pickle=False`` and torch files with ``weights_only=True``; every failure
to read becomes a :class:`~orienttrack.errors.FormatError` naming the file.
"""

from __future__ import annotations

import json
import os
import pickle
import threading
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .errors import FormatError

__all__ = ["read_npz", "parse_json", "load_torch", "atomic_write"]

# What numpy raises for a file that is not a readable archive: a truncated or corrupt zip
# (BadZipFile, zlib.error, EOFError), an empty file (EOFError), a non-npz file or a pickle
# (ValueError with allow_pickle=False), a damaged member (OSError, KeyError).
_NPZ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError)


def read_npz(path) -> dict[str, np.ndarray]:
    """Every entry of the ``.npz`` archive at ``path``, read without pickle.

    Raises
    ------
    FileNotFoundError, IsADirectoryError, PermissionError
        If the file cannot be opened.
    FormatError
        If it is not a readable ``.npz`` archive (truncated, empty, corrupt, a pickle).
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise FormatError(path, "is a single .npy array, not an .npz archive")
            return {k: npz[k] for k in npz.files}
    except (FileNotFoundError, IsADirectoryError, PermissionError, FormatError):
        raise
    except _NPZ_ERRORS as exc:
        raise FormatError(path, f"not a readable .npz archive ({type(exc).__name__}: {exc})") from None


def parse_json(text, source, what: str):
    """``json.loads(text)`` with a :class:`FormatError` naming ``source`` and ``what`` on failure."""
    if isinstance(text, np.ndarray):
        if text.dtype.kind != "U" or text.ndim != 0:
            raise FormatError(source, f"{what} is not a JSON string")
        text = str(text)
    try:
        return json.loads(text)
    except RecursionError:
        raise FormatError(source, f"{what} is nested too deeply") from None
    except (TypeError, ValueError) as exc:
        raise FormatError(source, f"{what} is not valid JSON ({exc})") from None


def load_torch(path):
    """``torch.load(path, weights_only=True)`` on the CPU, with a :class:`FormatError` on failure.

    ``weights_only=True`` refuses every pickled object other than tensors and plain
    containers, so a hostile file cannot run code.
    """
    import torch

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except (EOFError, RuntimeError, pickle.UnpicklingError, ValueError, KeyError, AttributeError,
            TypeError, zipfile.BadZipFile, OSError) as exc:
        if isinstance(exc, (IsADirectoryError, PermissionError)):
            raise
        problem = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FormatError(path, f"not a readable torch file ({type(exc).__name__}: {problem})") from None


def atomic_write(path, write) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    Readers never see a partly written file: ``os.replace`` is atomic on one file system.
    The temporary file is removed when ``write`` fails. ``write`` must write exactly to the
    path it is given (for ``np.savez`` pass an open file object, which keeps the name).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
