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

__all__ = ["build_parser", "main"]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="random seed of data, training and evaluation (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    p.add_argument("--no-cache", action="store_true",
                   help="regenerate data and retrain the base estimator instead of reusing cached ones")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="torch threads (default 1: fastest when the cores are shared with other work)")


def _cmd_demo(args) -> int:
    from .experiments import demo

    demo.run_demo(out=args.out, frames=args.frames, tiny=args.tiny, seed=args.seed, progress=not args.quiet,
                  cache=not args.no_cache, threads=args.threads)
    return 0


def _cmd_reproduce(args) -> int:
    from .experiments import reproduce

    reproduce.run_reproduce(profile="quick" if args.quick else ("tiny" if args.tiny else "full"), out=args.out,
                            objects=args.objects, seed=args.seed, progress=not args.quiet,
                            cache=not args.no_cache, threads=args.threads)
    return 0


def _cmd_track(args) -> int:
    from .experiments import tracking

    tracking.run_track(obj=args.object, frames=args.frames, out=args.out, method=args.method,
                       filters=args.filters, tiny=args.tiny, seed=args.seed, progress=not args.quiet,
                       cache=not args.no_cache, threads=args.threads)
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
    parser = argparse.ArgumentParser(
        prog="orienttrack",
        description="Probabilistic orientation estimation and tracking on SO(3).",
    )
    sub = parser.add_subparsers(dest="command", metavar="command")

    p = sub.add_parser("demo", help="render, estimate and track a symmetric and a non-symmetric object",
                       description="Render short videos of a non-symmetric (box) and a symmetric (block) "
                                   "object, estimate per-frame orientation distributions with learned "
                                   "estimators, track them with the filters, print a table and write figures.")
    p.add_argument("--out", default="orienttrack-demo", help="output folder (default ./orienttrack-demo)")
    p.add_argument("--frames", type=_positive_int, default=None, help="frames per video (default 60; 8 with --tiny)")
    p.add_argument("--tiny", action="store_true", help="a seconds-long smoke run with tiny data and models")
    _add_common(p)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("reproduce", help="the paper's evaluation on the synthetic world, as a report",
                       description="Generate data, train the base estimator, fit every estimator of the "
                                   "paper, evaluate them and write a report folder (markdown tables like "
                                   "the paper's, figures, results.json, comparison with the paper's claims).")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="the quick profile (under 10 minutes on 2 cores)")
    size.add_argument("--tiny", action="store_true", help="a smoke run of the pipeline (numbers are meaningless)")
    p.add_argument("--out", default=None, help="report folder (default ./orienttrack-report[-quick])")
    p.add_argument("--objects", nargs="+", default=None, metavar="NAME",
                   help="objects to evaluate (default: the profile's non-symmetric and symmetric objects)")
    _add_common(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("track", help="run the filters over one rendered video",
                       description="Per-frame distributions of a learned estimator fused by each filter over "
                                   "a rendered video: per-frame vs filtered error, log-likelihood, calibration.")
    p.add_argument("--object", default="box", help="object name (default box)")
    p.add_argument("--frames", type=_positive_int, default=None, help="video length (default 100)")
    p.add_argument("--method", default=None,
                   help="per-frame estimator: bingham_regression or comparison (default: by the object's symmetry)")
    p.add_argument("--filters", nargs="+", default=None, metavar="NAME",
                   help="filters to run: bingham histogram particle (default all)")
    p.add_argument("--out", default=None, help="output folder (default ./orienttrack-track-<object>)")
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
        Exit status: 0 on success, 2 on a usage error or a missing part of the library.
    """
    from .experiments.components import MissingComponentError

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except MissingComponentError as exc:
        print(f"orienttrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("orienttrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
