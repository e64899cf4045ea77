"""Settings and inputs of the tracking experiments: filter settings, sizes, videos and their per-frame estimates.

* :class:`TrackingSettings` -- outlier weight, grid level, particle count, HDR draws and the
  candidates of the validation search of the single-video rows (:mod:`.tracking_variants`);
* :func:`temper` -- a per-frame likelihood counted ``power`` times
  (:func:`orienttrack.filters.tempered`);
* :func:`prepare_estimator`, :func:`render_video`, :func:`per_frame_distributions` -- the
  base estimator, a fitted per-frame estimator, and rendered videos with one distribution per
  frame; ``track_size`` the sizes of ``orienttrack track`` and the demo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .. import data
from ..filters.settings import tempered
from .components import get_method
from .pipeline import (
    BaseEstimatorSettings,
    Progress,
    base_estimator,
    estimator_inputs,
    fit_method,
    grid_features,
    predict_method,
    scene_settings,
)

__all__ = ["TrackingSettings", "temper", "noise_concentration", "default_method", "prepare_estimator",
           "render_video", "per_frame_distributions", "VIDEO_SEED_OFFSET", "VALIDATION_SEED_OFFSET"]


@dataclass(frozen=True)
class TrackingSettings:
    """How the filters are configured.

    Attributes
    ----------
    noise_scale : float
        Process-noise standard deviation per axis as a multiple of the video's
        per-axis angular-velocity standard deviation (``angular_speed / sqrt(8/pi)``).
    outlier_weight : float
        Weight of the uniform density mixed into each frame's likelihood.
    histogram_level : int
        Level of the :func:`orienttrack.grids.so3_grid` of the histogram filter.
    n_particles : int
        Particles of the particle filter.
    hdr_samples : int
        Draws per distribution for the HDR coverage.
    likelihood_power : float
        Exponent ``a`` in ``(0, 1]`` applied to each per-frame likelihood before the update
        (:func:`temper`). ``1`` is exact Bayes for independent frames; a learned estimator's
        errors on consecutive frames of a video are strongly correlated (the same view looks
        the same), and multiplying ``T`` such likelihoods as if independent makes the
        posterior over-confident by about that factor; ``a = 1 / n_eff`` counts about
        ``n_eff`` frames as one.
    power_candidates : tuple of float
        Values of ``likelihood_power`` searched by :func:`choose_by_validation`, each in ``(0, 1]``.
    noise_scale_candidates : tuple of float
        Values of ``noise_scale`` searched by :func:`choose_by_validation`, each positive.
    inflation_candidates : tuple of float
        Output powers of the belief inflation searched by :func:`orienttrack.filters.fit_settings`
        for the multi-video rows (:mod:`.tracking_rows`), each in ``(0, 1]``.
    row_candidates : int or None
        Keep only the first ``row_candidates`` values of each setting of a row's candidate grid
        (``None``: the whole grid; 1 makes a smoke run fast).

    Notes
    -----
    ``likelihood_power`` and ``noise_scale`` are used as they are when no validation video
    is given; with one, every variant gets its own pair from the candidates.
    """

    noise_scale: float = 2.0
    outlier_weight: float = 0.05
    histogram_level: int = 2
    n_particles: int = 2000
    hdr_samples: int = 300
    likelihood_power: float = 1.0
    power_candidates: tuple = (0.1, 0.3, 1.0)
    noise_scale_candidates: tuple = (0.5, 1.0, 2.0, 4.0, 8.0)
    inflation_candidates: tuple = (0.3, 0.5, 0.75, 1.0)
    row_candidates: int | None = None

    def __post_init__(self):
        if not 0.0 < float(self.likelihood_power) <= 1.0:
            raise ValueError(f"likelihood_power must be in (0, 1], got {self.likelihood_power!r}")
        if not self.power_candidates or not all(0.0 < float(a) <= 1.0 for a in self.power_candidates):
            raise ValueError(f"power_candidates must be non-empty values in (0, 1], got {self.power_candidates!r}")
        if not self.noise_scale_candidates or not all(float(c) > 0.0 for c in self.noise_scale_candidates):
            raise ValueError("noise_scale_candidates must be non-empty positive values, "
                             f"got {self.noise_scale_candidates!r}")
        if self.row_candidates is not None and not (isinstance(self.row_candidates, int) and self.row_candidates >= 1):
            raise ValueError(f"row_candidates must be None or an int >= 1, got {self.row_candidates!r}")
        if not self.inflation_candidates or not all(0.0 < float(a) <= 1.0 for a in self.inflation_candidates):
            raise ValueError(f"inflation_candidates must be non-empty values in (0, 1], got "
                             f"{self.inflation_candidates!r}")


def temper(distribution, power: float):
    """The likelihood ``p(q)**power``, renormalised (:func:`orienttrack.filters.tempered`).

    Parameters
    ----------
    distribution : Bingham, IsotropicBingham, GridHistogram, Particles or Mixture
    power : float
        In ``(0, 1]``; ``1`` returns ``distribution`` itself.

    Raises
    ------
    ValueError
        For a power outside ``(0, 1]``.
    TypeError
        For another kind of distribution.
    """
    if not 0.0 < float(power) <= 1.0:
        raise ValueError(f"power must be in (0, 1], got {power!r}")
    return tempered(distribution, power)


def noise_concentration(angular_speed: float, noise_scale: float = 2.0) -> float:
    """Concentration ``kappa`` of isotropic Bingham process noise for a random-walk model.

    Near its mode an isotropic Bingham's rotation vector is Gaussian with variance
    ``2 / kappa`` per axis (DESIGN notes); the per-axis standard deviation of the video's
    angular velocity is ``angular_speed / sqrt(8 / pi)`` (:mod:`orienttrack.trajectory`).

    Parameters
    ----------
    angular_speed : float
        Mean rotation per frame, radians.
    noise_scale : float
        Multiple of that standard deviation used as the noise's.

    Returns
    -------
    float
        ``kappa = 2 / (noise_scale * sigma)^2``.
    """
    if not angular_speed > 0 or not noise_scale > 0:
        raise ValueError(f"angular_speed and noise_scale must be positive, got {angular_speed}, {noise_scale}")
    sigma = noise_scale * angular_speed / math.sqrt(8.0 / math.pi)
    return 2.0 / sigma**2


def default_method(obj) -> str:
    """``"bingham_regression"`` for an object without symmetry, ``"comparison"`` otherwise."""
    g = obj.symmetry
    trivial = getattr(g, "order", None) == 1
    return "bingham_regression" if trivial else "comparison"


@dataclass(frozen=True)
class TrackSize:
    """Sizes of one ``orienttrack track`` or demo run (shared by the two commands).

    Attributes: the base estimator's settings, the number of images for fitting the
    per-frame estimator and an optional wall-clock budget of that fit (``None``: it stops on
    validation patience or its maximum of epochs), the frames per video, the filters'
    settings, the fit's maximum epochs, the frames of the validation video and
    ``fit_options``, the constructor arguments of a per-frame estimator by method key
    (``{"comparison": {"hidden": 128}}``; a method without an entry gets its defaults).
    """

    base: BaseEstimatorSettings
    n_fit: int
    fit_budget_s: float | None
    frames: int
    settings: TrackingSettings
    fit_epochs: int = 60
    validation_frames: int = 60
    fit_options: dict = field(default_factory=dict)


def track_size(tiny: bool, seed: int) -> TrackSize:
    """Sizes of ``orienttrack track`` and the demo (``tiny``: a seconds-long smoke run)."""
    if tiny:
        return TrackSize(BaseEstimatorSettings(n_train=64, image_size=32, epochs=1, width=8,
                                                feature_dim=32, seed=seed),
                          n_fit=64, fit_budget_s=None, frames=8,
                          settings=TrackingSettings(histogram_level=1, n_particles=300, hdr_samples=50,
                                                    power_candidates=(0.3, 1.0), noise_scale_candidates=(1.0, 4.0),
                                                    inflation_candidates=(0.5, 1.0), row_candidates=1),
                          fit_epochs=2, validation_frames=8)
    # training stops on convergence (validation patience) or at its maximum of epochs, never on
    # the clock: a busy machine trains as long and as well as an idle one
    # (patience 10 epochs: the held-out loss of 240 images is noisy, and a patience of 5 stopped
    # the box estimator at epoch 21 with a median error of 22 degrees against 15 after 30)
    return TrackSize(BaseEstimatorSettings(n_train=2400, image_size=32, epochs=40, width=16,
                                            feature_dim=128, seed=seed, scene="simple", patience=10),
                      n_fit=1200, fit_budget_s=None, frames=100,
                      settings=TrackingSettings(histogram_level=2, n_particles=1500, hdr_samples=200,
                                                likelihood_power=0.1),
                      fit_epochs=30)


def prepare_estimator(obj_name: str, method_key: str, size, *, seed: int = 0, cache: bool = True,
                      progress: Progress | None = None):
    """Base estimator plus a fitted per-frame estimator for one object.

    Parameters
    ----------
    obj_name : str
        Object name.
    method_key : str
        Key of :data:`~.components.PAPER_METHODS`.
    size : TrackSize
        Data, training and filter sizes (see :func:`orienttrack.experiments.demo.demo_size`).
    seed : int
    cache : bool
        Reuse cached data and base estimator.
    progress : Progress, optional

    Returns
    -------
    (PoseNet, Estimator, GridFeatures or None, dict)
        The base estimator, the fitted per-frame estimator, the evaluation-grid features of
        a comparison method (else ``None``) and a dict of training information: the base
        estimator's (:func:`~.pipeline.base_estimator`), ``fit_time_s``, ``method``, ``fit``
        (:meth:`~orienttrack.learn.base.Estimator.training_summary`), ``fit_options`` and
        ``fit_val_log_likelihood``, the validation log-likelihood after each epoch (empty
        for an estimator without epochs), which shows whether the fit converged.
    """
    log = progress or Progress(False)
    net, info = base_estimator(obj_name, size.base, cache=cache, progress=log)
    method = get_method(method_key)
    ds = data.make_dataset(obj_name, size.n_fit, seed=seed + 1, size=size.base.image_size, progress=False,
                           settings=scene_settings(size.base.scene), cache=cache)
    n_val = max(1, len(ds) // 5)
    fit_rec = estimator_inputs(net, ds.images, ds.quaternions, mc_dropout=8 if method.key == "dropout" else 0,
                               seed=seed)
    train, val = fit_rec[: len(ds) - n_val], fit_rec[len(ds) - n_val:]
    gf_train = gf_eval = None
    if method.needs_grid_features:
        log(f"{obj_name}: rendering the grid for {method.long_label}")
        gf_train = grid_features(net, obj_name, 1, size.base.image_size)
        gf_eval = (gf_train if size.settings.histogram_level == 1
                   else grid_features(net, obj_name, size.settings.histogram_level, size.base.image_size))
    log(f"{obj_name}: fitting {method.long_label}")
    est, fit_time = fit_method(method, train, val, grid_features_train=gf_train, time_budget_s=size.fit_budget_s,
                               epochs=size.fit_epochs, seed=seed, options=size.fit_options.get(method.key))
    info = {**info, "fit_time_s": fit_time, "method": method.key, "fit": est.training_summary(),
            "fit_options": dict(size.fit_options.get(method.key, {})),
            "fit_val_log_likelihood": [float(r["val_log_likelihood"]) for r in est.history_]}
    return net, est, gf_eval, info


#: Offset added to the seed for the evaluated video and for the validation video of :func:`render_video`.
VIDEO_SEED_OFFSET = 100
VALIDATION_SEED_OFFSET = 200


def render_video(obj_name: str, n_frames: int, size, net, estimator, method_key: str, *, grid_features_eval=None,
                 seed: int = 0, validation: bool = False, cache: bool = True):
    """Render a video with one occlusion event (from 20 frames) and estimate a distribution per frame.

    Parameters
    ----------
    obj_name : str
    n_frames : int
    size : TrackSize
        Image size and scene.
    net, estimator, method_key, grid_features_eval
        As for :func:`per_frame_distributions`.
    seed : int
        The evaluated video has seed ``seed + 100``, the validation video ``seed + 200`` (never
        the same trajectory, scene or noise).
    validation : bool
        Render the validation video.
    cache : bool

    Returns
    -------
    (Video, list of Distributions)
    """
    offset = VALIDATION_SEED_OFFSET if validation else VIDEO_SEED_OFFSET
    video = data.make_video(obj_name, n_frames=int(n_frames), seed=seed + offset, size=size.base.image_size,
                            occlusion_events=1 if n_frames >= 20 else 0, settings=scene_settings(size.base.scene),
                            cache=cache)
    dists = per_frame_distributions(net, estimator, method_key, video.frames, grid_features_eval=grid_features_eval,
                                    seed=seed)
    return video, dists


def per_frame_distributions(net, estimator, method_key: str, frames, *, grid_features_eval=None, seed: int = 0):
    """The estimator's distribution for each frame of a video.

    Parameters
    ----------
    net : PoseNet
    estimator : fitted Estimator
    method_key : str
    frames : ndarray of shape (T, S, S, 3), uint8
    grid_features_eval : GridFeatures, optional
        For the comparison methods.
    seed : int
        Seed of the MC-dropout masks (dropout method only).

    Returns
    -------
    list of T Distributions
    """
    method = get_method(method_key)
    rec = estimator_inputs(net, frames, mc_dropout=8 if method.key == "dropout" else 0, seed=seed)
    return predict_method(method, estimator, rec, grid_features_eval=grid_features_eval)


