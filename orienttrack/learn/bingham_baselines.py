"""The paper's Bingham-family baselines (section V-A): one shared or one per-frame Bingham.

- :class:`FixedIsotropicBingham`: ``IsotropicBingham(point, kappa)`` with one ``kappa`` chosen
  by a sub-random (Sobol) search maximising the validation log-likelihood.
- :class:`IsotropicBinghamMixture`: a mixture of isotropic Binghams centred on the
  hypotheses, weighted by their normalised confidences, one shared ``kappa`` chosen the same
  way on the mixture's validation log-likelihood.
- :class:`MCDropoutBingham`: a Bingham fitted by maximum likelihood to the MC-dropout
  point estimates of each frame (the paper uses ``n = 50`` passes).

Quaternions are scalar-first ``(w, x, y, z)``; log densities are w.r.t. the rotation measure
of volume ``pi^2``. The learned Bingham regressions are in :mod:`.bingham_regression`.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.special import logsumexp

from .._validation import as_real_number
from ..distributions.bingham import Bingham, IsotropicBingham
from ..distributions.mixture import Mixture
from .base import register_estimator
from .bingham_loss import isotropic_bingham_log_likelihood
from .closed_form import NonNeuralEstimator, sobol_search

__all__ = ["FixedIsotropicBingham", "IsotropicBinghamMixture", "MCDropoutBingham"]


def _iso_log_likelihood(truth, mean, kappa) -> np.ndarray:
    """Isotropic Bingham log density of ``truth`` (n, 4) about ``mean`` (n, 4), scalar or (n,) kappa."""
    truth = torch.tensor(np.asarray(truth, dtype=np.float64))
    mean = torch.tensor(np.asarray(mean, dtype=np.float64))
    kappa = torch.as_tensor(np.broadcast_to(np.asarray(kappa, dtype=np.float64), truth.shape[:-1]).copy())
    with torch.no_grad():
        return isotropic_bingham_log_likelihood(truth, mean, kappa).numpy()



class _SharedKappaEstimator(NonNeuralEstimator):
    """Non-neural estimators whose fitted state is one shared concentration ``kappa``.

    ``kappa`` maximises the mean validation log-likelihood :meth:`_kappa_log_likelihood` over
    ``2**search_m`` candidates of a scrambled Sobol sequence in ``log10 kappa`` within
    ``log10_range``; subclasses give that log-likelihood and their prediction.
    """

    def __init__(self, log10_range=(-1.0, 5.0), search_m: int = 7):
        super().__init__()
        self.log10_range = (float(log10_range[0]), float(log10_range[1]))
        self.search_m = int(search_m)
        self.kappa = None

    def _kappa_log_likelihood(self, batch, kappa) -> np.ndarray:
        """Per-frame log-likelihood (n,) of ``batch``'s truth for the concentration ``kappa``."""
        raise NotImplementedError

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        train, val = self._start_fit(train, val, epochs, time_budget_s, seed)
        self.kappa, best = sobol_search(lambda k: float(np.mean(self._kappa_log_likelihood(val, k))),
                                        self.log10_range, self.search_m, seed)
        self.history_ = [{"kappa": self.kappa, "val_log_likelihood": best}]
        self._fitted = True
        return self

    def log_likelihood(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch, need_truth=True)
        return self._kappa_log_likelihood(batch, self.kappa)

    def _get_state(self):
        return {}, {"kappa": self.kappa}

    def _set_state(self, tensors, meta):
        self.kappa = float(meta["kappa"])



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
        super().__init__(log10_range, search_m)
        self.kappa = None if kappa is None else as_real_number(kappa, "kappa", minimum=0.0)
        self._fixed_kappa = self.kappa is not None
        if self._fixed_kappa:
            self._fitted = True

    def _config(self):
        return {"log10_range": list(self.log10_range), "search_m": self.search_m,
                "kappa": self.kappa if self._fixed_kappa else None}

    def _kappa_log_likelihood(self, batch, kappa):
        return _iso_log_likelihood(batch.truth, batch.point, kappa)

    def fit(self, train, val=None, *, epochs=1, time_budget_s=None, seed=0, progress=True):
        if self._fixed_kappa:
            self._start_fit(train, val, epochs, time_budget_s, seed)
            return self
        return super().fit(train, val, epochs=epochs, time_budget_s=time_budget_s, seed=seed, progress=progress)

    def predict(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch)
        return [IsotropicBingham(p, self.kappa) for p in batch.point]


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

    def _config(self):
        return {"log10_range": list(self.log10_range), "search_m": self.search_m}

    def _kappa_log_likelihood(self, batch, kappa):
        n, H, _ = batch.hypotheses.shape
        truth = np.repeat(batch.truth, H, axis=0)
        comp = _iso_log_likelihood(truth, batch.hypotheses.reshape(-1, 4), kappa).reshape(n, H)
        with np.errstate(divide="ignore"):
            log_w = np.log(batch.normalized_confidences())
        return logsumexp(comp + log_w, axis=1)

    def predict(self, batch):
        self._check_fitted()
        batch = self._check_batch(batch)
        w = batch.normalized_confidences()
        return [Mixture([IsotropicBingham(h, self.kappa) for h in hyps], wi) for hyps, wi in zip(batch.hypotheses, w)]


# -------------------------------------------------------------------- MC dropout


@register_estimator
class MCDropoutBingham(NonNeuralEstimator):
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

