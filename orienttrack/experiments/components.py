"""The library parts the experiments are built from, looked up by name with clear errors.

The experiments (:mod:`.reproduce`, :mod:`.tracking`, :mod:`.demo`) combine the data world
(:mod:`orienttrack.data`), the learned estimators (:mod:`orienttrack.learn`) and the filters
(:mod:`orienttrack.filters`). This module names each part once:

* :data:`PAPER_METHODS` -- the paper's estimator columns (in the order of its appendix
  tables) with the :mod:`orienttrack.learn` class implementing each;
* :data:`FILTERS` -- the filters run over videos, with the :mod:`orienttrack.filters` class;
* :func:`require` -- import one of them, raising :class:`MissingComponentError` that names
  the missing part and what needs it, instead of a bare ``ImportError`` deep in a run.

No experiment reports a number for a part that is missing: the run stops with the message.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

__all__ = ["MissingComponentError", "require", "Method", "PAPER_METHODS", "FilterSpec", "FILTERS",
           "method_names", "get_method"]


class MissingComponentError(RuntimeError):
    """A part of the library an experiment needs is not available in this installation."""


def require(path: str, purpose: str):
    """Import ``"package.module:attribute"`` (or a module ``"package.module"``).

    Parameters
    ----------
    path : str
        Dotted module path, optionally ``:attribute``.
    purpose : str
        What needs it, for the error message (e.g. ``"the histogram filter of the
        tracking section"``).

    Returns
    -------
    object
        The module or the attribute.

    Raises
    ------
    MissingComponentError
        If the module cannot be imported or lacks the attribute; the message names both
        and the purpose.
    """
    module_name, _, attr = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise MissingComponentError(
            f"{purpose} needs {path}, but {module_name} cannot be imported ({exc}); "
            "this part of orienttrack is missing from the installation"
        ) from exc
    if not attr:
        return module
    try:
        return getattr(module, attr)
    except AttributeError:
        raise MissingComponentError(
            f"{purpose} needs {path}, but {module_name} has no attribute {attr!r}; "
            "this part of orienttrack is missing from the installation"
        ) from None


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
    path : str
        ``"module:Class"`` implementing it.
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
    path: str
    neural: bool = False
    needs_grid_features: bool = False
    ours: bool = False
    addition: bool = False

    def load(self):
        """The estimator class (raises :class:`MissingComponentError` if absent)."""
        return require(self.path, f"the paper's {self.long_label} estimator")


#: The paper's methods, in the column order of its appendix tables, plus the additions marked
#: ``addition=True`` (labels ending in ``*``) after the baseline they vary.
PAPER_METHODS: tuple = (
    Method("uniform", "Uniform", "Uniform", "reference", "orienttrack.learn.baselines:UniformEstimator"),
    Method("confusion", "Conf", "Confusion Matrix", "histogram",
           "orienttrack.learn.baselines:ConfusionMatrixHistogram"),
    Method("histogram_regression", "Reg", "Histogram Regression", "histogram",
           "orienttrack.learn.baselines:DirectHistogramRegression", neural=True),
    Method("comparison", "Comp", "Learned Comparison", "histogram",
           "orienttrack.learn.comparison:LearnedComparisonHistogram", neural=True, needs_grid_features=True,
           ours=True),
    Method("cosine", "Cosine", "Cosine Distance", "histogram",
           "orienttrack.learn.baselines:CosineSimilarityHistogram", needs_grid_features=True),
    Method("cosine_tempered", "Cosine T*", "Tempered Cosine*", "histogram",
           "orienttrack.learn.baselines:TemperedCosineHistogram", needs_grid_features=True, addition=True),
    Method("fixed_bingham", "Fixed", "Fixed Bingham", "bingham", "orienttrack.learn.baselines:FixedIsotropicBingham"),
    Method("bingham_mixture", "Mix", "Bingham Mixture", "bingham",
           "orienttrack.learn.baselines:IsotropicBinghamMixture"),
    Method("dropout", "Dropout", "Dropout", "bingham", "orienttrack.learn.baselines:MCDropoutBingham"),
    Method("bingham_regression", "Reg Iso", "Bingham Regression", "bingham",
           "orienttrack.learn.bingham_regression:IsotropicBinghamRegression", neural=True, ours=True),
    Method("full_bingham", "Reg Full", "Full Bingham", "bingham",
           "orienttrack.learn.bingham_regression:FullBinghamRegression", neural=True),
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
    path : str
        ``"module:Class"``.
    """

    key: str
    label: str
    path: str

    def load(self):
        """The filter class (raises :class:`MissingComponentError` if absent)."""
        return require(self.path, f"the {self.label} of the tracking experiments")


#: Filters of the tracking experiments.
FILTERS: tuple = (
    FilterSpec("bingham", "Bingham filter", "orienttrack.filters.bingham_filter:BinghamFilter"),
    FilterSpec("histogram", "histogram filter", "orienttrack.filters.histogram_filter:HistogramFilter"),
    FilterSpec("particle", "particle filter", "orienttrack.filters.particle_filter:ParticleFilter"),
)
