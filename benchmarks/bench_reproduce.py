"""Wall time of `orienttrack reproduce` (a profile) and `orienttrack demo`, per stage.

Usage::

    python benchmarks/bench_reproduce.py [--profile quick|tiny] [--demo] [--repeats 1]

Runs the pipeline in a fresh cache folder (so the first run includes rendering and base
estimator training) and again with that cache warm, and prints a markdown table of the
median wall time over the repeats. pyrecest has no counterpart of this pipeline, so there
is no side-by-side column.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time


def _run(fn, repeats: int) -> list:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="quick", choices=("quick", "tiny"))
    ap.add_argument("--demo", action="store_true", help="also time `orienttrack demo`")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()

    from orienttrack.experiments.demo import run_demo
    from orienttrack.experiments.reproduce import run_reproduce

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["ORIENTTRACK_CACHE"] = os.path.join(tmp, "cache")
        jobs = [(f"reproduce --{args.profile}", lambda: run_reproduce(args.profile, out=os.path.join(tmp, "rep"),
                                                                      progress=False))]
        if args.demo:
            jobs.append(("demo", lambda: run_demo(out=os.path.join(tmp, "demo"), progress=False)))
        for name, fn in jobs:
            cold = _run(fn, 1)
            warm = _run(fn, args.repeats)
            rows.append((name, cold[0], statistics.median(warm)))
    print("| command | cold cache (s) | warm cache, median (s) | warm / cold |")
    print("|---|---|---|---|")
    for name, cold, warm in rows:
        print(f"| {name} | {cold:.1f} | {warm:.1f} | {warm / cold:.2f} |")


if __name__ == "__main__":
    main()
