"""The compiled ACG-envelope Bingham sampler: its empirical acceptance against the exact rate."""

import math

import numpy as np
import pytest

from orienttrack._kernels.bingham_sampler import envelope_parameter, sample_acg
from orienttrack.distributions.bingham_sampling import kgm_acceptance_rate

# 5-sigma two-sided CLT bound: false alarm 5.7e-7.
N_SIGMA = 5.0


@pytest.mark.parametrize(
    "Z", [(0.0, -1.0, -30.0, -1e4), (0.0, 0.0, -1e3, -1e5), (0.0, -2.0, -2.0, -5.0), (0.0, -1e3, -1e3, -1e3)]
)
def test_proposals_per_draw_match_the_exact_acceptance_rate(Z):
    Z = np.array(Z)
    rate = kgm_acceptance_rate(Z)
    lam = np.max(Z) - Z
    x = np.empty((20000, 4))
    proposed = sample_acg(lam, envelope_parameter(lam), 20000, np.random.default_rng(5), x)
    se = math.sqrt(rate * (1 - rate) / proposed)
    assert abs(20000 / proposed - rate) < N_SIGMA * se
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-14)
