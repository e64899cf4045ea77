"""Tests of orienttrack.experiments.reproduce: profiles, claims logic, and (slow) the tiny pipeline."""

import json

import numpy as np
import pytest

from orienttrack import metrics
from orienttrack.experiments import reproduce as R
from orienttrack.experiments.components import PAPER_METHODS
from orienttrack.metrics import FilterRow


def test_profiles_group_objects_by_symmetry():
    from orienttrack.data import get_object

    for prof in R.PROFILES.values():
        assert prof.non_symmetric and prof.symmetric
        for name in prof.non_symmetric:
            assert get_object(name).symmetry.order == 1
        for name in prof.symmetric:
            assert getattr(get_object(name).symmetry, "order", None) != 1
    assert R.PROFILES["quick"].expected_minutes <= 10


def _tables(nonsym, sym):
    keys = [m.key for m in PAPER_METHODS]
    ll = {"Non-Symmetric": dict(zip(keys, nonsym)), "Symmetric": dict(zip(keys, sym))}
    ll["All"] = {k: (ll["Non-Symmetric"][k] + ll["Symmetric"][k]) / 2 for k in keys}
    return {"loglik_grouped": ll}


def test_claims_verdicts_follow_the_numbers():
    u = metrics.LOG_UNIFORM_DENSITY
    # keys: uniform conf reg comp cosine fixed mix dropout reg_iso reg_full
    nonsym = [u, 0.0, 0.5, 1.5, -1.0, 1.0, 0.8, 0.2, 2.5, 2.4]
    sym = [u, -1.0, -0.5, 1.0, -1.5, -4.0, -3.0, -5.0, -6.0, -5.5]
    rows = [FilterRow(None, 0.0, 100, 0.0, {"angle_deg": 30.0}), FilterRow(10.0, 1.0, 50, 0.5, {"angle_deg": 20.0}),
            FilterRow(100.0, 10.0, 2, 0.98, {"angle_deg": 90.0})]  # too few kept: not compared
    claims = {c["id"]: c for c in R._claims(_tables(nonsym, sym), {("comparison", "symmetric"): rows},
                                            list(PAPER_METHODS))}
    assert claims["uniform"]["verdict"] == "agrees"
    assert claims["bingham_nonsym"]["verdict"] == "agrees"
    assert claims["comparison_sym"]["verdict"] == "agrees"
    assert claims["comparison_all"]["verdict"] == "agrees"  # (1.5 + 1.0) / 2 beats (2.5 - 6) / 2
    assert claims["sym_lower"]["verdict"] == "agrees"
    assert "Dropout" in claims["below_uniform"]["here"] and claims["below_uniform"]["verdict"] == "agrees"
    assert claims["comparison_vs_regression"]["verdict"] == "agrees"
    assert claims["thresholds"]["verdict"] == "agrees" and "30.0 -> 20.0" in claims["thresholds"]["here"]
    # the reverse ordering differs
    claims2 = {c["id"]: c for c in R._claims(_tables(sym, nonsym), {}, list(PAPER_METHODS))}
    assert claims2["bingham_nonsym"]["verdict"] == "differs"
    assert claims2["sym_lower"]["verdict"] == "differs"


def test_unknown_profile_is_rejected():
    with pytest.raises(ValueError, match="profile must be one of tiny, quick, full"):
        R.run_reproduce("huge")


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
    assert np.isclose(data["grouped"]["mean_log_likelihood"]["All"]["uniform"], metrics.LOG_UNIFORM_DENSITY)
    assert res["profile"] == "tiny"
    assert (tmp_path / "rep" / "figures" / "loglik.png").exists()
