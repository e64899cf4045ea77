"""The paper's histogram baselines (section V-A): a confusion matrix and direct regression.

- :class:`ConfusionMatrixHistogram`: counts of (predicted cell, true cell) pairs over a grid
  with Laplace smoothing; the prediction is the row of the predicted cell.
- :class:`DirectHistogramRegression`: an MLP from features to one sigmoid value per grid
  vertex, trained with the loss of equation (1).

Both predict :class:`~orienttrack.distributions.histogram.GridHistogram` on one grid
(``so3_grid(2)`` by default); densities are w.r.t. the rotation measure of volume ``pi^2``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ..grids import Grid, so3_grid
from .base import TorchEstimator, grid_from_state, grid_to_state, register_estimator
from .closed_form import NonNeuralEstimator, sobol_search
from .comparison import histograms_from_log_values
from .heads import HistogramNet
from .losses import grid_log_likelihood, histogram_log_likelihood_from_logits, knn_weights

__all__ = ["ConfusionMatrixHistogram", "DirectHistogramRegression"]


def _default_grid(grid, level=2):
    """``grid`` checked to be a :class:`~orienttrack.grids.Grid`, or ``so3_grid(level)`` for None."""
    if grid is None:
        return so3_grid(level)
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be an orienttrack.grids.Grid or None, got {type(grid).__name__}")
    return grid


@register_estimator
class ConfusionMatrixHistogram(NonNeuralEstimator):
    """Confusion matrix over a grid with Laplace smoothing (Marton et al.).

    ``X[a, b]`` counts the training frames whose point estimate's nearest vertex is ``a``
    and whose ground truth's nearest vertex is ``b``; ``epsilon`` is added to every entry.
    The prediction for a frame is the histogram of row ``X[a]`` of its predicted cell ``a``,
    normalised and interpolated over the ``k`` nearest vertices.

    Parameters
    ----------
    grid : orienttrack.grids.Grid, optional
        The discretisation (default ``so3_grid(2)``, 3,240 vertices; the matrix is ``N x N``).
    epsilon : float, optional
        Laplace smoothing constant. ``None`` (default) chooses it on the validation record
        by a Sobol search over ``log10 epsilon`` in ``[-4, 2]`` (without ``val``, on the
        held-out split of ``train``).
    k : int
        Interpolation neighbours.
    """

    def __init__(self, grid=None, epsilon: float | None = None, k: int = 4):
        super().__init__()
        self.grid = grid if grid is None else _default_grid(grid)
        if epsilon is not None and not (math.isfinite(float(epsilon)) and float(epsilon) > 0):
            raise ValueError(f"epsilon must be positive, got {epsilon}")
        self.epsilon = None if epsilon is None else float(epsilon)
        self._fixed_epsilon = self.epsilon is not None
        self.k = int(k)
        self.counts = None

    def _config(self):
        return {"epsilon": self.epsilon if self._fixed_epsilon else None, "k": self.k}

    def _cells(self, q):
        return self.grid.nearest(q, 1)[0][:, 0]

    def _log_rows(self, batch, epsilon):
        rows = self.counts[self._cells(batch.point)] + epsilon
        return np.log(rows)

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        self.grid = _default_grid(self.grid)
        N = len(self.grid)
        counts = np.zeros((N, N))
        np.add.at(counts, (self._cells(train.point), self._cells(train.truth)), 1.0)
        self.counts = counts
        if not self._fixed_epsilon:
            self.epsilon, best = sobol_search(
                lambda e: float(np.mean(grid_log_likelihood(self.grid, self._log_rows(val, e), val.truth, self.k))),
                (-4.0, 2.0), 5, seed)
            self.history_ = [{"epsilon": self.epsilon, "val_log_likelihood": best}]
        self._fitted = True
        return self

    def predict(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch)
        return histograms_from_log_values(self.grid, self._log_rows(batch, self.epsilon), self.k)

    def log_likelihood(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch, need_truth=True)
        return grid_log_likelihood(self.grid, self._log_rows(batch, self.epsilon), batch.truth, self.k)

    def _get_state(self):
        tensors, meta = {"counts": torch.as_tensor(self.counts)}, {"epsilon": self.epsilon}
        grid_to_state(self.grid, "", tensors, meta)
        return tensors, meta

    def _set_state(self, tensors, meta):
        self.grid = grid_from_state("", tensors, meta)
        self.counts = tensors["counts"].numpy()
        self.epsilon = float(meta["epsilon"])


# ------------------------------------------------------ direct histogram regression


@register_estimator
class DirectHistogramRegression(TorchEstimator):
    """Direct histogram regression: an MLP from features to sigmoid values at every grid vertex.

    Three linear layers ``F -> hidden -> hidden -> N`` (ReLU; dropout on the input and first
    hidden layer), trained with the interpolated ``K``-nearest loss of equation (1).

    Parameters
    ----------
    grid : orienttrack.grids.Grid, optional
        The output grid (default ``so3_grid(2)``); fixed at construction, restored by ``load``.
    hidden : int
        Hidden width (the paper uses 4096).
    dropout : float
    k : int
        Interpolation neighbours (the paper's ``K = 4``).
    lr, weight_decay, batch_size, patience, device
        See :class:`~orienttrack.learn.base.TorchEstimator`.
    """

    def __init__(self, grid=None, hidden: int = 256, dropout: float = 0.1, k: int = 4, lr: float = 1e-3,
                 weight_decay: float = 0.0, batch_size: int = 64, patience: int = 10, device=None):
        super().__init__(lr=lr, weight_decay=weight_decay, batch_size=batch_size, patience=patience, device=device)
        self.grid = grid if grid is None else _default_grid(grid)
        if isinstance(hidden, bool) or not isinstance(hidden, (int, np.integer)) or hidden < 1:
            raise ValueError(f"hidden must be a positive integer, got {hidden!r}")
        self.hidden = int(hidden)
        self.dropout = float(dropout)
        self.k = int(k)
        self._n_features = None

    def _config(self):
        return {"hidden": self.hidden, "dropout": self.dropout, "k": self.k, **self._train_config()}

    def _make(self):
        return HistogramNet(self._n_features, len(self.grid), self.hidden, self.dropout)

    def _build(self, train):
        self.grid = _default_grid(self.grid)
        self._n_features = train.n_features
        return self._make()

    def _tensors(self, batch, dtype=torch.float32):
        t = {"features": self._standardize(batch.features)}
        if batch.truth is not None:
            idx, w = knn_weights(self.grid, batch.truth, self.k)
            t["index"] = torch.as_tensor(idx)
            t["weights"] = torch.as_tensor(w, dtype=dtype)
        return t

    def _frame_log_likelihood(self, t):
        return histogram_log_likelihood_from_logits(self.net(t["features"]), t["index"], t["weights"])

    def log_values(self, batch) -> np.ndarray:
        """``log sigmoid(logits)`` (float64) per frame and vertex, shape (n, N)."""
        self._check_fitted()
        batch = self._check_batch(batch)
        with torch.no_grad():
            logits = self.net(self._standardize(batch.features))
        return torch.nn.functional.logsigmoid(logits.double()).cpu().numpy()

    def predict(self, batch):
        return histograms_from_log_values(self.grid, self.log_values(batch), self.k)

    def log_likelihood(self, batch):
        batch = self._check_batch(batch, need_truth=True)
        return grid_log_likelihood(self.grid, self.log_values(batch), batch.truth, self.k)

    def _get_state(self):
        tensors, meta = super()._get_state()
        grid_to_state(self.grid, "", tensors, meta)
        meta["n_features"] = self._n_features
        return tensors, meta

    def _set_state(self, tensors, meta):
        self.grid = grid_from_state("", tensors, meta)
        self._n_features = meta["n_features"]
        super()._set_state(tensors, meta)

    def _rebuild(self, meta):
        return self._make()

