"""Multi-video tracking rows on simulated measurements (no rendering, no training)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from orienttrack import quaternion as quat
from orienttrack.data import gyro_readings, get_object
from orienttrack.distributions import IsotropicBingham
from orienttrack.experiments import tracking_rows as R
from orienttrack.experiments.tracking_settings import TrackingSettings
from orienttrack.filters import settings as settings_module
from orienttrack.trajectory import random_trajectory

SETTINGS = TrackingSettings(histogram_level=1, n_particles=300, hdr_samples=40, inflation_candidates=(0.5, 1.0))


def _record(n_frames=30, seed=0, sigma_deg=10.0):
    rng = np.random.default_rng(seed)
    traj = random_trajectory(n_frames, rng, angular_speed=0.05)
    s = math.radians(sigma_deg)
    means = quat.multiply(traj.quaternions, quat.from_rotvec(s * rng.standard_normal((n_frames, 3))))
    meas = [IsotropicBingham(m, 2.0 / s**2) for m in means]
    gyro = gyro_readings(traj.angular_velocities, seed=seed)
    return R.VideoRecord(meas, traj.quaternions, traj.angular_velocities, gyro.rates, 0.05,
                         np.zeros(n_frames, bool), seed)


OBJ = SimpleNamespace(name="sim", symmetry=None, model_points=np.random.default_rng(0).normal(size=(20, 3)) * 0.05)


def test_rows_for_leaves_bingham_out_for_a_symmetric_object():
    assert [r.name for r in R.rows_for(get_object("block"))] == [r.name for r in R.ROWS
                                                             if r.filter not in ("bingham", "gtsam")]
    assert [r.name for r in R.rows_for(OBJ, ["bingham gyro", "bingham"])] == ["bingham", "bingham gyro"]
    with pytest.raises(ValueError, match="unknown rows"):
        R.rows_for(OBJ, ["nosuch"])


@pytest.mark.parametrize("name", [r.name for r in R.ROWS])
def test_every_row_runs_and_returns_one_belief_per_frame(name):
    row = {r.name: r for r in R.ROWS}[name]
    rec = _record(12)
    params = {k: v[0] for k, v in row.grid.items()}
    beliefs = R.run_row(row, rec, settings=SETTINGS, **params)
    assert len(beliefs) == 12
    assert R.point_estimates(beliefs).shape == (12, 4)


def test_gyro_and_true_motion_beat_the_per_frame_error():
    val, test = [_record(40, seed=s) for s in (1, 2)], [_record(40, seed=s) for s in (3, 4, 5)]
    rows = R.rows_for(OBJ, ["bingham", "bingham gyro", "bingham true"])
    fitted = R.fit_rows(rows, val, settings=SETTINGS)
    per_video = R.evaluate_rows(rows, fitted, test, OBJ, settings=SETTINGS, keep_beliefs=1)
    kept = per_video.pop("_beliefs")
    assert set(kept) == {"per-frame", "bingham", "bingham gyro", "bingham true"}
    summary = R.summarise(rows, per_video, fitted)
    by = {r["name"]: r for r in summary}
    assert [r["name"] for r in summary] == ["per-frame", "bingham", "bingham gyro", "bingham true"]
    for r in summary:
        for m in R.METRICS:
            assert np.isfinite(r[m]) and r[m + "_se"] >= 0
        assert r["videos"] == 3 and isinstance(r["causal"], bool)
    assert by["bingham true"]["mean_error_deg"] < 0.7 * by["per-frame"]["mean_error_deg"]
    assert by["bingham gyro"]["mean_error_deg"] < 0.8 * by["per-frame"]["mean_error_deg"]
    assert by["bingham gyro"]["motion"] == "gyro" and by["per-frame"]["motion"] == "none"
    diffs = {d["name"]: d for d in R.differences(summary, per_video)}
    assert diffs["bingham true"]["difference"] < 0 and diffs["bingham true"]["exceeds_se"]
    # the standard error is that of the mean over videos
    v = np.array([x["mean_error_deg"] for x in per_video["bingham"]])
    assert by["bingham"]["mean_error_deg_se"] == pytest.approx(v.std(ddof=1) / math.sqrt(3))


def test_fit_rows_runs_each_candidate_once_per_video(monkeypatch):
    # fit_settings's coverage calibration of the chosen candidate reuses the beliefs of its
    # scored runs, so no (video, settings) pair reaches the filter twice
    val = [_record(20, seed=s) for s in (1, 2)]
    rows = R.rows_for(OBJ, ["bingham"])
    calls = []
    real = R.run_row

    def counting(row, record, **kwargs):
        calls.append((id(record), tuple(sorted((k, float(v)) for k, v in kwargs.items() if k not in
                                               ("settings", "seed", "symmetry")))))
        return real(row, record, **kwargs)

    monkeypatch.setattr(R, "run_row", counting)
    fitted = R.fit_rows(rows, val, settings=SETTINGS)
    assert len(calls) == len(set(calls)) >= 2 * len(rows[0].grid["power"])
    monkeypatch.setattr(settings_module, "KEPT_BELIEFS", 0)  # nothing kept: the same settings, from repeated runs
    calls.clear()
    again = R.fit_rows(rows, val, settings=SETTINGS)
    assert len(calls) > len(set(calls))
    assert again["bingham"].params == fitted["bingham"].params
    assert again["bingham"].inflation == fitted["bingham"].inflation
