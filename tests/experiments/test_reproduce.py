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


U = metrics.LOG_UNIFORM_DENSITY
# keys: uniform conf reg comp cosine cosine_tempered fixed mix dropout reg_iso reg_full
NONSYM = [U, 0.0, 0.5, 1.5, -1.0, 3.0, 1.0, 0.8, 0.2, 2.5, 2.4]
SYM = [U, -1.0, -0.5, 1.0, -1.5, 2.0, -4.0, -3.0, -5.0, -6.0, -5.5]


def test_claims_verdicts_follow_the_numbers():
    rows = [FilterRow(None, 0.0, 100, 0.0, {"angle_deg": 30.0}), FilterRow(10.0, 1.0, 50, 0.5, {"angle_deg": 20.0}),
            FilterRow(100.0, 10.0, 2, 0.98, {"angle_deg": 90.0})]  # too few kept: not compared
    claims = {c["id"]: c for c in R._claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): rows},
                                            list(PAPER_METHODS))}
    # the uniform claim is true by construction: listed, not counted
    assert claims["uniform"]["verdict"] == "by construction" and claims["uniform"]["counted"] is False
    # the tempered cosine (an addition) is best in both rows but never ranked
    assert claims["bingham_nonsym"]["verdict"] == "agrees"
    assert claims["comparison_sym"]["verdict"] == "agrees"
    assert claims["comparison_all"]["verdict"] == "agrees"  # (1.5 + 1.0) / 2 beats (2.5 - 6) / 2
    assert claims["learned_vs_fixed"]["verdict"] == "agrees"  # 2.5 - 1.0 >= 0.3
    assert claims["bingham_family"]["verdict"] == "agrees"
    assert claims["comparison_vs_confusion"]["verdict"] == "agrees"
    assert claims["comparison_vs_cosine"]["verdict"] == "agrees"
    assert claims["sym_lower"]["verdict"] == "agrees"
    assert "Dropout" in claims["below_uniform"]["here"] and claims["below_uniform"]["verdict"] == "agrees"
    assert claims["comparison_vs_regression"]["verdict"] == "agrees"
    assert claims["thresholds"]["verdict"] == "agrees" and "30.0 -> 20.0" in claims["thresholds"]["here"]
    assert all(c["every_seed"] is None for c in claims.values())  # one seed
    assert "not counted" in R._claims_tally(list(claims.values()))
    # the reverse ordering differs
    claims2 = {c["id"]: c for c in R._claims(_tables(SYM, NONSYM), {}, list(PAPER_METHODS))}
    assert claims2["bingham_nonsym"]["verdict"] == "differs"
    assert claims2["sym_lower"]["verdict"] == "differs"
    assert claims2["learned_vs_fixed"]["verdict"] == "differs"


def test_learned_vs_fixed_needs_the_margin():
    nonsym = list(NONSYM)
    nonsym[9] = nonsym[6] + 0.2  # better than fixed by less than 0.3 nats
    claims = {c["id"]: c for c in R._claims(_tables(nonsym, SYM), {}, list(PAPER_METHODS))}
    assert claims["learned_vs_fixed"]["verdict"].startswith("partly")


def test_threshold_verdict_needs_a_monotone_curve():
    def rows(errs):
        n = 100
        return [FilterRow(None if i == 0 else float(i), float(i), n - 10 * i, 0.1 * i, {"angle_deg": e})
                for i, e in enumerate(errs)]

    falling = rows([30.0, 25.0, 25.5, 20.0])  # one rise of 0.5 deg: within the 1-degree tolerance
    bumpy = rows([30.0, 20.0, 28.0, 19.0])  # first > last, but a rise of 8 deg
    claims = {c["id"]: c for c in R._claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): falling},
                                            list(PAPER_METHODS))}
    assert claims["thresholds"]["verdict"] == "agrees"
    claims = {c["id"]: c for c in R._claims(_tables(NONSYM, SYM), {("comparison", "symmetric"): falling,
                                                                    ("comparison", "non-symmetric"): bumpy},
                                            list(PAPER_METHODS))}
    assert claims["thresholds"]["verdict"] == "partly" and "not monotone" in claims["thresholds"]["here"]
    assert R._monotone([3.0, 3.9, 2.0], 1.0) and not R._monotone([3.0, 4.1, 2.0], 1.0)
    assert not R._monotone([3.0, 3.0], 1.0)  # flat is not falling


def test_orderings_are_checked_in_every_seed():
    good, bad = _tables(NONSYM, SYM)["loglik_grouped"], _tables(SYM, NONSYM)["loglik_grouped"]
    claims = {c["id"]: c for c in R._claims({"loglik_grouped": good}, {}, list(PAPER_METHODS), [good, good, bad])}
    assert claims["learned_vs_fixed"]["every_seed"] is False and "2 of 3 seeds" in claims["learned_vs_fixed"]["here"]
    claims = {c["id"]: c for c in R._claims({"loglik_grouped": good}, {}, list(PAPER_METHODS), [good, good])}
    assert claims["comparison_sym"]["every_seed"] is True and "every seed" in claims["comparison_sym"]["here"]


def test_mean_and_standard_error_over_seeds():
    tables = [{"All": {"a": 1.0}}, {"All": {"a": 2.0}}, {"All": {"a": 4.0}}]
    mean, se = R._mean_se(tables)
    assert mean["All"]["a"] == pytest.approx(7 / 3)
    assert se["All"]["a"] == pytest.approx(np.std([1.0, 2.0, 4.0], ddof=1) / np.sqrt(3))
    mean1, se1 = R._mean_se(tables[:1])
    assert mean1["All"]["a"] == 1.0 and np.isnan(se1["All"]["a"])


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
