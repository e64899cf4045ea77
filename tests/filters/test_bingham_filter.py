import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham, compose_scatter
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.uniform import Uniform
from orienttrack.filters import BinghamFilter, evaluation as ev
from orienttrack.filters import bingham_filter as bf
from orienttrack.filters.simulate import anisotropic_noise, likelihood_of
from orienttrack.grids import so3_grid

from .conftest import with_outlier


def _random_bingham(rng, scale=100.0):
    M = Q.left_matrix(Q.random(rng=rng)) @ Q.right_matrix(Q.random(rng=rng))
    return Bingham(M, np.r_[-rng.uniform(1, scale, 3), 0.0])


def _same_bingham(a, b, z_rtol=1e-6, z_atol=1e-6, deg=1e-6):
    assert np.allclose(a.Z, b.Z, rtol=z_rtol, atol=z_atol)
    assert np.degrees(Q.angle(a.mode(), b.mode())) < deg
    assert np.allclose(a.scatter(), b.scatter(), atol=max(z_atol, 1e-9) * 10)


# ------------------------------------------------------------------- predict
def test_predict_isotropic_matches_closed_form_composition():
    prior = IsotropicBingham(Q.from_rotvec([0.3, -0.2, 0.1]), 80.0)
    noise = IsotropicBingham(Q.identity(), 300.0)
    f = BinghamFilter(prior, noise=noise)
    f.predict()
    ref = prior.compose(noise)  # isotropic: exact scatter and isotropic refit
    _same_bingham(f.belief, ref, z_rtol=1e-6)
    # repeated eigenvalues are kept exactly equal: the belief stays isotropic
    assert np.ptp(f.Z[0, :3]) < 1e-9 * abs(f.Z[0, 0])


@pytest.mark.parametrize("frame", ["body", "world"])
def test_predict_anisotropic_matches_scatter_composition(frame):
    rng = np.random.default_rng(1)
    prior = _random_bingham(rng, 60.0)
    noise = _random_bingham(rng, 400.0)
    delta = Q.from_rotvec([0.2, 0.1, -0.3])
    f = BinghamFilter(prior, noise=noise)
    f.predict(delta, frame=frame)
    rotated = prior.rotate(right=delta) if frame == "body" else prior.rotate(left=delta)
    S = compose_scatter(rotated.scatter(), noise.scatter()) if frame == "body" else compose_scatter(noise.scatter(), rotated.scatter())
    ref = Bingham.from_scatter(S)
    _same_bingham(f.belief, ref, z_rtol=1e-5)


def test_predict_scatter_against_monte_carlo():
    rng = np.random.default_rng(2)
    prior = _random_bingham(rng, 30.0)
    noise = _random_bingham(rng, 80.0)
    f = BinghamFilter(prior, noise=noise)
    f.predict()
    a = prior.sample(40000, rng=3)
    w = noise.sample(40000, rng=4)
    x = Q.multiply(a, w)
    S_mc = x.T @ x / len(x)
    assert np.abs(f.scatter()[0] - S_mc).max() < 0.01


def test_predict_delta_only_is_exact_rotation():
    prior = _random_bingham(np.random.default_rng(5))
    d = Q.from_rotvec([0.5, 0.0, 0.2])
    for frame, expect in (("body", prior.rotate(right=d)), ("world", prior.rotate(left=d))):
        f = BinghamFilter(prior)
        f.predict(d, frame=frame)
        q = Q.random(20, rng=6)
        assert np.allclose(f.belief.log_prob(q), expect.log_prob(q), atol=1e-9)


def test_uniform_noise_resets_and_uniform_prior_is_zero_concentration():
    f = BinghamFilter(IsotropicBingham(Q.identity(), 50.0))
    f.predict(noise=Uniform())
    assert np.allclose(f.Z, 0.0)
    f = BinghamFilter()
    assert np.allclose(f.belief.log_prob(Q.random(5, rng=0)), -math.log(math.pi**2))


# -------------------------------------------------------------------- update
def test_update_is_exact_bingham_product():
    rng = np.random.default_rng(7)
    prior, z = _random_bingham(rng), _random_bingham(rng)
    f = BinghamFilter(prior)
    f.update(z)
    _same_bingham(f.belief, prior.multiply(z), z_rtol=1e-9)


def test_mixture_likelihood_exact_posterior_is_collapsed_by_moments():
    prior = IsotropicBingham(Q.identity(), 40.0)
    comps = [IsotropicBingham(Q.from_rotvec([0.1, 0, 0]), 60.0), IsotropicBingham(Q.from_rotvec([0, 0.3, 0]), 30.0)]
    like = Mixture(comps, [0.7, 0.3])
    f = BinghamFilter(prior)
    f.update(like)
    post = Mixture([prior], [1.0]).multiply(like)  # exact mixture posterior
    S = sum(w * c.scatter() for w, c in zip(post.weights, post.components))
    _same_bingham(f.belief, Bingham.from_scatter(S), z_rtol=1e-5)


def test_outlier_weight_collapses_exact_two_component_posterior():
    prior = IsotropicBingham(Q.identity(), 100.0)
    z = IsotropicBingham(Q.from_rotvec([0.25, 0, 0]), 100.0)
    eps = 0.3
    f = BinghamFilter(prior)
    f.update(z, outlier_weight=eps)
    # brute force: posterior weights from evidences evaluated by quadrature over samples
    ev_post = np.mean(z.prob(prior.sample(200000, rng=9)))  # ∫ prior p dq, Monte Carlo
    a = (1 - eps) * ev_post / ((1 - eps) * ev_post + eps / math.pi**2)
    S = a * prior.multiply(z).scatter() + (1 - a) * prior.scatter()
    ref = Bingham.from_scatter(S)
    assert np.degrees(Q.angle(f.belief.mode(), ref.mode())) < 0.2
    assert np.allclose(f.belief.Z, ref.Z, rtol=0.03)


def test_lone_outlier_moves_robust_estimate_less_than_5_degrees(seq_robust):
    # the outlier frame against the same frame missing: its whole effect on the estimate
    t = 40
    seq = seq_robust
    missing = list(seq.measurements)
    missing[t] = None
    base = BinghamFilter(noise=seq.motion_noise, outlier_weight=0.05).run(missing, seq.deltas)
    hit = BinghamFilter(noise=seq.motion_noise, outlier_weight=0.05).run(with_outlier(seq, t), seq.deltas)
    for k in (t, t + 1, t + 5):
        assert np.degrees(Q.angle(base[k].mode(), hit[k].mode())) < 5.0
    # without the outlier weight the same frame drags the estimate much further
    plain = BinghamFilter(noise=seq.motion_noise).run(with_outlier(seq, t), seq.deltas)
    assert np.degrees(Q.angle(base[t].mode(), plain[t].mode())) > 5.0


def test_missing_frame_is_a_pure_predict():
    prior = IsotropicBingham(Q.identity(), 50.0)
    noise = IsotropicBingham(Q.identity(), 200.0)
    d = Q.from_rotvec([0.1, 0.2, 0.0])
    a = BinghamFilter(prior, noise=noise)
    beliefs = a.run([prior, None], deltas=[d])
    b = BinghamFilter(prior, noise=noise)
    b.update(prior)
    b.predict(d)
    _same_bingham(beliefs[1], b.belief, z_rtol=1e-12)


class _Opaque(IsotropicBingham):
    """An isotropic Bingham that does not offer its Bingham terms: updates take the
    sigma-point path, as for any likelihood without a closed-form product."""

    def bingham_terms(self):
        return None


@pytest.mark.parametrize("kappa", [8.0, 30.0])
def test_progressive_sigma_point_update_close_to_exact_product(kappa):
    prior = IsotropicBingham(Q.identity(), 60.0)
    exact_like = IsotropicBingham(Q.from_rotvec([0.05, 0.02, 0]), kappa)
    ref = prior.multiply(exact_like)
    # the exact Bingham likelihood forced through the sigma-point path
    f = BinghamFilter(prior)
    f.update(_Opaque(exact_like.mean(), exact_like.kappa))
    assert np.degrees(Q.angle(f.belief.mode(), ref.mode())) < 0.1
    assert np.allclose(f.belief.Z, ref.Z, rtol=0.05)
    # a histogram likelihood takes that path through update()
    hist_like = GridHistogram.from_distribution(exact_like, so3_grid(2))
    g = BinghamFilter(prior)
    g.update(hist_like)
    assert np.degrees(Q.angle(g.belief.mode(), ref.mode())) < 0.5
    assert np.allclose(g.belief.Z, ref.Z, rtol=0.1)


def test_one_step_sigma_point_update_is_the_plain_unscented_reweighting():
    prior = IsotropicBingham(Q.identity(), 60.0)
    like = IsotropicBingham(Q.from_rotvec([0.05, 0.0, 0.0]), 8.0)
    f = BinghamFilter(prior, max_progressive_steps=1)
    f.update(_Opaque(like.mean(), like.kappa))
    pts, w = bf.sigma_points(prior.M[None], prior.Z[None])
    w = w[0] * like.prob(pts[0])
    ref = Bingham.fit(pts[0], w)
    _same_bingham(f.belief, ref, z_rtol=1e-6)


def test_sigma_points_reproduce_the_scatter_matrix():
    rng = np.random.default_rng(10)
    B = [_random_bingham(rng, s) for s in (1.5, 5.0, 500.0)]
    M = np.stack([b.M for b in B])
    Z = np.stack([b.Z for b in B])
    pts, w = bf.sigma_points(M, Z)
    assert pts.shape == (3, 7, 4) and np.allclose(w.sum(1), 1) and np.all(w >= 0)
    assert np.allclose(np.linalg.norm(pts, axis=-1), 1.0)
    S = np.einsum("bn,bni,bnj->bij", w, pts, pts)
    assert np.allclose(S, np.stack([b.scatter() for b in B]), atol=1e-8)


# ------------------------------------------------------------------- batched
def test_batched_filter_equals_independent_filters():
    rng = np.random.default_rng(11)
    priors = [_random_bingham(rng, 100.0) for _ in range(4)]
    zs = [_random_bingham(rng, 100.0) for _ in range(4)]
    deltas = Q.from_rotvec(rng.normal(size=(4, 3)) * 0.1)
    for noise in (IsotropicBingham(Q.identity(), 500.0), _random_bingham(rng, 300.0)):
        batch = BinghamFilter(priors, noise=noise)
        batch.predict(deltas)
        batch.update(zs)
        for b in range(4):
            one = BinghamFilter(priors[b], noise=noise)
            one.predict(deltas[b])
            one.update(zs[b])
            _same_bingham(batch.beliefs[b], one.belief, z_rtol=1e-8)
    noise = IsotropicBingham(Q.identity(), 500.0)
    batch = BinghamFilter(priors, noise=noise)
    batch.predict(deltas)
    batch.update(zs)
    # exponent-matrix form of the measurement gives the same
    batch2 = BinghamFilter(priors, noise=noise)
    batch2.predict(deltas)
    batch2.update(np.stack([z.exponent_matrix for z in zs]))
    assert np.allclose(batch2.Z, batch.Z) and np.allclose(np.abs(np.einsum("bi,bi->b", batch2.modes(), batch.modes())), 1)


def test_from_arrays_and_modes_shape():
    M = np.stack([np.eye(4)] * 3)
    Z = np.tile([-10.0, -5.0, 0.0, -1.0], (3, 1))
    f = BinghamFilter.from_arrays(M, Z)
    assert f.n_tracks == 3 and f.modes().shape == (3, 4)
    assert np.allclose(f.Z[:, -1], 0) and np.all(np.diff(f.Z, axis=1) >= 0)
    assert np.allclose(np.abs(f.modes()[:, 2]), 1.0)


# ------------------------------------------------------------ on a sequence
def test_sequence_error_and_likelihood_with_outliers(seq_robust):
    seq = seq_robust
    beliefs = BinghamFilter(noise=seq.motion_noise, outlier_weight=0.05).run(seq.measurements, seq.deltas)
    per_frame = ev.mean_angular_error(seq.measurements, seq.truth)
    filtered = ev.mean_angular_error(beliefs, seq.truth)
    assert filtered < 0.7 * per_frame
    assert ev.mean_log_likelihood(beliefs, seq.truth) > ev.mean_log_likelihood(seq.measurements, seq.truth)
    for b in beliefs:
        assert np.all(np.isfinite(b.Z)) and np.allclose(b.M.T @ b.M, np.eye(4), atol=1e-9)
        assert abs(np.trace(b.scatter()) - 1) < 1e-9


def test_sequence_calibration(seq_clean):
    seq = seq_clean
    beliefs = BinghamFilter(noise=seq.motion_noise).run(seq.measurements, seq.deltas)
    assert ev.mean_angular_error(beliefs, seq.truth) < 0.7 * ev.mean_angular_error(seq.measurements, seq.truth)
    cov = ev.hdr_coverage(beliefs, seq.truth, levels=(0.5, 0.9), n_samples=1000, rng=0)
    assert np.all(np.abs(cov - [0.5, 0.9]) <= 0.1)


def test_cross_check_with_pyrecest_on_anisotropic_noise():
    pyrecest = pytest.importorskip("pyrecest")
    import pyrecest.backend

    if pyrecest.backend.__backend_name__ != "numpy":
        pytest.skip("pyrecest cross-check needs the numpy backend")
    from pyrecest.distributions import BinghamDistribution
    from pyrecest.filters import BinghamFilter as PyrecestBinghamFilter

    rng = np.random.default_rng(12)
    sys_noise = Bingham(np.eye(4)[:, [1, 2, 3, 0]] @ np.eye(4), [-400.0, -250.0, -120.0, 0.0])
    theirs = PyrecestBinghamFilter()
    theirs.filter_state = BinghamDistribution(np.array([-1e-3, -1e-3, -1e-3, 0.0]), np.eye(4))
    ours_prior = BinghamFilter(Bingham(np.eye(4), [-1e-3, -1e-3, -1e-3, 0.0]), noise=sys_noise)
    q = Q.random(rng=rng)
    for t in range(8):
        if t:
            theirs.predict_identity(BinghamDistribution(np.array(sys_noise.Z), np.array(sys_noise.M)))
            ours_prior.predict()
        v = anisotropic_noise(rng.uniform(30, 120), rng)
        z = Q.multiply(q, v.sample(1, rng=rng)[0])
        theirs.update_identity(BinghamDistribution(np.array(v.Z), np.array(v.M)), z)
        ours_prior.update(likelihood_of(z, v))
        fs = theirs.filter_state
        assert np.allclose(np.asarray(fs.Z), ours_prior.Z[0], rtol=1e-3, atol=1e-3)
        assert np.degrees(Q.angle(np.asarray(fs.mode()), ours_prior.modes())) < 0.01


# ----------------------------------------------------------------- bad input
def test_bad_input():
    with pytest.raises(TypeError, match="prior must be a Bingham"):
        BinghamFilter(GridHistogram(so3_grid(0), np.ones(60)))
    with pytest.raises(TypeError, match="noise must be a Distribution"):
        BinghamFilter(noise=3.0)
    with pytest.raises(ValueError, match="outlier_weight must lie in"):
        BinghamFilter(outlier_weight=1.0)
    with pytest.raises(ValueError, match="frame must be 'body' or 'world'"):
        BinghamFilter(frame="camera")
    f = BinghamFilter(n_tracks=2)
    with pytest.raises(ValueError, match=r"delta must have shape \(4,\) or \(2, 4\)"):
        f.predict(np.ones((3, 4)) / 2)
    with pytest.raises(ValueError, match="delta must be unit quaternions"):
        f.predict([1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"exponent matrices must have shape \(2, 4, 4\)"):
        f.update(np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="one entry per track"):
        f.update([None])
    with pytest.raises(TypeError, match="measurement must be None, a Distribution"):
        f.update("z")
    with pytest.raises(ValueError, match=r"deltas must have 2 entries"):
        BinghamFilter().run([None, None, None], deltas=[None])
    with pytest.raises(ValueError, match="n_tracks must be a positive integer"):
        BinghamFilter(n_tracks=0)
    with pytest.raises(ValueError, match="M and Z must be finite"):
        BinghamFilter.from_arrays(np.full((1, 4, 4), np.nan), np.zeros((1, 4)))


def test_update_with_a_bare_quaternion_names_the_distribution_to_use():
    f = BinghamFilter()
    for q in (Q.identity(), Q.identity()[None], [1.0, 0.0, 0.0, 0.0]):
        with pytest.raises(TypeError, match="IsotropicBingham.from_std"):
            f.update(q)


def test_mode_of_a_gravity_only_belief_warns_that_heading_is_arbitrary():
    from orienttrack.distributions import AmbiguousModeWarning

    f = BinghamFilter()
    f.update(Bingham.from_direction([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.05))
    with pytest.warns(AmbiguousModeWarning, match="not unique"):
        m = f.belief.mode()
    # the representative still has the measured tilt
    np.testing.assert_allclose(Q.rotate_vectors(m, [0.0, 0.0, 1.0]), [0, 0, 1], atol=1e-9)


def test_belief_is_always_one_distribution():
    one = BinghamFilter(prior=IsotropicBingham(Q.random(rng=1), 10.0))
    assert isinstance(one.belief, Bingham) and len(one.beliefs) == 1
    single_batch = BinghamFilter(prior=IsotropicBingham(Q.random(rng=1), 10.0), n_tracks=1)
    assert isinstance(single_batch.belief, Bingham)
    many = BinghamFilter(n_tracks=3)
    assert [type(b) for b in many.beliefs] == [Bingham] * 3
    with pytest.raises(ValueError, match="holds 3 tracks: read their beliefs from .beliefs"):
        many.belief


def test_any_noise_kind_is_moment_matched():
    # process noise of any kind: the prediction keeps the exact second moments of q ⊗ w
    prior = Bingham(Q.left_matrix(Q.random(rng=5)), [-30.0, -20.0, -5.0, 0.0])
    noise = IsotropicBingham(Q.identity(), 50.0).to_histogram(so3_grid(2))
    f = BinghamFilter(prior=prior, noise=noise)
    f.predict()
    np.testing.assert_allclose(f.belief.scatter(), compose_scatter(prior.scatter(), noise.scatter()), atol=1e-7)
