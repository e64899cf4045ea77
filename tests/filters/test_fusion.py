import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.particles import Particles
from orienttrack.distributions.uniform import Uniform
from orienttrack.filters import fuse_views
from orienttrack.filters.fusion import to_world
from orienttrack.grids import so3_grid


def _views(rng, n=3):
    truth = Q.random(rng=rng)
    cams = Q.random(n, rng=rng)
    views = []
    for c in cams:
        q_cam = Q.multiply(Q.conjugate(c), truth)  # object-to-camera rotation
        M = Q.left_matrix(q_cam) @ Q.left_matrix(Q.identity())[:, [1, 2, 3, 0]]
        views.append(Bingham(M, [-rng.uniform(20, 80), -rng.uniform(5, 20), -rng.uniform(1, 5), 0.0]))
    return truth, cams, views


def test_bingham_views_fuse_exactly():
    rng = np.random.default_rng(0)
    truth, cams, views = _views(rng)
    fused = fuse_views(views, cams)
    assert isinstance(fused, Bingham)
    # the log density differs from the sum of the views' world-frame log densities by a constant
    q = Q.random(200, rng=1)
    s = sum(v.log_prob(Q.multiply(Q.conjugate(c), q)) for v, c in zip(views, cams))
    diff = fused.log_prob(q) - s
    assert np.ptp(diff) < 1e-8
    # sharper than any single view; every view is centred on the truth, so is the product
    assert fused.Z[0] < min(v.Z[0] for v in views)
    assert np.degrees(Q.angle(fused.mode(), truth)) < 1e-6


def test_to_world_is_the_left_pushforward():
    rng = np.random.default_rng(1)
    _, cams, views = _views(rng, 2)
    world = to_world(views + [None], np.vstack([cams, Q.identity()]))
    q = Q.random(10, rng=2)
    for w, v, c in zip(world, views, cams):
        assert np.allclose(w.log_prob(q), v.log_prob(Q.multiply(Q.conjugate(c), q)))
    assert world[-1] is None


def test_mixture_view_is_exact_and_missing_views_are_skipped():
    rng = np.random.default_rng(2)
    truth, cams, views = _views(rng, 2)
    mix = Mixture([views[0], views[0].rotate(right=Q.from_rotvec([0, 0, np.pi]))], [0.5, 0.5])
    fused = fuse_views([mix, None, views[1]], np.vstack([cams[0], Q.random(rng=rng), cams[1]]))
    assert isinstance(fused, Mixture)
    q = Q.random(100, rng=3)
    s = mix.log_prob(Q.multiply(Q.conjugate(cams[0]), q)) + views[1].log_prob(Q.multiply(Q.conjugate(cams[1]), q))
    assert np.ptp(fused.log_prob(q) - s) < 1e-8


def test_histogram_and_particle_views():
    rng = np.random.default_rng(3)
    truth, cams, views = _views(rng, 2)
    grid = so3_grid(2)
    hist = GridHistogram.from_distribution(views[0], grid)
    fused = fuse_views([hist, views[1]], cams)
    assert isinstance(fused, GridHistogram)
    V = fused.vertices
    s = hist.log_prob(Q.multiply(Q.conjugate(cams[0]), V)) + views[1].log_prob(Q.multiply(Q.conjugate(cams[1]), V))
    ok = fused.probabilities > 1e-12
    assert np.ptp((np.log(fused.probabilities) - s)[ok]) < 1e-6
    parts = Particles(views[0].sample(500, rng=4))
    fused = fuse_views([parts, views[1]], cams)
    assert isinstance(fused, Particles)
    w = views[1].prob(Q.multiply(Q.conjugate(cams[1]), fused.quats))
    assert np.allclose(fused.weights, w / w.sum())


def test_prior_and_no_views():
    prior = IsotropicBingham(Q.identity(), 3.0)
    assert isinstance(fuse_views([None], [Q.identity()]), Uniform)
    assert fuse_views([None], [Q.identity()], prior=prior) is prior


def test_bad_input():
    with pytest.raises(ValueError, match=r"camera_to_world must have shape \(2, 4\)"):
        fuse_views([Uniform(), Uniform()], [Q.identity()])
    with pytest.raises(TypeError, match=r"measurements\[0\] must be a Distribution or None"):
        fuse_views(["view"], [Q.identity()])
    with pytest.raises(ValueError, match="camera_to_world must be unit quaternions"):
        fuse_views([Uniform()], [[1.0, 1.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="prior must be a Distribution or None"):
        fuse_views([Uniform()], [Q.identity()], prior="flat")
