"""The library parts the experiments are built from, named once.

The experiments (:mod:`.reproduce`, :mod:`.tracking`, :mod:`.demo`) combine the data world
(:mod:`orienttrack.data`), the learned estimators (:mod:`orienttrack.learn`) and the filters
(:mod:`orienttrack.filters`). This module names each part once:

* :data:`PAPER_METHODS` -- the paper's estimator columns (in the order of its appendix
  tables) with the :mod:`orienttrack.learn` class implementing each;
* :data:`FILTERS` -- the filters run over videos, with their :mod:`orienttrack.filters` class.

The estimator classes import torch, so a :class:`Method` names its class in
:mod:`orienttrack.learn` and :meth:`Method.load` takes it from there, where the package loads
it on first access; without torch that raises
:class:`~orienttrack.errors.MissingDependencyError` naming it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import learn
from ..filters import BinghamFilter, HistogramFilter, ParticleFilter

__all__ = ["Method", "PAPER_METHODS", "FilterSpec", "FILTERS", "method_names", "get_method"]


@dataclass(frozen=True)
class Method:
    """One estimator column of the paper's tables.

    Attributes
    ----------
    key : str
        Short identifier used in files and the JSON (``"comparison"``).
    label : str
        Column header as in the paper's appendix tables (``"Comp"``).
    long_label : str
        Column header of the paper's Table I (``"Learned Comparison"``).
    family : str
        ``"histogram"``, ``"bingham"`` or ``"reference"`` (the uniform distribution).
    estimator : str
        Name of the estimator class in :mod:`orienttrack.learn` (``"LearnedComparisonHistogram"``).
    neural : bool
        Trained by gradient descent (stops on validation patience or a maximum of epochs).
    needs_grid_features : bool
        Takes the rendered-grid features (comparison methods).
    ours : bool
        One of the paper's two proposed methods.
    addition : bool
        Not in the paper: a variant added here, reported in its own column and marked so.
    """

    key: str
    label: str
    long_label: str
    family: str
    estimator: str
    neural: bool = False
    needs_grid_features: bool = False
    ours: bool = False
    addition: bool = False

    def load(self) -> type:
        """The estimator class, from :mod:`orienttrack.learn` (imports torch on first use).

        Raises
        ------
        MissingDependencyError
            If torch is not installed.
        """
        return getattr(learn, self.estimator)


#: The paper's methods, in the column order of its appendix tables, plus the additions marked
#: ``addition=True`` (labels ending in ``*``) after the baseline they vary.
PAPER_METHODS: tuple = (
    Method("uniform", "Uniform", "Uniform", "reference", "UniformEstimator"),
    Method("confusion", "Conf", "Confusion Matrix", "histogram", "ConfusionMatrixHistogram"),
    Method("histogram_regression", "Reg", "Histogram Regression", "histogram", "DirectHistogramRegression",
           neural=True),
    Method("comparison", "Comp", "Learned Comparison", "histogram", "LearnedComparisonHistogram", neural=True,
           needs_grid_features=True, ours=True),
    Method("cosine", "Cosine", "Cosine Distance", "histogram", "CosineSimilarityHistogram",
           needs_grid_features=True),
    Method("cosine_tempered", "Cosine T*", "Tempered Cosine*", "histogram", "TemperedCosineHistogram",
           needs_grid_features=True, addition=True),
    Method("fixed_bingham", "Fixed", "Fixed Bingham", "bingham", "FixedIsotropicBingham"),
    Method("bingham_mixture", "Mix", "Bingham Mixture", "bingham", "IsotropicBinghamMixture"),
    Method("dropout", "Dropout", "Dropout", "bingham", "MCDropoutBingham"),
    Method("bingham_regression", "Reg Iso", "Bingham Regression", "bingham", "IsotropicBinghamRegression",
           neural=True, ours=True),
    Method("full_bingham", "Reg Full", "Full Bingham", "bingham", "FullBinghamRegression", neural=True),
)


def method_names() -> list[str]:
    """Keys of :data:`PAPER_METHODS`, in table order."""
    return [m.key for m in PAPER_METHODS]


def get_method(key: str) -> Method:
    """The :class:`Method` with this key.

    Raises
    ------
    ValueError
        For an unknown key (the message lists the known ones).
    """
    for m in PAPER_METHODS:
        if m.key == key:
            return m
    raise ValueError(f"unknown method {key!r}; known: {', '.join(method_names())}")


@dataclass(frozen=True)
class FilterSpec:
    """A filter run over videos.

    Attributes
    ----------
    key : str
    label : str
    cls : type
        The :mod:`orienttrack.filters` class.
    """

    key: str
    label: str
    cls: type


#: Filters of the tracking experiments.
FILTERS: tuple = (
    FilterSpec("bingham", "Bingham filter", BinghamFilter),
    FilterSpec("histogram", "histogram filter", HistogramFilter),
    FilterSpec("particle", "particle filter", ParticleFilter),
)
