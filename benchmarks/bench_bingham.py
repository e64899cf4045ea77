"""Bingham operations: orienttrack vs pyrecest 2.4.2, same inputs, one run.

Run ``python benchmarks/bench_bingham.py [--repeats N]``. Prints a markdown table of
median times (and the ratio pyrecest / orienttrack) for

* ``compose`` of two Binghams (second-moment matching and refit), after a warm-up on other
  ``Z`` (see the comment there),
* the moment fit (``from_scatter`` / ``fit_to_moment``) of an anisotropic and of an
  isotropic scatter matrix, with the moment error of each result (a correct fit reproduces
  the scatter's eigenvalues),
* the exact product ``multiply``,
* ``prob`` / ``pdf`` on 10^6 points.

pyrecest caches its normaliser per ``Z``; each timed call here uses a fresh ``Z`` where the
operation computes a normaliser, so that both libraries do the same work. pyrecest's
density is w.r.t. the full 3-sphere (``1/F``), orienttrack's w.r.t. the volume-pi^2
rotation measure (``2/F``); the table's check column compares them after that factor.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("PYRECEST_BACKEND", "numpy")

import numpy as np  # noqa: E402

from orienttrack import quaternion as Q  # noqa: E402
from orienttrack.distributions import Bingham, bingham_moments  # noqa: E402

try:
    from pyrecest.distributions import BinghamDistribution as PRBingham

    HAVE_PYRECEST = True
except Exception:  # pragma: no cover - optional peer
    HAVE_PYRECEST = False


CLOCK = time.perf_counter


def median_time(fn, repeats):
    times = []
    for i in range(repeats):
        t0 = CLOCK()
        fn(i)
        times.append(CLOCK() - t0)
    return statistics.median(times)


def random_orthogonal(rng):
    return np.linalg.qr(rng.standard_normal((4, 4)))[0]


def fmt(t):
    if t is None:
        return "—"
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.2f} s"


def moment_error(Z, M, S):
    """Largest |E[q qᵀ] - S| entry for the Bingham (M, Z)."""
    m = bingham_moments(np.asarray(Z, dtype=float))[1]
    return float(np.max(np.abs((M * m) @ M.T - S)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--timer", choices=("wall", "cpu"), default="wall",
                    help="cpu: process CPU time (steadier on a loaded machine; both libraries single-threaded here)")
    args = ap.parse_args()
    global CLOCK
    CLOCK = time.process_time if args.timer == "cpu" else time.perf_counter
    R = args.repeats
    rng = np.random.default_rng(0)
    rows = []

    # fresh, slightly different Z per repeat so no cache helps either side
    Ms = [random_orthogonal(rng) for _ in range(2 * R + 2)]
    Zs = [np.array([-40.0, -12.0, -3.0, 0.0]) * (1 + 0.01 * i) for i in range(2 * R + 2)]
    ours = [Bingham(M, Z) for M, Z in zip(Ms, Zs)]

    # compose. Both libraries first compose a warm-up set whose Z differ from the timed ones
    # (so pyrecest's per-Z normaliser cache cannot help; orienttrack has no per-Z cache, and
    # the warm-up loads its compiled kernels).
    warm = [Bingham(M, Z * 1.005) for M, Z in zip(Ms, Zs)]
    median_time(lambda i: warm[i].compose(warm[i + 1]), R)
    t_ours = median_time(lambda i: ours[i].compose(ours[i + 1]), R)
    t_pr = None
    if HAVE_PYRECEST:
        prs_warm = [PRBingham(Z * 1.005, M) for M, Z in zip(Ms, Zs)]
        median_time(lambda i: prs_warm[i].compose(prs_warm[i + 1]), max(3, R // 3))
        prs = [PRBingham(Z, M) for M, Z in zip(Ms, Zs)]
        t_pr = median_time(lambda i: prs[i].compose(prs[i + 1]), max(3, R // 3))
    rows.append(("compose (Z = -(40,12,3,0))", t_ours, t_pr, "no per-Z cache on either side"))

    # moment fit: anisotropic and isotropic scatter
    for label, Z in [("fit, anisotropic scatter", [-40.0, -12.0, -3.0, 0.0]), ("fit, isotropic scatter", [-20.0, -20.0, -20.0, 0.0])]:
        Ss = []
        for i in range(R):
            M = random_orthogonal(rng)
            m = bingham_moments(np.array(Z) * (1 + 0.01 * i))[1]
            Ss.append((M * m) @ M.T)
        t_ours = median_time(lambda i: Bingham.from_scatter(Ss[i]), R)
        b = Bingham.from_scatter(Ss[0])
        err_ours = moment_error(b.Z, b.M, Ss[0])
        t_pr, err_pr = None, None
        if HAVE_PYRECEST:
            t_pr = median_time(lambda i: PRBingham.fit_to_moment(Ss[i]), max(3, R // 3))
            try:
                p = PRBingham.fit_to_moment(Ss[0])
                err_pr = moment_error(np.asarray(p.Z), np.asarray(p.M), Ss[0])
            except Exception as exc:  # pragma: no cover
                err_pr = f"error: {exc}"
        note = f"moment error: ours {err_ours:.1e}, pyrecest {err_pr if isinstance(err_pr, str) else format(err_pr, '.1e') if err_pr is not None else '—'}"
        rows.append((label, t_ours, t_pr, note))

    # multiply
    t_ours = median_time(lambda i: ours[i].multiply(ours[i + 1]), R)
    t_pr = None
    if HAVE_PYRECEST:
        t_pr = median_time(lambda i: prs[i].multiply(prs[i + 1]), R)
    rows.append(("multiply", t_ours, t_pr, "pyrecest defers its normaliser to first use"))

    # prob on 1e6 points
    x = Q.random(1_000_000, rng=1)
    b = ours[0]
    t_ours = median_time(lambda i: b.prob(x), max(3, R // 3))
    t_pr, note = None, ""
    if HAVE_PYRECEST:
        p = PRBingham(Zs[0], Ms[0])
        p.pdf(x[:10])  # warm its normaliser cache
        t_pr = median_time(lambda i: p.pdf(x), max(3, R // 3))
        diff = np.max(np.abs(b.prob(x[:1000]) / 2 - np.asarray(p.pdf(x[:1000]))) / np.asarray(p.pdf(x[:1000])))
        note = f"max relative difference of densities (after the factor 2): {diff:.1e}"
    rows.append(("prob on 10^6 points", t_ours, t_pr, note))

    print("| operation | orienttrack | pyrecest 2.4.2 | ratio | note |")
    print("|---|---|---|---|---|")
    for label, a, b_, note in rows:
        ratio = (f"{b_ / a:.0f}x" if b_ / a >= 10 else f"{b_ / a:.1f}x") if (a and b_) else "—"
        print(f"| {label} | {fmt(a)} | {fmt(b_)} | {ratio} | {note} |")


if __name__ == "__main__":
    main()
