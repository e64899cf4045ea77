"""Tests of orienttrack.experiments.reproduce: profiles, options, and (slow) the tiny pipeline."""

import json

import numpy as np
import pytest

from orienttrack import metrics
from orienttrack.experiments import reproduce as R


def test_profiles_group_objects_by_symmetry():
    from orienttrack.data import get_object

    for prof in R.PROFILES.values():
        assert prof.non_symmetric and prof.symmetric
        for name in prof.non_symmetric:
            assert get_object(name).symmetry.order == 1
        for name in prof.symmetric:
            assert getattr(get_object(name).symmetry, "order", None) != 1
    assert R.PROFILES["quick"].expected_minutes <= 10


def test_deviations_list_the_comparison_width_and_the_grid():
    quick = {d[0]: d for d in R.deviations(R.PROFILES["quick"])}
    assert quick["Learned comparison width"][2] == str(R.PROFILES["quick"].comparison_hidden)
    assert "4096" in quick["Learned comparison width"][1]
    assert "so3_grid(1)" in quick["Histogram grid"][2]
    assert "Tempered cosine (Cosine T*)" in quick
    assert "no time budget" in quick["Training stop"][2]
    full = R.PROFILES["full"]
    assert full.seeds == (0, 1, 2) and full.fit_budget_s is None and full.eval_grid_level == 2


def test_method_options_give_every_histogram_method_the_same_grid():
    from orienttrack.experiments.components import get_method

    prof = R.PROFILES["quick"]
    for key in ("histogram_regression", "confusion"):
        assert R.method_options(get_method(key), prof)["grid"].level == prof.eval_grid_level
    assert R.method_options(get_method("comparison"), prof)["hidden"] == prof.comparison_hidden
    assert R.method_options(get_method("bingham_regression"), prof, device="cpu") == {
        "patience": prof.patience, "device": "cpu"}


def test_unknown_profile_is_rejected():
    with pytest.raises(ValueError, match="profile must be one of tiny, quick, full"):
        R.run_reproduce("huge")


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_jobs_must_be_a_positive_int(jobs):
    with pytest.raises(ValueError, match="jobs must be a positive int"):
        R.run_reproduce("tiny", jobs=jobs)


@pytest.mark.slow
def test_tiny_reproduce_does_not_depend_on_jobs(tmp_path, monkeypatch):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    one = R.run_reproduce("tiny", out=tmp_path / "one", progress=False, jobs=1)
    two = R.run_reproduce("tiny", out=tmp_path / "two", progress=False, jobs=2)
    for name, obj in one["objects"].items():
        mine, theirs = obj["seeds"]["0"], two["objects"][name]["seeds"]["0"]
        assert mine["base_estimator"]["test_point_error_median_deg"] == pytest.approx(
            theirs["base_estimator"]["test_point_error_median_deg"], rel=1e-6)
        for key, m in mine["methods"].items():
            assert m["summary"]["mean_log_likelihood"] == pytest.approx(
                theirs["methods"][key]["summary"]["mean_log_likelihood"], rel=1e-5, abs=1e-6)
    assert list(one["tracking"]) == list(two["tracking"]) == ["mug", "block"]


@pytest.mark.slow
def test_tiny_reproduce_writes_the_report(tmp_path, monkeypatch):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    res = R.run_reproduce("tiny", out=tmp_path / "rep", progress=False)
    md = (tmp_path / "rep" / "report.md").read_text()
    for heading in ("Table I", "Confidence filtering (Table III)", "Calibration of highest-density regions",
                    "Filters on videos", "Comparison with the paper's claims"):
        assert heading in md
    data = json.loads((tmp_path / "rep" / "results.json").read_text())
    assert set(data["objects"]) == {"mug", "block"}
    for obj in data["objects"].values():
        for m in obj["seeds"]["0"]["methods"].values():
            assert m["summary"]["stopped_by"] in ("patience", "epochs", "budget", "closed_form")
            assert m["summary"]["mean_log_likelihood_unclipped"] <= m["summary"]["mean_log_likelihood"] + 1e-9
    assert "Where this run departs from the paper" in md and "How each fit stopped" in md
    assert "Ablation: is Bingham Regression under-trained?" in md and "object by object" in md
    assert data["objects"]["mug"]["seeds"]["0"]["ablations"]["bingham_regression_long"]["stopped_by"] in (
        "patience", "epochs")
    assert np.isclose(data["grouped"]["mean_log_likelihood"]["All"]["uniform"], metrics.LOG_UNIFORM_DENSITY)
    assert res["profile"] == "tiny"
    assert (tmp_path / "rep" / "figures" / "loglik.png").exists()
