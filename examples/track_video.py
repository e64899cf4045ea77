"""Track an object through a rendered video with each filter.

A mug turns along a smooth random trajectory and is occluded for part of the video. Each
frame is turned into a likelihood over the mug's orientation by template matching against
clean renders at the vertices of the 600-cell grid (``_template_matching.py``): sharp
where the view is clear, multimodal where the handle is hidden, flat-ish under occlusion.
The likelihoods are then fused over time by

* the histogram (grid) filter, and its forward-backward smoother;
* the particle filter;
* the Bingham filter, given the moment-matched Bingham of each frame's likelihood.

Every filter uses the same motion model, a random walk in the body frame with isotropic
Bingham noise (the angular velocity is not given to them), and the same outlier weight.
The script prints the median error and mean log-likelihood of the truth per method, and
writes a tracking plot and the Mollweide view of one ambiguous frame.

Run: ``python examples/track_video.py`` (about 20 s; ``ORIENTTRACK_FAST=1`` halves it).
"""

from __future__ import annotations

import time

import numpy as np
from _template_matching import FAST, TemplateMatcher, output_dir

from orienttrack import plot
from orienttrack import quaternion as Q
from orienttrack.data import RenderSettings, make_video
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.filters.bingham_filter import BinghamFilter
from orienttrack.filters.histogram_filter import HistogramFilter
from orienttrack.filters.particle_filter import ParticleFilter

OBJECT = "mug"
SIZE = 32
N_FRAMES = 40 if FAST else 80
SETTINGS = RenderSettings(background="plain", distractors=0, noise=0.03, lighting="uniform")


def main() -> None:
    start = time.perf_counter()
    matcher = TemplateMatcher(OBJECT, level=2, size=SIZE)
    # choose the likelihood's temperature on a separate, held-out video
    held_out = make_video(OBJECT, 30, seed=100, size=SIZE, settings=SETTINGS, progress=False)
    tau = matcher.calibrate(held_out.frames, held_out.quaternions)
    video = make_video(OBJECT, N_FRAMES, seed=1, size=SIZE, settings=SETTINGS, angular_speed=0.05,
                       occlusion_events=1, progress=False)
    truth = video.quaternions
    measurements = matcher.likelihoods(video.frames)
    print(f"{len(video)} frames of {OBJECT!r} ({int(video.occluded.sum())} occluded), "
          f"templates on {len(matcher.grid)} rotations, temperature {tau:g}")

    noise = IsotropicBingham(Q.identity(), kappa=200.0)  # about 5.7 degrees per axis per frame
    eps = 0.05  # outlier weight: any frame may be wrong with this probability
    grid = matcher.grid
    posteriors = {
        "per-frame": measurements,
        "histogram": HistogramFilter(grid=grid, noise=noise, outlier_weight=eps).run(measurements),
        "histogram smoother": HistogramFilter(grid=grid, noise=noise, outlier_weight=eps).smooth(measurements),
        "particle": ParticleFilter(n_particles=2000, noise=noise, outlier_weight=eps, rng=0).run(measurements),
        "bingham": BinghamFilter(noise=noise, outlier_weight=eps).run([m.to_bingham() for m in measurements]),
    }

    print("\n| method | median error (deg) | frames within 20 deg | mean log-likelihood of truth |")
    print("| --- | ---: | ---: | ---: |")
    errors = {}
    for name, beliefs in posteriors.items():
        modes = np.stack([b.mode() for b in beliefs])
        err = np.degrees(Q.angle(modes, truth))
        ll = np.array([float(b.log_prob(q)) for b, q in zip(beliefs, truth)])
        errors[name] = err
        print(f"| {name} | {np.median(err):.1f} | {np.mean(err < 20):.0%} | {ll.mean():.2f} |")
        assert np.all(np.isfinite(ll)), name

    # Fusing over time must beat reading each frame on its own.
    assert np.median(errors["histogram"]) < np.median(errors["per-frame"])
    assert np.median(errors["particle"]) < np.median(errors["per-frame"])

    out = output_dir()
    fig = plot.tracking(posteriors=posteriors, truth=truth, title=f"{OBJECT}: tracking a rendered video")
    for ax in fig.axes:
        for t in np.flatnonzero(video.occluded):
            ax.axvspan(t - 0.5, t + 0.5, color="0.9", zorder=0, lw=0)
    fig.savefig(out / "track_video.png", dpi=110)
    worst = int(np.argmax(errors["per-frame"]))
    fig = plot.mollweide(measurements[worst], truth=truth[worst],
                         title=f"frame {worst}: template-matching likelihood")
    fig.savefig(out / "track_video_frame.png", dpi=110)
    print(f"\nfigures in {out}/ ; {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
