"""The shape every learned orientation-distribution estimator shares: fit, predict, save, load.

An estimator turns a base pose estimator's per-frame outputs (an
:class:`~orienttrack.learn.record.EstimatorInputs`) into one orientation distribution per
frame. Every estimator has

- ``fit(train, val=None, *, epochs, time_budget_s, seed, progress)`` on records with ground
  truth, with early stopping on the validation log-likelihood and the best epoch's weights
  restored; without ``val`` a seeded 20% of ``train`` is held out for it
  (:func:`validation_split`), never the training frames themselves;
- :meth:`~Estimator.training_summary`: how the fit ended, ``{"epochs", "stopped_by"}`` with
  ``stopped_by`` one of :data:`STOPPED_BY`;
- ``predict(batch)``: a list of :class:`~orienttrack.distributions.base.Distribution`, one
  per frame;
- ``log_likelihood(batch)``: the vectorised log density of ``batch.truth`` under the
  predictions, shape ``(n,)``, equal to ``[d.log_prob(t) for d, t in zip(predict(batch),
  batch.truth)]`` without building the distributions;
- ``save(path)`` / ``load(path)``: one file holding the tensors (state dict) and JSON
  metadata, read back with ``torch.load(weights_only=True)`` (no pickle).

Log densities are w.r.t. the volume-``pi**2`` rotation measure (uniform: ``-2.2895``).
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np
import torch

from .._files import load_torch, parse_json
from .._validation import as_positive_int, as_real_number
from ..errors import FormatError
from ..grids import Grid
from .record import EstimatorInputs

__all__ = ["LIKELIHOOD_CLIP", "STOPPED_BY", "VALIDATION_FRACTION", "Estimator", "TorchEstimator", "load_estimator",
           "register_estimator", "validation_split", "resolve_device"]

#: The paper clips likelihoods to at least this value when averaging log-likelihoods.
LIKELIHOOD_CLIP = 1e-6

#: Why a fit ended: patience on the validation log-likelihood ran out, the maximum number of
#: epochs was reached, the explicit wall-clock budget was spent, or the fit is a closed form or
#: a search with no epochs at all.
STOPPED_BY = ("patience", "epochs", "budget", "closed_form")

#: Fraction of ``train`` held out for validation when ``fit`` gets no ``val``.
VALIDATION_FRACTION = 0.2

_FORMAT = "orienttrack.learn.estimator"
_VERSION = 1
_REGISTRY: dict[str, type] = {}


def register_estimator(cls):
    """Class decorator: make ``cls`` loadable by :func:`load_estimator` under ``cls.__name__``.

    Overrides of the protocol methods without a docstring get the base class's.
    """
    _REGISTRY[cls.__name__] = cls
    for name in ("fit", "predict", "log_likelihood"):
        fn = cls.__dict__.get(name)
        if fn is not None and not (fn.__doc__ or "").strip():
            fn.__doc__ = getattr(Estimator, name).__doc__
    return cls


def _check_record(batch, name: str, need_truth: bool = False) -> EstimatorInputs:
    if not isinstance(batch, EstimatorInputs):
        raise TypeError(f"{name} must be an EstimatorInputs, got {type(batch).__name__}")
    if need_truth:
        batch.require("truth", who=f"{name} (ground truth is needed here)")
    return batch


def validation_split(record: EstimatorInputs, fraction: float = VALIDATION_FRACTION, seed: int = 0):
    """Split a record into ``(train, val)``: a seeded random ``fraction`` of its frames is held out.

    Used by every estimator's ``fit`` when no ``val`` is given, so that early stopping and any
    search never select on the frames they were fitted on.

    Parameters
    ----------
    record : EstimatorInputs
        At least 2 frames.
    fraction : float
        In ``(0, 1)``; the validation part has ``max(1, round(fraction * n))`` frames.
    seed : int
        Seed of the random choice of frames.

    Returns
    -------
    (EstimatorInputs, EstimatorInputs)
        The remaining frames (in their original order) and the held-out ones.
    """
    record = _check_record(record, "record")
    if not 0.0 < float(fraction) < 1.0:
        raise ValueError(f"fraction must lie in (0, 1), got {fraction!r}")
    n = len(record)
    if n < 2:
        raise ValueError(f"record needs at least 2 frames to hold out a validation split, got {n}")
    n_val = min(n - 1, max(1, int(round(float(fraction) * n))))
    perm = np.random.default_rng(int(seed)).permutation(n)
    val_idx = np.sort(perm[:n_val])
    train_idx = np.sort(perm[n_val:])
    return record[train_idx], record[val_idx]


def resolve_device(device) -> torch.device:
    """``device`` (``None``, a string such as ``"cpu"`` / ``"cuda"`` / ``"cuda:1"``, or a torch.device) as a torch.device.

    ``None`` means the CPU. A CUDA device is checked to exist, so a missing GPU fails at
    construction with a clear error rather than inside training.
    """
    if device is None:
        return torch.device("cpu")
    if not isinstance(device, (str, torch.device)):
        raise TypeError(f"device must be None, a str or a torch.device, got {type(device).__name__}")
    try:
        dev = torch.device(device)
    except RuntimeError as exc:
        raise ValueError(f"device must name a torch device such as 'cpu' or 'cuda', got {device!r}") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} was asked for but CUDA is not available in this torch installation")
    return dev


def check_fit_args(epochs, time_budget_s, seed):
    """Validate the arguments every estimator's ``fit`` takes (shared by the estimator modules).

    Raises ``ValueError`` unless ``epochs`` is a positive integer and ``time_budget_s`` a
    non-negative number of seconds or ``None``, ``TypeError`` unless ``seed`` is an int.
    """
    if isinstance(epochs, bool) or not isinstance(epochs, (int, np.integer)) or epochs < 1:
        raise ValueError(f"epochs must be a positive integer, got {epochs!r}")
    if time_budget_s is not None and not (
        isinstance(time_budget_s, (int, float)) and not isinstance(time_budget_s, bool) and time_budget_s >= 0
    ):
        raise ValueError(f"time_budget_s must be a non-negative number of seconds or None, got {time_budget_s!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")


def grid_to_state(grid, prefix: str, state: dict, meta: dict) -> None:
    """Store ``grid`` in an estimator's saved state: its vertices as the float64 tensor
    ``state[prefix + "vertices"]``, its name and level in ``meta[prefix + "grid"]``."""
    state[prefix + "vertices"] = torch.as_tensor(np.array(grid.vertices), dtype=torch.float64)
    meta[prefix + "grid"] = {"name": grid.name, "level": grid.level}


def grid_from_state(prefix: str, state: dict, meta: dict):
    """The :class:`~orienttrack.grids.Grid` stored by :func:`grid_to_state` under ``prefix``."""
    g = meta[prefix + "grid"]
    return Grid(state[prefix + "vertices"].numpy(), g["name"], g["level"])


class Estimator(ABC):
    """Base class of the learned and baseline orientation-distribution estimators.

    Subclasses set :attr:`requires` (the optional :class:`EstimatorInputs` fields they read)
    and implement :meth:`fit`, :meth:`predict`, :meth:`log_likelihood`, :meth:`_config`,
    :meth:`_get_state` and :meth:`_set_state`.
    """

    #: Optional EstimatorInputs fields this estimator reads (besides features and point).
    requires: tuple = ()

    def __init__(self):
        self._fitted = False
        self.history_: list[dict] = []

    # ---------------------------------------------------------------- protocol
    @abstractmethod
    def fit(self, train: EstimatorInputs, val: EstimatorInputs | None = None, *, epochs: int = 100,
            time_budget_s: float | None = None, seed: int = 0, progress: bool = True) -> Estimator:
        """Fit on ``train`` (with ``truth``); select by validation log-likelihood on ``val``.

        Parameters
        ----------
        train, val : EstimatorInputs
            Records with ground truth. Without ``val``, :func:`validation_split` holds out a
            seeded 20% of ``train`` (seeded by ``seed``) for validation and fits on the rest.
        epochs : int
            Maximum number of passes over ``train`` (network estimators).
        time_budget_s : float, optional
            Explicit opt-in wall-clock budget in seconds (network estimators; default none:
            training stops on patience or ``epochs`` only), checked after every optimiser
            step: training stops at the first step that ends past it, possibly mid-epoch, so
            at least one step always runs (``0`` runs exactly one).
        seed : int
            Seeds initialisation, shuffling, dropout and any random search.
        progress : bool
            Show a progress bar (on stderr) while training.

        Returns
        -------
        self
        """

    @abstractmethod
    def predict(self, batch: EstimatorInputs) -> list:
        """One :class:`~orienttrack.distributions.base.Distribution` per frame of ``batch``."""

    @abstractmethod
    def log_likelihood(self, batch: EstimatorInputs) -> np.ndarray:
        """Log density of ``batch.truth`` under each frame's prediction, shape (n,)."""

    def training_summary(self) -> dict:
        """How the last fit ended: ``{"epochs": int, "stopped_by": str}`` (:data:`STOPPED_BY`).

        Estimators without training (closed forms, searches) report ``0`` epochs and
        ``"closed_form"``; network estimators the epochs that ran and why they stopped.
        """
        self._check_fitted()
        return {"epochs": 0, "stopped_by": "closed_form"}

    def mean_log_likelihood(self, batch: EstimatorInputs, clip: float | None = LIKELIHOOD_CLIP, **kwargs) -> float:
        """Mean of :meth:`log_likelihood` with likelihoods clipped below at ``clip`` (the paper's metric)."""
        ll = self.log_likelihood(batch, **kwargs)
        if clip is not None:
            ll = np.maximum(ll, math.log(clip))
        return float(np.mean(ll))

    # ------------------------------------------------------------ validation
    def _check_fitted(self):
        if not self._fitted:
            raise RuntimeError(f"{type(self).__name__} is not fitted: call fit() or load() first")

    def _check_batch(self, batch, name: str = "batch", need_truth: bool = False) -> EstimatorInputs:
        batch = _check_record(batch, name, need_truth)
        batch.require(*self.requires, who=type(self).__name__)
        return batch

    # ----------------------------------------------------------- persistence
    @abstractmethod
    def _config(self) -> dict:
        """Constructor keyword arguments (JSON types)."""

    @abstractmethod
    def _get_state(self) -> tuple[dict, dict]:
        """``(tensors, metadata)`` describing the fitted state."""

    @abstractmethod
    def _set_state(self, tensors: dict, meta: dict) -> None:
        """Restore the fitted state from :meth:`_get_state` output."""

    def save(self, path) -> Path:
        """Write the fitted estimator to ``path`` (a torch file of tensors and JSON strings).

        The file is read by :meth:`load` / :func:`load_estimator` with
        ``torch.load(weights_only=True)``.
        """
        self._check_fitted()
        tensors, meta = self._get_state()
        payload = {
            "format": _FORMAT,
            "version": _VERSION,
            "class": type(self).__name__,
            "config": json.dumps(self._config()),
            "meta": json.dumps(meta),
            "history": json.dumps(self.history_),
            "state": {k: v.detach().cpu().clone() for k, v in tensors.items()},
        }
        path = Path(path)
        torch.save(payload, path)
        return path

    @classmethod
    def load(cls, path, device=None) -> Estimator:
        """Read an estimator written by :meth:`save` (of this class or, from the base class, any).

        ``device``: where a network estimator's weights go (default the CPU).
        """
        est = load_estimator(path, device=device)
        if cls is not Estimator and not isinstance(est, cls):
            raise TypeError(f"{path} holds a {type(est).__name__}, not a {cls.__name__}")
        return est

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._config().items())
        return f"{type(self).__name__}({args})"


def load_estimator(path, device=None) -> Estimator:
    """Read any estimator written by :meth:`Estimator.save`.

    The file is read with ``torch.load(weights_only=True)`` (no arbitrary pickle).
    ``device`` places a network estimator's weights (default the CPU); other estimators
    ignore it.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    FormatError
        If the file is empty, corrupt, not an estimator file, names an unknown class or
        holds a state that does not fit its configuration.
    """
    from . import baselines, bingham_regression, comparison  # noqa: F401  (register the classes)

    path = Path(path)
    payload = load_torch(path)
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise FormatError(path, "not an orienttrack estimator file")
    missing = {"class", "config", "meta", "state"} - set(payload)
    if missing:
        raise FormatError(path, f"missing entries {sorted(missing)}")
    name = payload["class"]
    if not isinstance(name, str) or name not in _REGISTRY:
        raise FormatError(path, f"unknown estimator class {name!r}; known: {sorted(_REGISTRY)}")
    config = parse_json(payload["config"], path, "'config'")
    meta = parse_json(payload["meta"], path, "'meta'")
    history = parse_json(payload.get("history", "[]"), path, "'history'")
    if not isinstance(config, dict) or not isinstance(payload["state"], dict):
        raise FormatError(path, "'config' and 'state' must be dicts")
    dev = resolve_device(device)
    try:
        est = _REGISTRY[name](**config)
        if isinstance(est, TorchEstimator):
            est.device = dev
        est._set_state(dict(payload["state"]), meta)
    except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
        what = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc).strip().splitlines()[0]
        raise FormatError(path, f"invalid {name} state: {what}") from None
    est.history_ = history
    est._fitted = True
    return est


class TorchEstimator(Estimator):
    """An estimator with a torch network trained by minibatch Adam on a per-frame negative log-likelihood.

    Subclasses implement :meth:`_build` (create ``self.net`` for the training data),
    :meth:`_tensors` (the per-frame tensors a loss needs) and :meth:`_frame_log_likelihood`
    (differentiable log-likelihood of the truth per frame, float32 during training).
    Features are standardised with the training mean and standard deviation (kept with the
    weights).

    Parameters
    ----------
    lr : float
        Adam learning rate.
    weight_decay : float
        Adam (L2) weight decay.
    batch_size : int
        Frames per minibatch.
    patience : int
        Stop after this many epochs without a better validation log-likelihood.
    device : str or torch.device, optional
        Where the network trains and predicts (default the CPU; ``"cuda"`` for a GPU). Inputs
        and outputs stay numpy arrays on the host; saved files hold CPU tensors, so a model
        trained on a GPU loads anywhere (:func:`load_estimator` takes a ``device`` too).
    """

    def __init__(self, lr: float = 1e-3, weight_decay: float = 0.0, batch_size: int = 64, patience: int = 10,
                 device=None):
        super().__init__()
        self.device = resolve_device(device)
        self.lr = as_real_number(lr, "lr", minimum=0.0, strict=True)
        self.weight_decay = as_real_number(weight_decay, "weight_decay", minimum=0.0)
        self.batch_size = as_positive_int(batch_size, "batch_size")
        self.patience = as_positive_int(patience, "patience")
        self.net: torch.nn.Module | None = None
        self._feat_mean = None
        self._feat_std = None

    def _train_config(self) -> dict:
        # the device is where this process runs the network, not part of the saved model
        return {"lr": self.lr, "weight_decay": self.weight_decay, "batch_size": self.batch_size,
                "patience": self.patience}

    # ----------------------------------------------------------------- hooks
    @abstractmethod
    def _build(self, train: EstimatorInputs) -> torch.nn.Module:
        """A freshly initialised network for ``train`` (uses the global torch RNG)."""

    @abstractmethod
    def _tensors(self, batch: EstimatorInputs, dtype=torch.float32) -> dict:
        """Per-frame tensors (first axis ``n``) for :meth:`_frame_log_likelihood`."""

    @abstractmethod
    def _frame_log_likelihood(self, tensors: dict) -> torch.Tensor:
        """Log-likelihood of the truth per frame, shape (n,), differentiable."""

    def _build_meta(self) -> dict:
        """JSON metadata needed to rebuild the network in :meth:`_set_state`."""
        return {}

    def _rebuild(self, meta: dict) -> torch.nn.Module:
        raise NotImplementedError

    def _check_batch(self, batch, name: str = "batch", need_truth: bool = False) -> EstimatorInputs:
        batch = super()._check_batch(batch, name, need_truth)
        if self._fitted and self._feat_mean is not None and batch.n_features != self._feat_mean.shape[0]:
            raise ValueError(
                f"{name} has {batch.n_features} features per frame, the estimator was fitted with "
                f"{self._feat_mean.shape[0]}"
            )
        return batch

    # -------------------------------------------------------------- features
    def _standardize(self, features: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        """Standardised features as a tensor on :attr:`device`."""
        x = torch.tensor(np.asarray(features), dtype=torch.float64)
        return ((x - self._feat_mean) / self._feat_std).to(dtype=dtype, device=self.device)

    def _on_device(self, tensors: dict) -> dict:
        """The per-frame tensors of :meth:`_tensors` moved to :attr:`device`."""
        return {k: v.to(self.device) for k, v in tensors.items()}

    def training_summary(self) -> dict:
        """``{"epochs": epochs run, "stopped_by": "patience" | "epochs" | "budget", "best_epoch": int}``."""
        self._check_fitted()
        return {"epochs": int(getattr(self, "n_epochs_", len(self.history_))),
                "stopped_by": getattr(self, "stop_reason_", "epochs"),
                "best_epoch": int(getattr(self, "best_epoch_", -1))}

    def _set_feature_scaling(self, features: np.ndarray) -> None:
        x = torch.tensor(np.asarray(features), dtype=torch.float64)
        self._feat_mean = x.mean(dim=0)
        std = x.std(dim=0, unbiased=False) if x.shape[0] > 1 else torch.ones_like(self._feat_mean)
        self._feat_std = torch.where(std > 1e-12, std, torch.ones_like(std))

    # ---------------------------------------------------------------- fitting
    def fit(self, train, val=None, *, epochs: int = 100, time_budget_s=None, seed: int = 0, progress: bool = True):
        """Train by minibatch Adam with early stopping on the validation log-likelihood.

        See :meth:`Estimator.fit` for the parameters. Each epoch visits the training frames
        once in a seeded random order; after it the mean validation log-likelihood is
        recorded in :attr:`history_`; training stops after ``patience`` epochs without
        improvement, after ``epochs`` epochs or when ``time_budget_s`` is spent, and the
        best epoch's weights are restored (:attr:`best_epoch_`). The global torch RNG is
        left as it was.

        The time budget is checked after every minibatch step. When it runs out mid-epoch
        the partial epoch is scored on ``val`` like a full one (a candidate for the best
        weights) and recorded with ``"complete": False``. Every :attr:`history_` record
        holds ``epoch``, ``steps`` (optimiser steps in that epoch), ``complete``,
        ``train_nll`` (mean over the frames the epoch visited), ``val_log_likelihood`` and
        ``seconds`` since the start. :attr:`n_steps_` is the total number of optimiser
        steps, :attr:`n_epochs_` the number of epochs that ran (the last possibly partial)
        and :attr:`stop_reason_` one of ``"epochs"``, ``"patience"``, ``"budget"``
        (:meth:`training_summary`). Without a budget, or before it runs out, the per-step
        check changes nothing: the steps, their order and the result are those of an
        unbudgeted run. Without ``val`` a seeded 20% of ``train`` is held out
        (:func:`validation_split`).
        """
        train = self._check_batch(train, "train", need_truth=True)
        check_fit_args(epochs, time_budget_s, seed)
        if val is None:
            train, val = validation_split(train, seed=seed)
        else:
            val = self._check_batch(val, "val", need_truth=True)
        if val.n_features != train.n_features:
            raise ValueError(f"val has {val.n_features} features per frame but train has {train.n_features}")
        start = time.perf_counter()
        self.history_ = []
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed))
            self._set_feature_scaling(train.features)
            self.net = self._build(train).to(self.device)
            gen = torch.Generator().manual_seed(int(seed))
            tr = self._on_device(self._tensors(train))
            va = self._on_device(self._tensors(val))
            opt = torch.optim.Adam(self.net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
            best_ll, best_state, best_epoch, stale = -math.inf, None, -1, 0
            bar = None
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=int(epochs), desc=type(self).__name__, file=sys.stderr, leave=False)
            n = len(train)
            n_steps, stop_reason = 0, "epochs"

            def out_of_time() -> bool:
                return time_budget_s is not None and time.perf_counter() - start >= time_budget_s

            try:
                for epoch in range(int(epochs)):
                    self.net.train()
                    perm = torch.randperm(n, generator=gen)
                    total, seen, steps = 0.0, 0, 0
                    for s in range(0, n, self.batch_size):
                        idx = perm[s:s + self.batch_size].to(self.device)
                        mb = {k: v[idx] for k, v in tr.items()}
                        loss = -self._frame_log_likelihood(mb).mean()
                        opt.zero_grad(set_to_none=True)
                        loss.backward()
                        opt.step()
                        total += loss.item() * len(idx)
                        seen += len(idx)
                        steps += 1
                        if out_of_time():
                            stop_reason = "budget"
                            break
                    n_steps += steps
                    val_ll = self._evaluate(va)
                    rec = {"epoch": epoch, "steps": steps, "complete": seen == n, "train_nll": total / seen,
                           "val_log_likelihood": val_ll, "seconds": time.perf_counter() - start}
                    self.history_.append(rec)
                    if val_ll > best_ll:
                        best_ll, best_epoch, stale = val_ll, epoch, 0
                        best_state = copy.deepcopy(self.net.state_dict())
                    else:
                        stale += 1
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(train_nll=f"{rec['train_nll']:.3f}", val_ll=f"{val_ll:.3f}")
                    if stop_reason == "budget":
                        break
                    if stale >= self.patience:
                        stop_reason = "patience"
                        break
                    if out_of_time() and epoch + 1 < int(epochs):
                        stop_reason = "budget"
                        break
            finally:
                if bar is not None:
                    bar.close()
            if best_state is not None:
                self.net.load_state_dict(best_state)
            self.net.eval()
        self.best_epoch_ = best_epoch
        self.n_steps_ = n_steps
        self.n_epochs_ = len(self.history_)
        self.stop_reason_ = stop_reason
        self._fitted = True
        return self

    def _eval_batch_size(self) -> int:
        """Frames per no-grad evaluation batch."""
        return max(self.batch_size, 256)

    def _evaluate(self, tensors: dict) -> float:
        """Mean log-likelihood (unclipped) in eval mode, in minibatches."""
        self.net.eval()
        n = next(iter(tensors.values())).shape[0]
        total = 0.0
        step = self._eval_batch_size()
        with torch.no_grad():
            for s in range(0, n, step):
                mb = {k: v[s:s + step] for k, v in tensors.items()}
                total += float(self._frame_log_likelihood(mb).double().sum())
        ll = total / n
        return ll if math.isfinite(ll) else -math.inf

    # ------------------------------------------------------------ persistence
    def _get_state(self):
        tensors = {"net." + k: v for k, v in self.net.state_dict().items()}
        tensors["feature_mean"] = self._feat_mean
        tensors["feature_std"] = self._feat_std
        meta = self._build_meta()
        if hasattr(self, "stop_reason_"):
            meta["training"] = self.training_summary()
        return tensors, meta

    def _set_state(self, tensors, meta):
        self._feat_mean = tensors["feature_mean"]
        self._feat_std = tensors["feature_std"]
        self.net = self._rebuild(meta)
        self.net.load_state_dict({k[4:]: v for k, v in tensors.items() if k.startswith("net.")})
        self.net.to(self.device)
        self.net.eval()
        if "training" in meta:
            t = meta["training"]
            self.n_epochs_, self.stop_reason_, self.best_epoch_ = t["epochs"], t["stopped_by"], t["best_epoch"]
