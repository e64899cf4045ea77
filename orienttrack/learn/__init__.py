"""Learned per-frame orientation-distribution estimators (torch) and the paper's baselines.

``import orienttrack`` does not import this package, and importing it imports no torch: the
public names below are loaded from their modules on first access (importing torch then, or
raising :class:`~orienttrack.errors.MissingDependencyError` naming it when it is missing).

Inputs are plain arrays (:class:`EstimatorInputs`, :class:`GridFeatures`); every estimator
has ``fit(train, val=None, ...)``, ``predict(batch)``, ``log_likelihood(batch)``,
``save(path)`` and ``load(path)`` (:mod:`orienttrack.learn.base`).

Example
-------
>>> from orienttrack.grids import so3_grid
>>> from orienttrack.learn import SyntheticFeatures, LearnedComparisonHistogram
>>> syn = SyntheticFeatures(n_features=16, seed=0)
>>> train, val = syn.frames(200, rng=1), syn.frames(50, rng=2)
>>> est = LearnedComparisonHistogram(syn.grid_features(so3_grid(1)), hidden=32)
>>> est = est.fit(train, val, epochs=2, progress=False)
>>> hists = est.predict(val[:3], syn.grid_features(so3_grid(2)))  # any grid level
>>> len(hists), len(hists[0])
(3, 3240)
"""

from __future__ import annotations

import importlib

from ..errors import missing_dependency

_EXPORTS = {
    "EstimatorInputs": "record",
    "GridFeatures": "record",
    "Estimator": "base",
    "TorchEstimator": "base",
    "load_estimator": "base",
    "LIKELIHOOD_CLIP": "base",
    "STOPPED_BY": "base",
    "validation_split": "base",
    "resample_uniform_coverage": "resampling",
    "knn_weights": "losses",
    "histogram_log_likelihood": "losses",
    "histogram_log_likelihood_from_logits": "losses",
    "knn_loss": "losses",
    "knn_loss_from_logits": "losses",
    "grid_log_likelihood": "losses",
    "IsotropicBinghamRegression": "bingham_regression",
    "FullBinghamRegression": "bingham_regression",
    "LearnedComparisonHistogram": "comparison",
    "UniformEstimator": "closed_form",
    "FixedIsotropicBingham": "bingham_baselines",
    "IsotropicBinghamMixture": "bingham_baselines",
    "MCDropoutBingham": "bingham_baselines",
    "ConfusionMatrixHistogram": "histogram_baselines",
    "DirectHistogramRegression": "histogram_baselines",
    "CosineSimilarityHistogram": "cosine_baselines",
    "TemperedCosineHistogram": "cosine_baselines",
    "sobol_search": "closed_form",
    "bingham_log_normalizer_torch": "bingham_loss",
    "isotropic_bingham_log_normalizer_torch": "bingham_loss",
    "bingham_log_likelihood": "bingham_loss",
    "isotropic_bingham_log_likelihood": "bingham_loss",
    "SyntheticFeatures": "synthetic",
    "sample_isotropic_bingham": "synthetic",
}

__all__ = list(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'orienttrack.learn' has no attribute {name!r}")
    with missing_dependency(f"orienttrack.learn.{name}"):
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
