"""Bingham regression (isotropic and full) on synthetic frames whose true concentration is known."""


import numpy as np
import pytest
import torch

from orienttrack.distributions.base import LOG_UNIFORM_DENSITY
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.learn.base import load_estimator
from orienttrack.learn.bingham_regression import (
    FullBinghamRegression,
    IsotropicBinghamRegression,
)
from orienttrack.learn.synthetic import SyntheticFeatures

LEVELS = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
FIT = dict(epochs=200, progress=False, seed=0)
NET = dict(hidden=(32, 32), lr=1e-3, patience=20, batch_size=100)


@pytest.fixture(scope="module")
def data():
    # point-estimate error concentration falls log-linearly from 200 (d=0) to 5 (d=1)
    syn = SyntheticFeatures(n_features=8, kappa_easy=200.0, kappa_hard=5.0, seed=0)
    train, val = syn.frames(2000, rng=1), syn.frames(1000, rng=2)
    test = syn.frames(len(LEVELS) * 200, rng=3, difficulty=np.repeat(LEVELS, 200))
    return syn, train, val, test


@pytest.fixture(scope="module")
def iso_softplus(data):
    _, train, val, _ = data
    return IsotropicBinghamRegression(**NET).fit(train, val, **FIT)


@pytest.mark.parametrize("link, tol", [("softplus", 0.20), ("exp", 0.10)])
def test_recovers_difficulty_dependent_concentration(data, iso_softplus, link, tol):
    syn, train, val, test = data
    est = iso_softplus if link == "softplus" else IsotropicBinghamRegression(link=link, **NET).fit(train, val, **FIT)
    kappa = est.concentration(test).reshape(len(LEVELS), -1)
    ratio = np.median(kappa, axis=1) / syn.kappa(LEVELS)
    np.testing.assert_allclose(ratio, 1.0, atol=tol)
    # and the concentration really depends on the input: easy frames are 40x tighter than hard ones
    assert np.median(kappa[0]) / np.median(kappa[-1]) > 10


def test_log_likelihood_near_the_exact_posterior(data, iso_softplus):
    syn, _, _, test = data
    ll = iso_softplus.log_likelihood(test)
    exact = syn.posterior_log_prob(test)
    assert ll.mean() > LOG_UNIFORM_DENSITY + 4
    assert exact.mean() - ll.mean() < 0.1  # within 0.1 nat of the Bayes posterior


def test_predictions_agree_with_vectorised_log_likelihood(data, iso_softplus):
    _, _, _, test = data
    sub = test[:5]
    dists = iso_softplus.predict(sub)
    assert all(isinstance(d, IsotropicBingham) for d in dists)
    np.testing.assert_allclose([d.kappa for d in dists], iso_softplus.concentration(sub))
    np.testing.assert_allclose([d.mean() for d in dists], np.where(sub.point[:, :1] < 0, -sub.point, sub.point))
    ref = [float(d.log_prob(t)) for d, t in zip(dists, sub.truth)]
    np.testing.assert_allclose(iso_softplus.log_likelihood(sub), ref, rtol=1e-10)


def test_save_load_round_trips_predictions_exactly(data, iso_softplus, tmp_path):
    _, _, _, test = data
    path = iso_softplus.save(tmp_path / "iso.pt")
    back = IsotropicBinghamRegression.load(path)
    np.testing.assert_array_equal(back.concentration(test), iso_softplus.concentration(test))
    np.testing.assert_array_equal(load_estimator(path).log_likelihood(test), iso_softplus.log_likelihood(test))
    assert back.hidden == iso_softplus.hidden and back.history_ == iso_softplus.history_
    # the file holds only tensors and strings
    torch.load(path, weights_only=True)


def test_same_seed_same_model(data):
    _, train, val, test = data
    small = dict(hidden=(8,), patience=3)
    a = IsotropicBinghamRegression(**small).fit(train[:300], val[:100], epochs=5, progress=False, seed=7)
    b = IsotropicBinghamRegression(**small).fit(train[:300], val[:100], epochs=5, progress=False, seed=7)
    c = IsotropicBinghamRegression(**small).fit(train[:300], val[:100], epochs=5, progress=False, seed=8)
    np.testing.assert_array_equal(a.concentration(test), b.concentration(test))
    assert not np.array_equal(a.concentration(test), c.concentration(test))


def test_full_bingham_regression_learns_and_round_trips(data, iso_softplus, tmp_path):
    _, train, val, test = data
    full = FullBinghamRegression(**NET).fit(train[:1000], val[:500], **FIT)
    ll = full.log_likelihood(test)
    assert ll.mean() > LOG_UNIFORM_DENSITY + 4
    # isotropic truth: the full model is no better than the isotropic one, and not much worse
    assert abs(ll.mean() - iso_softplus.log_likelihood(test).mean()) < 0.3
    dists = full.predict(test[:4])
    assert all(isinstance(d, Bingham) for d in dists)
    # same batch: equal up to float64 rounding; another batch size: float32 accuracy only
    np.testing.assert_allclose([float(d.log_prob(t)) for d, t in zip(dists, test.truth[:4])],
                               full.log_likelihood(test[:4]), rtol=1e-7)
    np.testing.assert_allclose(full.log_likelihood(test[:4]), ll[:4], rtol=1e-4, atol=1e-4)
    # centred: the mode is the point estimate
    for d, p in zip(dists, test.point[:4]):
        assert abs(abs(d.mode() @ p) - 1) < 1e-9
    back = load_estimator(full.save(tmp_path / "full.pt"))
    np.testing.assert_array_equal(back.log_likelihood(test), ll)


def test_full_bingham_recovers_anisotropic_error():
    # error concentrated 25x more about one body axis than the other two: Z = (0, -400, -16, -16)
    rng = np.random.default_rng(0)
    n = 1000
    from orienttrack import quaternion as Q

    truth = Q.random(n, rng=rng)
    M = np.eye(4)
    err = Bingham(M, [0.0, -400.0, -16.0, -16.0]).sample(n, rng=rng)
    point = Q.multiply(truth, err)  # truth = point ⊗ err⁻¹: body-frame error
    from orienttrack.learn.record import EstimatorInputs

    frames = EstimatorInputs(features=rng.normal(size=(n, 2)), point=point, truth=truth)
    est = FullBinghamRegression(hidden=(8,), lr=3e-3, patience=20, batch_size=100).fit(
        frames[:700], frames[700:], epochs=100, progress=False, seed=0)
    M_hat, Z_hat = est.parameters(frames[700:710])
    z = np.sort(-Z_hat[:, 1:], axis=1)[:, ::-1]  # largest concentration first
    np.testing.assert_allclose(np.median(z, axis=0), [400.0, 16.0, 16.0], rtol=0.3)
    # the tight axis is point ⊗ x: the body x axis of the error
    tight = np.take_along_axis(M_hat, np.argmin(Z_hat, axis=1)[:, None, None], axis=2)[..., 0]
    body = Q.multiply(frames.point[700:710], np.array([0.0, 1.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.abs(np.sum(tight * body, axis=1)), 1.0, atol=0.05)


def test_bad_inputs_raise(data, iso_softplus):
    _, train, _, test = data
    with pytest.raises(RuntimeError, match="not fitted"):
        IsotropicBinghamRegression().predict(test)
    with pytest.raises(ValueError, match="truth"):
        IsotropicBinghamRegression(hidden=(4,)).fit(test[:3].__class__(features=test.features, point=test.point))
    with pytest.raises(ValueError, match="features per frame"):
        iso_softplus.predict(test.__class__(features=test.features[:, :3], point=test.point))
    with pytest.raises(TypeError, match="EstimatorInputs"):
        iso_softplus.predict(test.features)
    with pytest.raises(ValueError, match="epochs"):
        IsotropicBinghamRegression(hidden=(4,)).fit(train, epochs=0)
    with pytest.raises(ValueError, match="hidden"):
        IsotropicBinghamRegression(hidden=(4, -1))
    with pytest.raises(ValueError, match="link"):
        IsotropicBinghamRegression(link="sigmoid")
    with pytest.raises(ValueError, match="lr"):
        FullBinghamRegression(lr=0.0)
