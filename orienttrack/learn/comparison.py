"""The learned comparison histogram (section IV-B), and the helpers shared by every histogram estimator.

A comparison function ``f(phi_j | phi)`` scores the frame's features ``phi`` against the
features ``phi_j`` of an image rendered at each grid vertex ``q_j``; normalised over the grid
and interpolated over the ``K = 4`` nearest vertices it is a density on rotations
(:mod:`orienttrack.learn.losses`). It is trained with the loss of equation (1) on one grid
and can be evaluated on any other grid for which rendered features exist.
"""

from __future__ import annotations

import numpy as np
import torch

from ..distributions.histogram import GridHistogram
from .base import TorchEstimator, grid_from_state, grid_to_state, register_estimator
from .heads import ComparisonNet
from .losses import (
    grid_log_likelihood,
    histogram_log_likelihood_from_logits,
    knn_weights,
)
from .record import GridFeatures

__all__ = ["LearnedComparisonHistogram", "histograms_from_log_values"]

#: Floats held at once by one chunk of (frames x vertices x hidden) activations.
_CHUNK_FLOATS = 1 << 24


def histograms_from_log_values(grid, log_values, k: int = 4) -> list:
    """One :class:`~orienttrack.distributions.histogram.GridHistogram` per row of ``log_values`` (n, N).

    Each row is shifted by its maximum before exponentiating (the histogram density does not
    depend on the scale of its values).
    """
    lv = np.asarray(log_values, dtype=np.float64)
    values = np.exp(lv - lv.max(axis=1, keepdims=True))
    return [GridHistogram(grid, v, k=k) for v in values]


def check_grid_features(gf, name="grid_features") -> GridFeatures:
    """``gf`` if it is a :class:`GridFeatures`, else ``TypeError`` naming ``name``."""
    if not isinstance(gf, GridFeatures):
        raise TypeError(f"{name} must be a GridFeatures, got {type(gf).__name__}")
    return gf


@register_estimator
class LearnedComparisonHistogram(TorchEstimator):
    """Learned comparison histogram: an MLP on ``[phi, phi_j]`` normalised over the grid.

    Parameters
    ----------
    grid_features : GridFeatures, optional
        Rendered-image features of the training grid (the paper trains on a coarse grid,
        about 26 degrees: ``so3_grid(1)``). Required by :meth:`fit`; restored by ``load``.
    hidden : int
        Hidden width of the two hidden layers (the paper's 4096 is available; a small
        default keeps CPU training fast).
    dropout : float
        Dropout on the inputs and the first hidden layer.
    k : int
        Interpolation neighbours of the histogram and of the loss (the paper's ``K = 4``).
    lr, weight_decay, batch_size, patience, device
        See :class:`~orienttrack.learn.base.TorchEstimator`.

    Notes
    -----
    The first layer is split (:class:`~orienttrack.learn.heads.ComparisonNet`), so the grid
    half is computed once per grid and call, not once per frame; at inference it is
    computed once per :meth:`log_values` call and the rest runs in chunks of vertices that
    bound memory. The output ``sigmoid(logit)`` is the unnormalised histogram value.
    """

    def __init__(self, grid_features: GridFeatures | None = None, hidden: int = 256, dropout: float = 0.1,
                 k: int = 4, lr: float = 1e-3, weight_decay: float = 0.0, batch_size: int = 32,
                 patience: int = 10, device=None):
        super().__init__(lr=lr, weight_decay=weight_decay, batch_size=batch_size, patience=patience, device=device)
        if grid_features is not None:
            check_grid_features(grid_features)
        if isinstance(hidden, bool) or not isinstance(hidden, (int, np.integer)) or hidden < 1:
            raise ValueError(f"hidden must be a positive integer, got {hidden!r}")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"k must be a positive integer, got {k!r}")
        self.grid_features = grid_features
        self.hidden = int(hidden)
        self.dropout = float(dropout)
        self.k = int(k)
        self._n_features = None
        self._vert_mean = None
        self._vert_std = None

    def _config(self):
        return {"hidden": self.hidden, "dropout": self.dropout, "k": self.k, **self._train_config()}

    # ---------------------------------------------------------------- network
    def _make(self):
        return ComparisonNet(self._n_features, self.grid_features.n_features, self.hidden, self.dropout)

    def _build(self, train):
        if self.grid_features is None:
            raise ValueError("LearnedComparisonHistogram needs grid_features (GridFeatures of the training grid) to fit")
        self._n_features = train.n_features
        if self.grid_features.n_features != train.n_features:
            raise ValueError(
                f"grid_features have {self.grid_features.n_features} features but frames have {train.n_features}"
            )
        v = torch.tensor(np.array(self.grid_features.features), dtype=torch.float64)
        self._vert_mean = v.mean(dim=0)
        std = v.std(dim=0, unbiased=False)
        self._vert_std = torch.where(std > 1e-12, std, torch.ones_like(std))
        self._train_vertices = self._standardize_vertices(self.grid_features.features)
        return self._make()

    def _standardize_vertices(self, features) -> torch.Tensor:
        v = torch.tensor(np.asarray(features), dtype=torch.float64)
        return ((v - self._vert_mean) / self._vert_std).to(dtype=torch.float32, device=self.device)

    def _tensors(self, batch, dtype=torch.float32):
        t = {"features": self._standardize(batch.features)}
        if batch.truth is not None:
            idx, w = knn_weights(self.grid_features.grid, batch.truth, self.k)
            t["index"] = torch.as_tensor(idx)
            t["weights"] = torch.as_tensor(w, dtype=dtype)
        return t

    def _eval_batch_size(self):
        # bound the (frames x vertices x hidden) activations of a validation pass
        return max(1, _CHUNK_FLOATS // (len(self.grid_features) * self.hidden))

    def _frame_log_likelihood(self, t):
        logits = self.net(t["features"], self._train_vertices)
        return histogram_log_likelihood_from_logits(logits, t["index"], t["weights"])

    # -------------------------------------------------------------- inference
    def _resolve(self, grid_features):
        self._check_fitted()
        gf = self.grid_features if grid_features is None else check_grid_features(grid_features)
        if gf.n_features != self.grid_features.n_features:
            raise ValueError(
                f"grid_features have {gf.n_features} features, the estimator was trained with "
                f"{self.grid_features.n_features}"
            )
        return gf

    def log_values(self, batch, grid_features: GridFeatures | None = None) -> np.ndarray:
        """``log f(phi_j | phi)`` (float64) for every frame and vertex, shape (n, N).

        Parameters
        ----------
        batch : EstimatorInputs
        grid_features : GridFeatures, optional
            Any grid with rendered features (default: the training grid).
        """
        batch = self._check_batch(batch)
        gf = self._resolve(grid_features)
        frames = self._standardize(batch.features)
        out = np.empty((len(batch), len(gf)), dtype=np.float64)
        fb = 64
        self.net.eval()
        with torch.no_grad():
            grid_h = self.net.grid_hidden(self._standardize_vertices(gf.features))
            for s in range(0, len(batch), fb):
                fh = self.net.frame_hidden(frames[s:s + fb])
                chunk = max(1, _CHUNK_FLOATS // (fh.shape[0] * self.hidden))
                logits = self.net.logits_from_hidden(fh, grid_h, chunk=chunk)
                out[s:s + fb] = torch.nn.functional.logsigmoid(logits.double()).cpu().numpy()
        return out

    def predict(self, batch, grid_features: GridFeatures | None = None) -> list:
        """One GridHistogram per frame on the grid of ``grid_features`` (default: the training grid)."""
        gf = self._resolve(grid_features)
        return histograms_from_log_values(gf.grid, self.log_values(batch, gf), self.k)

    def log_likelihood(self, batch, grid_features: GridFeatures | None = None) -> np.ndarray:
        """Log density of ``batch.truth`` under the histograms on the grid of ``grid_features``, shape (n,)."""
        batch = self._check_batch(batch, need_truth=True)
        gf = self._resolve(grid_features)
        return grid_log_likelihood(gf.grid, self.log_values(batch, gf), batch.truth, self.k)

    # ------------------------------------------------------------ persistence
    def _get_state(self):
        tensors, meta = super()._get_state()
        tensors["vertex_mean"] = self._vert_mean
        tensors["vertex_std"] = self._vert_std
        tensors["grid_features"] = torch.as_tensor(np.array(self.grid_features.features))
        grid_to_state(self.grid_features.grid, "train_", tensors, meta)
        meta["n_features"] = self._n_features
        return tensors, meta

    def _set_state(self, tensors, meta):
        self._n_features = meta["n_features"]
        grid = grid_from_state("train_", tensors, meta)
        self.grid_features = GridFeatures(grid, tensors["grid_features"].numpy())
        self._vert_mean = tensors["vertex_mean"]
        self._vert_std = tensors["vertex_std"]
        self._train_vertices = self._standardize_vertices(self.grid_features.features)
        super()._set_state(tensors, meta)

    def _rebuild(self, meta):
        return self._make()
