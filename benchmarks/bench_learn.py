"""Learned orientation-distribution estimators: training time and inference time per frame.

Run ``python benchmarks/bench_learn.py`` (``--quick`` for a smaller run). Prints markdown
tables:

1. training time of every estimator on synthetic frames (:class:`SyntheticFeatures`,
   64 + 1 features, training grid ``so3_grid(1)``, 420 vertices), at the default widths, for a
   fixed number of epochs (no early stopping), with the validation log-likelihood reached;
   the learned comparison at the paper's width (4096) is timed per optimiser step and
   extrapolated to an epoch;
2. inference time per frame (vectorised ``log_likelihood`` and ``predict``, which builds the
   distribution objects) at grid levels 2 (3,240 vertices) and 3 (25,680 vertices), for the
   learned comparison at its default width (256) and at the paper's width (4096);
3. side by side with pyrecest 2.4.2 where it has the feature: the MC-dropout baseline's
   per-frame Bingham fit to 50 samples, and the per-frame isotropic Bingham density;
4. the paper-size learned comparison: 4096 wide, its loss summed over the full grid, trained
   end to end on ``--device`` (``cuda`` for a GPU: by default ``so3_grid(2)``, 3,240 vertices,
   1,000 frames, 5 epochs; ``cpu``: a reduced size by default, ``so3_grid(0)``, 64 frames, one
   epoch), with the time per epoch and the validation log-likelihood reached. Sizes can be set
   with ``--paper-level``, ``--paper-frames`` and ``--paper-epochs``.

Times are medians over ``--repeats`` runs (wall clock, seconds). Torch uses
``--threads`` intra-op threads (default 1, so that numbers are comparable on a shared machine).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

os.environ.setdefault("PYRECEST_BACKEND", "numpy")

import numpy as np
import torch

from orienttrack.grids import so3_grid
from orienttrack.learn import (
    ConfusionMatrixHistogram,
    CosineSimilarityHistogram,
    DirectHistogramRegression,
    FixedIsotropicBingham,
    FullBinghamRegression,
    IsotropicBinghamMixture,
    IsotropicBinghamRegression,
    LearnedComparisonHistogram,
    MCDropoutBingham,
    SyntheticFeatures,
    UniformEstimator,
)
from orienttrack.learn.losses import histogram_log_likelihood_from_logits

try:
    from pyrecest.distributions import BinghamDistribution

    HAVE_PYRECEST = True
except ImportError:  # pragma: no cover - optional peer library
    HAVE_PYRECEST = False


def median_time(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def fmt(x, unit=" s"):
    if x is None:
        return "n/a"
    if x >= 100:
        return f"{x:.0f}{unit}"
    if x >= 1:
        return f"{x:.2f}{unit}"
    if x >= 1e-3:
        return f"{x * 1e3:.2f} ms"
    return f"{x * 1e6:.1f} µs"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames and epochs")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu", help="torch device of the neural estimators (cpu or cuda)")
    ap.add_argument("--paper-level", type=int, default=None, help="grid level of the paper-size comparison")
    ap.add_argument("--paper-frames", type=int, default=None, help="training frames of the paper-size comparison")
    ap.add_argument("--paper-epochs", type=int, default=None, help="epochs of the paper-size comparison")
    ap.add_argument("--only-paper-size", action="store_true", help="run only the paper-size comparison")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        ap.error(f"--device {args.device}: CUDA is not available in this torch installation")
    if args.only_paper_size:
        paper_size_comparison(args)
        return
    n_train, n_val, n_test, epochs = (300, 100, 50, 2) if args.quick else (1000, 200, 200, 5)
    R = args.repeats

    syn = SyntheticFeatures(n_features=64, kappa_easy=50.0, kappa_hard=10.0, seed=0)
    train, val, test = syn.frames(n_train, rng=1), syn.frames(n_val, rng=2), syn.frames(n_test, rng=3)
    grids = {lvl: so3_grid(lvl) for lvl in (1, 2, 3)}
    gfeat = {lvl: syn.grid_features(g) for lvl, g in grids.items()}

    dev = args.device
    print(f"# Learned estimators (torch {torch.__version__}, {args.threads} thread(s), device {dev}); "
          f"{n_train} training / {n_val} validation frames, {train.n_features} features\n")

    # ------------------------------------------------------------------ training
    fit_kw = dict(epochs=epochs, progress=False, seed=0)
    estimators = {
        "Uniform": lambda: UniformEstimator(),
        "Fixed isotropic Bingham (Sobol, 128)": lambda: FixedIsotropicBingham(),
        "Isotropic Bingham mixture (Sobol, 128)": lambda: IsotropicBinghamMixture(),
        "MC-dropout Bingham (S=50)": lambda: MCDropoutBingham(),
        "Confusion matrix (level 2)": lambda: ConfusionMatrixHistogram(grid=grids[2]),
        "Cosine similarity (level 1)": lambda: CosineSimilarityHistogram(gfeat[1]),
        "Isotropic Bingham regression (640/256/128)": lambda: IsotropicBinghamRegression(patience=10**6, device=dev),
        "Full Bingham regression (640/256/128)": lambda: FullBinghamRegression(patience=10**6, device=dev),
        "Direct histogram regression (256, level 2)": lambda: DirectHistogramRegression(grid=grids[2], patience=10**6,
                                                                                        device=dev),
        "Learned comparison (256, level 1)": lambda: LearnedComparisonHistogram(gfeat[1], patience=10**6, device=dev),
    }
    fitted = {}
    print("## Training time\n")
    print("| estimator | epochs | fit time (median) | per epoch | validation log-likelihood |")
    print("|---|---|---|---|---|")
    for name, make in estimators.items():
        neural = hasattr(make(), "net")
        reps = 1 if neural else R
        t, est = median_time(lambda make=make: make().fit(train, val, **fit_kw), reps)
        fitted[name] = est
        ll = est.mean_log_likelihood(val, clip=None)
        print(f"| {name} | {epochs if neural else '-'} | {fmt(t, ' s')} | {fmt(t / epochs, ' s') if neural else '-'} "
              f"| {ll:.3f} |")

    # the paper's width: one optimiser step on 32 frames x 420 vertices, extrapolated
    wide = LearnedComparisonHistogram(gfeat[1], hidden=4096)
    wide.fit(train[:32], val[:8], epochs=1, progress=False, seed=0)  # builds and initialises the network
    tens = wide._tensors(train[:32])
    opt = torch.optim.Adam(wide.net.parameters(), lr=1e-3)
    wide.net.train()

    def step():
        loss = -histogram_log_likelihood_from_logits(wide.net(tens["features"], wide._train_vertices),
                                                     tens["index"], tens["weights"]).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    t_step, _ = median_time(step, R)
    wide.net.eval()
    per_epoch = t_step * n_train / 32
    print(f"| Learned comparison (4096, level 1): one step of 32 frames | - | {fmt(t_step, ' s')} "
          f"| {fmt(per_epoch, ' s')} (extrapolated) | - |")

    # ----------------------------------------------------------------- inference
    print("\n## Inference time per frame\n")
    print("| estimator | grid | log_likelihood per frame | predict per frame | mean test log-likelihood |")
    print("|---|---|---|---|---|")

    def row(name, grid_label, est, batch, **kw):
        t_ll, ll = median_time(lambda: est.log_likelihood(batch, **kw), R)
        t_pr, _ = median_time(lambda: est.predict(batch, **kw), R)
        print(f"| {name} | {grid_label} | {fmt(t_ll / len(batch))} | {fmt(t_pr / len(batch))} | {np.mean(ll):.3f} |")

    for name in ("Uniform", "Fixed isotropic Bingham (Sobol, 128)", "Isotropic Bingham mixture (Sobol, 128)",
                 "MC-dropout Bingham (S=50)", "Isotropic Bingham regression (640/256/128)",
                 "Full Bingham regression (640/256/128)"):
        row(name, "-", fitted[name], test)
    row("Confusion matrix", "level 2", fitted["Confusion matrix (level 2)"], test)
    print("| Confusion matrix | level 3 | n/a (the N x N matrix would hold 6.6e8 entries) | n/a | - |")
    row("Direct histogram regression (256)", "level 2", fitted["Direct histogram regression (256, level 2)"], test)
    direct3 = DirectHistogramRegression(grid=grids[3], patience=10**6).fit(train, val, epochs=1, progress=False)
    row("Direct histogram regression (256, 1 epoch)", "level 3", direct3, test)
    for lvl in (2, 3):
        row("Cosine similarity", f"level {lvl}", fitted["Cosine similarity (level 1)"], test, grid_features=gfeat[lvl])
    comp = fitted["Learned comparison (256, level 1)"]
    for lvl in (2, 3):
        row("Learned comparison (256)", f"level {lvl}", comp, test[:50], grid_features=gfeat[lvl])
    for lvl, n in ((2, 4), (3, 1)):
        row(f"Learned comparison (4096, {n} frame(s))", f"level {lvl}", wide, test[:n], grid_features=gfeat[lvl])

    # -------------------------------------------------------------- vs pyrecest
    if not HAVE_PYRECEST:
        print("\npyrecest is not installed: no side-by-side table.")
    else:
        pyrecest_side_by_side(test, fitted, R)
    paper_size_comparison(args)


def paper_size_comparison(args):
    """Train the 4096-wide learned comparison on the full grid on ``args.device``; print its time."""
    cuda = args.device.startswith("cuda")
    level = args.paper_level if args.paper_level is not None else (2 if cuda else 0)
    n = args.paper_frames if args.paper_frames is not None else (1000 if cuda else 64)
    epochs = args.paper_epochs if args.paper_epochs is not None else (5 if cuda else 1)
    syn = SyntheticFeatures(n_features=64, kappa_easy=50.0, kappa_hard=10.0, seed=0)
    train, val = syn.frames(n, rng=1), syn.frames(max(16, n // 5), rng=2)
    gf = syn.grid_features(so3_grid(level))
    est = LearnedComparisonHistogram(gf, hidden=4096, patience=10**6, device=args.device)

    def sync():
        if cuda:
            torch.cuda.synchronize()

    sync()
    t = time.perf_counter()
    est.fit(train, val, epochs=epochs, progress=False, seed=0)
    sync()
    total = time.perf_counter() - t
    ll = est.mean_log_likelihood(val, clip=None)
    print("\n## Paper-size learned comparison (4096 wide, loss over the full grid)\n")
    print("| device | grid | frames | epochs | fit time | per epoch | validation log-likelihood |")
    print("|---|---|---|---|---|---|---|")
    print(f"| {args.device} | level {level} ({len(gf)} vertices) | {n} | {est.training_summary()['epochs']} "
          f"| {fmt(total)} | {fmt(total / epochs)} | {ll:.3f} |")


def pyrecest_side_by_side(test, fitted, R):
    print("\n## Side by side with pyrecest 2.4.2\n")
    print("| task | orienttrack | pyrecest | ratio (pyrecest / orienttrack) |")
    print("|---|---|---|---|")
    n_pr = 20
    samples = test.dropout_samples[:n_pr]
    sub = test[:n_pr]
    ours, _ = median_time(lambda: MCDropoutBingham().predict(sub), R)

    def pr_fit():
        out = []
        for s in samples:
            S = s.T @ s / len(s)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out.append(BinghamDistribution.fit_to_moment(S))
        return out

    theirs, _ = median_time(pr_fit, R)
    print(f"| Bingham MLE fit to 50 dropout samples, per frame | {fmt(ours / n_pr)} | {fmt(theirs / n_pr)} "
          f"| {theirs / ours:.1f} |")
    fixed = fitted["Fixed isotropic Bingham (Sobol, 128)"]
    ours, _ = median_time(lambda: fixed.log_likelihood(test), R)
    kappa = fixed.kappa

    def pr_iso():
        out = []
        for p, t in zip(test.point[:n_pr], test.truth[:n_pr]):
            # isotropic Bingham about p: Z = (-kappa, -kappa, -kappa, 0), last column the mode
            M = np.linalg.qr(np.column_stack([p, np.eye(4)[:, :3]]))[0][:, [1, 2, 3, 0]]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d = BinghamDistribution(np.array([-kappa, -kappa, -kappa, 0.0]), M)
                out.append(d.pdf(t[None]))
        return out

    theirs, _ = median_time(pr_iso, R)
    print(f"| isotropic Bingham density of the truth, per frame (each its own mean) | {fmt(ours / len(test))} "
          f"| {fmt(theirs / n_pr)} | {(theirs / n_pr) / (ours / len(test)):.0f} |")


if __name__ == "__main__":
    main()
