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

They live in :mod:`.closed_form` (with the shared :class:`~.closed_form.NonNeuralEstimator`
and :func:`~.closed_form.sobol_search`), :mod:`.bingham_baselines`, :mod:`.histogram_baselines`
and :mod:`.cosine_baselines`; every name is importable from here and from
:mod:`orienttrack.learn`. Full Bingham regression is
:class:`~orienttrack.learn.bingham_regression.FullBinghamRegression`.
"""

from .bingham_baselines import FixedIsotropicBingham, IsotropicBinghamMixture, MCDropoutBingham
from .closed_form import UniformEstimator, sobol_search
from .cosine_baselines import CosineSimilarityHistogram, TemperedCosineHistogram
from .histogram_baselines import ConfusionMatrixHistogram, DirectHistogramRegression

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
