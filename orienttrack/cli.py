"""The ``orienttrack`` command: ``demo``, ``reproduce``, ``track`` and ``data``.

``orienttrack demo`` is the first thing to run: it renders a short video of a non-symmetric
and a symmetric object, estimates a distribution per frame, tracks it with the filters,
prints a table and writes figures to a folder it names. ``orienttrack reproduce`` runs the
paper's evaluation on the synthetic world and writes a report; ``orienttrack track`` runs
the filters over one video; ``orienttrack data`` manages the generated data.

Run ``orienttrack <command> --help`` for the options. The same command is available as
``python -m orienttrack``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ._cli_args import (
    Parser,
    UsageError,
    add_validator,
    check_cache_writable,
    int_at_least,
    names_of,
    output_folder,
    report_usage_error,
    run_validators,
)

__all__ = ["build_parser", "main"]

_positive_int = int_at_least(1)
_seed = int_at_least(0, 2**63 - 1)
_video_count = int_at_least(1, 100)
_frame_count = int_at_least(2)
_seed_count = int_at_least(1, 20)


def _device(text: str) -> str:
    """A torch device name: ``cpu``, ``cuda`` or ``cuda:N`` (whether CUDA exists is checked when it runs)."""
    import re

    if not re.fullmatch(r"cpu|cuda(:\d+)?", text):
        raise argparse.ArgumentTypeError(f"must be cpu, cuda or cuda:N, got {text!r}")
    return text


def _object_names():
    from .data.objects import OBJECTS

    return OBJECTS


def _method_names():
    from .experiments.components import PAPER_METHODS

    return [m.key for m in PAPER_METHODS]


def _filter_names():
    from .experiments.components import FILTERS

    return [f.key for f in FILTERS]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=_seed, default=0, help="random seed of data, training and evaluation (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    p.add_argument("--no-cache", action="store_true",
                   help="regenerate data and retrain the base estimator instead of reusing cached ones")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="torch threads (default 1: fastest when the cores are shared with other work)")
    add_validator(p, check_cache_writable)


def _cmd_demo(args) -> int:
    from .experiments import demo

    demo.run_demo(out=args.out, frames=args.frames, tiny=args.tiny, seed=args.seed, progress=not args.quiet,
                  cache=not args.no_cache, threads=args.threads, jobs=args.jobs)
    return 0


def _cmd_reproduce(args) -> int:
    from .experiments import reproduce

    reproduce.run_reproduce(profile="quick" if args.quick else ("tiny" if args.tiny else "full"), out=args.out,
                            objects=args.objects, seed=args.seed, progress=not args.quiet,
                            cache=not args.no_cache, threads=args.threads, seeds=args.seeds, device=args.device,
                            jobs=args.jobs)
    return 0


def _cmd_track(args) -> int:
    from .experiments import tracking

    tracking.run_track(obj=args.object, videos=args.videos, frames=args.frames, out=args.out, method=args.method,
                       filters=args.filters, tiny=args.tiny, seed=args.seed, progress=not args.quiet,
                       cache=not args.no_cache, threads=args.threads, validation_videos=args.validation_videos)
    return 0


def _missing_data_commands(args) -> int:
    print("orienttrack: error: the data commands need orienttrack.data.cli.add_data_commands, "
          "which this installation does not provide", file=sys.stderr)
    return 2


def _mount_data_commands(sub) -> None:
    add_data_commands = None
    for module in ("orienttrack.data", "orienttrack.data.cli"):
        try:
            add_data_commands = getattr(importlib.import_module(module), "add_data_commands")
            break
        except (ImportError, AttributeError):
            continue
    if add_data_commands is not None:
        add_data_commands(sub)
        return
    p = sub.add_parser("data", help="manage generated data (unavailable in this installation)")
    p.set_defaults(func=_missing_data_commands)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``orienttrack`` command."""
    parser = Parser(
        prog="orienttrack",
        description="Probabilistic orientation estimation and tracking on SO(3).",
    )
    sub = parser.add_subparsers(dest="command", metavar="command")
    objects = names_of(_object_names)

    p = sub.add_parser("demo", help="render, estimate and track a symmetric and a non-symmetric object",
                       description="Render short videos of a non-symmetric (box) and a symmetric (block) "
                                   "object, estimate per-frame orientation distributions with learned "
                                   "estimators, track them with the filters, print a table and write figures.")
    p.add_argument("--out", type=output_folder, default="orienttrack-demo",
                   help="output folder (default ./orienttrack-demo)")
    p.add_argument("--frames", type=_positive_int, default=None, help="frames per video (default 60; 8 with --tiny)")
    p.add_argument("--tiny", action="store_true", help="a seconds-long smoke run with tiny data and models")
    p.add_argument("--jobs", type=_positive_int, default=2,
                   help="objects evaluated at once, one process each (default 2: the two objects side by side; "
                        "1: one after the other)")
    _add_common(p)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("reproduce", help="the paper's evaluation on the synthetic world, as a report",
                       description="Generate data, train the base estimator, fit every estimator of the "
                                   "paper, evaluate them and write a report folder (markdown tables like "
                                   "the paper's, figures, results.json, comparison with the paper's claims).")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="the quick profile (under 10 minutes on 2 cores)")
    size.add_argument("--tiny", action="store_true", help="a smoke run of the pipeline (numbers are meaningless)")
    p.add_argument("--out", type=output_folder, default=None, help="report folder (default ./orienttrack-report[-quick])")
    p.add_argument("--objects", nargs="+", default=None, metavar="NAME", choices=objects,
                   help="objects to evaluate (default: the profile's non-symmetric and symmetric objects)")
    p.add_argument("--seeds", type=_seed_count, default=None,
                   help="number of seeds, reported as mean and standard error (default: 3 for the full profile, "
                        "1 otherwise)")
    p.add_argument("--device", type=_device, default=None,
                   help="torch device of the networks: cpu (default) or cuda")
    p.add_argument("--jobs", type=_positive_int, default=2,
                   help="objects evaluated at once, one process each (default 2; 1: one after the other)")
    _add_common(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("track", help="run the filters over many held-out rendered videos",
                       description="Per-frame distributions of a learned estimator fused by each filter (no "
                                   "motion knowledge, a simulated gyro, the true motion) over N held-out rendered "
                                   "videos, settings fitted on validation videos; writes results.json with the "
                                   "mean and standard error over videos of every metric.")
    p.add_argument("--object", default="box", choices=objects, metavar="NAME", help="object name (default box)")
    p.add_argument("--videos", type=_video_count, default=3,
                   help="held-out videos evaluated (default 3, at most 100)")
    p.add_argument("--validation-videos", type=_video_count, default=3,
                   help="validation videos the settings are fitted on (default 3, at most 100)")
    p.add_argument("--frames", type=_frame_count, default=None, help="frames per video (default 100; 8 with --tiny)")
    p.add_argument("--method", default=None, choices=names_of(_method_names), metavar="NAME",
                   help="per-frame estimator, e.g. bingham_regression or comparison (default: by the object's symmetry)")
    p.add_argument("--filters", nargs="+", default=None, metavar="NAME", choices=names_of(_filter_names),
                   help="filters to run: bingham histogram particle (default all)")
    p.add_argument("--out", type=output_folder, default=None, help="output folder (default ./orienttrack-track-<object>)")
    p.add_argument("--tiny", action="store_true", help="a seconds-long smoke run")
    _add_common(p)
    p.set_defaults(func=_cmd_track)

    _mount_data_commands(sub)
    return parser


def main(argv=None) -> int:
    """Run the ``orienttrack`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success; 2 on a usage error (one line on standard error, before any
        work is done) or a missing optional dependency (torch, gtsam, matplotlib: one line
        naming it); 1 when the work itself fails on a
        file or folder (one line naming it).
    """
    from .errors import FormatError, MissingDependencyError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        return int(exc.code or 0)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    prog = f"orienttrack {args.command}"
    try:
        run_validators(args)
    except UsageError as exc:
        return report_usage_error(prog, str(exc))
    try:
        return int(args.func(args) or 0)
    except MissingDependencyError as exc:
        return report_usage_error("orienttrack", str(exc))
    except (FormatError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("orienttrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
