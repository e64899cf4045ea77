"""Tests of the ``data`` commands."""

import argparse

from orienttrack.data import cache
from orienttrack.data.cli import add_data_commands, main


def test_commands_mount_on_a_parent_parser():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_data_commands(sub)
    args = parser.parse_args(["data", "generate", "mug", "--n", "3", "--size", "16"])
    assert args.command == "data" and args.data_command == "generate" and callable(args.func)


def test_generate_info_clear(capsys):
    assert main(["data", "generate", "mug", "cube", "--n", "3", "--size", "16", "--no-progress"]) == 0
    assert main(["data", "generate", "can", "--kind", "grid", "--grid-level", "0", "--size", "16",
                 "--no-progress"]) == 0
    assert main(["data", "generate", "box", "--kind", "video", "--frames", "4", "--size", "16",
                 "--no-progress"]) == 0
    assert len(cache.entries()) == 4
    capsys.readouterr()
    assert main(["data", "info"]) == 0
    out = capsys.readouterr().out
    assert "4 entries" in out and "dataset" in out and "grid" in out and "video" in out
    assert main(["data", "info", "--objects"]) == 0
    assert "icosahedron" in capsys.readouterr().out
    assert main(["data", "clear"]) == 1  # needs --yes
    assert len(cache.entries()) == 4
    assert main(["data", "clear", "--kind", "grid", "--yes"]) == 0
    assert len(cache.entries()) == 3
    assert main(["data", "clear", "--yes"]) == 0
    assert cache.entries() == []


def test_unknown_object_is_an_error(capsys):
    assert main(["data", "generate", "teapot", "--n", "2"]) == 2
    assert "unknown object" in capsys.readouterr().err
