"""Mixture: density, sampling, mode, exact Bingham products, composition."""

import json
import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions.base import from_dict
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.uniform import Uniform
from quadrature import integrate


def two_modes(k1=40.0, k2=20.0, w=(0.3, 0.7)):
    m1 = Q.from_axis_angle([0, 0, 1], 0.0)
    m2 = Q.from_axis_angle([0, 0, 1], 2.0)
    return Mixture([IsotropicBingham(m1, k1), IsotropicBingham(m2, k2)], w), m1, m2


def test_density_is_weighted_sum_and_normalised():
    mix, m1, m2 = two_modes()
    q = Q.random(100, rng=0)
    ref = 0.3 * mix.components[0].prob(q) + 0.7 * mix.components[1].prob(q)
    np.testing.assert_allclose(mix.prob(q), ref, rtol=1e-12)
    assert abs(integrate(mix, n_radial=160) - 1) < 1e-6


def test_weights_are_normalised_and_validated():
    mix = Mixture([Uniform(), Uniform()], [2.0, 6.0])
    np.testing.assert_allclose(mix.weights, [0.25, 0.75])
    with pytest.raises(ValueError, match="non-negative"):
        Mixture([Uniform(), Uniform()], [-1.0, 2.0])
    with pytest.raises(ValueError, match="shape"):
        Mixture([Uniform()], [1.0, 2.0])
    with pytest.raises(ValueError, match="at least one"):
        Mixture([])
    with pytest.raises(TypeError, match="Distributions"):
        Mixture([1.0])


def test_sampling_fractions():
    mix, m1, m2 = two_modes()
    x = mix.sample(20_000, rng=1)
    near1 = Q.angle(x, m1) < Q.angle(x, m2)
    # binomial 5-sigma bound
    assert abs(near1.mean() - 0.3) < 5 * math.sqrt(0.3 * 0.7 / 20_000)
    np.testing.assert_array_equal(x, mix.sample(20_000, rng=1))


def test_mode_is_heavier_peak_refined():
    mix, m1, m2 = two_modes(k1=40.0, k2=40.0, w=(0.2, 0.8))
    assert Q.angle(mix.mode(), m2) < 1e-4
    # overlapping components: the mode lies between the means, found by ascent
    a, b = Q.identity(), Q.from_axis_angle([1, 0, 0], 0.2)
    close = Mixture([IsotropicBingham(a, 100.0), IsotropicBingham(b, 100.0)])
    mid = Q.slerp(a, b, 0.5)
    assert Q.angle(close.mode(), mid) < 1e-3


def test_product_with_bingham_is_exact():
    mix, _, _ = two_modes()
    lik = Bingham(np.linalg.qr(np.random.default_rng(2).standard_normal((4, 4)))[0], [-6, -3, -1, 0])
    post = mix.multiply(lik)
    assert isinstance(post, Mixture)
    q = Q.random(300, rng=3)
    un = mix.log_prob(q) + lik.log_prob(q)
    diff = post.log_prob(q) - un
    np.testing.assert_allclose(diff, diff[0], atol=1e-9)
    assert abs(integrate(post, n_radial=160) - 1) < 1e-6
    # product is commutative: Bingham.multiply routes to the mixture
    np.testing.assert_allclose(lik.multiply(mix).log_prob(q), post.log_prob(q), atol=1e-10)


def test_product_of_two_bingham_mixtures():
    a, _, _ = two_modes()
    b = Mixture([IsotropicBingham(Q.random(rng=4), 5.0), IsotropicBingham(Q.random(rng=5), 9.0)], [0.5, 0.5])
    post = a.multiply(b)
    assert len(post) == 4
    q = Q.random(200, rng=6)
    diff = post.log_prob(q) - (a.log_prob(q) + b.log_prob(q))
    np.testing.assert_allclose(diff, diff[0], atol=1e-9)


def test_product_with_uniform_is_identity():
    mix, _, _ = two_modes()
    assert mix.multiply(Uniform()) is mix


def test_compose_and_rotate_componentwise():
    mix, _, _ = two_modes()
    noise = IsotropicBingham(Q.identity(), 200.0)
    c = mix.compose(noise)
    assert all(isinstance(k, IsotropicBingham) for k in c.components)
    left = noise.compose(mix)
    assert isinstance(left, Mixture)
    L = Q.random(rng=7)
    r = mix.rotate(left=L)
    q = Q.random(50, rng=8)
    np.testing.assert_allclose(r.log_prob(Q.multiply(L, q)), mix.log_prob(q), atol=1e-12)


def test_serialisation_nested():
    mix, _, _ = two_modes()
    back = from_dict(json.loads(json.dumps(mix.to_dict())))
    q = Q.random(20, rng=9)
    np.testing.assert_allclose(back.log_prob(q), mix.log_prob(q), atol=1e-14)
