"""The paper's baseline orientation-distribution estimators (section V-A).

- :class:`UniformEstimator`: the uniform density ``1/pi^2`` everywhere.
- :class:`FixedIsotropicBingham`: ``IsotropicBingham(point, kappa)`` with one ``kappa`` chosen
  by a sub-random (Sobol) search maximising the validation log-likelihood.
- :class:`IsotropicBinghamMixture`: a mixture of isotropic Binghams centred on the
  hypotheses, weighted by their normalised confidences, one shared ``kappa`` chosen the same
  way on the mixture's validation log-likelihood.
- :class:`MCDropoutBingham`: a Bingham fitted by maximum likelihood to the MC-dropout
  point estimates of each frame (the paper uses ``n = 50`` passes).
- :class:`ConfusionMatrixHistogram`: counts of (predicted cell, true cell) pairs over a grid
  with Laplace smoothing; the prediction is the row of the predicted cell.
- :class:`DirectHistogramRegression`: an MLP from features to one sigmoid value per grid
  vertex, trained with the loss of equation (1).
- :class:`CosineSimilarityHistogram`: the cosine similarity of the frame's features to each
  vertex's rendered features as the histogram value (the paper's ``f = cos``).
- :class:`TemperedCosineHistogram`: an addition, not in the paper: values ``exp(cos / T)``
  with a temperature ``T`` fitted on validation.

Full Bingham regression is :class:`~orienttrack.learn.bingham_regression.FullBinghamRegression`.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.special import logsumexp
from scipy.stats import qmc

from .._validation import as_real_number
from ..distributions.base import LOG_UNIFORM_DENSITY
from ..distributions.bingham import Bingham, IsotropicBingham
from ..distributions.mixture import Mixture
from ..distributions.uniform import Uniform
from .base import (
    Estimator,
    TorchEstimator,
    check_fit_args,
    grid_from_state,
    grid_to_state,
    register_estimator,
    validation_split,
)
from .comparison import check_grid_features, histograms_from_log_values
from .heads import HistogramNet
from .losses import (
    grid_log_likelihood,
    histogram_log_likelihood_from_logits,
    knn_weights,
)
from .record import GridFeatures

__all__ = [
    "ConfusionMatrixHistogram",
    "CosineSimilarityHistogram",
    "DirectHistogramRegression",
    "FixedIsotropicBingham",
    "IsotropicBinghamMixture",
    "MCDropoutBingham",
    "TemperedCosineHistogram",
    "UniformEstimator",
    "sobol_search",
]


def sobol_search(objective, log10_range, m: int = 7, seed: int = 0) -> tuple[float, float]:
    """Maximise ``objective(x)`` over ``x = 10**u``, ``u`` a scrambled Sobol sequence in ``log10_range``.

    Parameters
    ----------
    objective : callable
        ``float -> float`` (``nan`` counts as ``-inf``).
    log10_range : (float, float)
        Search interval of ``log10 x``.
    m : int
        ``2**m`` candidates.
    seed : int
        Scrambling seed.

    Returns
    -------
    best_x, best_value : float
    """
    lo, hi = map(float, log10_range)
    if not hi > lo:
        raise ValueError(f"log10_range must be increasing, got {log10_range}")
    u = qmc.Sobol(d=1, scramble=True, seed=seed).random_base2(m=int(m))[:, 0]
    xs = 10.0 ** (lo + (hi - lo) * u)
    vals = np.array([objective(float(x)) for x in xs])
    vals = np.where(np.isnan(vals), -np.inf, vals)
    i = int(np.argmax(vals))
    return float(xs[i]), float(vals[i])


def _iso_log_likelihood(truth, mean, kappa) -> np.ndarray:
    """Isotropic Bingham log density of ``truth`` (n, 4) about ``mean`` (n, 4), scalar or (n,) kappa."""
    from .bingham_loss import isotropic_bingham_log_likelihood

    truth = torch.tensor(np.asarray(truth, dtype=np.float64))
    mean = torch.tensor(np.asarray(mean, dtype=np.float64))
    kappa = torch.as_tensor(np.broadcast_to(np.asarray(kappa, dtype=np.float64), truth.shape[:-1]).copy())
    with torch.no_grad():
        return isotropic_bingham_log_likelihood(truth, mean, kappa).numpy()


class _NonNeuralEstimator(Estimator):
    """Estimators whose fit is a closed form or a search (``epochs`` and ``time_budget_s`` unused).

    Without ``val`` the search runs on a seeded 20% of ``train`` held out by
    :func:`~orienttrack.learn.base.validation_split`, and the fit uses the rest.
    """

    def _start_fit(self, train, val, epochs, time_budget_s, seed):
        train = self._check_batch(train, "train", need_truth=True)
        check_fit_args(epochs, time_budget_s, seed)
        if val is None:
            return validation_split(train, seed=seed)
        return train, self._check_batch(val, "val", need_truth=True)

    def _config(self):
        return {}


class _SharedKappaEstimator(_NonNeuralEstimator):
    """Non-neural estimators whose fitted state is one shared concentration ``kappa``."""

    def _get_state(self):
        return {}, {"kappa": self.kappa}

    def _set_state(self, tensors, meta):
        self.kappa = float(meta["kappa"])


# ------------------------------------------------------------------------ uniform


@register_estimator
class UniformEstimator(_NonNeuralEstimator):
    """The uniform distribution for every frame (log-likelihood ``-log(pi^2) = -2.2895``)."""

    def __init__(self):
        super().__init__()
        self._fitted = True

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        self._start_fit(train, val, epochs, time_budget_s, seed)
        self._fitted = True
        return self

    def predict(self, batch):
        batch = self._check_batch(batch)
        return [Uniform() for _ in range(len(batch))]

    def log_likelihood(self, batch):
        batch = self._check_batch(batch, need_truth=True)
        return np.full(len(batch), LOG_UNIFORM_DENSITY)

    def _get_state(self):
        return {}, {}

    def _set_state(self, tensors, meta):
        pass


# ----------------------------------------------------------- fixed isotropic Bingham


@register_estimator
class FixedIsotropicBingham(_SharedKappaEstimator):
    """``IsotropicBingham(point, kappa)`` with a single ``kappa`` for all frames.

    ``kappa`` maximises the validation log-likelihood over ``2**search_m`` candidates of a
    scrambled Sobol sequence in ``log10 kappa`` (sub-random search).

    Parameters
    ----------
    log10_range : (float, float)
        Search interval of ``log10 kappa``.
    search_m : int
        ``2**search_m`` candidates.
    kappa : float, optional
        Fix the concentration instead of searching (``fit`` then only checks its inputs).
    """

    def __init__(self, log10_range=(-1.0, 5.0), search_m: int = 7, kappa: float | None = None):
        super().__init__()
        self.log10_range = (float(log10_range[0]), float(log10_range[1]))
        self.search_m = int(search_m)
        self.kappa = None if kappa is None else as_real_number(kappa, "kappa", minimum=0.0)
        self._fixed_kappa = self.kappa is not None
        if self._fixed_kappa:
            self._fitted = True

    def _config(self):
        return {"log10_range": list(self.log10_range), "search_m": self.search_m,
                "kappa": self.kappa if self._fixed_kappa else None}

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        if self._fixed_kappa:
            return self
        self.kappa, best = sobol_search(lambda k: float(np.mean(_iso_log_likelihood(val.truth, val.point, k))),
                                        self.log10_range, self.search_m, seed)
        self.history_ = [{"kappa": self.kappa, "val_log_likelihood": best}]
        self._fitted = True
        return self

    def predict(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch)
        return [IsotropicBingham(p, self.kappa) for p in batch.point]

    def log_likelihood(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch, need_truth=True)
        return _iso_log_likelihood(batch.truth, batch.point, self.kappa)


# ------------------------------------------------------------ mixture of Binghams


@register_estimator
class IsotropicBinghamMixture(_SharedKappaEstimator):
    """Mixture of isotropic Binghams on the hypotheses, weighted by normalised confidences.

    Frame ``i`` gets ``Σ_h c_ih / Σ_h c_ih · IsotropicBingham(hypotheses[i, h], kappa)``
    (equal weights where all confidences are 0). The shared ``kappa`` maximises the
    validation log-likelihood of the mixture over a Sobol search in ``log10 kappa``, as for
    :class:`FixedIsotropicBingham`.

    Parameters
    ----------
    log10_range : (float, float)
    search_m : int
    """

    requires = ("hypotheses", "confidences")

    def __init__(self, log10_range=(-1.0, 5.0), search_m: int = 7):
        super().__init__()
        self.log10_range = (float(log10_range[0]), float(log10_range[1]))
        self.search_m = int(search_m)
        self.kappa = None

    def _config(self):
        return {"log10_range": list(self.log10_range), "search_m": self.search_m}

    @staticmethod
    def _mixture_ll(batch, kappa):
        n, H, _ = batch.hypotheses.shape
        truth = np.repeat(batch.truth, H, axis=0)
        comp = _iso_log_likelihood(truth, batch.hypotheses.reshape(-1, 4), kappa).reshape(n, H)
        with np.errstate(divide="ignore"):
            log_w = np.log(batch.normalized_confidences())
        return logsumexp(comp + log_w, axis=1)

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        self.kappa, best = sobol_search(lambda k: float(np.mean(self._mixture_ll(val, k))),
                                        self.log10_range, self.search_m, seed)
        self.history_ = [{"kappa": self.kappa, "val_log_likelihood": best}]
        self._fitted = True
        return self

    def predict(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch)
        w = batch.normalized_confidences()
        return [Mixture([IsotropicBingham(h, self.kappa) for h in hyps], wi) for hyps, wi in zip(batch.hypotheses, w)]

    def log_likelihood(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch, need_truth=True)
        return self._mixture_ll(batch, self.kappa)


# -------------------------------------------------------------------- MC dropout


@register_estimator
class MCDropoutBingham(_NonNeuralEstimator):
    """A Bingham fitted to each frame's MC-dropout samples (``EstimatorInputs.dropout_samples``).

    The prediction is the maximum-likelihood :class:`~orienttrack.distributions.Bingham`
    of the ``S`` samples (scatter-matrix fit); the paper uses ``S = 50`` passes. Nothing is
    learned, ``fit`` only checks its inputs.

    Parameters
    ----------
    isotropic : bool
        Fit an :class:`~orienttrack.distributions.IsotropicBingham` (mean and one
        concentration) instead of a full Bingham.
    """

    requires = ("dropout_samples",)

    def __init__(self, isotropic: bool = False):
        super().__init__()
        self.isotropic = bool(isotropic)
        self._fitted = True

    def _config(self):
        return {"isotropic": self.isotropic}

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        self._start_fit(train, val, epochs, time_budget_s, seed)
        return self

    def predict(self, batch):
        batch = self._check_batch(batch)
        cls = IsotropicBingham if self.isotropic else Bingham
        return [cls.fit(s) for s in batch.dropout_samples]

    def log_likelihood(self, batch):
        batch = self._check_batch(batch, need_truth=True)
        return np.array([float(d.log_prob(t)) for d, t in zip(self.predict(batch), batch.truth)])

    def _get_state(self):
        return {}, {}

    def _set_state(self, tensors, meta):
        pass


# -------------------------------------------------------------- confusion matrix


def _default_grid(grid, level=2):
    from ..grids import Grid, so3_grid

    if grid is None:
        return so3_grid(level)
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be an orienttrack.grids.Grid or None, got {type(grid).__name__}")
    return grid


@register_estimator
class ConfusionMatrixHistogram(_NonNeuralEstimator):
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


# -------------------------------------------------------- cosine feature similarity


def _cosine(frame_features, vertex_features) -> np.ndarray:
    """Cosine similarities (n, N) of frame features (n, F) to vertex features (N, F); 0 for zero vectors."""
    a = np.asarray(frame_features, dtype=np.float64)
    b = np.asarray(vertex_features, dtype=np.float64)
    na = np.linalg.norm(a, axis=1, keepdims=True)
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    a = a / np.where(na > 0, na, 1.0)
    b = b / np.where(nb > 0, nb, 1.0)
    return a @ b.T


class _CosineBase(_NonNeuralEstimator):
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
