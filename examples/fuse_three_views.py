"""Fuse three calibrated views of an object into one orientation estimate.

Three cameras with known camera-to-world rotations ``r_c`` look at the same mug. Camera
``c`` sees the object-to-camera rotation ``q_c = r_c⁻¹ ⊗ q`` of the world orientation ``q``;
each image gives a template-matching likelihood over ``q_c`` (``_template_matching.py``),
possibly ambiguous (handle hidden) or occluded. ``fuse_views`` carries each into the world
frame (``p_c.rotate(left=r_c)``, exact) and multiplies them.

Two versions of the same fusion are compared over many random poses:

* the histograms themselves (multimodal, multiplied on the grid);
* the moment-matched Bingham of each view (exact products: exponents add).

Run: ``python examples/fuse_three_views.py`` (about 15 s; ``ORIENTTRACK_FAST=1`` shrinks it).
"""

from __future__ import annotations

import numpy as np
from _template_matching import FAST, TemplateMatcher, output_dir

from orienttrack import plot
from orienttrack import quaternion as Q
from orienttrack.data import RenderSettings, make_dataset, render
from orienttrack.filters.fusion import fuse_views, to_world

OBJECT = "mug"
SIZE = 32
N_POSES = 20 if FAST else 60
SETTINGS = RenderSettings(background="plain", distractors=0, occlusion=0.25, noise=0.03, lighting="uniform")

# Camera-to-world rotations: a front camera, one 90 degrees to the side, one looking down.
CAMERAS = np.stack([
    Q.identity(),
    Q.from_rotvec([0.0, np.pi / 2, 0.0]),
    Q.from_rotvec([-np.pi / 2, 0.0, 0.0]),
])


def main() -> None:
    matcher = TemplateMatcher(OBJECT, level=2, size=SIZE)
    held_out = make_dataset(OBJECT, 40, seed=100, size=SIZE, settings=SETTINGS, progress=False)
    tau = matcher.calibrate(held_out.images, held_out.quaternions)

    rng = np.random.default_rng(7)
    world = Q.random(N_POSES, rng=rng)  # object-to-world orientations
    # what each camera sees: q_c = r_c^-1 ⊗ q, for every pose (shape (C, N, 4))
    seen = Q.multiply(Q.inverse(CAMERAS)[:, None], world[None])
    images = render(OBJECT, seen, size=SIZE, rng=rng, settings=SETTINGS)
    likelihoods = [matcher.likelihoods(images[c]) for c in range(len(CAMERAS))]
    print(f"{N_POSES} poses of {OBJECT!r} seen by {len(CAMERAS)} cameras (temperature {tau:g})")

    errors = {f"camera {c}": [] for c in range(len(CAMERAS))}
    errors.update({"fused histograms": [], "fused Binghams": []})
    for i, q in enumerate(world):
        views = [likelihoods[c][i] for c in range(len(CAMERAS))]
        for c, d in enumerate(to_world(views, CAMERAS)):
            errors[f"camera {c}"].append(Q.angle(d.mode(), q))
        fused = fuse_views(views, CAMERAS)
        errors["fused histograms"].append(Q.angle(fused.mode(), q))
        fused_b = fuse_views([v.to_bingham() for v in views], CAMERAS)
        errors["fused Binghams"].append(Q.angle(fused_b.mode(), q))

    print("\n| estimate | median error (deg) | poses within 15 deg |")
    print("| --- | ---: | ---: |")
    for name, e in errors.items():
        e = np.degrees(e)
        print(f"| {name} | {np.median(e):.1f} | {np.mean(e < 15):.0%} |")
    single = min(np.median(errors[f"camera {c}"]) for c in range(len(CAMERAS)))
    assert np.median(errors["fused histograms"]) < single, "fusion must beat the best single camera"

    # Picture of one pose: each camera's world-frame belief and the fused one.
    from matplotlib.figure import Figure

    i = int(np.argmax(np.degrees(errors["camera 0"])))
    views = [likelihoods[c][i] for c in range(len(CAMERAS))]
    panels = to_world(views, CAMERAS) + [fuse_views(views, CAMERAS)]
    fig = Figure(figsize=(13, 8))
    for k, d in enumerate(panels):
        ax = fig.add_subplot(2, 2, k + 1, projection="mollweide")
        plot.mollweide(d, truth=world[i], ax=ax, title=f"camera {k}" if k < 3 else "fused", max_size=150)
    out = output_dir()
    fig.savefig(out / "fuse_three_views.png", dpi=100)
    print(f"\nfigure in {out}/")


if __name__ == "__main__":
    main()
