"""The algebra between kinds: every pair composes and multiplies, against brute force.

Brute force is sampling: the law of ``q_a ⊗ q_b`` is sampled by drawing from both operands
and multiplying; the normalised product ``p_a p_b`` by drawing from ``p_a`` and weighting by
``p_b`` (self-normalised importance sampling). Results are compared through their scatter
matrices ``E[q qᵀ]`` (the quantity every kind exposes), with tolerances set by the Monte
Carlo error (about 0.004 per entry for 20,000 draws) and, for grid and particle results,
their discretisation.
"""

import itertools
import math

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.distributions import (
    Bingham,
    Distribution,
    GridHistogram,
    IsotropicBingham,
    Mixture,
    Particles,
    Uniform,
    algebra,
)
from orienttrack.grids import so3_grid

from quadrature import rotation_quadrature

N_MC = 20000
_GRID = so3_grid(1)


def _rotation(seed):
    return Q.random(rng=seed)


def _frame(seed):
    return np.linalg.qr(np.random.default_rng(seed).normal(size=(4, 4)))[0]


def _kinds():
    bingham = Bingham(_frame(1), [-6.0, -4.0, -1.5, 0.0])
    return {
        "bingham": bingham,
        "isotropic": IsotropicBingham(_rotation(2), 4.0),
        "mixture": Mixture([IsotropicBingham(_rotation(3), 5.0), Bingham(_frame(4), [-5.0, -2.0, -2.0, 0.0])],
                           [0.6, 0.4]),
        "histogram": Bingham(_frame(5), [-4.0, -3.0, -1.0, 0.0]).to_histogram(_GRID),
        "particles": Particles(Bingham(_frame(6), [-5.0, -3.0, -2.0, 0.0]).sample(800, rng=6), bandwidth=60.0),
        "uniform": Uniform(),
    }


KINDS = _kinds()
PAIRS = list(itertools.product(KINDS, KINDS))


def _draw(d, n, rng):
    """Draws from the law of ``d``'s density (for particles, the kernel density estimate)."""
    if isinstance(d, Particles):
        return d.sample(n, rng=rng, smooth=True)
    return d.sample(n, rng=rng)


def _scatter(q, w=None):
    w = np.full(len(q), 1.0 / len(q)) if w is None else w / w.sum()
    return (q * w[:, None]).T @ q


def _result_scatter(d, rng):
    """Scatter of a result's own law, from its draws (its density, not its parameters)."""
    return _scatter(_draw(d, N_MC, rng))


def _tolerance(a, b):
    if a == b == "particles":
        # a product of two kernel density estimates, represented by one of them reweighted:
        # the result's kernel blurs the other factor once more
        return 0.05
    pointwise = {"histogram", "particles"}
    return 0.03 if pointwise & {a, b} else 0.012


def test_every_pair_of_kinds_has_a_rule():
    types = {type(d) for d in KINDS.values()}
    for operation in ("compose", "multiply"):
        for ta, tb in itertools.product(types, types):
            assert algebra.resolve(operation, ta, tb) is not None, (operation, ta, tb)


@pytest.mark.parametrize("a,b", PAIRS)
def test_compose_matches_sampled_products(a, b):
    da, db = KINDS[a], KINDS[b]
    out = da.compose(db, rng=11)
    assert isinstance(out, Distribution)
    rng = np.random.default_rng(12)
    brute = _scatter(Q.multiply(_draw(da, N_MC, rng), _draw(db, N_MC, rng)))
    got = _result_scatter(out, np.random.default_rng(13))
    np.testing.assert_allclose(got, brute, atol=_tolerance(a, b))


@pytest.mark.parametrize("a,b", PAIRS)
def test_multiply_matches_importance_weighted_draws(a, b):
    da, db = KINDS[a], KINDS[b]
    out = da.multiply(db)
    assert isinstance(out, Distribution)
    x = _draw(da, 4 * N_MC, np.random.default_rng(21))
    lw = db.log_prob(x)
    brute = _scatter(x, np.exp(lw - lw.max()))
    got = _result_scatter(out, np.random.default_rng(22))
    np.testing.assert_allclose(got, brute, atol=_tolerance(a, b))


def test_exact_pairs_give_their_closed_forms():
    b1, b2 = KINDS["bingham"], Bingham(_frame(9), [-3.0, -2.0, -1.0, 0.0])
    prod = b1.multiply(b2)
    A = b1.exponent_matrix + b2.exponent_matrix
    q = Q.random(50, rng=3)
    # same density up to a constant: log p differs from qᵀAq by one number
    diff = prod.log_prob(q) - np.einsum("ni,ij,nj->n", q, A, q)
    assert np.ptp(diff) < 1e-9
    iso = KINDS["isotropic"]
    assert type(iso.compose(IsotropicBingham(_rotation(8), 7.0))) is IsotropicBingham
    assert type(KINDS["uniform"].compose(iso)) is Uniform and type(iso.compose(Uniform())) is Uniform
    assert iso.multiply(Uniform()) is iso and Uniform().multiply(iso) is iso


def test_mixture_product_weights_are_the_evidences():
    # the evidence of two Binghams against quadrature, and the mixture's reweighting with it
    a, b = KINDS["isotropic"], KINDS["bingham"]
    q, w = rotation_quadrature(n_radial=48, n_polar=32, n_azimuth=64)
    integral = float(np.sum(w * a.prob(q) * b.prob(q)))
    assert math.isclose(algebra.log_evidence(a, b), math.log(integral), rel_tol=0, abs_tol=1e-8)
    mix = KINDS["mixture"]
    post = mix.multiply(b)
    ev = np.array([math.exp(algebra.log_evidence(c, b)) for c in mix.components]) * mix.weights
    np.testing.assert_allclose(post.weights, ev / ev.sum(), rtol=1e-10)
    assert math.isclose(algebra.log_evidence(Uniform(), b), -math.log(math.pi**2), rel_tol=1e-12)


def test_kinds_route_by_level_not_by_order():
    hist, parts, mix = KINDS["histogram"], KINDS["particles"], KINDS["mixture"]
    # pointwise kinds absorb products from either side; the left one wins between two
    assert type(mix.multiply(hist)) is GridHistogram and type(hist.multiply(mix)) is GridHistogram
    assert type(mix.multiply(parts)) is Particles and type(hist.multiply(parts)) is GridHistogram
    assert type(parts.multiply(hist)) is Particles
    assert type(mix.compose(hist)) is GridHistogram and type(hist.compose(mix)) is GridHistogram
    assert type(Uniform().compose(hist)) is Uniform and type(hist.multiply(Uniform())) is GridHistogram


def test_a_new_kind_needs_only_registry_entries():
    class Point(Distribution):
        """A toy kind: a point mass, with rules for composing with itself."""

        kind = "test_point"

        def __init__(self, q):
            self.q = Q.canonical(np.asarray(q, float))

        def log_prob(self, q):
            return np.where(np.abs(Q.as_quaternion(q) @ self.q) > 1 - 1e-12, 0.0, -np.inf)

        def sample(self, n, rng=None):
            return np.tile(self.q, (n, 1))

        def mode(self):
            return self.q

        def rotate(self, left=None, right=None):
            return Point(Q.multiply(Q.multiply(Q.identity() if left is None else left, self.q),
                                    Q.identity() if right is None else right))

        def tempered(self, power):
            return self

        def scatter(self):
            return np.outer(self.q, self.q)

        def _state(self):
            return {"q": self.q}

        @classmethod
        def _from_state(cls, state):
            return cls(state["q"])

    p1, p2 = Point(_rotation(1)), Point(_rotation(2))
    with pytest.raises(TypeError, match="compose is not defined for Point with Point"):
        p1.compose(p2)
    assert type(p1.compose(Uniform())) is Uniform  # existing rules already cover it
    try:
        algebra.rule("compose", Point, Point)(lambda a, b, options: Point(Q.multiply(a.q, b.q)))
        np.testing.assert_allclose(p1.compose(p2).q, Q.canonical(Q.multiply(p1.q, p2.q)))
        # the particles' rule reaches the new kind through its samples
        out = KINDS["particles"].compose(p2)
        np.testing.assert_allclose(out.quats, Q.canonical(Q.multiply(KINDS["particles"].quats, p2.q)),
                                   atol=1e-12)
    finally:
        assert algebra.unregister("compose", Point, Point)
    assert (Point, Point, algebra.EXACT) not in algebra.rules("compose")
    with pytest.raises(TypeError, match="compose is not defined for Point with Point"):
        p1.compose(p2)  # dispatch resolves again after the rule is gone
    assert not algebra.unregister("compose", Point, Point)


def test_compose_keywords_are_one_set_and_validated():
    h, b = KINDS["histogram"], KINDS["isotropic"]
    for d in KINDS.values():
        d.compose(b, rng=1, tol=1e-6, match_noise=False)  # accepted by every kind
    with pytest.raises(ValueError, match="tol must lie in"):
        h.compose(b, tol=2.0)
    with pytest.raises(TypeError, match="match_noise must be a bool"):
        b.compose(h, match_noise=1)
    with pytest.raises(TypeError, match="other must be a Distribution"):
        b.compose(np.eye(4))
    with pytest.raises(TypeError, match="other must be a Distribution"):
        b.multiply("uniform")
    with pytest.raises(ValueError, match="operation must be one of"):
        algebra.rule("add", Bingham, Bingham)


# ----------------------------------------------------------------------- tempered
def _normalised_power(d, power, q, w):
    """``p^power / ∫ p^power`` at the quadrature nodes ``q`` (weights ``w``)."""
    lp = power * d.log_prob(q)
    top = lp.max()
    return np.exp(lp - top) / np.sum(w * np.exp(lp - top))


@pytest.mark.parametrize("kind", ["bingham", "isotropic", "uniform"])
@pytest.mark.parametrize("power", [0.3, 1.0, 2.5])
def test_tempered_closed_forms_are_the_normalised_power(kind, power):
    d = KINDS[kind]
    t = d.tempered(power)
    assert type(t) is type(d)
    q, w = rotation_quadrature(n_radial=48, n_polar=32, n_azimuth=64)
    np.testing.assert_allclose(t.prob(q), _normalised_power(d, power, q, w), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("power", [0.5, 2.0])
def test_tempered_histogram_powers_the_vertex_values(power):
    h = KINDS["histogram"].rotate(left=_rotation(7))
    t = h.tempered(power)
    expect = h.probabilities**power
    np.testing.assert_allclose(t.probabilities, expect / expect.sum(), rtol=1e-12)
    np.testing.assert_allclose(t.vertices, h.vertices, atol=0)
    assert t.k == h.k


@pytest.mark.parametrize("power", [0.25, 0.7, 2.0])
def test_tempered_particles_scale_a_gaussian_cloud(power):
    # a Gaussian cloud in tangent space: p^power has covariance Sigma / power
    sigma = np.array([0.05, 0.08, 0.12])
    centre = _rotation(5)
    v = sigma * np.random.default_rng(6).standard_normal((20_000, 3))
    p = Particles(Q.multiply(centre, Q.from_rotvec(v)), bandwidth=5000.0)
    t = p.tempered(power)
    mean = Q.average(t.quats, t.weights)
    assert Q.angle(mean, centre) < 2e-3
    u = Q.to_rotvec(Q.canonical(Q.multiply(Q.conjugate(mean), t.quats)))
    np.testing.assert_allclose(u.std(axis=0), sigma / math.sqrt(power), rtol=0.03)
    np.testing.assert_array_equal(t.weights, p.weights)
    assert math.isclose(t.bandwidth, power * 5000.0)
    # against the tempered density itself: draws of p weighted by p^(power - 1), for a power
    # whose tempered law stays inside the cloud
    if power > 1:
        x = p.sample(N_MC, rng=9, smooth=True)
        brute = _scatter(x, np.exp((power - 1.0) * p.log_prob(x)))
        np.testing.assert_allclose(t.scatter(), brute, atol=2e-3)


def test_tempered_mixture_of_separated_components():
    far = Mixture([IsotropicBingham(Q.identity(), 200.0), IsotropicBingham(Q.from_rotvec([0, 0, 2.0]), 80.0)],
                  [0.3, 0.7])
    for power in (0.5, 2.0):
        t = far.tempered(power)
        log_norm = math.log(_power_integral(far, power))
        for c in far.components:
            # near each mode: the exact normalised power p^power / ∫ p^power
            near = Q.multiply(c.mode(), Q.from_rotvec(0.1 * np.random.default_rng(5).normal(size=(50, 3))))
            np.testing.assert_allclose(t.log_prob(near), power * far.log_prob(near) - log_norm, atol=1e-4)
    q = Q.random(100, rng=4)
    one = Mixture([KINDS["bingham"]])
    np.testing.assert_allclose(one.tempered(2.0).log_prob(q), KINDS["bingham"].tempered(2.0).log_prob(q),
                               atol=1e-10)


def _power_integral(d, power):
    """∫ p^power over rotations, by quadrature centred on each component's mode."""
    total = 0.0
    for c in d.components:
        q, w = rotation_quadrature(centre=c.mode(), r_split=0.6, n_radial=64, n_polar=32, n_azimuth=64)
        # each node is counted in the half-space nearer this component's mode
        others = [o.mode() for o in d.components if o is not c]
        mine = np.abs(q @ c.mode())
        keep = np.all([mine >= np.abs(q @ o) for o in others], axis=0)
        total += float(np.sum(w[keep] * np.exp(power * d.log_prob(q[keep]))))
    return total


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_tempered_validates_power(kind):
    d = KINDS[kind]
    assert d.tempered(1.0) is d
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="power must be finite and > 0"):
            d.tempered(bad)
    with pytest.raises(TypeError, match="power must be a real number"):
        d.tempered("2")


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_has_the_same_computed_quantities(kind):
    d = KINDS[kind]
    S = d.scatter()
    assert S.shape == (4, 4) and np.allclose(S, S.T) and math.isclose(np.trace(S), 1.0, rel_tol=1e-9)
    # the scatter against the law's own draws
    np.testing.assert_allclose(S, _result_scatter(d, np.random.default_rng(31)), atol=0.02)
    m = d.mean()
    assert m.shape == (4,) and math.isclose(np.linalg.norm(m), 1.0, rel_tol=1e-12)
    if kind != "uniform":  # the uniform's mean is the identity by convention
        principal = np.linalg.eigh(S)[1][:, -1]
        assert abs(float(principal @ m)) > 1 - 1e-6
    terms = d.bingham_terms()
    if kind in ("bingham", "isotropic", "mixture", "uniform"):
        logw, A = terms
        q = Q.random(20, rng=3)
        # the terms reproduce the density up to one constant per term
        dens = sum(np.exp(lw) * np.exp(np.einsum("ni,ij,nj->n", q, a, q)) for lw, a in zip(logw, A))
        assert kind == "mixture" or np.ptp(np.log(dens) - d.log_prob(q)) < 1e-9
    else:
        assert terms is None


def test_isotropic_mean_is_a_method_like_every_kinds():
    iso = IsotropicBingham(_rotation(4), 3.0)
    assert callable(iso.mean)
    np.testing.assert_array_equal(iso.mean(), iso.mode())
    np.testing.assert_allclose(Bingham(iso.M, iso.Z).mean(), iso.mean(), atol=1e-12)
