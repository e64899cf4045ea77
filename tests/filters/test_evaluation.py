import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.distributions.uniform import Uniform
from orienttrack.filters import evaluation as ev
from orienttrack.grids import so3_grid


def test_hdr_coverage_of_self_consistent_truths_is_nominal():
    rng = np.random.default_rng(0)
    beliefs, truths = [], []
    for _ in range(400):
        b = IsotropicBingham(Q.random(rng=rng), rng.uniform(5, 500))
        beliefs.append(b)
        truths.append(b.sample(1, rng=rng)[0])
    cov = ev.hdr_coverage(beliefs, np.array(truths), levels=(0.25, 0.5, 0.9), n_samples=400, rng=1)
    assert np.all(np.abs(cov - [0.25, 0.5, 0.9]) < 0.06)


def test_histogram_hdr_from_cell_masses():
    grid = so3_grid(1)
    values = np.zeros(len(grid))
    values[:4] = [4.0, 3.0, 2.0, 1.0]  # masses 0.4, 0.3, 0.2, 0.1
    h = GridHistogram(grid, values)
    V = grid.vertices
    assert list(ev.histogram_hdr_inside(h, V[0], [0.3, 0.5])) == [True, True]
    assert list(ev.histogram_hdr_inside(h, V[1], [0.3, 0.5])) == [False, True]  # 0.4 denser
    assert list(ev.histogram_hdr_inside(h, V[2], [0.7, 0.75])) == [False, True]
    assert list(ev.histogram_hdr_inside(h, V[10], [0.99])) == [False]
    # follows a recorded rotation of the histogram
    r = Q.from_rotvec([0.3, 0.2, 0.1])
    assert ev.histogram_hdr_inside(h.rotate(left=r), Q.multiply(r, V[0]), [0.3])[0]


def test_histogram_hdr_coverage_is_calibrated_when_one_cell_holds_much_mass():
    # a peaked histogram: the densest cell holds most of the mass, so counting the truth's
    # whole cell as inside (rather than splitting the tie at random) would over-cover
    h = GridHistogram.from_distribution(IsotropicBingham(Q.identity(), 300.0), so3_grid(1))
    assert h.probabilities.max() > 0.9
    truth = h.sample(4000, rng=2)
    cov = ev.hdr_coverage([h] * len(truth), truth, levels=(0.25, 0.5, 0.9), rng=3)
    np.testing.assert_allclose(cov, [0.25, 0.5, 0.9], atol=0.03)
    # the set-valued HDR still contains that cell at every level
    assert list(ev.histogram_hdr_inside(h, h.mode(), [0.25, 0.5, 0.9])) == [True, True, True]


def test_missing_beliefs_count_as_uniform_or_are_skipped():
    b = IsotropicBingham(Q.identity(), 30.0)
    truth = np.stack([b.mode(), b.mode(), b.mode()])
    cov_skip = ev.hdr_coverage([b, None, None], truth, levels=(0.5, 0.9))
    np.testing.assert_array_equal(cov_skip, [1.0, 1.0])  # the mode is in every HDR
    cov_uniform = ev.hdr_coverage([b, None, None], truth, levels=(0.5, 0.9), skip_missing=False)
    np.testing.assert_allclose(cov_uniform, [(1 + 2 * 0.5) / 3, (1 + 2 * 0.9) / 3])
    np.testing.assert_allclose(ev.hdr_coverage([None], truth[:1], levels=(0.3,), skip_missing=False), [0.3])


def test_errors_likelihood_and_estimates():
    truth = Q.random(3, rng=0)
    beliefs = [IsotropicBingham(truth[0], 10.0), None, IsotropicBingham(Q.multiply(truth[2], Q.from_rotvec([0.1, 0, 0])), 5.0)]
    e = ev.angular_errors(beliefs, truth)
    assert e[0] < 1e-7 and np.isnan(e[1]) and abs(e[2] - 0.1) < 1e-9
    assert abs(ev.mean_angular_error(beliefs, truth) - 0.05) < 1e-7
    ll = ev.mean_log_likelihood(beliefs, truth)
    expect = np.mean([beliefs[0].log_prob(truth[0]), -np.log(np.pi**2), beliefs[2].log_prob(truth[2])])
    assert abs(ll - expect) < 1e-12
    assert abs(ev.mean_log_likelihood([Uniform()], truth[:1]) + np.log(np.pi**2)) < 1e-12


def test_bad_input():
    truth = Q.random(2, rng=0)
    with pytest.raises(ValueError, match=r"truth must have shape \(1, 4\)"):
        ev.mean_angular_error([Uniform()], truth)
    with pytest.raises(TypeError, match=r"beliefs\[0\] must be a Distribution or None"):
        ev.mean_log_likelihood(["b", None], truth)
    with pytest.raises(ValueError, match="levels must be probabilities"):
        ev.hdr_coverage([Uniform(), Uniform()], truth, levels=(0.5, 1.0))
    with pytest.raises(ValueError, match="estimate must be one of"):
        ev.point_estimates([Uniform()], estimate="median")
    with pytest.raises(ValueError, match="no frame has a belief"):
        ev.mean_angular_error([None, None], truth)
    with pytest.raises(ValueError, match="no frame has a belief"):
        ev.hdr_coverage([None, None], truth)
    with pytest.raises(TypeError, match="histogram must be a GridHistogram"):
        ev.histogram_hdr_inside(Uniform(), truth[0], [0.5])
    with pytest.raises(ValueError, match=r"truth must be one rotation of shape \(4,\)"):
        ev.histogram_hdr_inside(GridHistogram(so3_grid(0), np.ones(60)), truth, [0.5])
