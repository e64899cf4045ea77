"""Filters and smoothers: accuracy on simulated sequences, and speed against pyrecest 2.4.2.

Run ``python benchmarks/bench_filters.py`` (add ``--quick`` for shorter sequences and fewer
repeats, ``--particles`` for the particle-filter speed rows only, ``--busy`` to repeat those
with a busy loop on another core, ``--cpu`` to time by CPU time). Prints markdown tables:

1. **Accuracy** on seeded sequences from :func:`orienttrack.filters.simulate_sequence`, per
   filter: mean rotation-angle error of the point estimate (degrees; symmetry-aware for the
   symmetric object), mean log-likelihood of the truth (volume-``pi^2`` measure; the orbit
   density for the symmetric object) and calibration (fraction of truths inside the 50% and
   90% highest-density regions), against the per-frame measurements.

   * *sharp*: 200 frames, per-frame concentrations 20-200 (per-axis std 18-5.7 degrees),
     odometry noise kappa 200, 5% missing frames, 5% outliers;
   * *broad*: 200 frames, concentrations 10-60, odometry noise kappa 60 (resolved by the
     level-2 grid), 5% missing, no outliers;
   * *symmetric*: a C2-symmetric object, broad noise, measurements on either symmetric mode;
     filters get the symmetrised measurements.

2. **Speed**, medians over repeats, side by side with pyrecest where it has the feature, and
   the ratio pyrecest / orienttrack: Bingham filter predict+update (one track, and 1000
   batched tracks), histogram filter predict+update (pyrecest's
   ``HyperhemisphericalGridFilter`` at 4,000 cells against the 600-cell grid at levels 2 and
   3 and the HEALPix grid of 4,608 cells), particle filter at 10^4 and 10^5 particles
   (with a Bingham and a histogram likelihood; 40 steps each, about half of which resample:
   the median step, the median predict and update, the mean step and the median of the steps
   without and with a resample), filterpy's resamplers against the vectorised ones, and the
   gtsam smoother over 1000 frames.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import tracemalloc
import warnings

os.environ.setdefault("PYRECEST_BACKEND", "numpy")

import numpy as np  # noqa: E402

from orienttrack import quaternion as Q  # noqa: E402
from orienttrack.distributions.bingham import Bingham, IsotropicBingham  # noqa: E402
from orienttrack.distributions.histogram import GridHistogram  # noqa: E402
from orienttrack.filters import (  # noqa: E402
    BinghamFilter,
    GtsamSmoother,
    HistogramFilter,
    ParticleFilter,
    evaluation as ev,
    simulate_sequence,
)
from orienttrack.filters import particle_filter as pfm  # noqa: E402
from orienttrack.grids import healpix_so3_grid, so3_grid  # noqa: E402
from orienttrack.symmetry import cyclic  # noqa: E402

QUICK = "--quick" in sys.argv
REPEATS = 3 if QUICK else 7
N_FRAMES = 80 if QUICK else 200

try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import pyrecest.backend
        from pyrecest.distributions import (
            BinghamDistribution,
            HyperhemisphericalDiracDistribution,
            VonMisesFisherDistribution,
            WatsonDistribution,
        )
        from pyrecest.filters import BinghamFilter as PyrecestBinghamFilter
        from pyrecest.filters import HyperhemisphericalGridFilter, HyperhemisphericalParticleFilter
    HAVE_PYRECEST = pyrecest.backend.__backend_name__ == "numpy"
except Exception:  # pragma: no cover - optional peer library
    HAVE_PYRECEST = False

try:
    import filterpy.monte_carlo as filterpy_mc
except Exception:  # pragma: no cover
    filterpy_mc = None


#: ``--cpu``: time by this process's CPU time instead of wall time (on a shared, overloaded
#: machine the wall time mostly measures how long the process waited for a core; every
#: kernel of the filters runs on the calling thread, so CPU time is the work done).
CLOCK = time.process_time if "--cpu" in sys.argv else time.perf_counter


def median_time(fn, repeats=REPEATS, setup=None):
    times = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = CLOCK()
        fn()
        times.append(CLOCK() - t0)
    return statistics.median(times)


def _busy_core():
    """A process spinning on one core (for the ``--busy`` rows)."""
    import subprocess

    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def ms(t):
    return "n/a" if t is None else f"{t * 1e3:.3g} ms"


def ratio(a, b):
    return "" if a is None or b is None else f"{a / b:.3g}x"


# ------------------------------------------------------------------------ accuracy
def _row(name, beliefs, seq, symmetry=None, estimate="auto", rng=0):
    err = np.degrees(ev.mean_angular_error(beliefs, seq.truth, symmetry=symmetry, estimate=estimate))
    ll = ev.mean_log_likelihood(beliefs, seq.truth, symmetry=symmetry)
    cov = ev.hdr_coverage(beliefs, seq.truth, levels=(0.5, 0.9), n_samples=500, rng=rng, symmetry=symmetry)
    return f"| {name} | {err:.2f} | {ll:.2f} | {cov[0]:.2f} | {cov[1]:.2f} |"


def accuracy():
    header = "| filter | mean error (deg) | mean log-lik | in 50% HDR | in 90% HDR |\n|---|---|---|---|---|"
    out = []

    seq = simulate_sequence(N_FRAMES, rng=3, kappa_range=(20.0, 200.0), motion_kappa=200.0,
                            missing_rate=0.05, outlier_rate=0.05)
    m, d, w = seq.measurements, seq.deltas, seq.motion_noise
    rows = [_row("per-frame measurements", m, seq)]
    rows.append(_row("BinghamFilter (outlier weight 0.05)", BinghamFilter(noise=w, outlier_weight=0.05).run(m, d), seq))
    rows.append(_row("BinghamFilter (no outlier weight)", BinghamFilter(noise=w).run(m, d), seq))
    hf = HistogramFilter(grid=so3_grid(3), noise=w, outlier_weight=0.05)
    sm, fl = hf.smooth(m, d, return_filtered=True)
    rows.append(_row("HistogramFilter level 3, filtered (eps 0.05)", fl, seq))
    rows.append(_row("HistogramFilter level 3, smoothed (eps 0.05)", sm, seq))
    rows.append(_row("ParticleFilter 5,000 (eps 0.05)", ParticleFilter(n_particles=5000, noise=w, outlier_weight=0.05, rng=0).run(m, d), seq))
    rows.append(_row("GtsamSmoother (Gaussian)", GtsamSmoother(noise=w).smooth(m, d), seq))
    rows.append(_row("GtsamSmoother (Cauchy)", GtsamSmoother(noise=w, robust="cauchy").smooth(m, d), seq))
    out.append(f"### Accuracy, *sharp* sequence ({N_FRAMES} frames, kappa 20-200, 5% missing, 5% outliers)\n\n{header}\n" + "\n".join(rows))

    seq = simulate_sequence(N_FRAMES, rng=0, kappa_range=(10.0, 60.0), motion_kappa=60.0,
                            missing_rate=0.05, outlier_rate=0.0)
    m, d, w = seq.measurements, seq.deltas, seq.motion_noise
    rows = [_row("per-frame measurements", m, seq)]
    rows.append(_row("BinghamFilter", BinghamFilter(noise=w).run(m, d), seq))
    hf = HistogramFilter(grid=so3_grid(2), noise=w)
    sm, fl = hf.smooth(m, d, return_filtered=True)
    rows.append(_row("HistogramFilter level 2, filtered", fl, seq))
    rows.append(_row("HistogramFilter level 2, smoothed", sm, seq))
    path = HistogramFilter(grid=so3_grid(2), noise=w).map_path(m, d)
    map_err = np.degrees(np.mean(Q.angle(path, seq.truth)))
    rows.append(f"| HistogramFilter level 2, MAP path (Viterbi) | {map_err:.2f} | | | |")
    rows.append(_row("ParticleFilter 5,000", ParticleFilter(n_particles=5000, noise=w, rng=0).run(m, d), seq))
    rows.append(_row("GtsamSmoother", GtsamSmoother(noise=w).smooth(m, d), seq))
    out.append(f"### Accuracy, *broad* sequence ({N_FRAMES} frames, kappa 10-60, 5% missing)\n\n{header}\n" + "\n".join(rows))

    sym = cyclic(2)
    n_sym = N_FRAMES // 2
    seq = simulate_sequence(n_sym, rng=5, kappa_range=(10.0, 60.0), motion_kappa=60.0,
                            missing_rate=0.05, outlier_rate=0.0, symmetry=sym)
    m, d, w = seq.measurements, seq.deltas, seq.motion_noise
    msym = seq.symmetrized_measurements()
    rows = [_row("per-frame measurements", m, seq, symmetry=sym, estimate="mode")]
    rows.append(_row("BinghamFilter on raw single-mode measurements", BinghamFilter(noise=w).run(m, d), seq, symmetry=sym))
    rows.append(_row("BinghamFilter on symmetrised measurements", BinghamFilter(noise=w).run(msym, d), seq, symmetry=sym))
    rows.append(_row("HistogramFilter level 2, symmetrised", HistogramFilter(grid=so3_grid(2), noise=w).run(msym, d), seq, symmetry=sym, estimate="mode"))
    rows.append(_row("ParticleFilter 3,000, symmetrised", ParticleFilter(n_particles=3000, noise=w, rng=0).run(msym, d), seq, symmetry=sym, estimate="mode"))
    out.append(f"### Accuracy, *symmetric* object (C2, {n_sym} frames; symmetric error, orbit log-likelihood)\n\n{header}\n" + "\n".join(rows))
    return "\n\n".join(out)


# --------------------------------------------------------------------------- speed
def _bingham_rows(rows):
    rng = np.random.default_rng(0)
    aniso = Bingham(np.eye(4)[:, [1, 2, 3, 0]], [-300.0, -200.0, -100.0, 0.0])
    iso = IsotropicBingham(Q.identity(), 300.0)
    prior = Bingham(Q.left_matrix(Q.random(rng=rng)), [-60.0, -50.0, -40.0, 0.0])
    z = Q.random(rng=rng)
    like = IsotropicBingham(z, 100.0)

    iso_prior = IsotropicBingham(Q.random(rng=rng), 50.0)
    for label, noise, start in (("anisotropic noise", aniso, prior), ("isotropic noise and prior", iso, iso_prior)):
        f = BinghamFilter(start, noise=noise)
        delta = Q.from_rotvec([0.01, 0.02, 0.0])
        one = BinghamFilter(start, noise=noise)
        one.predict()
        exact = start.compose(noise)

        def ours():
            f.predict(delta)
            f.update(like)

        ours()
        t_ours = median_time(ours, repeats=max(REPEATS, 20))
        t_py, note = None, ""
        if HAVE_PYRECEST:
            pf = PyrecestBinghamFilter()
            bw = BinghamDistribution(np.array(noise.Z), np.array(noise.M))
            bv = BinghamDistribution(np.array([-100.0, -100.0, -100.0, 0.0]), np.eye(4)[:, [1, 2, 3, 0]])

            def theirs():
                pf.predict_identity(bw)
                pf.update_identity(bv, z)

            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    pf.filter_state = BinghamDistribution(np.array(start.Z), np.array(start.M))
                    pf.predict_identity(bw)
                    z_py = float(np.asarray(pf.filter_state.Z)[0])
                    note = (f"; after one predict z1: pyrecest {z_py:.1f}, orienttrack {one.Z[0, 0]:.1f}, "
                            f"Bingham.compose {exact.Z[0]:.1f}")
                    pf.filter_state = BinghamDistribution(np.array(start.Z), np.array(start.M))
                    theirs()
                    t_py = median_time(theirs)
            except Exception as exc:  # pragma: no cover
                note = f" (pyrecest raised {type(exc).__name__})"
        rows.append(f"| Bingham filter predict+update, 1 track, {label}{note} | {ms(t_py)} | {ms(t_ours)} | {ratio(t_py, t_ours)} |")

    for B in (1000,):
        priors_M = np.stack([Q.left_matrix(q) for q in Q.random(B, rng=rng)])
        Z = np.tile([-300.0, -250.0, -200.0, 0.0], (B, 1))
        fb = BinghamFilter.from_arrays(priors_M, Z, noise=IsotropicBingham(Q.identity(), 2000.0))
        deltas = Q.from_rotvec(rng.normal(size=(B, 3)) * 0.03)
        A = np.stack([IsotropicBingham(q, 200.0).exponent_matrix for q in Q.multiply(fb.modes(), deltas)])

        def step():
            fb.predict(deltas)
            fb.update(A)

        step()
        t = median_time(step, repeats=max(REPEATS, 50))
        rows.append(f"| Bingham filter predict+update, {B} batched tracks (isotropic noise) | | {ms(t)} | |")


def _histogram_rows(rows):
    noise = IsotropicBingham(Q.identity(), 400.0)
    like_b = IsotropicBingham(Q.from_rotvec([0.1, 0.2, 0.3]), 100.0)
    delta = Q.from_rotvec([0.01, 0.02, 0.0])
    t_py = None
    if HAVE_PYRECEST:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            g = HyperhemisphericalGridFilter(4000, 3)
            wn = WatsonDistribution(np.array([0.0, 0.0, 0.0, 1.0]), 400.0)
            wm = WatsonDistribution(np.array([0.0, 0.0, 0.0, 1.0]), 100.0)
            zq = np.array([0.1, 0.2, 0.3, 0.9]) / np.linalg.norm([0.1, 0.2, 0.3, 0.9])

            def theirs():
                g.predict_identity(wn)
                g.update_identity(wm, zq)

            theirs()
            t_py = median_time(theirs, repeats=3)
    rows.append(f"| pyrecest HyperhemisphericalGridFilter, 4,000 cells (dense N x N transition per step) | {ms(t_py)} | | |")
    for name, grid in (("600-cell level 2, 3,240 cells", so3_grid(2)), ("HEALPix level 2, 4,608 cells", healpix_so3_grid(2)),
                       ("600-cell level 3, 25,680 cells", so3_grid(3))):
        tracemalloc.start()
        t0 = time.perf_counter()
        hf = HistogramFilter(grid=grid, noise=noise)
        hf.predict(delta)  # builds and caches the kernel
        build = time.perf_counter() - t0
        hf.update(like_b)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        K = hf.belief.transition_matrix(noise, tol=hf.tol)
        hist_like = GridHistogram.from_distribution(like_b, grid)

        def step_b():
            hf.predict(delta)
            hf.update(like_b)

        def step_h():
            hf.predict(delta)
            hf.update(hist_like)

        t_b = median_time(step_b, repeats=max(REPEATS, 10))
        t_h = median_time(step_h, repeats=max(REPEATS, 5))
        mem = (f"kernel {K.nnz:,} nonzeros, {(K.data.nbytes + K.indices.nbytes + K.indptr.nbytes) / 2**20:.0f} MiB, "
               f"built once in {build:.1f} s, peak traced allocation while building {peak / 2**20:.0f} MiB")
        cmp = t_py if "4,608" in name else None
        rows.append(f"| HistogramFilter {name}, Bingham likelihood ({mem}) | {ms(cmp)} | {ms(t_b)} | {ratio(cmp, t_b)} |")
        rows.append(f"| HistogramFilter {name}, histogram likelihood | | {ms(t_h)} | |")


def _particle_rows(rows, totals=None):
    """The particle-filter rows; ``totals``, when given, gets ``{row: (total, predict, update)}``."""
    noise = IsotropicBingham(Q.identity(), 400.0)
    like_b = IsotropicBingham(Q.from_rotvec([0.1, 0.2, 0.3]), 100.0)
    hist_like = GridHistogram.from_distribution(like_b, so3_grid(2))
    cell_like = GridHistogram(hist_like.grid, hist_like.probabilities, k=1)
    delta = Q.from_rotvec([0.01, 0.02, 0.0])
    # the grid's candidate lists for k = 4 and k = 1 are built on first use (once per grid)
    hist_like.prob(Q.identity())
    cell_like.prob(Q.identity())
    for n in (10_000, 100_000):
        prior = IsotropicBingham(Q.from_rotvec([0.1, 0.2, 0.3]), 50.0)
        pf = ParticleFilter(prior, n_particles=n, noise=noise, rng=0)
        for label, like in (("Bingham likelihood", like_b), ("histogram likelihood (level 2, k = 4 interpolation)", hist_like),
                            ("histogram likelihood (level 2, k = 1, the cell's value)", cell_like)):
            parts = {"predict": [], "update": [], "plain": [], "resampling": []}

            def step(like=like):
                k = pf.n_resamples
                t0 = CLOCK()
                pf.predict(delta)
                t1 = CLOCK()
                pf.update(like)
                t2 = CLOCK()
                parts["predict"].append(t1 - t0)
                parts["update"].append(t2 - t1)
                parts["resampling" if pf.n_resamples > k else "plain"].append(t2 - t0)

            for _ in range(2):  # steady state: lazily built lookup tables are in place
                step()
            for v in parts.values():
                v.clear()
            resamples = pf.n_resamples
            # enough steps for the mean to see resampling at its rate (the median of steps of
            # which about half resample falls anywhere between the two kinds of step)
            steps = 40
            t = median_time(step, repeats=steps)
            mean = statistics.fmean(parts["plain"] + parts["resampling"])
            kinds = ", ".join(f"{k} {ms(statistics.median(parts[k]))}" for k in ("plain", "resampling") if parts[k])
            split = (f"; per step: predict {ms(statistics.median(parts['predict']))}, update "
                     f"{ms(statistics.median(parts['update']))}, resampled in {pf.n_resamples - resamples} of {steps}; "
                     f"mean step {ms(mean)} ({kinds})")
            t_py = None
            if HAVE_PYRECEST and n == 10_000 and label.startswith("Bingham"):
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        pp = HyperhemisphericalParticleFilter(n, 3)
                        x = Q.random(n, rng=1)[:, [1, 2, 3, 0]]
                        x[x[:, 3] < 0] *= -1
                        pp.set_state(HyperhemisphericalDiracDistribution(x))
                        vmf = VonMisesFisherDistribution(np.array([0.0, 0.0, 0.0, 1.0]), 400.0)
                        wl = WatsonDistribution(np.array([0.2, 0.3, 0.1, 0.93]) / np.linalg.norm([0.2, 0.3, 0.1, 0.93]), 100.0)

                        def theirs():
                            pp.predict_identity(vmf)
                            pp.update_nonlinear_using_likelihood(wl.pdf)

                        t_py = median_time(theirs, repeats=1)
                except Exception:
                    t_py = None
            py_note = ""
            if n == 100_000 and label.startswith("Bingham"):
                py_note = " (pyrecest not run: its predict loops over particles in Python)"
            rows.append(f"| ParticleFilter {n:,} particles, {label}{py_note}{split} | {ms(t_py)} | {ms(t)} | {ratio(t_py, t)} |")
            if totals is not None:
                totals[f"ParticleFilter {n:,} particles, {label}"] = (
                    t, statistics.median(parts["predict"]), statistics.median(parts["update"]), mean)

    if filterpy_mc is not None:
        for n in (10_000, 100_000):
            w = np.random.default_rng(0).random(n)
            w /= w.sum()
            for name in ("systematic", "stratified", "residual", "multinomial"):
                theirs = getattr(filterpy_mc, f"{name}_resample")
                t_f = median_time(lambda: theirs(w), repeats=3)
                t_o = median_time(lambda: pfm.RESAMPLERS[name](w, rng=0), repeats=max(REPEATS, 10))
                rows.append(f"| resampling {n:,}: filterpy {name}_resample vs vectorised | {ms(t_f)} (filterpy) | {ms(t_o)} | {ratio(t_f, t_o)} |")


def _gtsam_rows(rows):
    seq = simulate_sequence(1000, rng=1, kappa_range=(20.0, 200.0), motion_kappa=200.0,
                            missing_rate=0.05, outlier_rate=0.0)
    sm = GtsamSmoother(noise=seq.motion_noise)
    sm.solve(seq.measurements, seq.deltas)
    t_solve = median_time(lambda: sm.solve(seq.measurements, seq.deltas), repeats=3)
    t_smooth = median_time(lambda: sm.smooth(seq.measurements, seq.deltas), repeats=3)
    rows.append(f"| GtsamSmoother 1000 frames: graph, Levenberg-Marquardt, all marginals (solve) | | {ms(t_solve)} | |")
    rows.append(f"| GtsamSmoother 1000 frames, also building 1000 IsotropicBingham beliefs (smooth) | | {ms(t_smooth)} | |")


def speed():
    rows = ["| operation | pyrecest 2.4.2 | orienttrack | ratio |", "|---|---|---|---|"]
    _bingham_rows(rows)
    _histogram_rows(rows)
    _particle_rows(rows)
    _gtsam_rows(rows)
    return "### Speed (medians)\n\n" + "\n".join(rows)


def main():
    print(f"# Filters benchmark ({'quick' if QUICK else 'full'}; pyrecest {'available' if HAVE_PYRECEST else 'missing'})\n")
    if "--particles" in sys.argv:  # only the particle-filter and resampling rows
        rows = ["| operation | pyrecest 2.4.2 | orienttrack | ratio |", "|---|---|---|---|"]
        idle = {}
        _particle_rows(rows, idle)
        print("### Speed (medians)\n\n" + "\n".join(rows))
        if "--busy" in sys.argv:  # the same rows again with another core kept busy
            busy = _busy_core()
            loaded = {}
            try:
                again = ["| operation | pyrecest 2.4.2 | orienttrack | ratio |", "|---|---|---|---|"]
                _particle_rows(again, loaded)
            finally:
                busy.kill()
            print("\n### The same with a busy loop on another core\n\n" + "\n".join(again))
            table = ["| row | step (predict / update), mean step | with a busy core | slowdown (step / predict / update / mean step) |",
                     "|---|---|---|---|"]
            for key, (t, p, u, m) in idle.items():
                tb, pb, ub, mb = loaded[key]
                table.append(f"| {key} | {ms(t)} ({ms(p)} / {ms(u)}), {ms(m)} | {ms(tb)} ({ms(pb)} / {ms(ub)}), {ms(mb)} | "
                             f"{tb / t:.2f}x / {pb / p:.2f}x / {ub / u:.2f}x / {mb / m:.2f}x |")
            print("\n### Slowdown with a busy core (same run)\n\n" + "\n".join(table))
        return
    print(speed())
    print()
    print(accuracy())


if __name__ == "__main__":
    main()
