"""Tests of orienttrack.experiments.report: markdown tables, best-entry marking, JSON."""

import json
import math

import numpy as np
import pytest

from orienttrack.experiments.report import Report, markdown_table, score_table, to_jsonable, write_json


def test_markdown_table_formats_cells():
    t = markdown_table(["a", "b", "c", "d"], [["x", 1, 2.345, None], ["y", np.int64(3), np.float32(0.5), math.nan]])
    lines = t.strip().split("\n")
    assert lines[0] == "| a | b | c | d |"
    assert lines[1] == "|---|---|---|---|"
    assert lines[2] == "| x | 1 | 2.35 | - |"
    assert lines[3] == "| y | 3 | 0.50 | - |"
    with pytest.raises(ValueError, match=r"rows\[0\] has 1 cells, expected 2"):
        markdown_table(["a", "b"], [["x"]])


def test_score_table_marks_best_and_second_per_row():
    t = score_table(["r1", "r2"], ["A", "B", "C"], [[1.0, 3.0, 2.0], [np.nan, -1.0, -1.0]], corner="obj")
    lines = t.strip().split("\n")
    assert lines[0] == "| obj | A | B | C |"
    assert lines[2] == "| r1 | 1.00 | **3.00** | *2.00* |"
    # ties share the bold; NaN is never ranked
    assert lines[3] == "| r2 | - | **-1.00** | **-1.00** |"
    t_min = score_table(["r"], ["A", "B"], [[1.0, 2.0]], best="min")
    assert "**1.00**" in t_min and "*2.00*" in t_min
    with pytest.raises(ValueError, match=r"values must have shape \(1, 2\)"):
        score_table(["r"], ["A", "B"], [[1.0]])
    with pytest.raises(ValueError, match="best must be"):
        score_table(["r"], ["A"], [[1.0]], best="top")


def test_to_jsonable_handles_numpy_and_nan(tmp_path):
    class Row:
        def as_dict(self):
            return {"x": np.float64(1.5)}

    obj = {"a": np.arange(3), "b": np.float32(np.inf), 3: (np.bool_(True), math.nan), "r": Row(),
           "p": tmp_path}
    out = to_jsonable(obj)
    assert out == {"a": [0, 1, 2], "b": None, "3": [True, None], "r": {"x": 1.5}, "p": str(tmp_path)}
    path = write_json(tmp_path / "sub" / "r.json", obj)
    assert json.loads(path.read_text())["a"] == [0, 1, 2]
    with pytest.raises(TypeError, match="cannot write object to JSON"):
        to_jsonable(object())


def test_report_writes_markdown_and_json(tmp_path):
    rep = Report(tmp_path / "out", "Title")
    rep.heading("Section")
    rep.text("Some text.")
    rep.table(markdown_table(["a"], [[1.0]]), caption="cap")
    fig = rep.figure_dir / "f.png"
    fig.write_bytes(b"")
    rep.figure(fig, "a figure")
    rep.results = {"x": np.float64(2.0)}
    path = rep.write()
    md = path.read_text()
    assert md.startswith("# Title\n")
    assert "## Section" in md and "*cap*" in md and "![a figure](figures/f.png)" in md
    assert json.loads((tmp_path / "out" / "results.json").read_text()) == {"x": 2.0}
    with pytest.raises(ValueError, match="level must be an integer"):
        rep.heading("x", level=0)
