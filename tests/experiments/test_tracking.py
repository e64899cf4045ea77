"""Tests of orienttrack.experiments.tracking on simulated measurements (no rendering, no training)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from orienttrack import quaternion as quat
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.experiments import tracking as T
from orienttrack.trajectory import random_trajectory


def test_noise_concentration_closed_form():
    # sigma = scale * speed / sqrt(8/pi); kappa = 2 / sigma^2
    speed, scale = 0.05, 2.0
    sigma = scale * speed / math.sqrt(8 / math.pi)
    assert T.noise_concentration(speed, scale) == pytest.approx(2 / sigma**2)
    with pytest.raises(ValueError, match="must be positive"):
        T.noise_concentration(0.0)


def test_make_filter_rejects_unknown_kind():
    with pytest.raises(ValueError, match="unknown filter 'kalman'; known: bingham, histogram, particle"):
        T.make_filter("kalman", 100.0, T.TrackingSettings())


def _simulated(n_frames=40, kappa_meas=150.0, seed=0):
    rng = np.random.default_rng(seed)
    traj = random_trajectory(n_frames, rng, angular_speed=0.05)
    # measurement = truth perturbed by a draw of the measurement noise, with that noise's density
    noise = IsotropicBingham(quat.identity(), kappa_meas).sample(n_frames, rng=rng)
    means = quat.multiply(traj.quaternions, noise)
    meas = [IsotropicBingham(m, kappa_meas) for m in means]
    video = SimpleNamespace(quaternions=traj.quaternions, occluded=np.zeros(n_frames, bool),
                            params={"angular_speed": 0.05})
    obj = SimpleNamespace(name="sim", symmetry=None, model_points=rng.normal(size=(50, 3)) * 0.05)
    return video, meas, obj


def test_filters_reduce_error_of_noisy_per_frame_binghams():
    video, meas, obj = _simulated()
    settings = T.TrackingSettings(histogram_level=2, n_particles=1000, hdr_samples=100)
    res = T.track_video(video, meas, obj, method="simulated", filters=("bingham", "particle"), settings=settings,
                        seed=1)
    s = res.summary()
    assert set(s) == {"per-frame", "bingham", "particle"}
    per_frame = s["per-frame"]["mean_mode_error_deg"]
    # averaging ~many frames of independent noise must beat single frames after the start
    assert s["bingham"]["mean_mode_error_deg"] < 0.8 * per_frame
    assert s["particle"]["mean_mode_error_deg"] < per_frame
    assert s["bingham"]["mean_log_likelihood"] > s["per-frame"]["mean_log_likelihood"]
    # the per-frame measurements are exactly calibrated (truth drawn from them)
    assert abs(s["per-frame"]["hdr_90"] - 0.9) < 0.15
    table = T.tracking_table([res])
    assert "| sim | simulated |" in table and "bingham filter" in table


def test_track_video_checks_lengths():
    video, meas, obj = _simulated(n_frames=5)
    with pytest.raises(ValueError, match="measurements has 4 frames, the video 5"):
        T.track_video(video, meas[:4], obj, method="m", filters=())


def test_temper_raises_likelihoods_to_a_power():
    from orienttrack.distributions.bingham import Bingham
    from orienttrack.grids import so3_grid

    q = quat.random(6, rng=3)
    iso = IsotropicBingham(quat.random(rng=4), 40.0)
    full = Bingham(quat.left_matrix(quat.random(rng=5)), np.array([-30.0, -8.0, -2.0, 0.0]))
    for d in (iso, full):
        t = T.temper(d, 0.25)
        # log p_a(q) - log p_a(q0) = a (log p(q) - log p(q0)): same shape, flattened
        np.testing.assert_allclose(t.log_prob(q) - t.log_prob(q[0]), 0.25 * (d.log_prob(q) - d.log_prob(q[0])),
                                   atol=1e-9)
    h = iso.to_histogram(so3_grid(1)).rotate(left=quat.random(rng=6))
    th = T.temper(h, 0.5)
    v = quat.multiply(h.left, h.grid.vertices[:5])
    np.testing.assert_allclose(th.log_prob(v) - th.log_prob(v[0]), 0.5 * (h.log_prob(v) - h.log_prob(v[0])),
                               atol=1e-9)
    assert T.temper(iso, 1.0) is iso
    with pytest.raises(TypeError, match="tempered supports Bingham, GridHistogram"):
        T.temper(object(), 0.5)
    with pytest.raises(ValueError, match=r"power must be in \(0, 1\]"):
        T.temper(iso, 1.5)
    with pytest.raises(ValueError, match="likelihood_power must be in"):
        T.TrackingSettings(likelihood_power=0.0)


def _sequence_video(seq, angular_speed=0.05):
    """A video-like record of a simulated sequence (truth, true deltas, speed, no occlusion)."""
    return SimpleNamespace(quaternions=seq.truth, deltas=seq.true_deltas, occluded=np.zeros(len(seq), bool),
                           params={"angular_speed": angular_speed})


def _mean_error_deg(beliefs, truth, symmetry=None):
    from orienttrack import metrics

    modes = np.array([b.mode() for b in beliefs])
    return float(np.degrees(np.mean(metrics.symmetric_angular_error(modes, truth, symmetry))))


def test_variant_keys_labels_and_order():
    vs = T.variants(("bingham", "histogram", "particle"), smoother=True, known_motion=("bingham", "histogram"))
    assert [v.key for v in vs] == ["bingham", "histogram", "particle", "histogram smoother", "bingham known motion",
                                   "histogram known motion"]
    assert vs[3].label == "histogram smoother (offline)"
    assert vs[4].label == "bingham filter + known motion"
    # no smoother without the histogram filter, known motion only for requested filters
    assert [v.key for v in T.variants(("particle",), smoother=True, known_motion=("bingham",))] == ["particle"]
    with pytest.raises(ValueError, match="only the histogram filter has a smoother"):
        T.Variant("particle", smoother=True)
    with pytest.raises(ValueError, match="needs deltas"):
        T.run_variant(T.Variant("bingham", known_motion=True), [], angular_speed=0.05)


def test_lag_frames_recovers_a_known_shift():
    traj = random_trajectory(60, np.random.default_rng(2), angular_speed=0.08)
    truth = quat.canonical(traj.quaternions)
    assert T.lag_frames(truth, truth) == 0
    for k in (3, 7):
        delayed = np.concatenate([np.repeat(truth[:1], k, axis=0), truth[:-k]])  # estimate[t] = truth[t - k]
        assert T.lag_frames(delayed, truth) == k
    with pytest.raises(ValueError, match="modes and truth must both have shape"):
        T.lag_frames(truth[:5], truth)


def test_validation_choice_is_a_candidate_maximising_the_score_and_deterministic():
    from orienttrack import metrics
    from orienttrack.filters import simulate_sequence

    seq = simulate_sequence(30, rng=5, kappa_range=(30.0, 100.0), missing_rate=0.0, outlier_rate=0.0)
    video = _sequence_video(seq)
    settings = T.TrackingSettings(n_particles=300, power_candidates=(0.2, 1.0), noise_scale_candidates=(0.5, 4.0))
    for variant in (T.Variant("bingham"), T.Variant("particle")):
        choice = T.choose_by_validation(variant, video, seq.measurements, settings=settings, seed=3)
        assert set(choice.scores) == {(0.2, 0.5), (0.2, 4.0), (1.0, 0.5), (1.0, 4.0)}
        assert (choice.power, choice.noise_scale) in choice.scores
        assert choice.scores[(choice.power, choice.noise_scale)] == max(choice.scores.values())
        again = T.choose_by_validation(variant, video, seq.measurements, settings=settings, seed=3)
        assert again == choice
    # the score of the chosen pair is the mean log-likelihood of a run with that pair (brute force)
    choice = T.choose_by_validation(T.Variant("bingham"), video, seq.measurements, settings=settings, seed=3)
    beliefs = T.run_variant(T.Variant("bingham"), seq.measurements, angular_speed=0.05, power=choice.power,
                            noise_scale=choice.noise_scale, settings=settings, seed=3)
    assert choice.scores[(choice.power, choice.noise_scale)] == pytest.approx(
        np.mean(metrics.log_likelihood(beliefs, seq.truth)))
    with pytest.raises(ValueError, match="power_candidates must be"):
        T.TrackingSettings(power_candidates=(0.0, 1.0))
    with pytest.raises(ValueError, match="noise_scale_candidates must be"):
        T.TrackingSettings(noise_scale_candidates=())


def test_known_motion_beats_the_random_walk_on_a_fast_simulated_sequence():
    from orienttrack.filters import simulate_sequence

    # fast, smooth motion: a random walk must lag or forget, the known motion lets frames be averaged
    seq = simulate_sequence(60, rng=11, angular_speed=0.15, kappa_range=(20.0, 60.0), motion_kappa=1e4,
                            missing_rate=0.0, outlier_rate=0.0)
    settings = T.TrackingSettings(histogram_level=2)
    for key in ("bingham", "histogram"):
        walk = T.run_variant(T.Variant(key), seq.measurements, angular_speed=0.15, power=1.0, noise_scale=2.0,
                             settings=settings)
        known = T.run_variant(T.Variant(key, known_motion=True), seq.measurements, angular_speed=0.15,
                              deltas=seq.true_deltas, power=1.0, noise_scale=0.5, settings=settings)
        e_walk, e_known = _mean_error_deg(walk, seq.truth), _mean_error_deg(known, seq.truth)
        assert e_known < 0.7 * e_walk, (key, e_known, e_walk)


def test_histogram_smoother_ends_at_the_filter_and_removes_lag():
    from orienttrack.filters import simulate_sequence

    seq = simulate_sequence(50, rng=4, angular_speed=0.1, kappa_range=(20.0, 60.0), missing_rate=0.0,
                            outlier_rate=0.0)
    settings = T.TrackingSettings(histogram_level=2)
    kw = {"angular_speed": 0.1, "power": 1.0, "noise_scale": 2.0, "settings": settings}
    filt = T.run_variant(T.Variant("histogram"), seq.measurements, **kw)
    smooth = T.run_variant(T.Variant("histogram", smoother=True), seq.measurements, **kw)
    # the last frame has no future: smoothed == filtered there
    np.testing.assert_allclose(smooth[-1].probabilities, filt[-1].probabilities, atol=1e-12)
    assert _mean_error_deg(smooth, seq.truth) < _mean_error_deg(filt, seq.truth)
    modes = lambda bs: np.array([b.mode() for b in bs])
    assert T.lag_frames(modes(smooth), seq.truth) <= T.lag_frames(modes(filt), seq.truth)


def test_bingham_filter_is_not_applicable_to_a_symmetric_object():
    from orienttrack.filters import simulate_sequence
    from orienttrack.symmetry import dihedral

    g = dihedral(4)
    seq = simulate_sequence(12, rng=2, symmetry=g, missing_rate=0.0, outlier_rate=0.0)
    video = _sequence_video(seq)
    obj = SimpleNamespace(name="sym", symmetry=g, model_points=np.random.default_rng(0).normal(size=(20, 3)))
    settings = T.TrackingSettings(histogram_level=1, n_particles=200, hdr_samples=0)
    res = T.track_video(video, seq.symmetrized_measurements(), obj, method="simulated",
                        filters=("bingham", "histogram"), settings=settings, smoother=True,
                        known_motion=("bingham", "histogram"))
    s = res.summary()
    assert list(s) == ["per-frame", "bingham", "histogram", "histogram smoother", "bingham known motion",
                       "histogram known motion"]
    assert s["bingham"] == {"not_applicable": T.BINGHAM_NOT_APPLICABLE}
    assert s["bingham known motion"] == {"not_applicable": T.BINGHAM_NOT_APPLICABLE}
    assert "bingham" not in res.estimates and "histogram known motion" in res.estimates
    assert s["histogram"]["likelihood_power"] == settings.likelihood_power
    table = T.tracking_table([res])
    assert "| sym | bingham filter: n/a (symmetric object) | - |" in table
    assert "| sym | histogram smoother (offline) |" in table


def test_shared_validation_runs_give_the_same_choices_as_separate_ones():
    from orienttrack.filters import simulate_sequence

    seq = simulate_sequence(20, rng=8, kappa_range=(30.0, 100.0), missing_rate=0.1, outlier_rate=0.0)
    video = _sequence_video(seq)
    settings = T.TrackingSettings(histogram_level=1, power_candidates=(0.3, 1.0), noise_scale_candidates=(1.0, 4.0))
    group = [T.Variant("histogram"), T.Variant("histogram", smoother=True), T.Variant("histogram", known_motion=True)]
    shared = T.choose_all_by_validation(group, video, seq.measurements, settings=settings)
    for v in group:
        alone = T.choose_by_validation(v, video, seq.measurements, settings=settings)
        assert shared[v.key].scores == pytest.approx(alone.scores, abs=1e-12)
        assert (shared[v.key].power, shared[v.key].noise_scale) == (alone.power, alone.noise_scale)


def test_error_correlation_of_independent_and_constant_errors():
    from orienttrack.symmetry import dihedral

    rng = np.random.default_rng(7)
    truth = quat.canonical(random_trajectory(400, rng, angular_speed=0.05).quaternions)
    independent = quat.multiply(truth, IsotropicBingham(quat.identity(), 100.0).sample(400, rng=rng))
    assert abs(T.error_correlation(independent, truth, 5)) < 0.15
    bias = quat.from_rotvec(np.array([0.2, -0.1, 0.05]))
    assert T.error_correlation(quat.multiply(truth, bias), truth, 5) == pytest.approx(1.0)
    # a symmetric object: the same errors seen through random symmetric equivalents
    g = dihedral(4)
    flipped = quat.multiply(quat.multiply(truth, bias), g.elements[rng.integers(0, 8, 400)])
    assert T.error_correlation(flipped, truth, 5, g) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="lag must lie in"):
        T.error_correlation(truth, truth, 400)


def test_particle_beliefs_of_a_symmetric_object_are_read_modulo_the_group():
    from orienttrack.distributions.particles import Particles
    from orienttrack.symmetry import dihedral

    g = dihedral(4)
    rng = np.random.default_rng(9)
    one_mode = Particles(quat.multiply(quat.random(rng=rng), IsotropicBingham(quat.identity(), 200.0).sample(
        300, rng=rng)))
    (sym,) = T.as_symmetric_estimate([one_mode], T.Variant("particle"), g)
    q = quat.random(5, rng=rng)
    for e in g.elements:  # the density is the same at every equivalent rotation
        np.testing.assert_allclose(sym.log_prob(quat.multiply(q, e)), sym.log_prob(q), atol=1e-9)
    assert T.as_symmetric_estimate([one_mode], T.Variant("particle"), None)[0] is one_mode
    assert T.as_symmetric_estimate([one_mode], T.Variant("histogram"), g)[0] is one_mode
