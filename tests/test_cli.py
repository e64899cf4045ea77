"""Tests of the orienttrack command (orienttrack.cli) and python -m orienttrack."""

import json
import subprocess
import sys

import pytest

from orienttrack import cli
from orienttrack.experiments.components import MissingComponentError


def test_parser_has_the_commands():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"demo", "reproduce", "track", "data"} <= set(sub.choices)
    args = parser.parse_args(["reproduce", "--quick", "--out", "x"])
    assert args.quick and args.out == "x"
    with pytest.raises(SystemExit):
        parser.parse_args(["reproduce", "--quick", "--tiny"])
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--frames", "0"])


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 2
    assert "demo" in capsys.readouterr().out


def test_missing_component_is_a_clear_error(monkeypatch, capsys):
    from orienttrack.experiments import demo

    def missing(**kwargs):
        raise MissingComponentError("orienttrack demo needs orienttrack.filters.x:Y, which is missing")

    monkeypatch.setattr(demo, "run_demo", missing)
    assert cli.main(["demo", "--tiny"]) == 2
    assert "orienttrack: error: orienttrack demo needs orienttrack.filters.x:Y" in capsys.readouterr().err


def test_python_dash_m_runs_the_command():
    out = subprocess.run([sys.executable, "-m", "orienttrack", "--help"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0
    assert "reproduce" in out.stdout and "track" in out.stdout


def test_tiny_demo_writes_outputs_and_prints_the_table(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "demo"
    assert cli.main(["demo", "--tiny", "--frames", "5", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "| object | estimate | mean err (deg)" in printed
    assert "| box | bingham_regression |" in printed and "| block | comparison |" in printed
    for name in ("heatmap-box.png", "heatmap-block.png", "tracking-box.png", "tracking-block.png"):
        assert (out / "figures" / name).stat().st_size > 0
    res = json.loads((out / "results.json").read_text())
    assert res["tiny"] and res["frames"] == 5
    assert set(res["objects"]["block"]["summary"]) >= {"per-frame", "bingham", "histogram", "particle"}
    assert "Tiny run" in (out / "report.md").read_text()


@pytest.mark.slow
def test_full_demo_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    res = cli.main(["demo", "--out", str(tmp_path / "demo"), "--quiet"])
    assert res == 0
    data = json.loads((tmp_path / "demo" / "results.json").read_text())
    assert data["frames"] == 60 and not data["tiny"]


@pytest.mark.slow
def test_tiny_track_command(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "track"
    assert cli.main(["track", "--object", "block", "--tiny", "--out", str(out), "--quiet"]) == 0
    assert "| block | comparison |" in capsys.readouterr().out
    assert (out / "figures" / "tracking-block.png").exists()
