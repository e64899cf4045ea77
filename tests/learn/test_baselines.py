"""The paper's baselines: each learns what it should on synthetic frames; persistence; bad input."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from orienttrack import quaternion as Q
from orienttrack.distributions.base import LOG_UNIFORM_DENSITY
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.uniform import Uniform
from orienttrack.grids import so3_grid
from orienttrack.learn.base import load_estimator
from orienttrack.learn.baselines import (
    ConfusionMatrixHistogram,
    CosineSimilarityHistogram,
    DirectHistogramRegression,
    FixedIsotropicBingham,
    IsotropicBinghamMixture,
    MCDropoutBingham,
    TemperedCosineHistogram,
    UniformEstimator,
    sobol_search,
)
from orienttrack.learn.record import EstimatorInputs, GridFeatures
from orienttrack.learn.synthetic import SyntheticFeatures
from orienttrack.symmetry import cyclic

GRID = so3_grid(1)


@pytest.fixture(scope="module")
def plain():
    syn = SyntheticFeatures(n_features=32, kappa_easy=50.0, kappa_hard=10.0, n_dropout=50, dropout_factor=1.0, seed=0)
    return syn, syn.frames(1500, rng=1), syn.frames(300, rng=2), syn.frames(200, rng=3)


def _iso_moment(kappa):
    # E[(mean·q)^2] of exp(kappa (mean·q)^2) on S^3 by quadrature of the marginal ∝ e^{k w²} sqrt(1 - w²)
    f = lambda w, p: w**p * math.exp(kappa * (w * w - 1)) * math.sqrt(1 - w * w)
    return quad(f, -1, 1, args=(2,))[0] / quad(f, -1, 1, args=(0,))[0]


def test_uniform():
    fr = SyntheticFeatures(n_features=2).frames(5, rng=0)
    est = UniformEstimator().fit(fr)
    np.testing.assert_allclose(est.log_likelihood(fr), -math.log(math.pi**2))
    assert all(isinstance(d, Uniform) for d in est.predict(fr))


def test_fixed_bingham_finds_the_maximum_likelihood_concentration():
    syn = SyntheticFeatures(n_features=2, kappa_easy=40.0, kappa_hard=40.0, seed=0)
    train, val = syn.frames(100, rng=0), syn.frames(3000, rng=1)
    est = FixedIsotropicBingham().fit(train, val, seed=0)
    m = np.mean(np.sum(val.point * val.truth, axis=1) ** 2)
    mle = brentq(lambda k: _iso_moment(k) - m, 1.0, 1e3)  # the MLE matches the second moment
    assert est.kappa == pytest.approx(mle, rel=0.1)
    assert mle == pytest.approx(40.0, rel=0.1)
    dists = est.predict(val[:3])
    assert all(isinstance(d, IsotropicBingham) and d.kappa == est.kappa for d in dists)
    np.testing.assert_allclose([float(d.log_prob(t)) for d, t in zip(dists, val.truth[:3])],
                               est.log_likelihood(val[:3]), rtol=1e-10)


def test_mixture_covers_the_modes_a_single_bingham_misses():
    syn = SyntheticFeatures(n_features=2, kappa_easy=100.0, kappa_hard=30.0, symmetry=cyclic(2), n_hypotheses=6, seed=0)
    train, val, test = syn.frames(200, rng=0), syn.frames(400, rng=1), syn.frames(400, rng=2)
    fixed = FixedIsotropicBingham().fit(train, val)
    mix = IsotropicBinghamMixture().fit(train, val)
    ll_mix, ll_fixed = mix.log_likelihood(test).mean(), fixed.log_likelihood(test).mean()
    assert ll_mix > ll_fixed + 0.3
    assert ll_mix > LOG_UNIFORM_DENSITY + 3
    d = mix.predict(test[:2])[0]
    assert isinstance(d, Mixture) and len(d) == 6
    np.testing.assert_allclose(d.weights, test.normalized_confidences()[0])
    np.testing.assert_allclose([float(x.log_prob(t)) for x, t in zip(mix.predict(test[:5]), test.truth[:5])],
                               mix.log_likelihood(test[:5]), rtol=1e-7)


def test_mc_dropout_fit_to_calibrated_samples_nears_the_posterior(plain):
    syn, _, _, test = plain
    est = MCDropoutBingham().fit(test)
    ll = est.log_likelihood(test)
    assert ll.mean() > syn.posterior_log_prob(test).mean() - 0.3
    d = est.predict(test[:1])[0]
    assert isinstance(d, Bingham)
    # the mode is the principal axis of the samples' scatter matrix
    s = test.dropout_samples[0]
    axis = np.linalg.eigh(s.T @ s)[1][:, -1]
    assert abs(abs(d.mode() @ axis) - 1) < 1e-9
    assert isinstance(MCDropoutBingham(isotropic=True).predict(test[:1])[0], IsotropicBingham)


def test_confusion_matrix_counts_and_learns(plain):
    _, train, val, test = plain
    est = ConfusionMatrixHistogram(grid=GRID).fit(train, val)
    pred = GRID.nearest(train.point, 1)[0][:, 0]
    true = GRID.nearest(train.truth, 1)[0][:, 0]
    brute = np.zeros((len(GRID), len(GRID)))
    for a, b in zip(pred, true):
        brute[a, b] += 1
    np.testing.assert_array_equal(est.counts, brute)
    assert 1e-4 <= est.epsilon <= 1e2
    assert est.log_likelihood(test).mean() > LOG_UNIFORM_DENSITY + 0.5
    h = est.predict(test[:1])[0]
    row = brute[GRID.nearest(test.point[:1], 1)[0][0, 0]] + est.epsilon
    np.testing.assert_allclose(h.probabilities, row / row.sum(), rtol=1e-12)
    fixed = ConfusionMatrixHistogram(grid=GRID, epsilon=0.5).fit(train)
    assert fixed.epsilon == 0.5
    held = ConfusionMatrixHistogram(grid=GRID).fit(train)  # epsilon searched on a held-out 20%
    assert held.history_ and 1e-4 <= held.epsilon <= 1e2


def test_direct_histogram_regression_learns(plain):
    # one output per vertex generalises only with many frames per vertex (the paper's point):
    # the 60-vertex grid keeps this test small
    _, train, val, test = plain
    est = DirectHistogramRegression(grid=so3_grid(0), hidden=64, lr=3e-3, patience=5).fit(
        train[:600], val, epochs=20, progress=False)
    ll = est.log_likelihood(test)
    assert ll.mean() > LOG_UNIFORM_DENSITY + 0.6
    hists = est.predict(test[:3])
    assert all(isinstance(h, GridHistogram) for h in hists)
    # predict and log_likelihood share one batch path: equal on the same batch up to float64
    # rounding; across batch sizes the float32 network agrees only to float32 accuracy
    np.testing.assert_allclose([float(h.log_prob(t)) for h, t in zip(hists, test.truth[:3])],
                               est.log_likelihood(test[:3]), rtol=1e-7)
    np.testing.assert_allclose(est.log_likelihood(test[:3]), ll[:3], rtol=1e-4, atol=1e-4)


def test_cosine_similarity_histogram_is_the_papers_raw_cosine(plain):
    syn, train, val, test = plain
    gf = syn.grid_features(GRID)
    est = CosineSimilarityHistogram(gf).fit(train, val)
    # values are the cosine itself (computed by hand), negative cosines a value of 0
    f, v = test.features[0], gf.features
    cos = v @ f / (np.linalg.norm(v, axis=1) * np.linalg.norm(f))
    lv = est.log_values(test[:1])[0]
    pos = cos > 0
    np.testing.assert_allclose(np.exp(lv[pos]), cos[pos], rtol=1e-12)
    assert np.all(np.isneginf(lv[~pos]))
    # the density is the normalised, interpolated histogram of those values
    h = GridHistogram(GRID, np.maximum(cos, 0.0), k=4)
    assert est.log_likelihood(test[:1])[0] == pytest.approx(float(h.log_prob(test.truth[0])), rel=1e-9)
    # a frame whose cosines are all <= 0 gets the uniform histogram
    neg = EstimatorInputs(features=-np.abs(gf.features[:1]) - 1.0, point=test.point[:1], truth=test.truth[:1])
    nonneg_gf = GridFeatures(GRID, np.abs(gf.features) + 1e-3)
    raw = CosineSimilarityHistogram(nonneg_gf).fit(train, val)
    assert raw.log_likelihood(neg)[0] == pytest.approx(LOG_UNIFORM_DENSITY)


def test_tempered_cosine_histogram(plain):
    syn, train, val, test = plain
    gf = syn.grid_features(GRID)
    est = TemperedCosineHistogram(gf).fit(train, val)
    assert est.log_likelihood(test).mean() > LOG_UNIFORM_DENSITY + 1.0
    # values are exp(cos / T), the cosine computed by hand
    f, v = test.features[0], gf.features
    cos = v @ f / (np.linalg.norm(v, axis=1) * np.linalg.norm(f))
    np.testing.assert_allclose(est.log_values(test[:1])[0], cos / est.temperature, rtol=1e-12)
    # the fitted temperature beats a much hotter and a much colder one
    best = est.mean_log_likelihood(val, clip=None)
    for T in (est.temperature * 10, est.temperature / 10):
        assert TemperedCosineHistogram(gf, temperature=T).fit(train).mean_log_likelihood(val, clip=None) < best
    fine = syn.grid_features(so3_grid(2))
    assert est.log_likelihood(test, fine).mean() > LOG_UNIFORM_DENSITY + 1.0
    assert len(est.predict(test[:1], fine)[0]) == len(fine)


@pytest.mark.parametrize("make", [
    lambda syn: UniformEstimator(),
    lambda syn: FixedIsotropicBingham(search_m=4),
    lambda syn: IsotropicBinghamMixture(search_m=4),
    lambda syn: MCDropoutBingham(),
    lambda syn: ConfusionMatrixHistogram(grid=so3_grid(0)),
    lambda syn: CosineSimilarityHistogram(syn.grid_features(so3_grid(0))),
    lambda syn: TemperedCosineHistogram(syn.grid_features(so3_grid(0))),
    lambda syn: DirectHistogramRegression(grid=so3_grid(0), hidden=8),
], ids=["uniform", "fixed", "mixture", "dropout", "confusion", "cosine", "cosine_tempered", "direct"])
def test_save_load_round_trips_exactly(make, tmp_path):
    syn = SyntheticFeatures(n_features=4, n_dropout=6, seed=0)
    train, test = syn.frames(60, rng=0), syn.frames(10, rng=1)
    est = make(syn).fit(train, train[:30], epochs=2, progress=False)
    back = load_estimator(est.save(tmp_path / "est.pt"))
    assert type(back) is type(est)
    np.testing.assert_array_equal(back.log_likelihood(test), est.log_likelihood(test))
    a, b = est.predict(test[:2]), back.predict(test[:2])
    np.testing.assert_array_equal([x.log_prob(t) for x, t in zip(a, test.truth[:2])],
                                  [x.log_prob(t) for x, t in zip(b, test.truth[:2])])
    with pytest.raises(TypeError, match="holds a"):
        (FixedIsotropicBingham if type(est) is not FixedIsotropicBingham else UniformEstimator).load(
            tmp_path / "est.pt")


def test_sobol_search_finds_a_maximum():
    x, v = sobol_search(lambda x: -(math.log10(x) - 1.3) ** 2, (-2, 4), m=8, seed=0)
    assert math.log10(x) == pytest.approx(1.3, abs=0.03)
    assert v == pytest.approx(-(math.log10(x) - 1.3) ** 2)
    with pytest.raises(ValueError, match="increasing"):
        sobol_search(lambda x: 0.0, (1, 1))


def test_bad_inputs_raise():
    bare = EstimatorInputs(features=np.zeros((3, 2)), point=Q.identity((3,)), truth=Q.identity((3,)))
    with pytest.raises(ValueError, match="hypotheses"):
        IsotropicBinghamMixture().fit(bare)
    with pytest.raises(ValueError, match="dropout_samples"):
        MCDropoutBingham().predict(bare)
    with pytest.raises(ValueError, match="needs grid_features"):
        CosineSimilarityHistogram().fit(bare)
    with pytest.raises(ValueError, match="truth"):
        FixedIsotropicBingham().fit(EstimatorInputs(features=np.zeros((3, 2)), point=Q.identity((3,))))
    with pytest.raises(RuntimeError, match="not fitted"):
        FixedIsotropicBingham().predict(bare)
    with pytest.raises(TypeError, match="Grid"):
        ConfusionMatrixHistogram(grid=np.eye(4))
    with pytest.raises(ValueError, match="epsilon"):
        ConfusionMatrixHistogram(epsilon=0.0)
    with pytest.raises(ValueError, match="temperature"):
        TemperedCosineHistogram(temperature=-1.0)
    with pytest.raises(ValueError, match="kappa"):
        FixedIsotropicBingham(kappa=-1.0)
    with pytest.raises(ValueError, match="features"):
        CosineSimilarityHistogram(SyntheticFeatures(n_features=5).grid_features(so3_grid(0))).fit(bare)


def test_fixed_concentration_is_kept_by_fit():
    fr = SyntheticFeatures(n_features=2).frames(20, rng=0)
    assert FixedIsotropicBingham(kappa=7.0).fit(fr).kappa == 7.0
