"""Train the base pose CNN per object and report its held-out symmetric rotation error.

Run ``python benchmarks/bench_pose_net.py [--objects mug box block can] [--n-train 8000]
[--budget 180]``. For each object: render (or load from the user cache) a training set
and a held-out set with the realistic scene defaults, train :class:`PoseNet` under a
wall-clock budget, and print a markdown table of the training time, throughput and the
symmetry-aware rotation error of the point estimate (median / mean, fraction under 15
and 30 degrees), next to the error of a random guess under the same symmetry (chance).
Also the best-of-K error of the hypotheses head and the MC-dropout spread. Nothing is
written into the repository (datasets go to the user cache). pyrecest has no pose
estimator, so there is no peer column.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from orienttrack import quaternion as quat
from orienttrack import symmetry as sym
from orienttrack.data import OBJECTS, make_dataset


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--objects", nargs="+", default=["mug", "box", "block", "can"])
    ap.add_argument("--n-train", type=int, default=8000)
    ap.add_argument("--n-test", type=int, default=500)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--budget", type=float, default=180.0, help="training seconds per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None,
                    help="torch intra-op threads for training (default: torch's setting)")
    args = ap.parse_args()

    import torch

    from orienttrack.data.pose_net import evaluate_pose_net, train_pose_net

    rows = []
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for name in args.objects:
        o = OBJECTS[name]
        t = time.perf_counter()
        train = make_dataset(name, args.n_train, seed=args.seed, size=args.size, progress=False)
        test = make_dataset(name, args.n_test, seed=args.seed + 1000, size=args.size, progress=False)
        t_data = time.perf_counter() - t
        net = train_pose_net(train, epochs=args.epochs, time_budget_s=args.budget, seed=args.seed, progress=False,
                             num_threads=args.threads)
        m = net.metadata
        r = evaluate_pose_net(net, test)
        pred = net.predict(test.images, mc_dropout=10)
        hyp_err = np.degrees(sym.symmetric_angle(pred["hypotheses"], test.quaternions[:, None], o.symmetry))
        best_k = float(np.median(hyp_err.min(axis=1)))
        mc = pred["mc_quaternions"]
        spread = float(np.median(np.degrees(quat.angle(mc, pred["quaternion"][:, None]))))
        axis_err = np.degrees(sym.symmetric_angle(pred["quaternion"], test.quaternions,
                                                  sym.ContinuousSymmetry([0, 0, 1])))
        chance = np.degrees(sym.symmetric_angle(quat.random(20000, rng=1), quat.random(20000, rng=2), o.symmetry))
        rows.append((name, o.n_symmetries, len(train), m["epochs_run"], m["train_time_s"],
                     m["steps"] * m["batch_size"] / m["train_time_s"], r["median_deg"], r["mean_deg"],
                     r["acc15"], r["acc30"], best_k, spread, float(np.median(chance)), t_data,
                     float(np.median(axis_err))))
        print(f"{name}: median {r['median_deg']:.1f} deg after {m['train_time_s']:.0f} s", flush=True)

    print(f"\n### Base pose CNN, {args.size}x{args.size}, budget {args.budget:.0f} s per object, "
          f"torch threads {args.threads or torch.get_num_threads()}\n")
    print("| object | symmetries | train images | epochs | train time (s) | images/s | median err (deg) | "
          "mean err (deg) | <15 deg | <30 deg | best-of-K median (deg) | MC-dropout spread (deg) | "
          "chance median (deg) | z-axis median (deg) | data time (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.0f} | {r[5]:.0f} | {r[6]:.1f} | {r[7]:.1f} | "
              f"{r[8]:.2f} | {r[9]:.2f} | {r[10]:.1f} | {r[11]:.1f} | {r[12]:.1f} | {r[14]:.1f} | {r[13]:.0f} |")
    print("\nz-axis: angle between the estimated and true images of the object's z axis (the mug's, "
          "can's and block's long axis), i.e. the error left once rotation about that axis is ignored.")
    print("Errors are orienttrack.symmetry.symmetric_angle (rotation angle to the nearest symmetric copy; "
          "axis angle for continuous symmetries) on the held-out set.")


if __name__ == "__main__":
    main()
