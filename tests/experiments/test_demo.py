"""Tests of orienttrack.experiments.demo: a tiny run (seconds; its numbers mean nothing) and its report text."""

import json

import numpy as np
import pytest

from orienttrack.experiments import demo
from orienttrack.experiments import tracking as T


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    mp = pytest.MonkeyPatch()
    mp.setenv("ORIENTTRACK_CACHE", str(root / "cache"))
    try:
        res = demo.run_demo(out=root / "out", tiny=True, progress=False)
    finally:
        mp.undo()
    return root / "out", res


def test_demo_sizes_have_a_separate_validation_video():
    full, tiny = demo.demo_size(False), demo.demo_size(True)
    assert (full.frames, full.validation_frames) == (60, 60)
    assert (tiny.frames, tiny.validation_frames) == (8, 8)
    assert T.VALIDATION_SEED_OFFSET != T.VIDEO_SEED_OFFSET


def test_tiny_demo_reports_every_variant_with_validated_settings(tiny_demo):
    out, res = tiny_demo
    size = demo.demo_size(True)
    box, block = res["objects"]["box"]["summary"], res["objects"]["block"]["summary"]
    expected = ["per-frame", "bingham", "histogram", "particle", "histogram smoother", "bingham known motion",
                "histogram known motion"]
    assert list(box) == expected and list(block) == expected
    # the Bingham filter does not apply to the D4 block: a reason, no numbers
    assert block["bingham"] == {"not_applicable": T.BINGHAM_NOT_APPLICABLE}
    assert block["bingham known motion"] == {"not_applicable": T.BINGHAM_NOT_APPLICABLE}
    for summary in (box, block):
        for name, s in summary.items():
            if name == "per-frame" or "not_applicable" in s:
                continue
            assert s["likelihood_power"] in size.settings.power_candidates
            assert s["noise_scale"] in size.settings.noise_scale_candidates
            assert np.isfinite(s["mean_mode_error_deg"])
    saved = json.loads((out / "results.json").read_text())
    assert saved["validation_frames"] == 8
    text = (out / "report.md").read_text()
    assert "validation video of another seed" in text and "histogram smoother (offline)" in text
    assert "bingham filter: n/a (symmetric object)" in text and "Measured here:" in text


def test_evidence_text_lists_correlation_and_lags():
    from types import SimpleNamespace

    fake = SimpleNamespace(object_name="box", labels={"bingham": "bingham filter"},
                           summary=lambda: {"per-frame": {"error_correlation_5": 0.5, "lag_frames": 0},
                                            "bingham": {"lag_frames": 7},
                                            "histogram": {"not_applicable": "n/a"}})
    assert demo.evidence_text([fake]) == ("Measured here: box: per-frame error correlation between frames 5 apart "
                                          "0.50; lag in frames: bingham filter 7.")
