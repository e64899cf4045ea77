"""Rendering throughput: images per second at 64 and 128 pixels for both rasterisers.

Run ``python benchmarks/bench_render.py [--repeats R] [--n N]``. Prints markdown tables:
images/s (median over repeats) for clean and realistic scenes on each backend, the
OpenGL/numpy speed ratio, and the time to render a whole grid (clean, head-light).
pyrecest has no renderer, so there is no peer column here.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from orienttrack import grids
from orienttrack import quaternion as quat
from orienttrack.data import gl_available, render


def _median_rate(fn, n, repeats):
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        rates.append(n / (time.perf_counter() - t))
    return float(np.median(rates))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n", type=int, default=100, help="images per repeat")
    ap.add_argument("--objects", nargs="+", default=["mug", "block", "bowl"])
    args = ap.parse_args()
    backends = ["numpy"] + (["gl"] if gl_available() else [])
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if "gl" not in backends:
        print("OpenGL unavailable: numpy rasteriser only")
    q = quat.random(args.n, rng=0)
    render("mug", q[:2], size=64, rng=0, backend=backends[-1])  # warm up (context, buffers)

    print(f"\n### Images per second (median of {args.repeats} x {args.n} images)\n")
    print("| object | faces | size | scene | " + " | ".join(backends) + (" | gl / numpy |" if len(backends) == 2 else " |"))
    print("|---|---:|---:|---|" + "---:|" * (len(backends) + (1 if len(backends) == 2 else 0)))
    from orienttrack.data import OBJECTS

    for name in args.objects:
        for size in (64, 128):
            for clean in (True, False):
                rates = [_median_rate(lambda b=b: render(name, q, size=size, rng=1, clean=clean, backend=b),
                                      args.n, args.repeats) for b in backends]
                row = f"| {name} | {OBJECTS[name].mesh.n_faces} | {size} | {'clean' if clean else 'realistic'} | "
                row += " | ".join(f"{r:,.0f}" for r in rates)
                if len(rates) == 2:
                    row += f" | {rates[1] / rates[0]:.1f}x"
                print(row + " |")

    print("\n### Whole-grid renders (clean, 64x64, one repeat per cell; median of 3 for level 1)\n")
    print("| object | grid | vertices | backend | seconds | images/s |")
    print("|---|---|---:|---|---:|---:|")
    for name in args.objects[:2]:
        for level in (1, 2):
            v = grids.so3_grid(level).vertices
            for b in backends:
                if b == "numpy" and level == 2:
                    continue  # about 30 s: skipped, the per-image rate above gives it
                reps = 3 if level == 1 else 1
                times = []
                for _ in range(reps):
                    t = time.perf_counter()
                    render(name, v, size=64, clean=True, backend=b)
                    times.append(time.perf_counter() - t)
                s = float(np.median(times))
                print(f"| {name} | so3 level {level} | {len(v):,} | {b} | {s:.2f} | {len(v) / s:,.0f} |")


if __name__ == "__main__":
    main()
