"""Tests of the orienttrack command (orienttrack.cli) and python -m orienttrack."""

import json
import subprocess
import sys

import pytest

from orienttrack import cli
from orienttrack.errors import MissingDependencyError


def test_parser_has_the_commands():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"demo", "reproduce", "track", "data"} <= set(sub.choices)
    args = parser.parse_args(["reproduce", "--quick", "--out", "x"])
    assert args.quick and args.out == "x" and args.jobs == 2
    assert parser.parse_args(["reproduce", "--jobs", "1"]).jobs == 1
    with pytest.raises(SystemExit):
        parser.parse_args(["reproduce", "--quick", "--tiny"])
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--frames", "0"])


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 2
    assert "demo" in capsys.readouterr().out


def test_missing_dependency_is_a_clear_error(monkeypatch, capsys):
    from orienttrack.experiments import demo

    def missing(**kwargs):
        raise MissingDependencyError("torch", "orienttrack demo")

    monkeypatch.setattr(demo, "run_demo", missing)
    assert cli.main(["demo", "--tiny"]) == 2
    assert ("orienttrack: error: orienttrack demo needs torch, which is not installed (pip install torch)"
            in capsys.readouterr().err)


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
    assert "| object | estimate | causal | motion | mean err (deg)" in printed
    assert "| box | per-frame |" in printed and "| block | per-frame |" in printed
    for name in ("beliefs-box.png", "beliefs-block.png", "tracking-box.png", "tracking-block.png"):
        assert (out / "figures" / name).stat().st_size > 0
    res = json.loads((out / "results.json").read_text())
    assert res["tiny"] and res["frames"] == 5
    assert [r["name"] for r in res["objects"]["block"]["rows"]][:2] == ["per-frame", "histogram"]
    assert "Tiny run" in (out / "report.md").read_text()


@pytest.mark.slow
def test_full_demo_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    res = cli.main(["demo", "--out", str(tmp_path / "demo"), "--quiet"])
    assert res == 0
    data = json.loads((tmp_path / "demo" / "results.json").read_text())
    assert data["frames"] == 60 and not data["tiny"] and data["videos"] >= 3


def test_tiny_track_command_writes_the_rows(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "track"
    assert cli.main(["track", "--object", "box", "--tiny", "--videos", "2", "--validation-videos", "2",
                     "--frames", "5", "--filters", "bingham", "--seed", "3", "--out", str(out), "--quiet"]) == 0
    assert "| box | per-frame |" in capsys.readouterr().out
    res = json.loads((out / "results.json").read_text())
    assert [r["name"] for r in res["rows"]] == ["per-frame", "bingham", "bingham gyro", "bingham true"]
    keys = {"name", "causal", "motion"} | {m for m in ("mean_error_deg", "median_error_deg", "mean_log_likelihood",
                                                         "hdr_50", "hdr_90", "lag_frames")}
    for r in res["rows"]:
        assert keys <= set(r) and all(k + "_se" in r for k in keys - {"name", "causal", "motion"})
    assert res["videos"] == 2 and res["frames"] == 5 and res["seed"] == 3
    assert (out / "figures" / "beliefs-box.png").exists() and (out / "figures" / "tracking-box.png").exists()


# ------------------------------------------------------------ bad arguments
_BAD_ARGUMENTS = [
    # track
    (["track", "--object", "nosuch"], "--object: invalid choice: 'nosuch'"),
    (["track", "--method", "nosuch"], "--method: invalid choice: 'nosuch'"),
    (["track", "--filters", "nosuch"], "--filters: invalid choice: 'nosuch'"),
    (["track", "--filters", "bingham", "nosuch"], "--filters: invalid choice: 'nosuch'"),
    (["track", "--frames", "1"], "--frames: expected an integer >= 2, got 1"),
    (["track", "--frames", "-3"], "--frames: expected an integer >= 2"),
    (["track", "--videos", "0"], "--videos: expected an integer from 1 to 100, got 0"),
    (["track", "--videos", "101"], "--videos: expected an integer from 1 to 100, got 101"),
    (["track", "--validation-videos", "x"], "--validation-videos: expected an integer, got 'x'"),
    (["track", "--frames", "ten"], "--frames: expected an integer, got 'ten'"),
    (["track", "--seed", "-1"], "--seed: expected an integer from 0"),
    (["track", "--seed", "1.5"], "--seed: expected an integer"),
    (["track", "--threads", "0"], "--threads: expected an integer >= 1"),
    (["track", "--out", "{file}"], "exists and is not a folder"),
    (["track", "--out", "{file}/sub"], "is not a folder"),
    (["track", "--tiny", "--bogus"], "unrecognized arguments: --bogus"),
    # demo
    (["demo", "--frames", "0"], "--frames: expected an integer >= 1"),
    (["demo", "--frames", "abc"], "--frames: expected an integer"),
    (["demo", "--out", "{file}"], "exists and is not a folder"),
    (["demo", "--seed", "-1"], "--seed"),
    (["demo", "--threads", "x"], "--threads"),
    # reproduce
    (["reproduce", "--objects", "nosuch"], "--objects: invalid choice: 'nosuch'"),
    (["reproduce", "--objects", "box", "nosuch"], "--objects: invalid choice: 'nosuch'"),
    (["reproduce", "--quick", "--tiny"], "not allowed with argument"),
    (["reproduce", "--out", "{file}"], "exists and is not a folder"),
    (["reproduce", "--seed", "x"], "--seed"),
    (["reproduce", "--threads", "-1"], "--threads"),
    (["reproduce", "--seeds", "0"], "--seeds: expected an integer from 1 to 20"),
    (["reproduce", "--device", "tpu"], "--device: must be cpu, cuda or cuda:N"),
    (["reproduce", "--jobs", "0"], "--jobs"),
    # data
    (["data", "generate", "nosuch"], "unknown object 'nosuch'"),
    (["data", "generate", "mug", "--n", "-5"], "--n: expected an integer >= 1, got -5"),
    (["data", "generate", "mug", "--n", "0"], "--n: expected an integer >= 1"),
    (["data", "generate", "mug", "--size", "0"], "--size: expected an integer from 8 to 2048, got 0"),
    (["data", "generate", "mug", "--size", "7"], "--size"),
    (["data", "generate", "mug", "--size", "100000"], "--size"),
    (["data", "generate", "mug", "--grid-level", "99"], "--grid-level: expected an integer from 0 to 6"),
    (["data", "generate", "mug", "--grid-level", "-1"], "--grid-level"),
    (["data", "generate", "mug", "--kind", "grid", "--grid-level", "6"], "--grid-level must be from 0 to 5 for the so3"),
    (["data", "generate", "mug", "--orientations", "stratified", "--grid-level", "6"], "from 0 to 5 for the so3"),
    (["data", "generate", "mug", "--grid", "nosuch"], "--grid: invalid choice"),
    (["data", "generate", "mug", "--kind", "nosuch"], "--kind: invalid choice"),
    (["data", "generate", "mug", "--frames", "0"], "--frames"),
    (["data", "generate", "mug", "--occlusions", "-1"], "--occlusions: expected an integer >= 0"),
    (["data", "generate", "mug", "--orientations", "nosuch"], "--orientations: invalid choice"),
    (["data", "generate", "mug", "--backend", "nosuch"], "--backend: invalid choice"),
    (["data", "generate", "mug", "--seed", "-1"], "--seed"),
    (["data", "generate"], "the following arguments are required: object"),
    (["data", "clear", "--kind", "nosuch"], "--kind: invalid choice"),
    (["data", "clear", "--object", "nosuch"], "--object: invalid choice"),
    (["data"], "the following arguments are required"),
    (["nosuch"], "invalid choice: 'nosuch'"),
]


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    """Make every command's work fail loudly, so a test shows nothing started."""
    from orienttrack import data
    from orienttrack.experiments import demo, reproduce, tracking

    def started(*args, **kwargs):
        raise AssertionError("work started before the arguments were validated")

    for module, name in [(demo, "run_demo"), (reproduce, "run_reproduce"), (tracking, "run_track"),
                         (data, "make_dataset"), (data, "make_video"), (data, "render_grid")]:
        monkeypatch.setattr(module, name, started)
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(tmp_path / "cache"))
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    return blocker


@pytest.mark.parametrize("argv, message", _BAD_ARGUMENTS, ids=lambda a: " ".join(a) if isinstance(a, list) else "")
def test_bad_arguments_give_one_line_and_exit_2_before_any_work(no_work, capsys, argv, message):
    argv = [a.replace("{file}", str(no_work)) for a in argv]
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert "error:" in err and message in err, err


@pytest.mark.parametrize("argv", [["track", "--tiny"], ["demo", "--tiny"], ["reproduce", "--tiny"],
                                  ["data", "generate", "mug", "--n", "2"]])
def test_unwritable_cache_is_a_usage_error(no_work, capsys, monkeypatch, argv):
    monkeypatch.setenv("ORIENTTRACK_CACHE", str(no_work / "sub"))
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot write the data cache (ORIENTTRACK_CACHE=" in err, err
    if argv[0] != "data":  # --no-cache needs no cache folder: the work starts
        with pytest.raises(AssertionError, match="work started"):
            cli.main(argv + ["--no-cache"])


def test_bad_arguments_through_python_dash_m(tmp_path):
    env = {**__import__("os").environ, "ORIENTTRACK_CACHE": str(tmp_path / "c")}
    for argv in (["track", "--filters", "nosuch"], ["data", "generate", "mug", "--n", "-5"]):
        out = subprocess.run([sys.executable, "-m", "orienttrack", *argv], capture_output=True, text=True,
                             timeout=120, env=env)
        assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert "Traceback" not in out.stderr
