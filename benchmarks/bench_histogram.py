"""GridHistogram and Particles: orienttrack vs pyrecest 2.4.2.

Run ``python benchmarks/bench_histogram.py``. Prints two markdown tables of median times
over repeats, with the ratio pyrecest / orienttrack where pyrecest has the feature:

1. ``GridHistogram`` on the 600-cell grids of level 2 (3,240 cells) and level 3 (25,680):
   density at 10^6 rotations (``k=4`` and ``k=1``), tabulation from a Bingham, products,
   rotation, sampling and composition with isotropic noise (sparse kernel, built once and
   cached). pyrecest's ``HyperhemisphericalGridDistribution`` (``leopardi_symm`` grid with
   the same number of points, nearest-neighbour density) is the peer.
2. ``Particles``: KDE density, resampling, Bayes reweighting and rotation, against
   pyrecest's ``HyperhemisphericalDiracDistribution`` (which has no density).

pyrecest's grid density searches all grid points by brute force; it is timed on a few
hundred or thousand queries and reported extrapolated to the row's size (marked "extrap.").
Its grid sampler is a Metropolis–Hastings chain (not independent draws), timed on 200 draws
and extrapolated likewise.
"""

from __future__ import annotations

import os
import statistics
import time
import warnings

os.environ.setdefault("PYRECEST_BACKEND", "numpy")

import numpy as np  # noqa: E402

from orienttrack import quaternion as Q  # noqa: E402
from orienttrack.distributions.bingham import Bingham, IsotropicBingham  # noqa: E402
from orienttrack.distributions.diffusion_kernel import clear_diffusion_kernel_cache, diffusion_kernel  # noqa: E402
from orienttrack.distributions.histogram import GridHistogram  # noqa: E402
from orienttrack.distributions.particles import Particles  # noqa: E402
from orienttrack.grids import so3_grid  # noqa: E402

try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pyrecest.distributions import (
            BinghamDistribution,
            HyperhemisphericalDiracDistribution,
            HyperhemisphericalGridDistribution,
        )
    HAVE_PYRECEST = True
except Exception:  # pragma: no cover - optional peer library
    HAVE_PYRECEST = False


def median_time(fn, repeats=3):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def fmt(t):
    if t is None:
        return "n/a"
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1:
        return f"{t * 1e3:.1f} ms"
    return f"{t:.2f} s"


def ratio(ours, peer):
    return "n/a" if ours is None or peer is None else f"{peer / ours:.3g}"


def peer_time(fn, repeats=3):
    """Median time of a pyrecest call, or ``None`` if it is unavailable or fails."""
    if not HAVE_PYRECEST:
        return None
    try:
        return median_time(quiet(fn), repeats)
    except Exception as exc:  # pragma: no cover - peer library behaviour
        print(f"<!-- pyrecest call failed: {type(exc).__name__}: {exc} -->")
        return None


def table(title, rows):
    print(f"\n### {title}\n")
    print("| operation | orienttrack | pyrecest | pyrecest / orienttrack |")
    print("|---|---|---|---|")
    for name, ours, peer, note in rows:
        peer_s = fmt(peer) + (f" ({note})" if note and peer is not None else "")
        print(f"| {name} | {fmt(ours)} | {peer_s} | {ratio(ours, peer)} |")


def quiet(fn):
    def wrapped():
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return fn()

    return wrapped


def bench_histograms():
    M = Q.left_matrix(Q.from_rotvec([0.3, -0.5, 0.9]))
    Z = np.array([-40.0, -25.0, -10.0, 0.0])
    bingham = Bingham(M, Z)
    other = IsotropicBingham(Q.from_rotvec([0.2, 0.1, -0.3]), 5.0)
    x = Q.random(1_000_000, rng=0)
    rows = []
    for level in (2, 3):
        grid = so3_grid(level)
        n = len(grid)
        tag = f"L{level} ({n:,})"
        h4 = GridHistogram.from_distribution(bingham, grid, k=4)
        h1 = GridHistogram.from_distribution(bingham, grid, k=1)
        pr_h = pr_b = None
        if HAVE_PYRECEST:
            # pyrecest is scalar-last-agnostic here: the Bingham's axes are given as is
            pr_b = BinghamDistribution(Z, M)
            pr_h = quiet(lambda: HyperhemisphericalGridDistribution.from_distribution(pr_b, n))()
        # density at 10^6 points
        t4 = median_time(lambda: h4.prob(x))
        t1 = median_time(lambda: h1.prob(x))
        peer = None
        if pr_h is not None:
            m = 2000 if level == 2 else 200
            xs = x[:m]
            peer = peer_time(lambda: pr_h.pdf(xs))
            peer = None if peer is None else peer * (len(x) / m)
        rows.append((f"{tag} prob, 10^6 points, k=4", t4, None, None))
        rows.append((f"{tag} prob, 10^6 points, k=1 (nearest)", t1, peer, "extrap."))
        # tabulation from a Bingham
        t = median_time(lambda: GridHistogram.from_distribution(bingham, grid))
        peer = peer_time(lambda: HyperhemisphericalGridDistribution.from_distribution(pr_b, n)) if pr_h is not None else None
        rows.append((f"{tag} from Bingham", t, peer, "incl. grid"))
        # products
        t = median_time(lambda: h4.multiply(h4))
        peer = peer_time(lambda: pr_h.multiply(pr_h)) if pr_h is not None else None
        rows.append((f"{tag} multiply histogram × histogram", t, peer, None))
        t = median_time(lambda: h4.multiply(other))
        rows.append((f"{tag} multiply × IsotropicBingham", t, None, None))
        # rotation
        L, R = Q.from_rotvec([0.3, 0.0, -0.4]), Q.from_rotvec([0.0, 1.2, 0.1])
        t = median_time(lambda: h4.rotate(L, R), repeats=20)
        rows.append((f"{tag} rotate (exact, lazy)", t, None, None))
        rot = h4.rotate(L, R)
        t = median_time(lambda: rot.on_grid())
        rows.append((f"{tag} rotate + re-tabulate on grid", t, None, None))
        # sampling
        t = median_time(lambda: h4.sample(100_000, rng=1))
        peer = None
        if pr_h is not None and level == 2:
            np.random.seed(0)
            peer = peer_time(lambda: pr_h.sample(200), repeats=1)
            peer = None if peer is None else peer * (100_000 / 200)
        rows.append((f"{tag} sample 10^5", t, peer, "MH, extrap."))
        # composition with isotropic noise
        noise = IsotropicBingham(Q.identity(), 200.0)
        clear_diffusion_kernel_cache()
        t_build = median_time(lambda: (clear_diffusion_kernel_cache(), diffusion_kernel(grid, noise)), repeats=1 if level == 3 else 3)
        T = diffusion_kernel(grid, noise)
        rows.append((f"{tag} diffusion kernel build, kappa=200 (nnz {T.nnz:,})", t_build, None, None))
        t = median_time(lambda: h4.compose(noise), repeats=5)
        rows.append((f"{tag} compose × IsotropicBingham (cached kernel)", t, None, None))
    table("GridHistogram (600-cell grids; pyrecest: HyperhemisphericalGridDistribution)", rows)


def bench_particles():
    src = IsotropicBingham(Q.identity(), 50.0)
    rows = []
    p4 = Particles(src.sample(10_000, rng=2))
    xq = np.concatenate([src.sample(5_000, rng=3), Q.random(5_000, rng=4)])
    t = median_time(lambda: p4.log_prob(xq))
    rows.append((f"prob, 10^4 particles × 10^4 queries (kappa {p4.bandwidth:.0f})", t, None, None))
    wide = Particles(Q.random(100_000, rng=5), bandwidth=5000.0)
    t = median_time(lambda: wide.log_prob(xq), repeats=3)
    rows.append(("prob, 10^5 spread particles × 10^4 queries (kappa 5000)", t, None, None))
    p5 = Particles(src.sample(100_000, rng=6), np.random.default_rng(7).random(100_000))
    t = median_time(lambda: p5.sample(1_000_000, rng=8))
    peer_d = None
    if HAVE_PYRECEST:
        peer_d = HyperhemisphericalDiracDistribution(p5.quats, p5.weights)
        peer = peer_time(lambda: peer_d.sample(1_000_000))
    else:
        peer = None
    rows.append(("sample 10^6 from 10^5 particles (resample)", t, peer, None))
    t = median_time(lambda: p5.sample(1_000_000, rng=8, smooth=True))
    rows.append(("sample 10^6, smoothed by the kernel", t, None, None))
    lik = IsotropicBingham(Q.from_rotvec([0.1, 0.0, 0.2]), 20.0)
    t = median_time(lambda: p5.multiply(lik))
    peer = peer_time(lambda: peer_d.reweigh(lambda d: lik.prob(d))) if peer_d is not None else None
    rows.append(("multiply (reweight) 10^5 particles × IsotropicBingham", t, peer, None))
    L, R = Q.from_rotvec([0.3, 0.0, -0.4]), Q.from_rotvec([0.0, 1.2, 0.1])
    t = median_time(lambda: p5.rotate(L, R))
    peer = (
        peer_time(lambda: peer_d.apply_function(lambda d: Q.multiply(Q.multiply(L, d), R))) if peer_d is not None else None
    )
    rows.append(("rotate 10^5 particles", t, peer, "apply_function"))
    table("Particles (pyrecest: HyperhemisphericalDiracDistribution)", rows)


def main():
    print("# GridHistogram and Particles benchmark")
    print(f"\npyrecest available: {HAVE_PYRECEST}. Times are medians over repeats (3 unless noted).")
    bench_histograms()
    bench_particles()


if __name__ == "__main__":
    main()
