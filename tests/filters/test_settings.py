"""fit_settings, tempered and the integrated autocorrelation time."""

import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions import Bingham, IsotropicBingham, Mixture, Particles
from orienttrack.filters import (ValidationSequence, calibrate_coverage, fit_settings, integrated_autocorrelation,
                                 tempered)
from orienttrack.hdr import coverage, ranks
from orienttrack.filters.motion import sigma_to_kappa
from orienttrack.grids import so3_grid


def test_integrated_autocorrelation_of_an_ar1_sequence():
    # AR(1) with coefficient r: tau = (1 + r) / (1 - r)
    gen = np.random.default_rng(0)
    r, n = 0.6, 40_000
    e = np.empty((n, 3))
    e[0] = gen.standard_normal(3)
    for t in range(1, n):
        e[t] = r * e[t - 1] + math.sqrt(1 - r * r) * gen.standard_normal(3)
    assert integrated_autocorrelation(e, max_lag=40) == pytest.approx((1 + r) / (1 - r), rel=0.05)
    assert integrated_autocorrelation(gen.standard_normal((5000, 3))) == pytest.approx(1.0, abs=0.1)
    with pytest.raises(ValueError, match="errors must have shape"):
        integrated_autocorrelation(np.zeros((4, 2)))


def test_tempered_scales_the_log_density():
    q = Q.random(8, rng=1)
    for d in (IsotropicBingham(Q.random(rng=2), 30.0),
              Bingham(Q.left_matrix(Q.random(rng=3)), [0.0, -5.0, -20.0, -40.0]),
              IsotropicBingham(Q.random(rng=4), 10.0).to_histogram(so3_grid(1))):
        t = tempered(d, 0.4)
        v = d.vertices[:8] if hasattr(d, "vertices") else q
        np.testing.assert_allclose(t.log_prob(v) - t.log_prob(v[0]), 0.4 * (d.log_prob(v) - d.log_prob(v[0])),
                                   atol=1e-9)
    with pytest.raises(ValueError, match="power must be a positive finite number"):
        tempered(IsotropicBingham(Q.identity(), 1.0), 0.0)
    with pytest.raises(TypeError, match="tempered supports"):
        tempered(np.ones(4), 0.5)


def test_tempered_particles_inflate_a_gaussian_cloud():
    sigma = 0.05
    q = Q.multiply(Q.random(rng=5), Q.from_rotvec(sigma * np.random.default_rng(6).standard_normal((20_000, 3))))
    p = Particles(q)
    t = tempered(p, 0.25)  # variance x 4: the spread doubles
    mean = Q.average(t.quats, t.weights)
    v = Q.to_rotvec(Q.canonical(Q.multiply(Q.conjugate(mean), t.quats)))
    np.testing.assert_allclose(v.std(axis=0), 2 * sigma, rtol=0.03)
    mix = tempered(Mixture([IsotropicBingham(Q.identity(), 20.0), IsotropicBingham(Q.random(rng=1), 20.0)]), 0.5)
    assert [c.kappa for c in mix.components] == [10.0, 10.0]


def _sequences(n_seq, frames=40, sigma_deg=8.0, rho=0.8, seed=0):
    """Static truth, measurements whose errors follow an AR(1) (correlated over frames)."""
    gen = np.random.default_rng(seed)
    s = math.radians(sigma_deg)
    out = []
    for _ in range(n_seq):
        truth = np.tile(Q.random(rng=gen), (frames, 1))
        e = np.empty((frames, 3))
        e[0] = gen.standard_normal(3)
        for t in range(1, frames):
            e[t] = rho * e[t - 1] + math.sqrt(1 - rho * rho) * gen.standard_normal(3)
        z = Q.multiply(truth, Q.from_rotvec(s * e))
        out.append(ValidationSequence([IsotropicBingham(m, sigma_to_kappa(s)) for m in z], truth))
    return out


def _average(seq, power, noise):
    """A static Bingham 'filter': the product of the first t tempered measurements (closed form)."""
    beliefs, acc = [], np.zeros((4, 4))
    for z in seq.measurements:
        acc = acc + power * z.kappa * np.outer(z.mean(), z.mean()) * noise
        w, v = np.linalg.eigh(acc)
        beliefs.append(Bingham(v, w - w.max()))
    return beliefs


def test_fit_settings_counts_correlated_frames_less():
    seqs = _sequences(4)
    fit = fit_settings(_average, seqs, {"power": (0.05, 0.2, 1.0), "noise": (1.0,)})
    # independent frames would want power 1; correlated ones (tau = 9) much less
    assert fit.params["power"] < 1.0 or fit.inflation < 1.0
    assert set(fit.held_out) == {"power", "inflation", "autocorrelation"}
    assert fit.method == max(fit.held_out, key=fit.held_out.get)
    # the chosen settings score at least as well as the uncorrected ones on fresh sequences
    fresh = _sequences(3, seed=9)
    from orienttrack.metrics import log_likelihood

    def score(power, inflation):
        return np.mean([log_likelihood([tempered(b, inflation) for b in _average(s, power, 1.0)], s.truth)
                        for s in fresh])

    assert score(fit.params["power"], fit.inflation) > score(1.0, 1.0)


def test_fit_settings_autocorrelation_sets_the_power_from_tau():
    seqs = _sequences(2)
    fit = fit_settings(_average, seqs, {"power": (1.0,), "noise": (1.0,)}, methods=("autocorrelation",))
    assert fit.method == "autocorrelation" and fit.tau > 2.0
    assert fit.params["power"] == pytest.approx(1.0 / fit.tau)


def test_fit_settings_bad_input():
    seqs = _sequences(1, frames=5)
    with pytest.raises(ValueError, match="sequences must hold at least one"):
        fit_settings(_average, [], {"power": (1.0,)})
    with pytest.raises(ValueError, match="including 'power'"):
        fit_settings(_average, seqs, {"noise": (1.0,)})
    with pytest.raises(ValueError, match=r"grid\['power'\] values must lie in"):
        fit_settings(_average, seqs, {"power": (2.0,)})
    with pytest.raises(ValueError, match="methods must be a non-empty subset"):
        fit_settings(_average, seqs, {"power": (1.0,)}, methods=("magic",))
    with pytest.raises(ValueError, match="inflations must be non-empty"):
        fit_settings(_average, seqs, {"power": (1.0,)}, inflations=(0.0,))
    with pytest.raises(TypeError, match="ValidationSequence"):
        fit_settings(_average, [object()], {"power": (1.0,)})


def _misspecified(kappa_belief, kappa_truth=20.0, n=400, seed=0):
    """Beliefs IsotropicBingham(mu_i, kappa_belief); truths drawn about mu_i with kappa_truth."""
    gen = np.random.default_rng(seed)
    mu = Q.random(n, rng=gen)
    truth = Q.multiply(mu, IsotropicBingham(Q.identity(), kappa_truth).sample(n, rng=gen))
    return [IsotropicBingham(m, kappa_belief) for m in mu], truth


@pytest.mark.parametrize("kappa_belief, lo, hi", [(60.0, 0.25, 0.42), (20.0, 0.85, 1.2), (8.0, 2.0, 3.0)])
def test_calibrate_coverage_recovers_the_concentration_ratio(kappa_belief, lo, hi):
    # tempering IsotropicBingham(kappa) by lam is IsotropicBingham(lam * kappa): the calibrated
    # power is about kappa_truth / kappa_belief, and the tempered regions hold the truth at the
    # nominal rates on fresh draws too
    beliefs, truth = _misspecified(kappa_belief)
    c = calibrate_coverage(beliefs, truth)
    assert lo <= c.power <= hi
    assert np.all(np.abs(c.coverage - [0.5, 0.9]) < 0.06)
    fresh, t2 = _misspecified(kappa_belief, seed=5)
    held = coverage(ranks([tempered(b, c.power) for b in fresh], t2, rng=1))
    assert np.all(np.abs(held - [0.5, 0.9]) < 0.08)
    if kappa_belief != 20.0:
        assert np.any(np.abs(c.untempered - [0.5, 0.9]) > 0.2)


def _lost(frac, n=600, seed=0):
    """Beliefs IsotropicBingham(mu_i, 20); truths about mu_i with kappa 20, a fraction ``frac`` uniform."""
    gen = np.random.default_rng(seed)
    mu = Q.random(n, rng=gen)
    truth = Q.multiply(mu, IsotropicBingham(Q.identity(), 20.0).sample(n, rng=gen))
    lost = gen.uniform(size=n) < frac
    truth[lost] = Q.random(int(lost.sum()), rng=gen)
    return [IsotropicBingham(m, 20.0) for m in mu], truth


def test_calibrate_coverage_adds_a_uniform_part_for_lost_tracks():
    # 15 % of the truths are anywhere: the tempered belief alone cannot hold 90 % without
    # giving up the 50 % region; the uniform part of about that weight restores both
    beliefs, truth = _lost(0.15, n=500)
    powers = (0.5, 0.7, 0.85, 1.0, 1.2, 1.4)
    c = calibrate_coverage(beliefs, truth, powers=powers)
    assert 0.05 <= c.outlier_weight <= 0.2
    assert np.all(np.abs(c.coverage - [0.5, 0.9]) < 0.05)
    only_power = calibrate_coverage(beliefs, truth, powers=powers, outlier_weights=(0.0,))
    assert only_power.outlier_weight == 0.0
    assert np.sum((c.coverage - [0.5, 0.9]) ** 2) < np.sum((only_power.coverage - [0.5, 0.9]) ** 2)
    # the reported belief is the mixture, and its coverage holds on fresh draws (Monte Carlo ranks)
    reported = c.apply(beliefs[0])
    assert isinstance(reported, Mixture)
    q = Q.random(5, rng=1)
    expected = np.logaddexp(np.log1p(-c.outlier_weight) + tempered(beliefs[0], c.power).log_prob(q),
                            np.log(c.outlier_weight) - np.log(np.pi**2))
    np.testing.assert_allclose(reported.log_prob(q), expected, rtol=1e-10)
    fresh, t2 = _lost(0.15, n=300, seed=4)
    held = coverage(ranks([c.apply(b) for b in fresh], t2, rng=2))
    assert np.all(np.abs(held - [0.5, 0.9]) < 0.08)


def test_fit_settings_calibrates_coverage_on_held_out_sequences():
    seqs, fresh = _sequences(4), _sequences(4, seed=9)
    grid = {"power": (0.05, 0.2, 1.0), "noise": (1.0,)}
    by_cov = fit_settings(_average, seqs, grid)
    by_ll = fit_settings(_average, seqs, grid, calibration="log_likelihood")
    assert by_ll.calibration is None and by_cov.calibration is not None
    assert by_cov.inflation == by_cov.calibration.power
    b0 = _average(seqs[0], 1.0, 1.0)[3]
    assert by_cov.reported(b0).log_prob(Q.identity()) == pytest.approx(
        by_cov.calibration.apply(b0).log_prob(Q.identity()))
    assert by_ll.reported(b0).log_prob(Q.identity()) == pytest.approx(
        tempered(b0, by_ll.inflation).log_prob(Q.identity()))
    assert by_cov.as_dict()["calibration"]["power"] == by_cov.inflation

    def held_out(fit):
        b = [fit.reported(x) for s in fresh for x in _average(s, fit.params["power"], 1.0)]
        return coverage(ranks(b, np.concatenate([s.truth for s in fresh]), rng=2))

    err_cov = np.abs(held_out(by_cov) - [0.5, 0.9])
    assert np.all(err_cov < 0.1)
    assert err_cov.sum() <= np.abs(held_out(by_ll) - [0.5, 0.9]).sum() + 0.02


def test_calibrate_coverage_bad_input():
    beliefs, truth = _misspecified(20.0, n=5)
    with pytest.raises(ValueError, match="beliefs must hold at least one"):
        calibrate_coverage([], truth[:0])
    with pytest.raises(ValueError, match=r"truth must have shape \(5, 4\)"):
        calibrate_coverage(beliefs, truth[:3])
    with pytest.raises(ValueError, match="powers must be non-empty positive"):
        calibrate_coverage(beliefs, truth, powers=(0.5, -1.0))
    with pytest.raises(ValueError, match="powers must be non-empty positive"):
        calibrate_coverage(beliefs, truth, powers=())
    with pytest.raises(ValueError, match=r"outlier_weights must be non-empty numbers in \[0, 1\)"):
        calibrate_coverage(beliefs, truth, outlier_weights=(0.5, 1.0))
    with pytest.raises(ValueError, match="calibration must be one of"):
        fit_settings(_average, _sequences(1, frames=5), {"power": (1.0,)}, calibration="magic")


def test_fit_settings_runs_each_candidate_once_per_sequence(monkeypatch):
    # the coverage calibration reuses the chosen candidate's scored beliefs; with nothing kept
    # it runs that candidate once more per sequence, and both choose the same
    from orienttrack.filters import settings as settings_module

    seqs = _sequences(3)
    grid = {"power": (0.05, 0.2, 1.0), "noise": (1.0,)}
    calls = []

    def counting(seq, **params):
        calls.append((id(seq), tuple(sorted(params.items()))))
        return _average(seq, **params)

    fit = fit_settings(counting, seqs, grid)
    assert len(calls) == len(set(calls)) >= len(seqs) * len(grid["power"])
    n_scored = len(calls)
    calls.clear()
    monkeypatch.setattr(settings_module, "KEPT_BELIEFS", 0)
    again = fit_settings(counting, seqs, grid)
    assert len(calls) == n_scored + len(seqs)
    assert again.params == fit.params and again.inflation == fit.inflation
