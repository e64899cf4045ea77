"""Uniform: the -2.29 of the paper's tables, identity of the product."""

import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.base import LOG_UNIFORM_DENSITY, UNIFORM_DENSITY
from orienttrack.distributions.uniform import Uniform
from quadrature import integrate


def test_uniform_value():
    u = Uniform()
    np.testing.assert_allclose(u.log_prob(Q.random(5, rng=0)), -math.log(math.pi**2))
    assert round(LOG_UNIFORM_DENSITY, 2) == -2.29
    assert round(UNIFORM_DENSITY, 3) == 0.101
    assert abs(integrate(u) - 1) < 1e-12


def test_uniform_samples_and_algebra(tmp_path):
    u = Uniform()
    x = u.sample(10, rng=1)
    assert x.shape == (10, 4)
    assert u.rotate(left=Q.random(rng=2)) == u
    assert isinstance(u.compose(u), Uniform)
    assert u.multiply(u) == u
    from orienttrack.distributions.base import load

    assert load(u.save(tmp_path / "u.npz")) == u


def test_rotate_validates_its_arguments_although_the_result_is_unchanged():
    u = Uniform()
    with pytest.raises(ValueError, match="left must be finite"):
        u.rotate(left=[np.nan] * 4, right="abc")
    with pytest.raises(TypeError, match="right must be a numeric array"):
        u.rotate(right="abc")
    with pytest.raises(ValueError, match="left must be a single rotation"):
        u.rotate(left=np.tile([1.0, 0, 0, 0], (2, 1)))
    assert u.rotate([0.0, 1.0, 0.0, 0.0]) == u
