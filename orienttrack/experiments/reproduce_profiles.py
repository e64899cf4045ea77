"""Sizes and settings of ``orienttrack reproduce``, and how each departs from the paper.

* :class:`Profile` -- the sizes of one run (objects, images, epochs, grids, widths, seeds);
* :data:`PROFILES` -- the named profiles ``tiny``, ``quick`` and ``full``;
* :func:`method_options` -- the constructor arguments of one paper method under a profile;
* :func:`deviations` -- every way a profile's run departs from the paper's experiment;
* :data:`TABLE1_ORDER`, :data:`FILTERING_THRESHOLDS`, :data:`ABLATION_LONG` -- the table
  layout, the confidence-filtering thresholds and the training ablation of the report.

Grids are ``so3_grid(level)`` of :mod:`orienttrack.grids`; thresholds are multiples of the
uniform density (w.r.t. the rotation measure of volume ``pi**2``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import grids
from .pipeline import BaseEstimatorSettings
from .tracking import TrackingSettings

__all__ = ["Profile", "PROFILES", "TABLE1_ORDER", "FILTERING_THRESHOLDS", "ABLATION_LONG", "method_options",
           "deviations"]


@dataclass(frozen=True)
class Profile:
    """Sizes of one reproduction run.

    Attributes
    ----------
    name : str
    non_symmetric, symmetric : tuple of str
        Object names of the two groups.
    base : BaseEstimatorSettings
        Base pose estimator training (to convergence on held-out images).
    n_fit : int
        Images on which the distribution estimators are fitted (80%) and validated (20%).
    n_test : int
        Test images per object.
    epochs : int
        Maximum epochs of the neural estimators.
    patience : int
        Epochs without a better validation log-likelihood after which a neural estimator stops.
    mc_dropout : int
        MC-dropout passes per image (the paper uses 50).
    resample_grid_level : int
        The coarse grid ``so3_grid(level)`` on which the training frames are resampled to a
        uniform coverage (:func:`~orienttrack.learn.resample_uniform_coverage`; the paper's
        is about 26 degrees, level 1). It chooses the training frames only.
    eval_grid_level : int
        The grid of every histogram method: the comparison's loss sums over it, histogram
        regression and the confusion matrix predict on it, and all are evaluated on it (the
        paper's scheme, level 2 as the paper's).
    comparison_hidden, histogram_hidden : int
        Hidden widths of the learned comparison and of histogram regression (the paper: 4096).
    hdr_samples : int
        Draws per distribution for the HDR coverage.
    video_frames : int
        Length of the tracking videos (0 skips the tracking section).
    tracking : TrackingSettings
    expected_minutes : float
        Stated wall time on two CPU cores (a guide, not a guarantee).
    seeds : tuple of int
        Offsets added to the run's seed; each trains its own base estimators on its own data,
        and the report gives the mean and standard error over them.
    fit_budget_s : float, optional
        Explicit opt-in wall-clock budget of each neural estimator (default none).
    """

    name: str
    non_symmetric: tuple
    symmetric: tuple
    base: BaseEstimatorSettings
    n_fit: int
    n_test: int
    epochs: int
    patience: int
    mc_dropout: int
    resample_grid_level: int
    eval_grid_level: int
    comparison_hidden: int
    histogram_hidden: int
    hdr_samples: int
    video_frames: int
    tracking: TrackingSettings
    expected_minutes: float
    seeds: tuple = (0,)
    fit_budget_s: float | None = None

    @property
    def objects(self) -> tuple:
        """Non-symmetric objects, then symmetric ones."""
        return tuple(self.non_symmetric) + tuple(self.symmetric)


PROFILES = {
    "tiny": Profile("tiny", ("mug",), ("block",),
                    BaseEstimatorSettings(n_train=96, image_size=32, epochs=2, width=8, feature_dim=32, patience=None),
                    n_fit=120, n_test=40, epochs=3, patience=2, mc_dropout=8, resample_grid_level=0,
                    eval_grid_level=1, comparison_hidden=32, histogram_hidden=32, hdr_samples=30, video_frames=8,
                    tracking=TrackingSettings(histogram_level=1, n_particles=200, hdr_samples=30),
                    expected_minutes=1.5),
    "quick": Profile("quick", ("mug", "box"), ("block", "can"),
                     BaseEstimatorSettings(n_train=4800, image_size=40, epochs=100, patience=6, width=16,
                                           feature_dim=128, scene="simple", residual=True, schedule="plateau"),
                     n_fit=800, n_test=200, epochs=60, patience=6, mc_dropout=20, resample_grid_level=0,
                     eval_grid_level=1, comparison_hidden=128, histogram_hidden=256, hdr_samples=100,
                     video_frames=40,
                     tracking=TrackingSettings(histogram_level=1, n_particles=1000, hdr_samples=100,
                                               likelihood_power=0.1),
                     expected_minutes=5.0),
    "full": Profile("full", ("mug", "box"),
                    ("block", "can", "bowl", "tetrahedron", "cube", "icosahedron", "cone", "cylinder"),
                    BaseEstimatorSettings(n_train=6000, image_size=48, epochs=100, patience=6, width=16,
                                          feature_dim=256, scene="simple", residual=True, schedule="plateau"),
                    n_fit=2000, n_test=500, epochs=100, patience=10, mc_dropout=50, resample_grid_level=1,
                    eval_grid_level=2, comparison_hidden=256, histogram_hidden=256, hdr_samples=300,
                    video_frames=100,
                    tracking=TrackingSettings(histogram_level=2, n_particles=2000, hdr_samples=300,
                                              likelihood_power=0.1),
                    expected_minutes=1500.0, seeds=(0, 1, 2)),
}
"""Named profiles of :func:`run_reproduce`."""

#: Column order of the paper's Table I (its two methods first, then the baselines).
TABLE1_ORDER = ("bingham_regression", "comparison", "fixed_bingham", "bingham_mixture", "dropout", "confusion",
                "cosine", "full_bingham", "histogram_regression", "cosine_tempered")

#: Confidence-filtering thresholds of the paper's Table III, by (method, group).
FILTERING_THRESHOLDS = {
    ("comparison", "non-symmetric"): (None, 1.0, 10.0, 50.0, 100.0, 200.0),
    ("bingham_regression", "non-symmetric"): (None, 1.0, 50.0, 250.0, 1e3, 2e3),
    ("comparison", "symmetric"): (None, 1.0, 2.0, 5.0, 15.0),
    ("bingham_regression", "symmetric"): (None, 1.0, 2.0, 5.0, 15.0),
}

#: The ablation of :func:`.reproduce.run_object`: Bingham Regression with a lower learning rate
#: and a longer patience, to tell under-training from what an isotropic Bingham cannot represent.
ABLATION_LONG = {"lr": 3e-4, "patience": 20}


def method_options(method, profile: Profile, device=None) -> dict:
    """Constructor arguments of one method under a profile (grids, widths, patience, device)."""
    opts = {}
    if method.neural:
        opts["patience"] = profile.patience
        if device is not None:
            opts["device"] = device
    if method.key == "comparison":
        opts["hidden"] = profile.comparison_hidden
    elif method.key == "histogram_regression":
        opts["hidden"] = profile.histogram_hidden
        opts["grid"] = grids.so3_grid(profile.eval_grid_level)
    elif method.key == "confusion":
        opts["grid"] = grids.so3_grid(profile.eval_grid_level)
    return opts


#: Grid levels: vertices and the paper's name for them.
_GRID_NOTE = {0: "60 vertices", 1: "420 vertices, about 26 deg to the nearest vertex",
              2: "3,240 vertices, about 10 deg"}


def deviations(profile: Profile) -> list:
    """Every way a profile's run departs from the paper's experiment: ``(what, paper, here, reason)`` rows."""
    rows = [
        ("Data", "YCB-Video, real images of 21 objects", "synthetic renders of orienttrack's objects "
         f"({profile.base.scene} scenes)", "no data set is downloaded; the renderer gives exact ground truth and "
         "exact symmetries"),
        ("Base estimator", "PoseCNN / DenseFusion, pretrained", f"a small CNN ({'residual, ' if profile.base.residual else ''}"
         f"width {profile.base.width}, {profile.base.feature_dim} features{', augmented' if profile.base.augment else ''})"
         f" trained here on {profile.base.n_train} images of {profile.base.image_size} px to convergence"
         + (" (learning rate lowered whenever the held-out loss stalls)" if profile.base.schedule == "plateau" else ""),
         "CPU budget; one feature set is used for every method (the paper uses the DenseFusion local feature for "
         "Bingham Regression and the global one for the histograms)"),
        ("Learned comparison width", "4096 per hidden layer", str(profile.comparison_hidden),
         "CPU budget: the comparison runs its hidden layers on every (frame, vertex) pair; "
         "`benchmarks/bench_learn.py --device cuda` trains the 4096-wide network"),
        ("Histogram regression width", "4096 per hidden layer", str(profile.histogram_hidden), "CPU budget"),
    ]
    if profile.eval_grid_level != 2:
        rows.append(("Histogram grid", "Straub grid subdivided twice (3,885 vertices, about 10 deg)",
                     f"so3_grid({profile.eval_grid_level}) ({_GRID_NOTE.get(profile.eval_grid_level, '')}) for every "
                     "histogram method", "CPU budget: the comparison's loss sums over the whole grid"))
    else:
        rows.append(("Histogram grid", "Straub grid subdivided twice (3,885 vertices)",
                     "so3_grid(2) (3,240 vertices: the rotations of the subdivided 600-cell, antipodes merged)",
                     "the same construction counted as rotations"))
    if profile.resample_grid_level != 1:
        rows.append(("Resampling grid", "about 26 deg to the nearest bin centre",
                     f"so3_grid({profile.resample_grid_level}) ({_GRID_NOTE.get(profile.resample_grid_level, '')})",
                     "one level coarser than the histogram grid, as the paper's"))
    if profile.mc_dropout != 50:
        rows.append(("MC-dropout passes", "50", str(profile.mc_dropout), "CPU budget"))
    rows.append(("Tempered cosine (Cosine T*)", "not in the paper", "an added column: exp(cos / T), T fitted on "
                 "validation", "shows how much of the learned comparison's gain a single fitted temperature gives; "
                 "the paper's Cosine column is the raw cosine"))
    rows.append(("Training stop", "not stated", f"patience {profile.patience} epochs on the validation "
                 f"log-likelihood, at most {profile.epochs} epochs"
                 + (f", budget {profile.fit_budget_s:g} s" if profile.fit_budget_s is not None else ", no time budget"),
                 "convergence, not wall clock, decides"))
    if len(profile.seeds) == 1:
        rows.append(("Seeds", "one run", "one seed", "the quick profile; the full profile runs three"))
    return rows
