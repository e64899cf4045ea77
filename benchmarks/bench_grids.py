"""Benchmark the SO(3) grids: size, covering radius, build time and nearest-vertex queries.

Run ``python benchmarks/bench_grids.py`` (add ``--quick`` for fewer samples and repeats,
``--search`` for only the K-nearest search table: uniform and clustered queries, the search
and the histogram interpolation against scipy's cKDTree, by CPU time).
Prints markdown tables. pyrecest has no 600-cell or Implicit-PDF grid; its closest
feature is the symmetric Leopardi equal-area grid on the hyperhemisphere
(``get_grid_hyperhemisphere("leopardi_symm", n, 3)``), built here with the same number of
points as each 600-cell level, and its grid distributions' brute-force antipodal
nearest-point lookup (``HyperhemisphericalGridDistribution.get_closest_point``).
All times are medians over repeats, in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
from scipy.spatial import cKDTree

from orienttrack import grids
from orienttrack import quaternion as quat


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def clear_grid_caches():
    from orienttrack.grids import construction, healpix

    for f in (construction._so3_grid_cached, construction._sphere_vertices, construction.sphere_mesh,
              construction.cells_600, construction.binary_icosahedral, healpix._healpix_grid_cached):
        f.cache_clear()


def build_so3(level):
    clear_grid_caches()
    return grids.so3_grid(level)


def build_healpix(level):
    clear_grid_caches()
    return grids.healpix_so3_grid(level)


def pyrecest_leopardi(n):
    from pyrecest.sampling.hyperspherical_sampler import get_grid_hyperhemisphere

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g, _ = get_grid_hyperhemisphere("leopardi_symm", n, 3)
    return np.asarray(g, dtype=np.float64)


def fmt(x, nd=2):
    return "—" if x is None else f"{x:.{nd}f}"


def table_grids(samples, repeats, max_level):
    print(f"### Grid size, covering radius (degrees, {samples:,} uniform samples) and build time\n")
    print("| grid | level | vertices | max | mean | build (ms) | pyrecest Leopardi max | mean "
          "| build (ms) | build ratio pyrecest / ours |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for level in range(max_level + 1):
        reps = repeats if level < 4 else max(1, repeats // 2)
        t_ours = median_time(lambda: build_so3(level), reps)
        g = grids.so3_grid(level)
        mx, mean = grids.covering_radius(g, n=samples, rng=0)
        leo = None
        if len(g) <= 30_000:
            try:
                t_leo = median_time(lambda: pyrecest_leopardi(len(g)), max(1, reps if len(g) < 5000 else 1))
                pts = pyrecest_leopardi(len(g))
                lg = grids.Grid(quat.normalize(pts[:, [3, 0, 1, 2]]), "leopardi", level)
                lmx, lmean = grids.covering_radius(lg, n=samples, rng=0)
                leo = (lmx, lmean, t_leo)
            except ImportError:
                leo = None
        row = f"| so3 (600-cell) | {level} | {len(g):,} | {mx:.2f} | {mean:.2f} | {1e3 * t_ours:.1f} |"
        if leo is None:
            row += " — | — | — | — |"
        else:
            row += f" {leo[0]:.2f} | {leo[1]:.2f} | {1e3 * leo[2]:.1f} | {leo[2] / t_ours:.1f} |"
        print(row)
    for level in range(max_level + 1):
        reps = repeats if level < 4 else max(1, repeats // 2)
        t_ours = median_time(lambda: build_healpix(level), reps)
        g = grids.healpix_so3_grid(level)
        mx, mean = grids.covering_radius(g, n=samples, rng=0)
        print(f"| healpix (Implicit-PDF) | {level} | {len(g):,} | {mx:.2f} | {mean:.2f} | "
              f"{1e3 * t_ours:.1f} | — | — | — | — |")
    print()


def table_queries(n_queries, repeats, levels):
    print(f"### Nearest-vertex queries ({n_queries:,} random rotations; microseconds per query)\n")
    print("Brute force and pyrecest run on the first queries only where the full set would take"
          " minutes; the per-query time is what is compared.\n")
    print("| grid | vertices | k | index build, k = 4 (ms) | ours | scipy cKDTree | ratio cKDTree / ours "
          "| numpy brute force | ratio brute / ours | pyrecest get_closest_point (k=1) | ratio pyrecest / ours |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    try:
        from pyrecest.distributions.hypersphere_subset.hyperhemispherical_grid_distribution import (
            HyperhemisphericalGridDistribution,
        )
    except ImportError:
        HyperhemisphericalGridDistribution = None
    q = quat.random(n_queries, rng=1)
    for level in levels:
        g0 = grids.so3_grid(level)
        t_tree = median_time(lambda: grids.Grid(g0.vertices, "so3", level).nearest(quat.identity(), k=4), repeats)
        g0.nearest(quat.identity(), k=1)
        g0.nearest(quat.identity(), k=4)
        v = g0.vertices
        chunk = max(1, 20_000_000 // len(v))
        n_brute = max(100, min(n_queries, 400_000_000 // len(v)))

        def brute(k):
            for s in range(0, n_brute, chunk):
                d = np.abs(q[s:min(s + chunk, n_brute)] @ v.T)
                if k == 1:
                    np.argmax(d, axis=1)
                else:
                    np.argpartition(-d, k, axis=1)[:, :k]

        t_py = None
        if HyperhemisphericalGridDistribution is not None:
            dist = HyperhemisphericalGridDistribution(v[:, [1, 2, 3, 0]], np.ones(len(v)))
            n_py = max(10, min(n_queries, 4_000_000 // len(v)))
            qp = q[:n_py, [1, 2, 3, 0]]
            t_py = median_time(lambda: dist.get_closest_point(qp), repeats) / n_py
        tree = cKDTree(np.concatenate([v, -v]))
        for k in (1, 4):
            t_kd = median_time(lambda: tree.query(q, k=k), repeats) / n_queries
            t_ours = median_time(lambda: g0.nearest(q, k=k), repeats) / n_queries
            t_b = median_time(lambda: brute(k), max(1, repeats // 2)) / n_brute
            py = "— | —" if (t_py is None or k != 1) else f"{1e6 * t_py:.2f} | {t_py / t_ours:.0f}"
            print(f"| so3 level {level} | {len(v):,} | {k} | {1e3 * t_tree:.1f} | {1e6 * t_ours:.2f} | "
                  f"{1e6 * t_kd:.2f} | {t_kd / t_ours:.1f} | {1e6 * t_b:.2f} | {t_b / t_ours:.1f} | {py} |")
    print()


def table_search(n, repeats, levels):
    """K-nearest search and interpolation, ns per query (CPU time), against cKDTree."""
    from orienttrack.distributions.bingham import IsotropicBingham

    print(f"### K-nearest search, {n:,} queries (CPU time, ns per query, medians of {repeats} interleaved runs)\n")
    print("*cloud*: samples of an isotropic Bingham with kappa 50, as a particle filter's particles; "
          "*interpolate*: the histogram's log density at the queries (`GridHistogram.log_prob`'s pass).\n")
    print("| grid | queries | k | ours: nearest | ours: interpolate + log | scipy cKDTree | ratio cKDTree / ours (nearest) |")
    print("|---|---|---|---|---|---|---|")
    sets = {"uniform": quat.random(n, rng=1),
            "cloud": np.ascontiguousarray(IsotropicBingham(quat.from_rotvec([0.1, 0.2, 0.3]), 50.0).sample(n, rng=2))}
    for level in levels:
        g = grids.so3_grid(level)
        values = np.random.default_rng(0).random(len(g)) + 0.5
        tree = cKDTree(np.concatenate([g.vertices, -g.vertices]))
        for k in (1, 4):
            for name, q in sets.items():
                runs = {"nearest": lambda: g.nearest_unit(q, k), "interp": lambda: g.interpolate_unit(q, k, values, 1e-12, True),
                        "kd": lambda: tree.query(q, k=k)}
                for f in runs.values():
                    f()
                times = {key: [] for key in runs}
                rng = np.random.default_rng(0)
                for _ in range(repeats):
                    for key in rng.permutation(list(runs)):
                        t0 = time.process_time()
                        runs[key]()
                        times[key].append(time.process_time() - t0)
                t = {key: 1e9 * statistics.median(v) / n for key, v in times.items()}
                print(f"| so3 level {level} ({len(g):,}) | {name} | {k} | {t['nearest']:.0f} | {t['interp']:.0f} | "
                      f"{t['kd']:.0f} | {t['kd'] / t['nearest']:.1f} |")
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    parser.add_argument("--search", action="store_true", help="only the K-nearest search table (CPU time)")
    args = parser.parse_args()
    if args.search:
        table_search(100_000, 5 if args.quick else 15, (2, 3))
        return
    samples = 20_000 if args.quick else 100_000
    repeats = 3 if args.quick else 5
    max_level = 3 if args.quick else 4
    table_grids(samples, repeats, max_level)
    table_queries(20_000 if args.quick else 100_000, repeats, (2, 3) if args.quick else (2, 3, 4))


if __name__ == "__main__":
    main()
