"""The synthetic base-estimator generator: exact noise, invariant features, known posterior."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from orienttrack import quaternion as Q
from orienttrack.grids import so3_grid
from orienttrack.learn.synthetic import SyntheticFeatures, sample_isotropic_bingham
from orienttrack.symmetry import cyclic


def _second_moment_by_quadrature(kappa):
    # marginal of w = mean·q on S^3 under exp(kappa w^2): ∝ exp(kappa w^2) sqrt(1 - w^2)
    num = quad(lambda w: w * w * math.exp(kappa * (w * w - 1)) * math.sqrt(1 - w * w), -1, 1, points=[0])[0]
    den = quad(lambda w: math.exp(kappa * (w * w - 1)) * math.sqrt(1 - w * w), -1, 1, points=[0])[0]
    return num / den


@pytest.mark.parametrize("kappa", [0.0, 2.0, 30.0, 1000.0])
def test_sampler_matches_quadrature_moment(kappa):
    n = 40_000
    mean = Q.random(1, rng=0)
    s = sample_isotropic_bingham(np.repeat(mean, n, 0), np.full(n, kappa), rng=1)
    m = np.mean((s @ mean[0]) ** 2)
    ref = _second_moment_by_quadrature(kappa)
    # standard error of the mean of w^2 is below 0.003 for these kappas
    assert abs(m - ref) < 4 * max(np.std((s @ mean[0]) ** 2) / math.sqrt(n), 1e-6)


def test_sampler_handles_mixed_concentrations_and_isotropy():
    kap = np.array([0.5, 50.0] * 5000)
    s = sample_isotropic_bingham(Q.identity((len(kap),)), kap, rng=2)
    for k in (0.5, 50.0):
        sel = s[kap == k]
        assert np.mean(sel[:, 0] ** 2) == pytest.approx(_second_moment_by_quadrature(k), abs=0.01)
        # the three tangent directions are exchangeable
        t = np.mean(sel[:, 1:] ** 2, axis=0)
        np.testing.assert_allclose(t, t.mean(), atol=0.01)


def test_sampler_bad_input():
    with pytest.raises(ValueError, match="kappa"):
        sample_isotropic_bingham(Q.identity((2,)), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="kappa must have shape"):
        sample_isotropic_bingham(Q.identity((2,)), np.array([1.0]))


def test_frames_are_consistent():
    syn = SyntheticFeatures(n_features=8, n_hypotheses=3, n_dropout=5, seed=0)
    fr = syn.frames(20, rng=0)
    assert fr.features.shape == (20, 9)
    assert fr.hypotheses.shape == (20, 3, 4) and fr.dropout_samples.shape == (20, 5, 4)
    np.testing.assert_array_equal(fr.point, fr.hypotheses[:, 0])
    np.testing.assert_allclose(syn.kappa([0.0, 1.0]), [syn.kappa_easy, syn.kappa_hard])
    # same seed, same frames
    np.testing.assert_array_equal(syn.frames(20, rng=0).features, fr.features)


def test_point_error_has_the_stated_concentration():
    syn = SyntheticFeatures(n_features=4, kappa_easy=40.0, kappa_hard=40.0, seed=0)
    fr = syn.frames(20_000, rng=1)
    m = np.mean(np.sum(fr.point * fr.truth, axis=1) ** 2)
    assert m == pytest.approx(_second_moment_by_quadrature(40.0), abs=0.003)


def test_symmetric_features_are_invariant_and_grid_features_clean():
    sym = cyclic(4)
    syn = SyntheticFeatures(n_features=16, symmetry=sym, seed=3)
    q = Q.random(10, rng=4)
    f = syn.encode(q)
    for g in sym.elements:
        np.testing.assert_allclose(syn.encode(Q.multiply(q, g)), f, atol=1e-12)
    assert not np.allclose(syn.encode(Q.random(10, rng=5)), f)
    gf = syn.grid_features(so3_grid(0))
    np.testing.assert_allclose(gf.features[:, :-1], syn.encode(so3_grid(0).vertices))
    assert np.all(gf.features[:, -1] == 0)
    modes = syn.posterior_modes(q)
    assert modes.shape == (10, 4, 4)


def test_posterior_log_prob_is_a_normalised_density_value():
    # exact posterior of a non-symmetric object = IsotropicBingham(point, kappa(d))
    syn = SyntheticFeatures(n_features=4, kappa_easy=20.0, kappa_hard=20.0, seed=0)
    fr = syn.frames(3, rng=0)
    from orienttrack.distributions.bingham import IsotropicBingham

    ref = [IsotropicBingham(p, 20.0).log_prob(t) for p, t in zip(fr.point, fr.truth)]
    np.testing.assert_allclose(syn.posterior_log_prob(fr), ref, rtol=1e-12)
