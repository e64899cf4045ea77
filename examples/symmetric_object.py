"""Track a symmetric object: histogram filter versus Bingham filter.

A regular tetrahedron has 12 rotations that leave it looking the same (the group T). From
images alone its orientation is defined only up to that group, so every frame's
template-matching likelihood (``_template_matching.py``) has 12 equal modes.

* The **histogram filter** carries the whole 12-modal belief through time: every mode
  follows the motion, the mass stays split equally between the symmetric copies of the
  truth, and the track is right up to symmetry in every frame.
* The **Bingham filter** has a single (antipodal) mode. Given the moment-matched Bingham of
  each 12-modal likelihood it sees an almost uniform measurement and drifts; given the
  symmetrised mixture of an isotropic Bingham at each frame's best template (the exact
  12-modal likelihood, collapsed to one Bingham after each update) it averages the copies
  away; given only the isotropic Bingham at the best template it tracks as long as that
  template is right, and jumps between copies when it is not.

Errors are symmetric rotation errors (to the nearest symmetric copy of the truth). The
600-cell grid contains the tetrahedral group, so the copies sit on equivalent vertices; for
a group the grid lacks (the D4 of the ``block``, with its 4-fold axis) the copies fall at
different offsets from the vertices, and over many frames the filter favours the copies
that happen to lie nearer to vertices.

Run: ``python examples/symmetric_object.py`` (about 15 s; ``ORIENTTRACK_FAST=1`` shrinks it).
"""

from __future__ import annotations

import numpy as np
from _template_matching import FAST, TemplateMatcher, output_dir

from orienttrack import plot
from orienttrack import quaternion as Q
from orienttrack.data import RenderSettings, get_object, make_video
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.filters.bingham_filter import BinghamFilter
from orienttrack.filters.histogram_filter import HistogramFilter
from orienttrack.symmetry import symmetric_angle, symmetrize

OBJECT = "tetrahedron"
SIZE = 32
N_FRAMES = 40 if FAST else 80
SETTINGS = RenderSettings(background="plain", distractors=0, noise=0.03, lighting="uniform")


def main() -> None:
    symmetry = get_object(OBJECT).symmetry
    matcher = TemplateMatcher(OBJECT, level=2, size=SIZE)
    held_out = make_video(OBJECT, 30, seed=100, size=SIZE, settings=SETTINGS, progress=False)
    # the likelihood of a symmetric object is symmetric: calibrate with a symmetric score
    matcher.calibrate(held_out.frames, held_out.quaternions)
    video = make_video(OBJECT, N_FRAMES, seed=2, size=SIZE, settings=SETTINGS, angular_speed=0.05,
                       occlusion_events=1, progress=False)
    truth = video.quaternions
    measurements = matcher.likelihoods(video.frames)
    print(f"{len(video)} frames of {OBJECT!r}, symmetry {symmetry.name} (order {symmetry.order})")

    noise = IsotropicBingham(Q.identity(), kappa=200.0)
    eps = 0.05
    kappa_frame = 100.0  # concentration given to a per-frame isotropic Bingham measurement
    best = [IsotropicBingham(m.mode(), kappa_frame) for m in measurements]
    posteriors = {
        "histogram filter": HistogramFilter(grid=matcher.grid, noise=noise, outlier_weight=eps).run(measurements),
        "Bingham, moment-matched": BinghamFilter(noise=noise, outlier_weight=eps).run(
            [m.to_bingham() for m in measurements]),
        "Bingham, best template": BinghamFilter(noise=noise, outlier_weight=eps).run(best),
        "Bingham, symmetrised": BinghamFilter(noise=noise, outlier_weight=eps).run(
            [symmetrize(b, symmetry) for b in best]),
    }

    print("\n| method | median symmetric error (deg) | frames within 20 deg |")
    print("| --- | ---: | ---: |")
    errors = {}
    for name, beliefs in posteriors.items():
        modes = np.stack([b.mode() for b in beliefs])
        errors[name] = symmetric_angle(modes, truth, symmetry)
        e = np.degrees(errors[name])
        print(f"| {name} | {np.median(e):.1f} | {np.mean(e < 20):.0%} |")
    # the histogram filter's belief is multimodal: mass near each symmetric copy of the truth
    t = len(video) // 2
    belief = posteriors["histogram filter"][t]
    copies = Q.multiply(truth[t], symmetry.elements)
    near = Q.angle(belief.vertices[:, None], copies[None]) < np.radians(20)
    mass = belief.probabilities @ near
    print(f"\nhistogram belief at frame {t}: mass within 20 deg of each of the {symmetry.order} "
          f"symmetric copies of the truth {np.round(mass, 2)}")
    within = {name: np.mean(np.degrees(e) < 20) for name, e in errors.items()}
    assert all(within["histogram filter"] >= w for w in within.values()), "the histogram filter should do best"
    assert np.allclose(mass, 1.0 / symmetry.order, atol=0.03), "the belief should split evenly"

    # log-likelihood of the truth: a symmetric belief spreads its mass over the symmetric copies
    ll = {name: np.array([float(b.log_prob(q)) for b, q in zip(bs, truth)]) for name, bs in posteriors.items()}
    fig = plot.tracking(errors=errors, log_likelihoods=ll, title=f"{OBJECT} ({symmetry.name}): symmetric errors")
    out = output_dir()
    fig.savefig(out / "symmetric_object.png", dpi=110)
    fig = plot.axis_angle_heatmap(posteriors["histogram filter"][t], truth=copies, hdr=0.9,
                                  title=f"histogram-filter belief at frame {t}: {symmetry.order} symmetric modes")
    fig.savefig(out / "symmetric_object_belief.png", dpi=110)
    print(f"\nfigures in {out}/")


if __name__ == "__main__":
    main()
