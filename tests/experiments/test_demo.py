"""Tests of orienttrack.experiments.demo: a tiny run (seconds; its numbers mean nothing) and its report."""

import json

import pytest

from orienttrack.experiments import demo
from orienttrack.experiments import tracking_rows as R


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    mp = pytest.MonkeyPatch()
    mp.setenv("ORIENTTRACK_CACHE", str(root / "cache"))
    try:
        res = demo.run_demo(out=root / "out", tiny=True, progress=False, frames=6)
    finally:
        mp.undo()
    return root / "out", res


def test_demo_sizes():
    full, tiny = demo.demo_size(False), demo.demo_size(True)
    assert (full.frames, tiny.frames) == (60, 8)
    assert demo.DEMO_VIDEOS[0] >= 3
    assert set(demo.DEMO_ROWS["box"]) <= {r.name for r in R.ROWS}
    assert not any(name.startswith("bingham") for name in demo.DEMO_ROWS["block"])
    # no wall-clock budget: the per-frame estimators stop on convergence or their maximum of epochs
    assert full.fit_budget_s is None and full.base.time_budget_s is None
    assert full.fit_options["comparison"]["hidden"] == demo.DEMO_COMPARISON_HIDDEN


def test_tiny_demo_reports_every_row_with_standard_errors(tiny_demo):
    out, res = tiny_demo
    assert res["videos"] == demo.DEMO_VIDEOS[1] and res["frames"] == 6
    for obj in ("box", "block"):
        rows = res["objects"][obj]["rows"]
        assert [r["name"] for r in rows] == ["per-frame", *demo.DEMO_ROWS[obj]]
        for r in rows:
            for m in R.METRICS:
                assert m in r and m + "_se" in r
            assert r["motion"] in ("none", "gyro", "true")
        assert {d["name"] for d in res["objects"][obj]["differences"]} == set(demo.DEMO_ROWS[obj])
        info = res["objects"][obj]["base_estimator"]
        # the per-frame fit's validation curve is recorded, one value per epoch run
        assert len(info["fit_val_log_likelihood"]) == info["fit"]["epochs"] >= 1
        assert info["cpu_time_s"] > 0
    assert res["objects"]["block"]["base_estimator"]["fit_options"] == {"hidden": demo.DEMO_COMPARISON_HIDDEN}
    saved = json.loads((out / "results.json").read_text())
    assert saved["objects"]["box"]["rows"][0]["name"] == "per-frame"
    text = (out / "report.md").read_text()
    assert "Tiny run" in text and "standard error" in text and "Paired differences" in text
    for name in ("beliefs-box.png", "beliefs-block.png", "tracking-box.png", "tracking-block.png"):
        assert (out / "figures" / name).stat().st_size > 0


def test_objects_side_by_side_give_the_results_of_one_after_the_other(tiny_demo, tmp_path, monkeypatch):
    # the fixture ran the two objects in two worker processes (the default); in this process,
    # one after the other, on the same cache, every row comes out the same
    out, res = tiny_demo
    assert res["jobs"] == 2
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(out.parent / "cache"))
    again = demo.run_demo(out=tmp_path / "out", tiny=True, progress=False, frames=6, jobs=1)
    assert again["jobs"] == 1
    for obj in ("box", "block"):
        assert again["objects"][obj]["rows"] == res["objects"][obj]["rows"]
        assert again["objects"][obj]["differences"] == res["objects"][obj]["differences"]


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_bad_jobs_are_refused(jobs, tmp_path):
    with pytest.raises(ValueError, match="jobs"):
        demo.run_demo(out=tmp_path / "out", tiny=True, progress=False, jobs=jobs)
