"""``orienttrack data generate|info|clear``: the synthetic-data commands.

:func:`add_data_commands` mounts them on the main command's subparsers; each parsed
namespace carries its handler as ``func`` (called with the namespace, returns an exit
code). ``python -m orienttrack.data.cli ...`` runs them on their own.
"""

from __future__ import annotations

import argparse
import sys

from .._cli_args import (
    Parser,
    UsageError,
    add_validator,
    check_cache_writable,
    int_at_least,
    names_of,
    report_usage_error,
    run_validators,
)

__all__ = ["add_data_commands", "main"]

#: Largest level of each grid family (what :func:`orienttrack.grids.so3_grid` and
#: :func:`~orienttrack.grids.healpix_so3_grid` accept).
_GRID_LEVELS = {"so3": 5, "healpix": 6}
#: Image sides the renderer accepts, in pixels.
_MIN_SIZE, _MAX_SIZE = 8, 2048


def _object_names():
    from .objects import OBJECTS

    return OBJECTS


def _check_generate(args) -> None:
    """Validator of ``data generate``: object names and the grid level for the chosen grid."""
    known = names_of(_object_names) or []
    unknown = [n for n in args.object if n != "all" and n not in known]
    if unknown:
        raise UsageError(f"unknown object {unknown[0]!r}; known: {', '.join(known)} or all")
    top = _GRID_LEVELS[args.grid]
    uses_grid = args.kind == "grid" or (args.kind == "dataset" and args.orientations == "stratified")
    if uses_grid and args.grid_level > top:
        raise UsageError(f"--grid-level must be from 0 to {top} for the {args.grid} grid, got {args.grid_level}")


def _generate(args) -> int:
    from . import cache, make_dataset, make_video, render_grid
    from .objects import OBJECTS

    names = list(OBJECTS) if "all" in args.object else args.object
    progress = not args.no_progress
    for name in names:
        if args.kind == "dataset":
            ds = make_dataset(name, args.n, seed=args.seed, size=args.size, orientations=args.orientations,
                              grid_level=args.grid_level, clean=args.clean, backend=args.backend, progress=progress)
            print(f"dataset {name}: {len(ds)} images of {ds.size}x{ds.size}")
        elif args.kind == "grid":
            g = render_grid(name, args.grid_level, args.size, grid=args.grid, backend=args.backend, progress=progress)
            print(f"grid {name}: {len(g)} renders ({args.grid} level {args.grid_level})")
        else:
            v = make_video(name, args.frames, seed=args.seed, size=args.size, occlusion_events=args.occlusions,
                           backend=args.backend, progress=progress)
            print(f"video {name}: {len(v)} frames, {int(v.occluded.sum())} occluded")
    print(f"cache: {cache.cache_dir()}")
    return 0


def _info(args) -> int:
    from . import cache
    from .objects import OBJECTS
    from .render import gl_available

    if args.objects:
        for name in OBJECTS:
            o = OBJECTS[name]
            print(f"{name:12s} {o.n_symmetries!s:>4} symmetries  {o.mesh.n_faces:5d} faces  "
                  f"diameter {1000 * o.diameter:5.0f} mm  {o.description}")
        return 0
    ents = cache.entries()
    print(f"cache folder: {cache.cache_dir()}")
    print(f"renderer: {'OpenGL (EGL)' if gl_available() else 'numpy (OpenGL unavailable)'}")
    total = 0
    for e in ents:
        total += e.size_bytes
        p = e.params
        desc = ", ".join(f"{k}={p[k]}" for k in ("n", "n_frames", "level", "size", "seed") if k in p)
        print(f"  {e.kind:8s} {e.object:12s} {e.size_bytes / 1e6:8.2f} MB  {desc}  {e.path.name}")
    print(f"{len(ents)} entries, {total / 1e6:.2f} MB")
    return 0


def _clear(args) -> int:
    from . import cache

    ents = [e for e in cache.entries()
            if (args.kind is None or e.kind == args.kind) and (args.object is None or e.object == args.object)]
    if not ents:
        print("nothing to clear")
        return 0
    if not args.yes:
        print(f"would delete {len(ents)} entries from {cache.cache_dir()}; pass --yes to delete")
        return 1
    n = cache.clear(args.kind, args.object)
    print(f"deleted {n} entries")
    return 0


def add_data_commands(subparsers) -> argparse.ArgumentParser:
    """Add the ``data`` command (``generate``, ``info``, ``clear``) to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()`` of the main command.

    Returns
    -------
    argparse.ArgumentParser
        The ``data`` parser.
    """
    p = subparsers.add_parser("data", help="generate, inspect and clear the synthetic data cache",
                              description="Synthetic rendered data: datasets, grid renders and videos.")
    sub = p.add_subparsers(dest="data_command", metavar="{generate,info,clear}")
    sub.required = True

    g = sub.add_parser("generate", help="render and cache datasets, grid renders or videos")
    g.add_argument("object", nargs="+", help="object names, or 'all'")
    g.add_argument("--kind", choices=("dataset", "grid", "video"), default="dataset")
    g.add_argument("--n", type=int_at_least(1), default=1000, help="images in a dataset (default 1000)")
    g.add_argument("--seed", type=int_at_least(0, 2**63 - 1), default=0)
    g.add_argument("--size", type=int_at_least(_MIN_SIZE, _MAX_SIZE), default=64,
                   help=f"image side in pixels, {_MIN_SIZE} to {_MAX_SIZE} (default 64)")
    g.add_argument("--orientations", choices=("uniform", "stratified"), default="uniform")
    g.add_argument("--grid", choices=tuple(_GRID_LEVELS), default="so3")
    g.add_argument("--grid-level", type=int_at_least(0, max(_GRID_LEVELS.values())), default=1,
                   help="grid level (so3: 0-5, healpix: 0-6; default 1)")
    g.add_argument("--frames", type=int_at_least(1), default=100, help="frames in a video (default 100)")
    g.add_argument("--occlusions", type=int_at_least(0), default=1, help="occlusion events in a video")
    g.add_argument("--clean", action="store_true", help="plain background, no clutter/occlusion/noise")
    g.add_argument("--backend", choices=("auto", "gl", "numpy"), default="auto")
    g.add_argument("--no-progress", action="store_true")
    g.set_defaults(func=_generate)
    add_validator(g, _check_generate)
    add_validator(g, check_cache_writable)

    i = sub.add_parser("info", help="show the cache contents (or the objects)")
    i.add_argument("--objects", action="store_true", help="list the registered objects instead")
    i.set_defaults(func=_info)

    c = sub.add_parser("clear", help="delete cache entries")
    c.add_argument("--kind", choices=("dataset", "grid", "video"))
    c.add_argument("--object", choices=names_of(_object_names), metavar="NAME")
    c.add_argument("--yes", action="store_true", help="really delete")
    c.set_defaults(func=_clear)
    return p


def main(argv=None) -> int:
    """Run ``data ...`` commands standalone (``python -m orienttrack.data.cli data info``)."""
    parser = Parser(prog="orienttrack")
    sub = parser.add_subparsers(dest="command")
    sub.required = True
    add_data_commands(sub)
    try:
        args = parser.parse_args(argv)
        run_validators(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    except UsageError as exc:
        return report_usage_error("orienttrack data", str(exc))
    try:
        return int(args.func(args))
    except OSError as exc:  # the cache folder or a file in it
        print(f"orienttrack data: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
