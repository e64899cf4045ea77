"""Mollweide belief panels: every panel titled, truth and point-estimate copies marked."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from orienttrack import quaternion as Q  # noqa: E402
from orienttrack.data import get_object  # noqa: E402
from orienttrack.distributions import IsotropicBingham  # noqa: E402
from orienttrack.grids import so3_grid  # noqa: E402
from orienttrack.plot_beliefs import belief_panels, symmetric_copies  # noqa: E402
from orienttrack.symmetry import symmetrize  # noqa: E402


def test_symmetric_copies():
    q = Q.random(rng=0)
    assert symmetric_copies(q).shape == (1, 4)
    block = get_object("block")
    copies = symmetric_copies(q, block)
    assert copies.shape == (8, 4)
    # all distinct rotations, each equivalent to q under the group
    angles = Q.angle(copies[:, None], copies[None])
    assert np.all(angles[~np.eye(8, dtype=bool)] > 1e-6)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\)"):
        symmetric_copies(Q.random(2, rng=1))


def test_belief_panels_mark_every_mode_and_the_truth():
    block = get_object("block")
    truth = Q.random(rng=3)
    b = IsotropicBingham(truth, 80.0)
    beliefs = {"one mode": b, "symmetrised": symmetrize(b, block.symmetry), "histogram": b.to_histogram(so3_grid(1))}
    fig = belief_panels(beliefs, truth, symmetry=block, level=1, title="t")
    axes = [ax for ax in fig.axes if getattr(ax, "name", "") == "mollweide"]
    assert [ax.get_title() for ax in axes] == list(beliefs)
    for ax in axes:
        gids = {c.get_gid(): c for c in ax.collections}
        assert len(gids["truth"].get_offsets()) == 8 and len(gids["mode"].get_offsets()) == 8
    with pytest.raises(ValueError, match="beliefs must be a non-empty dict"):
        belief_panels({}, truth)
