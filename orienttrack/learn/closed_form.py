"""Estimators fitted by a closed form or a one-parameter search, and that search.

* :class:`NonNeuralEstimator` -- the base of every estimator whose ``fit`` is a formula or
  a search (``epochs`` and ``time_budget_s`` are accepted and unused; without ``val`` the
  search runs on a held-out split of ``train``); the baselines of
  :mod:`.bingham_baselines`, :mod:`.histogram_baselines` and :mod:`.cosine_baselines`
  derive from it;
* :func:`sobol_search` -- maximise a function of one positive parameter over a scrambled
  Sobol sequence of its ``log10``;
* :class:`UniformEstimator` -- the reference: the uniform density ``1/pi^2`` everywhere
  (log ``-2.2895``, w.r.t. the rotation measure of volume ``pi^2``).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from ..distributions.base import LOG_UNIFORM_DENSITY
from ..distributions.uniform import Uniform
from .base import Estimator, check_fit_args, register_estimator, validation_split

__all__ = ["NonNeuralEstimator", "UniformEstimator", "sobol_search"]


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



class NonNeuralEstimator(Estimator):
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



@register_estimator
class UniformEstimator(NonNeuralEstimator):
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
