"""The input records of the learned estimators: a base estimator's outputs as plain arrays.

Every estimator in :mod:`orienttrack.learn` reads one :class:`EstimatorInputs` record (the
per-frame outputs of any base pose estimator, with ground truth for training) and, for the
comparison methods, one :class:`GridFeatures` record (the base estimator's features of images
rendered at each vertex of a grid). Nothing here depends on a particular network: features
from any pose estimator plug in.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton unit quaternions (active rotations),
either sign.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .. import quaternion as Q
from .._files import parse_json, read_npz
from .._validation import as_finite_array
from ..errors import FormatError
from ..grids import Grid

__all__ = ["EstimatorInputs", "GridFeatures"]

_OPTIONAL = ("hypotheses", "confidences", "truth", "dropout_samples")


def _features(x, name: str, ndim: int = 2) -> np.ndarray:
    arr = as_finite_array(x, name)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions (n, F), got shape {arr.shape}")
    return arr


def _quats(x, name: str, ndim: int) -> np.ndarray:
    arr, _ = Q.checked_with_norm2(x, name)  # validated, not renormalised (kept as given)
    if arr.ndim != ndim:
        want = {2: "(n, 4)", 3: "(n, H, 4)"}[ndim]
        raise ValueError(f"{name} must have shape {want}, got shape {arr.shape}")
    return arr


@dataclass(frozen=True, eq=False)
class EstimatorInputs:
    """Per-frame outputs of a base pose estimator, the input of every learned estimator.

    Parameters
    ----------
    features : array_like of shape (n, F)
        The base estimator's feature vector ``phi(I)`` of each frame (any real values).
    point : array_like of shape (n, 4)
        Its point estimate of the orientation, unit quaternions (scalar-first, either sign).
    hypotheses : array_like of shape (n, H, 4), optional
        Several orientation hypotheses per frame (e.g. DenseFusion's per-pixel estimates).
    confidences : array_like of shape (n, H), optional
        Non-negative confidences of the hypotheses (not necessarily normalised). Requires
        ``hypotheses``.
    truth : array_like of shape (n, 4), optional
        Ground-truth orientations; required for fitting and for :meth:`log_likelihood`
        evaluation of the estimators.
    dropout_samples : array_like of shape (n, S, 4), optional
        Point estimates of ``S`` stochastic (MC-dropout) forward passes per frame.

    Notes
    -----
    Arrays are stored as float64, read-only. Quaternions must be unit to 1e-6 and are not
    renormalised. ``len(record)`` is ``n``; indexing with an int, slice, integer array or
    boolean mask gives a new record of the selected frames (an int keeps a frame axis of 1).
    """

    features: np.ndarray
    point: np.ndarray
    hypotheses: np.ndarray | None = None
    confidences: np.ndarray | None = None
    truth: np.ndarray | None = None
    dropout_samples: np.ndarray | None = None

    def __post_init__(self):
        feats = _features(self.features, "features")
        n = feats.shape[0]
        if n == 0:
            raise ValueError("features must hold at least one frame, got shape (0, F)")
        point = _quats(self.point, "point", 2)
        values = {"features": feats, "point": point}
        if self.hypotheses is not None:
            values["hypotheses"] = _quats(self.hypotheses, "hypotheses", 3)
        if self.confidences is not None:
            if self.hypotheses is None:
                raise ValueError("confidences given without hypotheses")
            c = as_finite_array(self.confidences, "confidences")
            if c.shape != values["hypotheses"].shape[:2]:
                raise ValueError(
                    f"confidences must have shape {values['hypotheses'].shape[:2]} (n, H), got {c.shape}"
                )
            if np.any(c < 0):
                raise ValueError("confidences must be non-negative")
            values["confidences"] = c
        if self.truth is not None:
            values["truth"] = _quats(self.truth, "truth", 2)
        if self.dropout_samples is not None:
            values["dropout_samples"] = _quats(self.dropout_samples, "dropout_samples", 3)
        for name, arr in values.items():
            if arr.shape[0] != n:
                raise ValueError(f"{name} has {arr.shape[0]} frames but features has {n}")
            arr = np.array(arr, dtype=np.float64)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    # ----------------------------------------------------------------- access
    def __len__(self) -> int:
        return self.features.shape[0]

    @property
    def n_features(self) -> int:
        """Length ``F`` of a feature vector."""
        return self.features.shape[1]

    def __getitem__(self, index) -> EstimatorInputs:
        if isinstance(index, (numbers.Integral, np.integer)) and not isinstance(index, bool):
            index = slice(int(index), int(index) + 1 if int(index) != -1 else None)
        kwargs = {}
        for f in fields(self):
            arr = getattr(self, f.name)
            kwargs[f.name] = None if arr is None else arr[index]
        return EstimatorInputs(**kwargs)

    def require(self, *names: str, who: str = "this estimator") -> None:
        """Raise ``ValueError`` unless every optional field in ``names`` is present."""
        missing = [n for n in names if getattr(self, n) is None]
        if missing:
            raise ValueError(f"{who} needs EstimatorInputs.{', '.join(missing)}, which is None")

    def normalized_confidences(self) -> np.ndarray:
        """Confidences divided by their per-frame sum, shape (n, H); equal weights where a row sums to 0."""
        self.require("hypotheses", "confidences", who="normalized_confidences")
        c = self.confidences
        s = c.sum(axis=1, keepdims=True)
        equal = np.full_like(c, 1.0 / c.shape[1])
        return np.where(s > 0, c / np.where(s > 0, s, 1.0), equal)

    @staticmethod
    def concatenate(records) -> EstimatorInputs:
        """Stack records frame-wise (their optional fields must be present in all or none)."""
        records = list(records)
        if not records:
            raise ValueError("records must contain at least one EstimatorInputs")
        kwargs = {}
        for f in fields(EstimatorInputs):
            arrs = [getattr(r, f.name) for r in records]
            if all(a is None for a in arrs):
                kwargs[f.name] = None
            elif any(a is None for a in arrs):
                raise ValueError(f"field {f.name} is present in some records but not others")
            else:
                kwargs[f.name] = np.concatenate(arrs, axis=0)
        return EstimatorInputs(**kwargs)

    # ------------------------------------------------------------------ files
    def to_npz(self, path) -> Path:
        """Write the record to ``path`` (``.npz``, one entry per present field; no pickle)."""
        path = Path(path)
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}
        np.savez(path, **arrays)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def from_npz(cls, path) -> EstimatorInputs:
        """Read a record written by :meth:`to_npz` (or any ``.npz`` with these entry names).

        The arrays are validated as by the constructor and kept exactly (quaternions are
        not renormalised), so ``from_npz(r.to_npz(p))`` reproduces ``r`` bit for bit.

        Raises
        ------
        FormatError
            If the file is not a readable ``.npz`` archive, has unknown or missing entries,
            or holds arrays the constructor refuses.
        """
        path = Path(path)
        arrays = read_npz(path)
        names = {f.name for f in fields(cls)}
        unknown = set(arrays) - names
        if unknown:
            raise FormatError(path, f"unknown entries {sorted(unknown)}; expected some of {sorted(names)}")
        missing = {"features", "point"} - set(arrays)
        if missing:
            raise FormatError(path, f"missing entries {sorted(missing)}")
        try:
            return cls(**arrays)
        except (TypeError, ValueError) as exc:
            raise FormatError(path, str(exc)) from None

    def __repr__(self) -> str:
        present = [f.name for f in fields(self) if getattr(self, f.name) is not None]
        return f"EstimatorInputs(n={len(self)}, F={self.n_features}, fields={present})"


class GridFeatures:
    """A grid of rotations with the base estimator's features of an image rendered at each vertex.

    Parameters
    ----------
    grid : orienttrack.grids.Grid
        The rotation grid (``len(grid) == N``).
    features : array_like of shape (N, F)
        Feature vector ``phi_j`` of the image rendered at vertex ``j`` (row order of
        ``grid.vertices``).

    Notes
    -----
    The comparison estimators train on one ``GridFeatures`` and evaluate on any other (e.g. a
    finer level of the same grid family), provided ``F`` agrees.
    """

    __slots__ = ("_features", "_grid")

    def __init__(self, grid, features):
        if not isinstance(grid, Grid):
            raise TypeError(f"grid must be an orienttrack.grids.Grid, got {type(grid).__name__}")
        feats = _features(features, "features")
        if feats.shape[0] != len(grid):
            raise ValueError(f"features must have one row per grid vertex ({len(grid)}), got {feats.shape[0]}")
        feats = np.array(feats, dtype=np.float64)
        feats.flags.writeable = False
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_features", feats)

    def __setattr__(self, key, value):
        raise AttributeError("GridFeatures is immutable")

    def __reduce__(self):
        return (GridFeatures, (self._grid, np.array(self._features)))

    @property
    def grid(self):
        """The :class:`~orienttrack.grids.Grid`."""
        return self._grid

    @property
    def features(self) -> np.ndarray:
        """Features per vertex, shape (N, F), read-only."""
        return self._features

    @property
    def n_features(self) -> int:
        """Length ``F`` of a feature vector."""
        return self._features.shape[1]

    def __len__(self) -> int:
        return len(self._grid)

    def to_npz(self, path) -> Path:
        """Write vertices, features and the grid's name and level to ``path`` (``.npz``)."""
        path = Path(path)
        meta = json.dumps({"name": self._grid.name, "level": self._grid.level})
        np.savez(path, vertices=self._grid.vertices, features=self._features, meta=np.array(meta))
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def from_npz(cls, path) -> GridFeatures:
        """Read a record written by :meth:`to_npz`.

        Raises
        ------
        FormatError
            If the file is not a readable ``.npz`` archive, lacks an entry or holds arrays
            the constructors refuse.
        """
        path = Path(path)
        arrays = read_npz(path)
        missing = {"meta", "vertices", "features"} - set(arrays)
        if missing:
            raise FormatError(path, f"missing entries {sorted(missing)}")
        meta = parse_json(arrays["meta"], path, "'meta'")
        if not isinstance(meta, dict) or "name" not in meta or "level" not in meta:
            raise FormatError(path, "'meta' must hold the grid's 'name' and 'level'")
        try:
            return cls(Grid(arrays["vertices"], meta["name"], meta["level"]), arrays["features"])
        except (TypeError, ValueError) as exc:
            raise FormatError(path, str(exc)) from None

    def __repr__(self) -> str:
        return f"GridFeatures({self._grid!r}, F={self.n_features})"
