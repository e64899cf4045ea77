"""Bingham normaliser, moment fit and sampler: orienttrack vs pyrecest 2.4.2.

Run ``python benchmarks/bench_normalizer.py``. Prints markdown tables:

1. accuracy of ``log F`` over a spread of concentrations against an mpmath reference
   (30 digits), for both libraries (NaN/inf/exceptions counted);
2. time per call for one ``Z`` (median of repeats) and for 10^5 different ``Z`` (ours measured,
   pyrecest extrapolated from its per-call time);
3. the MLE concentration fit for an isotropic target;
4. sampling 10^5 draws at kappa = 0.1 and 1e3 (pyrecest's sampler is a Metropolis–Hastings
   chain with uniform proposals; it is timed on fewer draws and reported per sample);
5. the first use of each compiled kernel in a fresh process: compiling it (empty on-disk
   cache) and loading it from the cache.

Run with ``NUMBA_NUM_THREADS=1`` for the one-core figures (batches of 64 rows or more are
otherwise spread over the cores).

pyrecest caches its normaliser per ``Z``; the uncached function is timed here.
``--timer cpu`` measures process CPU time instead of wall-clock time (both libraries are
single-threaded here), which is steadier on a loaded machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

os.environ.setdefault("PYRECEST_BACKEND", "numpy")

import mpmath as mp  # noqa: E402
import numpy as np  # noqa: E402

from orienttrack.distributions.bingham_sampling import sample_bingham  # noqa: E402
from orienttrack.distributions.concentration_fit import fit_bingham_concentrations  # noqa: E402
from orienttrack.distributions.normalizer import bingham_log_normalizer, bingham_moments  # noqa: E402

try:
    from pyrecest.distributions import BinghamDistribution
    from pyrecest.distributions.hypersphere_subset import bingham_distribution as _pr_bingham

    _pr_F_dF = _pr_bingham._calculate_F_and_dF_cached.__wrapped__
    HAVE_PYRECEST = True
except Exception:  # pragma: no cover - optional peer library
    HAVE_PYRECEST = False


def mp_log_normalizer(Z, dps=30):
    """log F from mpmath quadrature of the 1-D Hopf formula, split at the peak scales."""
    with mp.workdps(dps):
        z1, z2, z3, z4 = sorted((mp.mpf(float(x)) for x in Z), reverse=True)
        a, c, d = (z1 - z2) / 2, (z3 - z4) / 2, z1 - z3
        I0e = lambda x: mp.besseli(0, x) * mp.exp(-x)  # noqa: E731
        f = lambda v: mp.exp(-v * d) * I0e((1 - v) * a) * I0e(v * c)  # noqa: E731
        pts = {mp.mpf(0), mp.mpf(1)}
        for s in (float(d), float(c), float(a), 1.0):
            for k in (0.03, 0.3, 1, 3, 10, 30, 100):
                t = k / max(s, 1e-30)
                if 0 < t < 1:
                    pts |= {mp.mpf(t), 1 - mp.mpf(t)}
        return float(mp.log(2 * mp.pi**2) + z1 + mp.log(mp.quad(f, sorted(pts))))


def pyrecest_log_normalizer(Z):
    Zs = np.sort(np.asarray(Z, float))
    shift = Zs[-1]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        F, _ = _pr_F_dF(tuple(Zs - shift))
    return math.log(F) + shift if F > 0 and math.isfinite(F) else float("nan")


CLOCK = time.perf_counter


def median_time(fn, repeats, inner=1):
    times = []
    for _ in range(repeats):
        t0 = CLOCK()
        for _ in range(inner):
            fn()
        times.append((CLOCK() - t0) / inner)
    return statistics.median(times)


def fmt_t(s):
    if s != s:
        return "n/a"
    if s < 1e-3:
        return f"{s * 1e6:.1f} µs"
    if s < 1:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


_FIRST_USE = """
import json, time
t0 = time.perf_counter()
import numpy as np
from orienttrack._kernels import bingham_fit as fit
from orienttrack._kernels import bingham_normaliser as K
from orienttrack._kernels import bingham_sampler as sampler
out = {"import (the package, numpy, scipy, numba; compiles nothing)": (time.perf_counter() - t0, time.process_time())}
one = np.array([[0.0, -2.0, -10.0, -30.0]])
batch = np.ascontiguousarray(np.tile(one, (100, 1)))
s1 = np.array([[0.7, 0.2, 0.07, 0.03]])
sb = np.ascontiguousarray(np.tile(s1, (100, 1)))
calls = [
    ("log F, moments, Hessian: one row", lambda: K.moment_hessian(one)),
    ("log F, moments, Hessian: batch (threaded)", lambda: K.moment_hessian(batch)),
    ("moment fit, one row", lambda: fit.fit_rows(s1.copy(), -1e6, 1e-12, 100)),
    ("moment fit, batch", lambda: fit.fit_rows(sb.copy(), -1e6, 1e-12, 100)),
    ("scatter fit (eigendecomposition and moment fit)", lambda: fit.scatter_fit(np.diag(s1[0]), -1e6, 1e-12, 100)),
    ("sampler (envelope and proposals)", lambda: sampler.sample_acg(np.array([0.0, 1.0, 2.0, 3.0]),
        sampler.envelope_parameter(np.array([0.0, 1.0, 2.0, 3.0])), 10, np.random.default_rng(0), np.empty((10, 4)))),
]
for name, fn in calls:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    out[name] = (time.perf_counter() - t0, time.process_time() - c0)
print(json.dumps(out))
"""


def first_use():
    """First use of each kernel in fresh processes: with an empty cache, then from the cache."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": root}
        runs = [json.loads(subprocess.run([sys.executable, "-c", _FIRST_USE], env=env, check=True,
                                          capture_output=True, text=True).stdout) for _ in range(3)]
    print("\n## First use of each kernel in a fresh process (wall clock / process CPU time)\n")
    print("| step | compile (empty cache) | load from the on-disk cache (two processes) |")
    print("|---|---|---|")

    def cell(t):
        return f"{fmt_t(t[0])} / {fmt_t(t[1])}"

    for key in runs[0]:
        print(f"| {key} | {cell(runs[0][key])} | {cell(runs[1][key])}, {cell(runs[2][key])} |")
    total = [[sum(v[j] for k, v in r.items() if not k.startswith("import")) for j in (0, 1)] for r in runs]
    print(f"| all kernels | {cell(total[0])} | {cell(total[1])}, {cell(total[2])} |")


def accuracy_cases(rng):
    named = [
        (0, 0, 0, 0), (1, 1, 1, 1), (0, -1e-9, -2e-9, -1), (-3, -2, -1, 0), (5, 3, -2, -7),
        (-3000, -2, -1, 0), (-1e5, -1e5, -1e5, 0), (-1e5, -5e4, -1, 0), (0, -1, -2, -1e5),
        (0, -35, -36, -1e5), (0, -1e3, -1e3, -1e3), (0, -20, -40, -60), (200, 150, -3, 1e3),
    ]
    mags = 10.0 ** rng.uniform(-2, 5, size=(27, 3))
    rand = np.concatenate([np.zeros((27, 1)), -mags], axis=1)
    return [np.array(z, float) for z in named] + list(rand)


def main():
    global CLOCK
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timer", choices=("wall", "cpu"), default="wall")
    parser.add_argument("--first-use", action="store_true", help="only the first-use table")
    args = parser.parse_args()
    if args.first_use:
        first_use()
        return
    CLOCK = time.process_time if args.timer == "cpu" else time.perf_counter
    rng = np.random.default_rng(0)
    cases = accuracy_cases(rng)
    ref = np.array([mp_log_normalizer(z) for z in cases])
    ours = bingham_log_normalizer(np.array(cases))
    err_ours = np.abs(ours - ref)
    rel_ours = err_ours / np.maximum(1.0, np.abs(ref))
    print(f"## Bingham normaliser log F: accuracy over {len(cases)} Z (|z| up to 1e5) vs mpmath (30 digits)\n")
    print("| library | max abs err | max rel err | median abs err | NaN/inf/failed |")
    print("|---|---|---|---|---|")
    print(f"| orienttrack | {err_ours.max():.1e} | {rel_ours.max():.1e} | {np.median(err_ours):.1e} | "
          f"{int(np.sum(~np.isfinite(ours)))} |")
    if HAVE_PYRECEST:
        pr = []
        for z in cases:
            try:
                pr.append(pyrecest_log_normalizer(z))
            except Exception:
                pr.append(float("nan"))
        pr = np.array(pr)
        bad = ~np.isfinite(pr)
        e = np.abs(pr - ref)[~bad]
        r = (np.abs(pr - ref) / np.maximum(1.0, np.abs(ref)))[~bad]
        print(f"| pyrecest 2.4.2 | {e.max():.1e} (finite only) | {r.max():.1e} (finite only) | {np.median(e):.1e} | "
              f"{int(bad.sum())} of {len(cases)} |")
        small = np.array([np.abs(z).max() <= 50 for z in cases])
        es = np.abs(pr - ref)[small & ~bad]
        print(f"| pyrecest 2.4.2, only max|z| <= 50 ({int(small.sum())} Z) | {es.max():.1e} | | "
              f"{np.median(es):.1e} | {int((bad & small).sum())} |")

    # ------------------------------------------------------------------ timing
    z1 = np.array([-30.0, -10.0, -2.0, 0.0])
    t_ours = median_time(lambda: bingham_log_normalizer(z1), 15, 200)

    t_ours_m = median_time(lambda: bingham_moments(z1), 15, 200)
    Zbatch = np.concatenate([np.zeros((100_000, 1)), -(10.0 ** rng.uniform(-2, 5, size=(100_000, 3)))], axis=1)
    t_batch = median_time(lambda: bingham_log_normalizer(Zbatch), 5)
    t_batch_m = median_time(lambda: bingham_moments(Zbatch), 3)
    print(f"\n## Time ({args.timer}-clock, median of repeats)\n")
    print("| task | orienttrack | pyrecest 2.4.2 | ratio (pyrecest / ours) |")
    print("|---|---|---|---|")
    if HAVE_PYRECEST:
        zt = tuple(np.sort(z1))
        t_pr = median_time(lambda: _pr_F_dF(zt), 15, 5)
        print(f"| log F, one Z | {fmt_t(t_ours)} | {fmt_t(t_pr)} (F and dF together, uncached) | {t_pr / t_ours:.0f}x |")
        print(f"| log F and moments, one Z | {fmt_t(t_ours_m)} | {fmt_t(t_pr)} | {t_pr / t_ours_m:.0f}x |")
        # one call per Z over the accuracy spread (those pyrecest can evaluate), medians over Z
        spread = [z for z, v in zip(cases, pr) if np.isfinite(v)]
        per_ours, per_pr = [], []
        for z in spread:
            zq = tuple(np.sort(z) - np.sort(z)[-1])
            per_ours.append(median_time(lambda z=z: bingham_log_normalizer(z), 7, 50))
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                per_pr.append(median_time(lambda zq=zq: _pr_F_dF(zq), 3, 2))
        per_ours, per_pr = np.array(per_ours), np.array(per_pr)
        print(f"| log F, one Z, each of the {len(spread)} Z above that pyrecest evaluates (median over Z) | "
              f"{fmt_t(np.median(per_ours))} | {fmt_t(np.median(per_pr))} (range {fmt_t(per_pr.min())} to "
              f"{fmt_t(per_pr.max())}) | {np.median(per_pr / per_ours):.0f}x (median of per-Z ratios) |")
        print(f"| log F, 10^5 different Z | {fmt_t(t_batch)} | {fmt_t(t_pr * 1e5)} (extrapolated) | "
              f"{t_pr * 1e5 / t_batch:.0f}x |")
        print(f"| log F and moments, 10^5 Z | {fmt_t(t_batch_m)} | {fmt_t(t_pr * 1e5)} (extrapolated) | "
              f"{t_pr * 1e5 / t_batch_m:.0f}x |")
    else:
        print(f"| log F, one Z | {fmt_t(t_ours)} | n/a | |")
        print(f"| log F, 10^5 Z | {fmt_t(t_batch)} | n/a | |")

    # --------------------------------------------------------------------- fit
    s_iso = np.array([0.1, 0.1, 0.1, 0.7])
    t_fit = median_time(lambda: fit_bingham_concentrations(s_iso), 7, 5)
    Zf = fit_bingham_concentrations(s_iso)
    err_fit = np.abs(bingham_moments(Zf)[1] - s_iso).max()
    print("\n## MLE fit of Z to moments s = (0.1, 0.1, 0.1, 0.7) (isotropic)\n")
    print("| library | Z | max |E[q_i^2] - s_i| | time (median) |")
    print("|---|---|---|---|")
    print(f"| orienttrack | {np.array2string(Zf, precision=4)} | {err_fit:.1e} | {fmt_t(t_fit)} |")
    if HAVE_PYRECEST:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            t0 = CLOCK()
            try:
                B = BinghamDistribution.fit_to_moment(np.diag(s_iso))
                Zp = np.asarray(B.Z, float)
                _, mp_ = bingham_moments(Zp)
                err_p = np.abs(np.sort(mp_) - np.sort(s_iso)).max()
                zp = np.array2string(Zp, precision=4)
            except Exception as exc:  # pragma: no cover
                zp, err_p = f"failed: {type(exc).__name__}", float("nan")
            t_p = CLOCK() - t0
        print(f"| pyrecest 2.4.2 | {zp} | {err_p:.1e} | {fmt_t(t_p)} (one run, cold cache) |")

    # ---------------------------------------------------------------- sampling
    print("\n## Sampling (isotropic Z = (0, -k, -k, -k))\n")
    print("| kappa | orienttrack 10^5 draws | per draw | pyrecest per draw (MH, n=2000) | ratio per draw |")
    print("|---|---|---|---|---|")
    for kappa in (0.1, 1e3):
        Z = np.array([0.0, -kappa, -kappa, -kappa])
        t_s = median_time(lambda: sample_bingham(np.eye(4), Z, 100_000, rng=1), 5)
        if HAVE_PYRECEST:
            B = BinghamDistribution(np.array([-kappa, -kappa, -kappa, 0.0]), np.eye(4))
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                t_p = median_time(lambda: B.sample(2000), 3) / 2000
            print(f"| {kappa:g} | {fmt_t(t_s)} | {fmt_t(t_s / 1e5)} | {fmt_t(t_p)} | {t_p / (t_s / 1e5):.0f}x |")
        else:
            print(f"| {kappa:g} | {fmt_t(t_s)} | {fmt_t(t_s / 1e5)} | n/a | |")
    print("\npyrecest's draws are a Metropolis–Hastings chain (correlated, approximate); ours are exact i.i.d.")
    first_use()


if __name__ == "__main__":
    main()
