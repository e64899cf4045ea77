"""The paper's cosine-distance baseline and a tempered variant of it (section V-A).

- :class:`CosineSimilarityHistogram`: the cosine similarity of the frame's features to each
  vertex's rendered features as the histogram value (the paper's ``f = cos``).
- :class:`TemperedCosineHistogram`: an addition, not in the paper: values ``exp(cos / T)``
  with a temperature ``T`` fitted on validation.

Both need the rendered-grid features (:class:`~orienttrack.learn.record.GridFeatures`) and
predict histograms on that grid, as the learned comparison (:mod:`.comparison`) does.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .base import grid_from_state, grid_to_state, register_estimator
from .closed_form import NonNeuralEstimator, sobol_search
from .comparison import check_grid_features, histograms_from_log_values
from .losses import grid_log_likelihood
from .record import GridFeatures

__all__ = ["CosineSimilarityHistogram", "TemperedCosineHistogram"]


def _cosine(frame_features, vertex_features) -> np.ndarray:
    """Cosine similarities (n, N) of frame features (n, F) to vertex features (N, F); 0 for zero vectors."""
    a = np.asarray(frame_features, dtype=np.float64)
    b = np.asarray(vertex_features, dtype=np.float64)
    na = np.linalg.norm(a, axis=1, keepdims=True)
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    a = a / np.where(na > 0, na, 1.0)
    b = b / np.where(nb > 0, nb, 1.0)
    return a @ b.T


class _CosineBase(NonNeuralEstimator):
    """Shared parts of the cosine-similarity histograms: the grid features and the prediction."""

    def __init__(self, grid_features: GridFeatures | None = None, k: int = 4):
        super().__init__()
        if grid_features is not None:
            check_grid_features(grid_features)
        self.grid_features = grid_features
        self.k = int(k)

    def _resolve(self, grid_features, frames=None):
        gf = self.grid_features if grid_features is None else check_grid_features(grid_features)
        if gf is None:
            raise ValueError(f"{type(self).__name__} needs grid_features (GridFeatures)")
        if frames is not None and gf.n_features != frames.n_features:
            raise ValueError(f"grid_features have {gf.n_features} features but frames have {frames.n_features}")
        return gf

    cosine = staticmethod(_cosine)

    def log_values(self, batch, grid_features: GridFeatures | None = None) -> np.ndarray:
        """Log histogram values per frame and vertex, shape (n, N)."""
        self._check_fitted()
        batch = self._check_batch(batch)
        gf = self._resolve(grid_features, batch)
        return self._log_values_from_cosine(_cosine(batch.features, gf.features))

    def predict(self, batch, grid_features: GridFeatures | None = None):
        gf = self._resolve(grid_features)
        return histograms_from_log_values(gf.grid, self.log_values(batch, gf), self.k)

    def log_likelihood(self, batch, grid_features: GridFeatures | None = None):
        batch = self._check_batch(batch, need_truth=True)
        gf = self._resolve(grid_features, batch)
        return grid_log_likelihood(gf.grid, self.log_values(batch, gf), batch.truth, self.k)

    def _features_state(self, tensors, meta):
        if self.grid_features is not None:
            tensors["grid_features"] = torch.as_tensor(np.array(self.grid_features.features))
            grid_to_state(self.grid_features.grid, "", tensors, meta)
        return tensors, meta

    def _restore_features(self, tensors, meta):
        if "grid_features" in tensors:
            self.grid_features = GridFeatures(grid_from_state("", tensors, meta), tensors["grid_features"].numpy())


@register_estimator
class CosineSimilarityHistogram(_CosineBase):
    """Cosine feature similarity histogram, the paper's ablation: ``f(phi_j, phi) = cos(phi, phi_j)``.

    The value at vertex ``j`` is the cosine similarity ``phi·phi_j / (|phi| |phi_j|)`` itself
    (0 where a feature vector is 0), normalised over the grid and interpolated like every
    histogram here; nothing is fitted. The base estimator's features are post-ReLU, so the
    cosines lie in ``[0, 1]``; for other features a negative cosine is a value of 0 (a density
    of 0 there), and a frame whose cosines are all ``<= 0`` gets the uniform histogram (its
    values are all 0, which carries no preference). The tempered variant
    ``exp(cos / T)`` is :class:`TemperedCosineHistogram`.

    Parameters
    ----------
    grid_features : GridFeatures, optional
        Rendered-image features of the default grid (required by :meth:`fit`; any other grid
        can be passed to :meth:`predict`).
    k : int
        Interpolation neighbours.
    """

    def _config(self):
        return {"k": self.k}

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        self._resolve(None, train)
        self._fitted = True
        return self

    @staticmethod
    def _log_values_from_cosine(cos):
        with np.errstate(divide="ignore"):
            lv = np.log(np.maximum(cos, 0.0))
        empty = ~np.isfinite(lv).any(axis=1)
        lv[empty] = 0.0
        return lv

    def _get_state(self):
        return self._features_state({}, {})

    def _set_state(self, tensors, meta):
        self._restore_features(tensors, meta)


@register_estimator
class TemperedCosineHistogram(_CosineBase):
    """Tempered cosine similarity histogram (an addition, not in the paper): values ``exp(cos / T)``.

    ``T > 0`` maximises the validation log-likelihood over a Sobol search in ``log10 T`` on
    the grid of ``grid_features``; ``T -> inf`` gives the uniform density. The paper's
    baseline is the untempered :class:`CosineSimilarityHistogram`.

    Parameters
    ----------
    grid_features : GridFeatures, optional
        Rendered-image features of the default grid (required by :meth:`fit`).
    temperature : float, optional
        Fix ``T`` instead of fitting it.
    log10_range : (float, float)
        Search interval of ``log10 T``.
    k : int
        Interpolation neighbours.
    """

    def __init__(self, grid_features: GridFeatures | None = None, temperature: float | None = None,
                 log10_range=(-3.0, 1.0), k: int = 4):
        super().__init__(grid_features, k)
        if temperature is not None and not (math.isfinite(float(temperature)) and float(temperature) > 0):
            raise ValueError(f"temperature must be positive, got {temperature}")
        self.temperature = None if temperature is None else float(temperature)
        self._fixed_temperature = self.temperature is not None
        self.log10_range = (float(log10_range[0]), float(log10_range[1]))

    def _config(self):
        return {"temperature": self.temperature if self._fixed_temperature else None,
                "log10_range": list(self.log10_range), "k": self.k}

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        gf = self._resolve(None, train)
        if not self._fixed_temperature:
            cos = _cosine(val.features, gf.features)
            self.temperature, best = sobol_search(
                lambda T: float(np.mean(grid_log_likelihood(gf.grid, cos / T, val.truth, self.k))),
                self.log10_range, 6, seed)
            self.history_ = [{"temperature": self.temperature, "val_log_likelihood": best}]
        self._fitted = True
        return self

    def _log_values_from_cosine(self, cos):
        return cos / self.temperature

    def _get_state(self):
        return self._features_state({}, {"temperature": self.temperature})

    def _set_state(self, tensors, meta):
        self.temperature = float(meta["temperature"])
        self._restore_features(tensors, meta)
