"""The learned comparison histogram on synthetic frames of a plain and of a symmetric object."""

import math

import numpy as np
import pytest
import torch

from orienttrack import quaternion as Q
from orienttrack.distributions.base import LOG_UNIFORM_DENSITY
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.grids import so3_grid
from orienttrack.learn.base import load_estimator
from orienttrack.learn.comparison import LearnedComparisonHistogram
from orienttrack.learn.record import EstimatorInputs, GridFeatures
from orienttrack.learn.synthetic import SyntheticFeatures
from orienttrack.symmetry import cyclic

GRID = so3_grid(1)  # 420 vertices, the paper's ~26 degree training grid
NET = dict(hidden=64, lr=3e-3, dropout=0.1, patience=5)
RADIUS = math.radians(35)
# fraction of SO(3) within rotation angle r of a point: (r - sin r) / pi
BALL = (RADIUS - math.sin(RADIUS)) / math.pi


def _setup(symmetry):
    syn = SyntheticFeatures(n_features=32, kappa_easy=50.0, kappa_hard=10.0, symmetry=symmetry, seed=0)
    train, val, test = syn.frames(300, rng=1), syn.frames(100, rng=2), syn.frames(100, rng=3)
    est = LearnedComparisonHistogram(syn.grid_features(GRID), **NET).fit(train, val, epochs=10, progress=False, seed=0)
    return syn, est, test


@pytest.fixture(scope="module")
def plain():
    return _setup(None)


@pytest.fixture(scope="module")
def symmetric():
    return _setup(cyclic(2))


def test_beats_uniform_by_a_wide_margin(plain):
    _, est, test = plain
    ll = est.log_likelihood(test)
    assert ll.mean() > LOG_UNIFORM_DENSITY + 1.0  # ~3x the uniform likelihood on average
    assert np.mean(ll > LOG_UNIFORM_DENSITY) > 0.8


def test_evaluates_on_a_finer_grid(plain):
    syn, est, test = plain
    fine = syn.grid_features(so3_grid(2))
    ll = est.log_likelihood(test, fine)
    assert ll.mean() > LOG_UNIFORM_DENSITY + 1.0
    hists = est.predict(test[:3], fine)
    assert all(isinstance(h, GridHistogram) and len(h) == len(fine) for h in hists)
    # same batch: equal up to float64 rounding; another batch size: float32 accuracy only
    np.testing.assert_allclose([float(h.log_prob(t)) for h, t in zip(hists, test.truth[:3])],
                               est.log_likelihood(test[:3], fine), rtol=1e-7)
    np.testing.assert_allclose(est.log_likelihood(test[:3], fine), ll[:3], rtol=1e-4, atol=1e-4)


def test_places_mass_on_every_mode_of_a_symmetric_object(symmetric):
    syn, est, test = symmetric
    assert est.log_likelihood(test).mean() > LOG_UNIFORM_DENSITY + 1.0
    hists = est.predict(test[:30])
    modes = syn.posterior_modes(test.point[:30])  # point ⊗ g for both elements of C2
    mass = np.array([[h.probabilities[Q.angle(m, GRID.vertices) < RADIUS].sum() for m in mm]
                     for h, mm in zip(hists, modes)])
    # each of the two modes holds several times the mass a uniform density puts in its ball
    assert np.all(np.median(mass, axis=0) > 5 * BALL)
    # and the two modes share it evenly: neither is dropped
    ratio = mass[:, 0] / mass[:, 1]
    assert np.all((ratio > 0.5) & (ratio < 2.0))


def test_predictions_match_vectorised_log_likelihood(plain):
    _, est, test = plain
    hists = est.predict(test[:4])
    np.testing.assert_allclose([float(h.log_prob(t)) for h, t in zip(hists, test.truth[:4])],
                               est.log_likelihood(test[:4]), rtol=1e-7)


def test_grid_half_is_computed_once_per_call(plain):
    _, est, test = plain
    calls = []
    hook = est.net.vertex_layer.register_forward_hook(lambda m, i, o: calls.append(o.shape))
    frame_calls = []
    hook2 = est.net.frame_layer.register_forward_hook(lambda m, i, o: frame_calls.append(o.shape))
    try:
        est.log_values(test)
    finally:
        hook.remove()
        hook2.remove()
    assert calls == [torch.Size([len(GRID), est.hidden])]
    assert sum(s[0] for s in frame_calls) == len(test)


def test_save_load_round_trips_exactly(plain, tmp_path):
    syn, est, test = plain
    back = load_estimator(est.save(tmp_path / "comp.pt"))
    assert isinstance(back, LearnedComparisonHistogram)
    np.testing.assert_array_equal(back.log_values(test), est.log_values(test))
    fine = syn.grid_features(so3_grid(2))
    np.testing.assert_array_equal(back.log_likelihood(test, fine), est.log_likelihood(test, fine))
    assert back.grid_features.grid == GRID


def test_bad_inputs_raise(plain):
    _, est, test = plain
    with pytest.raises(ValueError, match="needs grid_features"):
        LearnedComparisonHistogram(hidden=4).fit(test, epochs=1, progress=False)
    wrong = GridFeatures(GRID, np.zeros((len(GRID), 3)))
    with pytest.raises(ValueError, match="3 features"):
        est.log_likelihood(test, wrong)
    with pytest.raises(ValueError, match="grid_features have 3 features but frames have 33"):
        LearnedComparisonHistogram(wrong, hidden=4).fit(test, epochs=1, progress=False)
    with pytest.raises(TypeError, match="GridFeatures"):
        est.predict(test, GRID)
    with pytest.raises(ValueError, match="truth"):
        est.log_likelihood(EstimatorInputs(features=test.features, point=test.point))
    with pytest.raises(ValueError, match="hidden"):
        LearnedComparisonHistogram(hidden=0)
    with pytest.raises(ValueError, match="dropout"):
        LearnedComparisonHistogram(dropout=1.0)
