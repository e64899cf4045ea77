"""Evaluation metrics for orientation distributions and point estimates.

The metrics of the paper's evaluation and a calibration check it does not report:

* :func:`log_likelihood` -- log density of the ground truth, clipped below at a density of
  ``1e-6`` as in the paper ("Evaluation Method"); works for any
  :class:`~orienttrack.distributions.base.Distribution` through its ``log_prob`` (histograms
  through their interpolation, Binghams exactly).
* :func:`modes`, :func:`mode_error` -- the distribution mode and its (symmetric) rotation
  angle error; :func:`angular_error`, :func:`symmetric_angular_error`.
* :func:`add`, :func:`add_s` -- average distance (ADD) and average closest-point distance
  (ADD-S) of model points, metres, as in PoseCNN.
* :func:`auc`, :func:`accuracy_curve`, :func:`add_auc`, :func:`angular_auc` -- area under
  the accuracy-threshold curve (PoseCNN style): thresholds ``0 .. 0.1 m`` for ADD / ADD-S
  (:data:`ADD_MAX_THRESHOLD`) and ``0 .. 180 degrees`` of rotation angle for the symmetric
  angular error (:data:`ANGLE_MAX_THRESHOLD`).
* :func:`confidence_filtering` -- error and rejection rate when estimates whose density is
  below a multiple of the uniform density are rejected (the paper's Table III).
* :func:`hdr_log_thresholds`, :func:`hdr_coverage` -- calibration of highest-density
  regions (HDR): how often the truth lies in a distribution's own 50% / 90% HDR (thin
  wrappers of :mod:`orienttrack.hdr`, which computes every HDR of the package).
* :func:`evaluate` -- all of the above for one set of frames, as an :class:`Evaluation`.

Conventions: quaternions are scalar-first ``(w, x, y, z)`` Hamilton unit quaternions,
active rotations, either sign. Densities are with respect to the rotation measure of total
volume ``pi**2`` (uniform density ``1/pi**2 = 0.1013``, log ``-2.2895``; the paper rounds it
to ``0.101``). Angles are rotation angles ``2 arccos|<p, q>|`` in radians unless a name ends
in ``_deg``. Distances are in the units of the model points (metres for
:data:`orienttrack.data.OBJECTS`).

The package is split by concept: :mod:`~orienttrack.metrics.likelihood` (log-likelihood,
modes, angular errors), :mod:`~orienttrack.metrics.pose` (ADD, ADD-S),
:mod:`~orienttrack.metrics.accuracy` (AUC, confidence filtering),
:mod:`~orienttrack.metrics.calibration` (HDR), :mod:`~orienttrack.metrics.evaluation`
(everything at once), with :mod:`~orienttrack.metrics.constants` and the shared input
checks of :mod:`~orienttrack.metrics.inputs`; every public name is importable from here.

Distributions are passed either as one distribution (evaluated at every truth) or as a
sequence of ``n`` distributions, one per frame (evaluated at the matching truth).
"""

from .accuracy import FilterRow, accuracy_curve, add_auc, angular_auc, auc, confidence_filtering
from .calibration import HDRCoverage, hdr_coverage, hdr_log_thresholds, hdr_ranks
from .constants import (
    ADD_MAX_THRESHOLD,
    ANGLE_MAX_THRESHOLD,
    CLIP_DENSITY,
    LOG_UNIFORM_DENSITY,
    PAPER_THRESHOLD_MULTIPLES,
    UNIFORM_DENSITY,
)
from .evaluation import Evaluation, evaluate
from .likelihood import angular_error, log_density_at, log_likelihood, mode_error, modes, symmetric_angular_error
from .pose import add, add_s

__all__ = [
    "CLIP_DENSITY",
    "UNIFORM_DENSITY",
    "LOG_UNIFORM_DENSITY",
    "ADD_MAX_THRESHOLD",
    "ANGLE_MAX_THRESHOLD",
    "PAPER_THRESHOLD_MULTIPLES",
    "log_likelihood",
    "log_density_at",
    "modes",
    "angular_error",
    "symmetric_angular_error",
    "mode_error",
    "add",
    "add_s",
    "accuracy_curve",
    "auc",
    "add_auc",
    "angular_auc",
    "FilterRow",
    "confidence_filtering",
    "hdr_log_thresholds",
    "hdr_ranks",
    "HDRCoverage",
    "hdr_coverage",
    "Evaluation",
    "evaluate",
]
