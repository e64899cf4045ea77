"""Tests of orienttrack.experiments.reproduce_scores: group scores over objects and seeds."""

import numpy as np
import pytest

from orienttrack.experiments.reproduce_scores import mean_se


def test_mean_and_standard_error_over_seeds():
    tables = [{"All": {"a": 1.0}}, {"All": {"a": 2.0}}, {"All": {"a": 4.0}}]
    mean, se = mean_se(tables)
    assert mean["All"]["a"] == pytest.approx(7 / 3)
    assert se["All"]["a"] == pytest.approx(np.std([1.0, 2.0, 4.0], ddof=1) / np.sqrt(3))
    mean1, se1 = mean_se(tables[:1])
    assert mean1["All"]["a"] == 1.0 and np.isnan(se1["All"]["a"])
