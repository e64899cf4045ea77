"""Shared fixed-seed sequences for the filter tests."""

import numpy as np
import pytest

from orienttrack.filters import simulate_sequence


@pytest.fixture(scope="session")
def seq_robust():
    """100 frames, 5% missing, 5% outliers, per-frame concentrations 20..200 (non-symmetric)."""
    return simulate_sequence(100, rng=3, kappa_range=(20.0, 200.0), motion_kappa=200.0,
                             missing_rate=0.05, outlier_rate=0.05)


@pytest.fixture(scope="session")
def seq_clean():
    """60 frames, 5% missing, no outliers, concentrations 20..200."""
    return simulate_sequence(60, rng=11, kappa_range=(20.0, 200.0), motion_kappa=200.0,
                             missing_rate=0.05, outlier_rate=0.0)


@pytest.fixture(scope="session")
def seq_broad():
    """80 frames of broad measurements and motion noise that a level-2 grid resolves.

    Motion noise kappa 150 (about 6.6 degrees per axis per step) against measurement kappa
    10-60: over seeds 0-11 the histogram filter's error is 0.57 (0.50-0.64) of the per-frame
    error, so the 0.7 bound of the tests is not a coin toss on the seed.
    """
    return simulate_sequence(80, rng=0, kappa_range=(10.0, 60.0), motion_kappa=150.0,
                             missing_rate=0.05, outlier_rate=0.0)


def with_outlier(seq, t, rng=0):
    """The sequence's measurements with frame ``t`` replaced by a confident outlier at 90+ degrees."""
    from orienttrack import quaternion as Q
    from orienttrack.distributions.bingham import IsotropicBingham

    gen = np.random.default_rng(rng)
    while True:
        z = Q.random(rng=gen)
        if np.degrees(Q.angle(z, seq.truth[t])) > 90:
            break
    ms = list(seq.measurements)
    ms[t] = IsotropicBingham(z, 150.0)
    return ms
