"""Building blocks shared by the experiments: base estimator, estimator inputs, fitting, evaluation.

The synthetic pipeline mirrors the paper's:

1. render images of an object with ground truth (:func:`orienttrack.data.make_dataset`);
2. train the base pose estimator, a small PoseCNN-like network
   (:func:`orienttrack.data.pose_net.train_pose_net`), once per object and settings; the
   trained weights are cached next to the data cache (``<cache>/models``), so a second run
   reuses them (:func:`base_estimator`);
3. turn its outputs on each image (features, point estimate, hypotheses with confidences,
   MC-dropout samples) into :class:`~orienttrack.learn.record.EstimatorInputs`
   (:func:`estimator_inputs`), and its features of clean renders of every grid vertex into
   :class:`~orienttrack.learn.record.GridFeatures` (:func:`grid_features`);
4. fit the paper's estimators (:func:`fit_method`) and evaluate their per-frame
   distributions with :func:`orienttrack.metrics.evaluate` (:func:`evaluate_method`).

Progress goes to standard error through :class:`Progress`.
"""

from __future__ import annotations

import contextlib
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import data, grids, metrics
from .. import quaternion as quat
from ..data import cache as data_cache
from ..data.render import RenderSettings, resolve_backend
from ..learn.record import EstimatorInputs, GridFeatures
from .components import Method

__all__ = ["Progress", "torch_threads", "BaseEstimatorSettings", "base_estimator", "estimator_inputs", "grid_features",
           "fit_method", "predict_method", "evaluate_method", "fast_modes", "MethodResult", "models_dir", "SCENES",
           "scene_settings"]


@contextlib.contextmanager
def torch_threads(n: int | None):
    """Run the enclosed block with ``n`` torch intra-op threads (``None``: leave torch's setting).

    On a machine whose cores are shared with other work, one thread trains the small networks
    here many times faster than several (measured on two busy cores: 2 epochs of the base
    estimator in 3 s with one thread, 35 s with two), so the experiments default to 1.
    """
    if n is None:  # no torch import needed
        yield
        return
    with data.torch_threads(n, name="threads"):
        yield


class Progress:
    """Timestamped progress lines on a stream (standard error by default).

    Parameters
    ----------
    enabled : bool
        Print nothing when false.
    stream : file-like, optional
    """

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = bool(enabled)
        self.stream = stream
        self.t0 = time.perf_counter()

    @property
    def elapsed(self) -> float:
        """Seconds since creation."""
        return time.perf_counter() - self.t0

    def __call__(self, message: str) -> None:
        """Print ``[   12.3 s] message``."""
        if self.enabled:
            stream = self.stream if self.stream is not None else sys.stderr
            print(f"[{self.elapsed:7.1f} s] {message}", file=stream, flush=True)


@dataclass(frozen=True)
class BaseEstimatorSettings:
    """How the base pose estimator of one object is trained.

    Attributes
    ----------
    n_train : int
        Training images (uniform random orientations, realistic scenes).
    image_size : int
        Image side, pixels.
    time_budget_s : float, optional
        Explicit opt-in training wall-clock budget, seconds (default none: training stops
        on ``patience`` or ``epochs``).
    epochs : int
        Maximum epochs.
    patience : int, optional
        Stop after this many epochs without a lower loss on a held-out 10% of the training
        images, restoring the best epoch (``None``: run ``epochs`` epochs on every image).
    width, feature_dim : int
        :class:`~orienttrack.data.pose_net.PoseNet` size.
    residual : bool
        A residual block after every stage (:class:`~orienttrack.data.pose_net.PoseNet`).
    schedule : {"cosine", "plateau"}
        Learning-rate schedule of :func:`~orienttrack.data.pose_net.train_pose_net`
        (``"plateau"``: lowered when the held-out loss stalls, so training ends on patience).
    augment : bool
        Photometric and small-shift augmentation while training.
    seed : int
        Seed of the data and the training.
    scene : {"realistic", "simple"}
        Scene of every image (:func:`scene_settings`): the renderer's realistic defaults
        (random textured background, clutter, occluders, noise, random light) or a simple
        scene (plain background, no clutter, fewer occluders, little noise), on which the
        small base estimator learns within a CPU budget of seconds.
    """

    n_train: int = 2000
    image_size: int = 64
    time_budget_s: float | None = None
    epochs: int = 60
    width: int = 16
    feature_dim: int = 128
    seed: int = 0
    scene: str = "realistic"
    patience: int | None = 5
    residual: bool = False
    augment: bool = False
    schedule: str = "cosine"

    def __post_init__(self):
        if self.scene not in SCENES:
            raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {self.scene!r}")
        if self.schedule not in ("cosine", "plateau"):
            raise ValueError(f"schedule must be 'cosine' or 'plateau', got {self.schedule!r}")

    def as_dict(self) -> dict:
        """Plain dict of the settings."""
        return dict(self.__dict__)


#: Scene kinds of :func:`scene_settings`.
SCENES = ("realistic", "simple")


def scene_settings(scene: str):
    """The :class:`~orienttrack.data.render.RenderSettings` of a scene kind.

    ``"realistic"``: the renderer's defaults. ``"simple"``: plain background, no clutter,
    an occluder in 15% of the images, pixel noise 0.01, random light.
    """
    if scene == "realistic":
        return RenderSettings()
    if scene == "simple":
        return RenderSettings(background="plain", distractors=0, occlusion=0.15, noise=0.01, lighting="random")
    raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")


def models_dir() -> Path:
    """Folder of cached trained base estimators: ``<orienttrack cache>/models``."""
    return data_cache.cache_dir().parent / "models"


def base_estimator(obj, settings: BaseEstimatorSettings, *, cache: bool = True, progress: Progress | None = None,
                   device=None):
    """Train (or load from the cache) the base pose estimator of one object.

    Parameters
    ----------
    obj : str
        Object name (:data:`orienttrack.data.OBJECTS`).
    settings : BaseEstimatorSettings
    cache : bool
        Reuse a network trained earlier with the same settings, and store a new one.
    progress : Progress, optional
    device : str or torch.device, optional
        Where to train (default the CPU); the network is returned on the CPU.

    Returns
    -------
    (PoseNet, dict)
        The network (eval mode) and a dict of the settings, then ``max_epochs`` (the
        settings' ``epochs``), ``cached`` (bool), ``train_time_s``, ``epochs`` (the epochs
        actually run) and ``stopped_by``.
    """
    log = progress or Progress(False)
    params = {"object": str(obj), **settings.as_dict(), "backend": resolve_backend("auto")}
    path = models_dir() / f"posenet-{obj}-{data_cache.cache_key(params)}"
    if cache and path.with_suffix(".pt").exists() and path.with_suffix(".json").exists():
        try:
            net = data.load_pose_net(path)
            log(f"{obj}: loaded cached base estimator {path.name}")
            return net, {**params, "max_epochs": settings.epochs, "cached": True,
                         "train_time_s": float(net.metadata.get("train_time_s", float("nan"))),
                         **_training_info(net), "path": str(path)}
        except (OSError, RuntimeError, ValueError, KeyError):
            log(f"{obj}: cached base estimator unreadable, retraining")
    log(f"{obj}: rendering {settings.n_train} training images ({settings.image_size} px)")
    ds = data.make_dataset(obj, settings.n_train, seed=settings.seed, size=settings.image_size, progress=False,
                           settings=scene_settings(settings.scene), cache=cache)
    stop = (f"budget {settings.time_budget_s:.0f} s" if settings.time_budget_s is not None else
            f"patience {settings.patience}" if settings.patience is not None else "no early stop")
    log(f"{obj}: training the base pose estimator (at most {settings.epochs} epochs, {stop})")
    t = time.perf_counter()
    net = data.train_pose_net(ds, epochs=settings.epochs, time_budget_s=settings.time_budget_s,
                              seed=settings.seed, progress=False, width=settings.width,
                              feature_dim=settings.feature_dim, patience=settings.patience,
                              residual=settings.residual, augment=settings.augment, schedule=settings.schedule, device=device)
    elapsed = time.perf_counter() - t
    if cache:
        net.save(path)
    return net, {**params, "max_epochs": settings.epochs, "cached": False, "train_time_s": elapsed,
                 **_training_info(net), "path": str(path)}


def _training_info(net) -> dict:
    """``epochs`` and ``stopped_by`` of a trained base network (from its metadata)."""
    meta = net.metadata
    return {"epochs": int(meta.get("epochs_run", 0)), "stopped_by": str(meta.get("stopped_by", "epochs"))}


def estimator_inputs(net, images, truth=None, *, mc_dropout: int = 0, seed: int = 0):
    """The base estimator's outputs on images as an :class:`~orienttrack.learn.record.EstimatorInputs`.

    Parameters
    ----------
    net : PoseNet
    images : ndarray of shape (n, S, S, 3), uint8
    truth : array_like of shape (n, 4), optional
        Ground-truth rotations.
    mc_dropout : int
        Number of MC-dropout passes (``dropout_samples``); 0 for none.
    seed : int
        Seed of the dropout masks.

    Returns
    -------
    EstimatorInputs
        ``features``, ``point``, ``hypotheses``, ``confidences``, ``truth`` and, with
        ``mc_dropout``, ``dropout_samples``.
    """
    out = net.predict(images, mc_dropout=int(mc_dropout), seed=seed)
    return EstimatorInputs(features=out["features"], point=out["quaternion"], hypotheses=out["hypotheses"],
                  confidences=out["confidences"], truth=truth, dropout_samples=out.get("mc_quaternions"))


def grid_features(net, obj, level: int, size: int):
    """Features of clean renders of every vertex of ``so3_grid(level)`` (comparison methods).

    Returns
    -------
    GridFeatures
    """
    renders = data.render_grid(obj, level=level, size=size, progress=False)
    grid = grids.so3_grid(level)
    feats = net.predict(renders.images)["features"]
    return GridFeatures(grid, feats)


def fit_method(method: Method, train, val, *, grid_features_train=None, time_budget_s: float | None = None,
               epochs: int = 200, seed: int = 0, options: dict | None = None):
    """Construct and fit one of the paper's estimators.

    Parameters
    ----------
    method : Method
    train, val : EstimatorInputs
        With ground truth.
    grid_features_train : GridFeatures, optional
        Needed by the comparison methods: the rendered features of the grid the loss sums
        over (the paper's scheme: the full evaluation grid).
    time_budget_s : float, optional
        Explicit opt-in wall-clock budget of the neural estimators, seconds. Default none:
        they stop on validation patience or after ``epochs``.
    epochs : int
        Maximum epochs of the neural estimators.
    seed : int
    options : dict, optional
        Extra constructor arguments of the estimator (``hidden``, ``device``, ...).

    Returns
    -------
    (Estimator, float)
        The fitted estimator and the fitting time, seconds; ``est.training_summary()``
        says how it stopped.
    """
    cls = method.load()
    kwargs = dict(options or {})
    if method.needs_grid_features:
        kwargs["grid_features"] = grid_features_train
    est = cls(**kwargs)
    t = time.perf_counter()
    if method.neural:
        est.fit(train, val, epochs=epochs, time_budget_s=time_budget_s, seed=seed, progress=False)
    else:
        est.fit(train, val, seed=seed, progress=False)
    return est, time.perf_counter() - t


def predict_method(method: Method, estimator, batch, *, grid_features_eval=None) -> list:
    """Per-frame distributions of a fitted estimator (comparison methods on ``grid_features_eval``)."""
    if method.needs_grid_features and grid_features_eval is not None:
        return estimator.predict(batch, grid_features=grid_features_eval)
    return estimator.predict(batch)


def fast_modes(distributions) -> np.ndarray:
    """Modes of per-frame distributions, with a cheap rule for mixtures.

    For a :class:`~orienttrack.distributions.Mixture` the mode is taken as the component
    mode of highest mixture density (its exact :meth:`mode` refines every component mode by
    a numerical optimisation, about a second per distribution); for any other kind the
    distribution's own ``mode()``. With well-separated or equally concentrated components
    the two agree to a small fraction of a degree.

    Returns
    -------
    numpy.ndarray of shape (n, 4)
    """
    out = []
    for d in distributions:
        comps = getattr(d, "components", None)
        if comps:
            cand = np.stack([np.asarray(c.mode(), dtype=np.float64) for c in comps])
            out.append(cand[int(np.argmax(d.log_prob(cand)))])
        else:
            out.append(np.asarray(d.mode(), dtype=np.float64))
    return quat.canonical(np.stack(out)) if out else np.zeros((0, 4))


@dataclass
class MethodResult:
    """Evaluation of one method on one object's test frames.

    Attributes
    ----------
    method : str
        :attr:`Method.key`.
    evaluation : orienttrack.metrics.Evaluation
    summary : dict
        :meth:`~orienttrack.metrics.Evaluation.summary` (clipped mean log-likelihood) plus
        ``mean_log_likelihood_unclipped``, the fit's ``epochs`` and ``stopped_by``
        (:meth:`~orienttrack.learn.base.Estimator.training_summary`; ``"closed_form"`` for
        methods without training), ``fit_time_s`` and ``predict_time_s``.
    filtering : list of FilterRow
        Confidence filtering of the base estimator's point estimate.
    """

    method: str
    evaluation: object
    summary: dict
    filtering: list = field(default_factory=list)


def evaluate_method(method: Method, estimator, test, obj, *, grid_features_eval=None, hdr_samples: int = 500,
                    multiples=metrics.PAPER_THRESHOLD_MULTIPLES, fit_time_s: float = float("nan"),
                    seed: int = 0) -> MethodResult:
    """Predict on the test frames and compute every metric.

    Parameters
    ----------
    method : Method
    estimator : fitted Estimator
    test : EstimatorInputs
        With ground truth.
    obj : SyntheticObject
        Supplies the symmetry and the model points.
    grid_features_eval : GridFeatures, optional
        Fine grid for the comparison methods.
    hdr_samples : int
        Draws per distribution for the HDR coverage (0 skips it).
    multiples : sequence
        Confidence-filtering thresholds (multiples of the uniform density).
    fit_time_s : float
    seed : int

    Returns
    -------
    MethodResult
    """
    t = time.perf_counter()
    dists = predict_method(method, estimator, test, grid_features_eval=grid_features_eval)
    predict_time = time.perf_counter() - t
    ev = metrics.evaluate(dists, test.truth, symmetry=obj, point=test.point, hdr_samples=hdr_samples, rng=seed,
                          mode=fast_modes(dists))
    summary = ev.summary()
    summary["mean_log_likelihood_unclipped"] = float(np.mean(metrics.log_likelihood(dists, test.truth, clip=None)))
    summary.update(estimator.training_summary())
    summary["fit_time_s"] = float(fit_time_s)
    summary["predict_time_s"] = float(predict_time)
    point_err_deg = np.degrees(ev.point_error)
    dist_err = metrics.add_s(test.point, test.truth, obj) if ev.symmetric else metrics.add(test.point, test.truth, obj)
    rows = metrics.confidence_filtering(ev.point_log_density, {"angle_deg": point_err_deg, "distance_m": dist_err},
                                        multiples)
    return MethodResult(method.key, ev, summary, rows)
