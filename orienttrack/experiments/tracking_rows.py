"""Tracking rows over many videos: motion models without, with a gyro and with the true motion.

Each :class:`Row` is one way of fusing a video's per-frame distributions: a filter
(``"bingham"``, ``"histogram"``, ``"particle"``), a motion input (``"none"``: nothing
known about the motion; ``"gyro"``: a simulated gyroscope, :func:`orienttrack.data.gyro_readings`,
white noise and a bias unknown to the filter; ``"true"``: the generator's angular velocity,
an oracle) and whether it is causal (a filter) or offline (the histogram smoother):

* motion ``"none"``: the Bingham and histogram filters predict with a random walk; the
  particle filter carries an angular velocity per particle
  (:class:`~orienttrack.filters.ConstantVelocity`); the causal gtsam fixed-lag smoother
  (:class:`~orienttrack.filters.gtsam_fixed_lag.FixedLagSmoother`) estimates orientations and
  angular velocities over a sliding window with a robust loss; the histogram smoother runs
  forward-backward with the random walk;
* motion ``"gyro"``: the Bingham and histogram filters predict with the rate minus a bias
  estimate updated from the innovations (:class:`~orienttrack.filters.StepEstimator`); the
  particle filter carries a bias per particle (:class:`~orienttrack.filters.Gyro`);
* motion ``"true"``: the true rate with a small residual noise.

A particle filter's belief is reported as the Bingham fitted to its weighted particles
(``Bingham.fit``, a moment fit; symmetrised over the group for a symmetric object, whose
particles settle on one of the equivalent modes): a density that can be evaluated, tempered
and sampled cheaply, where the kernel density of the particle set costs a range search per
query.

Every row's settings (likelihood power, noise, gains) are chosen by
:func:`orienttrack.filters.fit_settings` on validation videos of other seeds, never on the
evaluated ones, and so is the output power of its reported beliefs, by the HDR coverage of
the validation truths (:func:`orienttrack.filters.calibrate_coverage`: a power and a uniform
part). The per-frame row is calibrated the same way: the estimator's distributions are
reported with the power and uniform part that make their regions hold the validation truths
at the nominal rates. :func:`evaluate_rows` then runs every row over the evaluated videos and
:func:`summarise` gives, per row, the mean over videos and its standard error of each
metric (the ``rows`` of ``results.json``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import metrics
from .. import quaternion as quat
from .. import filters as flt
from ..distributions.bingham import Bingham, IsotropicBingham
from ..filters.gtsam_fixed_lag import FixedLagSmoother
from ..filters.settings import FittedSettings, ValidationSequence, calibrate_coverage, fit_settings, tempered
from ..grids import so3_grid
from ..symmetry import symmetrize
from .pipeline import Progress, fast_modes
from .tracking_variants import is_symmetric, lag_frames

__all__ = ["Row", "VideoRecord", "ROWS", "METRICS", "rows_for", "run_row", "fit_rows", "evaluate_rows",
           "summarise", "differences", "point_estimates", "GYRO_NOISE_DEG", "GYRO_BIAS_DEG"]

#: The simulated gyro of the ``"gyro"`` rows: white noise per axis and constant bias, degrees per frame.
GYRO_NOISE_DEG = 1.0
GYRO_BIAS_DEG = 0.5

#: Metrics of a row, each reported as mean over videos with ``<metric>_se``.
METRICS = ("mean_error_deg", "median_error_deg", "mean_log_likelihood", "hdr_50", "hdr_90", "lag_frames")


@dataclass(frozen=True)
class Row:
    """One estimate of the table.

    Attributes
    ----------
    name : str
        Row name in ``results.json`` (``"per-frame"`` for the estimator itself).
    filter : str
        ``"bingham"``, ``"histogram"``, ``"particle"``, ``"gtsam"`` or ``""`` for the per-frame row.
    motion : str
        ``"none"``, ``"gyro"`` or ``"true"``.
    causal : bool
    grid : dict
        Candidates of :func:`orienttrack.filters.fit_settings` (``power`` and the row's own).
    """

    name: str
    filter: str
    motion: str
    causal: bool = True
    grid: dict = field(default_factory=dict)


@dataclass
class VideoRecord:
    """One video's truth, motion inputs and per-frame distributions.

    Attributes
    ----------
    measurements : list of Distributions
    truth : numpy.ndarray of shape (T, 4)
    angular_velocities : numpy.ndarray of shape (T - 1, 3)
        The true body rates (radians per frame).
    gyro : numpy.ndarray of shape (T - 1, 3)
        Simulated gyro rates (:func:`orienttrack.data.gyro_readings`).
    angular_speed : float
        Mean rotation per frame of the generator (radians).
    occluded : numpy.ndarray of shape (T,), bool
    seed : int
    """

    measurements: list
    truth: np.ndarray
    angular_velocities: np.ndarray
    gyro: np.ndarray
    angular_speed: float
    occluded: np.ndarray
    seed: int = 0


def _axis_sigma(speed: float) -> float:
    return float(speed) / math.sqrt(8.0 / math.pi)


#: Every row (for an object without symmetry); :func:`rows_for` picks those that apply.
ROWS = (
    Row("bingham", "bingham", "none", grid={"power": (0.3, 1.0), "noise": (2.0, 3.0, 4.0)}),
    Row("histogram", "histogram", "none", grid={"power": (0.3, 1.0), "noise": (1.5, 3.0)}),
    Row("particle velocity", "particle", "none", grid={"power": (0.3, 1.0), "accel": (0.3, 0.7), "noise": (1.0,)}),
    Row("gtsam fixed-lag", "gtsam", "none", grid={"power": (0.3, 1.0), "noise": (2.0, 3.0), "accel": (0.1,)}),
    Row("histogram smoother", "histogram", "none", causal=False, grid={"power": (0.3, 1.0), "noise": (1.5, 3.0)}),
    Row("bingham gyro", "bingham", "gyro", grid={"power": (0.3, 1.0), "gain": (0.01, 0.03, 0.1)}),
    Row("histogram gyro", "histogram", "gyro", grid={"power": (0.3, 1.0), "gain": (0.01, 0.03)}),
    Row("particle gyro", "particle", "gyro", grid={"power": (0.3, 1.0), "bias_walk": (0.01,)}),
    Row("bingham true", "bingham", "true", grid={"power": (0.3, 1.0), "noise": (0.1, 0.3)}),
    Row("histogram true", "histogram", "true", grid={"power": (0.3, 1.0), "noise": (0.1, 0.3)}),
)


#: Filters whose belief has one mode (with its antipode): not applicable to a symmetric object.
UNIMODAL_FILTERS = ("bingham", "gtsam")


def rows_for(obj, names=None) -> list:
    """The rows that apply to ``obj``: no Bingham or gtsam rows for a symmetric object (one
    mode cannot hold the ``|G|`` equivalent modes). ``names`` restricts them (in the order of
    :data:`ROWS`)."""
    rows = [r for r in ROWS if not (r.filter in UNIMODAL_FILTERS and is_symmetric(obj))]
    if names is None:
        return rows
    by_name = {r.name: r for r in ROWS}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"unknown rows {unknown}; known: {', '.join(by_name)}")
    return [r for r in rows if r.name in names]


def _likelihoods(record, power):
    return [None if z is None else tempered(z, power) for z in record.measurements]


def run_row(row: Row, record: VideoRecord, *, settings, seed: int = 0, symmetry=None, **params) -> list:
    """Run one row over one video with candidate ``params`` (``power`` and the row's grid keys).

    Parameters
    ----------
    row : Row
    record : VideoRecord
    settings : TrackingSettings
        Grid level, particle count, outlier weight.
    seed : int
        Seed of the particle filter.
    symmetry : FiniteSymmetry, optional
        A particle filter's Bingham beliefs are symmetrised over it.

    Returns
    -------
    list of T Distributions
    """
    zs = _likelihoods(record, params["power"])
    sigma = _axis_sigma(record.angular_speed)
    eps = settings.outlier_weight
    if row.filter == "particle":
        if row.motion == "none":
            model = flt.ConstantVelocity(params["accel"] * sigma, sigma=params["noise"] * sigma,
                                         initial_sigma=sigma)
            rates = None
        else:
            noise = math.radians(GYRO_NOISE_DEG) if row.motion == "gyro" else 1e-3
            model = flt.Gyro(noise, bias_sigma=math.radians(1.0) if row.motion == "gyro" else 0.0,
                             bias_walk=math.radians(params.get("bias_walk", 0.0)))
            rates = record.gyro if row.motion == "gyro" else record.angular_velocities
        pf = flt.ParticleFilter(n_particles=settings.n_particles, motion=model, outlier_weight=eps, rng=seed)
        beliefs = [Bingham.fit(b.quats, b.weights) for b in pf.run(zs, rates=rates)]
        if is_symmetric(symmetry):
            beliefs = [symmetrize(b, symmetry) for b in beliefs]
        return beliefs
    if row.filter == "gtsam":
        return FixedLagSmoother(params["noise"] * sigma, params["accel"] * sigma, initial_velocity_sigma=sigma,
                   power=1.0).run(zs)
    if row.filter == "bingham":
        f = flt.BinghamFilter(outlier_weight=eps)
    else:
        f = flt.HistogramFilter(grid=so3_grid(settings.histogram_level), outlier_weight=eps)
    if not row.causal:
        noise = IsotropicBingham(quat.identity(), flt.motion.sigma_to_kappa(params["noise"] * sigma))
        f.noise = noise
        return list(f.smooth(zs))
    if row.motion == "none":
        est, rates = flt.StepEstimator(flt.RandomWalk(params["noise"] * sigma)), None
    elif row.motion == "gyro":
        est = flt.StepEstimator(flt.Gyro(math.radians(GYRO_NOISE_DEG)), gain=params["gain"],
                                state_sigma=math.radians(0.1))
        rates = record.gyro
    else:
        est, rates = flt.StepEstimator(flt.Gyro(math.radians(params["noise"]))), record.angular_velocities
    return flt.run_with_steps(f, zs, est, rates=rates)


def point_estimates(beliefs) -> np.ndarray:
    """Point estimate per belief (T, 4): a particle set's weighted mean rotation (the first
    component's for a symmetrised one), the first component's mode for a mixture of Binghams
    (a symmetrised belief, whose components are copies), any other belief's mode
    (:func:`~.pipeline.fast_modes`)."""
    out = []
    for b in beliefs:
        comp = getattr(b, "components", None)
        base = comp[0] if comp else b
        if hasattr(base, "quats"):
            out.append(quat.average(base.quats, base.weights))
        elif comp and hasattr(base, "exponent_matrix"):
            out.append(base.mode())
        else:
            out.append(fast_modes([b])[0])
    return quat.canonical(np.stack(out))


def _sequence(record: VideoRecord, symmetry):
    return ValidationSequence(record.measurements, record.truth, rates=record.gyro, symmetry=symmetry)


def fit_rows(rows, validation, *, settings, seed: int = 0, symmetry=None, progress=None) -> dict:
    """:func:`orienttrack.filters.fit_settings` for every row on the validation videos.

    Returns
    -------
    dict
        ``row name -> FittedSettings``, and ``"per-frame"`` for the output power of the
        per-frame distributions (no filter settings; ``calibration`` holds its coverage fit).
    """
    log = progress or Progress(False)
    records, seqs = {}, []
    for r in validation:
        s = _sequence(r, symmetry)
        records[id(s)] = r
        seqs.append(s)
    zs = [z for r in validation for z in r.measurements if z is not None]
    truth = np.concatenate([r.truth[[z is not None for z in r.measurements]] for r in validation])
    calib = calibrate_coverage(zs, truth, n_samples=settings.hdr_samples)
    score = float(np.mean(metrics.log_likelihood([calib.apply(z) for z in zs], truth)))
    out = {"per-frame": FittedSettings({}, calib.power, "none", score, calibration=calib)}
    log(f"per-frame: output power {calib.power:g}, uniform part {calib.outlier_weight:g} (validation coverage "
        f"{calib.untempered[0]:.2f}/{calib.untempered[1]:.2f} -> {calib.coverage[0]:.2f}/{calib.coverage[1]:.2f})")
    for row in rows:
        t = time.perf_counter()

        def run(seq, _row=row, **params):
            return run_row(_row, records[id(seq)], settings=settings, seed=seed, symmetry=symmetry, **params)

        n = getattr(settings, "row_candidates", None)
        grid = row.grid if n is None else {k: tuple(v)[:n] for k, v in row.grid.items()}
        out[row.name] = fit_settings(run, seqs, grid, inflations=settings.inflation_candidates,
                                     hdr_samples=settings.hdr_samples)
        f = out[row.name]
        c = f.calibration
        log(f"{row.name}: {f.method} calibration, settings "
            + ", ".join(f"{k} {v:g}" for k, v in f.params.items())
            + f", output power {f.inflation:g}, uniform part {c.outlier_weight:g} (validation coverage "
            + f"{c.untempered[0]:.2f}/{c.untempered[1]:.2f}"
            + f" -> {c.coverage[0]:.2f}/{c.coverage[1]:.2f}; {time.perf_counter() - t:.1f} s on {len(seqs)} videos)")
    return out


def _video_metrics(beliefs, record: VideoRecord, obj, hdr_samples: int, seed: int, modes=None) -> dict:
    m = point_estimates(beliefs) if modes is None else modes
    ev = metrics.evaluate(beliefs, record.truth, symmetry=obj, hdr_samples=hdr_samples, rng=seed, mode=m)
    err = np.degrees(ev.mode_error)
    cov = ev.hdr.coverage if ev.hdr is not None else (np.nan, np.nan)
    return {"mean_error_deg": float(err.mean()), "median_error_deg": float(np.median(err)),
            "mean_log_likelihood": float(np.mean(ev.log_likelihood)), "hdr_50": float(cov[0]),
            "hdr_90": float(cov[1]), "lag_frames": float(lag_frames(m, record.truth, getattr(obj, "symmetry", None))),
            "errors_deg": err, "log_likelihoods": np.asarray(ev.log_likelihood)}


def evaluate_rows(rows, fitted: dict, videos, obj, *, settings, seed: int = 0, progress=None,
                  keep_beliefs: int = 0) -> dict:
    """Run every row over the evaluated videos and measure each video.

    Parameters
    ----------
    rows : sequence of Row
    fitted : dict
        ``row name -> FittedSettings`` (:func:`fit_rows`); each row's beliefs are reported by
        :meth:`~orienttrack.filters.FittedSettings.reported`, and so are the per-frame
        distributions when ``"per-frame"`` is present.
    videos : sequence of VideoRecord
        The evaluated (held-out) videos.
    obj : SyntheticObject
        Symmetry and model points of the metrics.
    settings : TrackingSettings
    seed : int
    progress : Progress, optional
    keep_beliefs : int
        Keep the beliefs of the first ``keep_beliefs`` videos (for figures).

    Returns
    -------
    dict
        ``name -> list of per-video metric dicts`` (``"per-frame"`` first), plus
        ``"_beliefs" -> {name: [beliefs of video 0, ...]}``.
    """
    log = progress or Progress(False)
    symmetry = getattr(obj, "symmetry", None)
    out = {"per-frame": []}
    kept = {"per-frame": []}
    calibrated = fitted.get("per-frame")
    for i, rec in enumerate(videos):
        zs = (rec.measurements if calibrated is None
              else [None if z is None else calibrated.reported(z) for z in rec.measurements])
        out["per-frame"].append(_video_metrics(zs, rec, obj, settings.hdr_samples, seed,
                                               modes=fast_modes(rec.measurements)))
        if i < keep_beliefs:
            kept["per-frame"].append(zs)
    for row in rows:
        f = fitted[row.name]
        t = time.perf_counter()
        res = []
        for i, rec in enumerate(videos):
            beliefs = run_row(row, rec, settings=settings, seed=seed + i, symmetry=symmetry, **f.params)
            modes = point_estimates(beliefs)
            beliefs = [f.reported(b) for b in beliefs]
            res.append(_video_metrics(beliefs, rec, obj, settings.hdr_samples, seed + i, modes=modes))
            if i < keep_beliefs:
                kept.setdefault(row.name, []).append(beliefs)
        out[row.name] = res
        log(f"{row.name}: {len(videos)} videos in {time.perf_counter() - t:.1f} s, mean error "
            f"{np.mean([r['mean_error_deg'] for r in res]):.1f} deg")
    out["_beliefs"] = kept
    return out


def summarise(rows, per_video: dict, fitted: dict) -> list:
    """Rows of ``results.json``: mean over videos and standard error (``<metric>_se``) of :data:`METRICS`.

    The standard error is ``std / sqrt(n)`` over the ``n`` videos (``ddof=1``; 0 for one video).
    Each row also records the settings it ran with (``settings``).
    """
    specs = [Row("per-frame", "", "none")] + list(rows)
    out = []
    for row in specs:
        vids = per_video.get(row.name)
        if not vids:
            continue
        d = {"name": row.name, "causal": bool(row.causal), "motion": row.motion}
        for m in METRICS:
            v = np.array([x[m] for x in vids], dtype=float)
            d[m] = float(np.mean(v))
            d[m + "_se"] = float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else 0.0
        if row.name in fitted:
            d["settings"] = fitted[row.name].as_dict()
        d["videos"] = len(vids)
        out.append(d)
    return out


def differences(summary: list, per_video: dict, metric: str = "mean_error_deg") -> list:
    """Each row against the per-frame row: the mean paired difference over videos and its SE.

    Returns
    -------
    list of dict
        ``{"name", "difference", "se", "exceeds_se"}`` per row (``difference`` = row minus
        per-frame; ``exceeds_se`` when ``|difference| > se``, ``se`` of the paired differences).
    """
    base = np.array([x[metric] for x in per_video["per-frame"]], dtype=float)
    out = []
    for r in summary:
        if r["name"] == "per-frame":
            continue
        v = np.array([x[metric] for x in per_video[r["name"]]], dtype=float)
        d = v - base
        se = float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else float("inf")
        out.append({"name": r["name"], "difference": float(d.mean()), "se": se,
                    "exceeds_se": bool(abs(d.mean()) > se)})
    return out
