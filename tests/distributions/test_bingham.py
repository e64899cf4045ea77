"""Bingham and IsotropicBingham: normalisation, sampling, fitting, products, composition."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate as sint

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham, compose_scatter, scatter_matrix
from orienttrack.distributions.uniform import Uniform
from quadrature import integrate

LOG_UNIFORM = -math.log(math.pi**2)


def random_orthogonal(seed):
    A = np.random.default_rng(seed).standard_normal((4, 4))
    return np.linalg.qr(A)[0]


def isotropic_density_by_angle(kappa):
    """Independent 1-D normalisation of exp(kappa cos^2(theta/2)) over the volume-pi^2 measure."""
    f = lambda t: math.exp(kappa * (math.cos(t / 2) ** 2 - 1)) * 4 * math.pi * math.sin(t / 2) ** 2 / 2
    pts = [0, min(1.0, 30 / math.sqrt(kappa + 1)), math.pi]
    total = sum(sint.quad(f, a, b, epsabs=0, epsrel=1e-13, limit=200)[0] for a, b in zip(pts, pts[1:]))
    return lambda q_dot_mu: np.exp(kappa * (q_dot_mu**2 - 1)) / total


@pytest.mark.parametrize("kappa", [0.0, 0.5, 10.0, 300.0, 1e4])
def test_isotropic_density_matches_independent_normalisation(kappa):
    mean = Q.from_axis_angle([1, -1, 2], 0.9)
    d = IsotropicBingham(mean, kappa)
    q = Q.multiply(mean, Q.from_rotvec(np.random.default_rng(0).normal(scale=min(1.0, 3 / math.sqrt(kappa + 1e-9)), size=(50, 3))))
    ref = isotropic_density_by_angle(kappa)(np.abs(q @ mean))
    np.testing.assert_allclose(d.prob(q), ref, rtol=1e-9)


def test_uniform_limit():
    d = IsotropicBingham(Q.identity(), 0.0)
    np.testing.assert_allclose(d.log_prob(Q.random(10, rng=1)), LOG_UNIFORM, atol=1e-12)


@pytest.mark.parametrize(
    "Z",
    [(0, 0, 0, 0), (-1, -2, -3, 0), (-50, -20, -5, 0), (-400, -400, -30, 0), (-1e4, -3e3, -1e3, 0), (-1e4, -1e4, -1e4, 0)],
)
def test_full_bingham_integrates_to_one(Z):
    M = random_orthogonal(3)
    d = Bingham(M, Z)
    width = 1.0 if min(Z) > -100 else 12 / math.sqrt(-max(z for z in Z if z < 0) if any(z < 0 for z in Z) else 1)
    kw = dict(n_radial=120, n_polar=64, n_azimuth=128) if min(Z) < -1000 else {}
    total = integrate(d, centre=d.mode(), r_split=min(width, 3.0), **kw)
    assert abs(total - 1) < 1e-6


def test_sign_invariance_and_shift_invariance():
    M = random_orthogonal(4)
    a = Bingham(M, [-3.0, -2.0, -1.0, 0.0])
    b = Bingham(M, [7.0, 8.0, 9.0, 10.0])
    q = Q.random(100, rng=5)
    np.testing.assert_allclose(a.log_prob(q), a.log_prob(-q), atol=1e-12)
    np.testing.assert_allclose(a.log_prob(q), b.log_prob(q), atol=1e-12)


def test_isotropic_is_a_bingham():
    mean = Q.random(rng=6)
    iso = IsotropicBingham(mean, 7.5)
    q = Q.random(200, rng=7)
    ref = 7.5 * (q @ mean) ** 2
    diff = iso.log_prob(q) - ref
    np.testing.assert_allclose(diff, diff[0], atol=1e-12)
    np.testing.assert_allclose(iso.mode(), Q.canonical(mean))
    np.testing.assert_allclose(iso.Z, [-7.5, -7.5, -7.5, 0])


def test_exact_product_of_binghams():
    a = Bingham(random_orthogonal(8), [-5, -3, -1, 0])
    b = Bingham(random_orthogonal(9), [-9, -2, -2, 0])
    p = a.multiply(b)
    q = Q.random(300, rng=10)
    un = a.log_prob(q) + b.log_prob(q)
    diff = p.log_prob(q) - un
    np.testing.assert_allclose(diff, diff[0], atol=1e-10)
    assert abs(integrate(p, centre=p.mode()) - 1) < 1e-8


def test_isotropic_product_same_mean_stays_isotropic():
    m = Q.random(rng=11)
    p = IsotropicBingham(m, 3.0).multiply(IsotropicBingham(-m, 4.0))
    assert isinstance(p, IsotropicBingham)
    assert p.kappa == pytest.approx(7.0)


def test_product_with_uniform_is_identity():
    a = Bingham(random_orthogonal(12), [-5, -3, -1, 0])
    assert a.multiply(Uniform()) is a
    q = Q.random(20, rng=1)
    np.testing.assert_allclose(Uniform().multiply(a).log_prob(q), a.log_prob(q))


def test_rotate_is_exact_pushforward():
    a = Bingham(random_orthogonal(13), [-6, -3, -1, 0])
    L, R = Q.random(rng=14), Q.random(rng=15)
    r = a.rotate(left=L, right=R)
    q = Q.random(100, rng=16)
    moved = Q.multiply(Q.multiply(L, q), R)
    np.testing.assert_allclose(r.log_prob(moved), a.log_prob(q), atol=1e-12)
    iso = IsotropicBingham(Q.identity(), 4.0).rotate(left=L)
    assert isinstance(iso, IsotropicBingham)
    np.testing.assert_allclose(iso.mean(), Q.canonical(L), atol=1e-12)


@pytest.mark.parametrize("Z", [(-0.1, -0.1, -0.1, 0), (-30, -10, -2, 0), (-1e3, -1e3, -1e3, 0), (-2e4, -500, -500, 0)])
def test_samples_match_moments(Z):
    M = random_orthogonal(17)
    d = Bingham(M, Z)
    n = 40_000
    x = d.sample(n, rng=18)
    assert x.shape == (n, 4)
    proj2 = (x @ d.M) ** 2
    m = d.moments()
    # per-axis CLT bound at 5 sigma: false-alarm rate below 1e-5 per comparison
    sd = np.sqrt(np.var(proj2, axis=0) / n)
    assert np.all(np.abs(proj2.mean(axis=0) - m) < 5 * sd + 1e-12)
    np.testing.assert_array_equal(x, d.sample(n, rng=18))


def test_isotropic_samples_follow_density_ks():
    """KS test of the rotation angle against the exact CDF (fixed seed; alpha = 1e-3)."""
    from scipy import stats

    kappa = 50.0
    d = IsotropicBingham(Q.random(rng=19), kappa)
    ang = Q.angle(d.sample(5000, rng=20), d.mean())
    dens = lambda t: np.exp(kappa * (np.cos(t / 2) ** 2 - 1)) * np.sin(t / 2) ** 2
    grid = np.linspace(0, np.pi, 20001)
    cdf = sint.cumulative_trapezoid(dens(grid), grid, initial=0)
    cdf /= cdf[-1]
    res = stats.kstest(ang, lambda t: np.interp(t, grid, cdf))
    assert res.pvalue > 1e-3


@settings(max_examples=15, deadline=None)
@given(st.floats(0.3, 5.0), st.floats(0.3, 5.0), st.integers(0, 10_000))
def test_fit_recovers_parameters(a, b, seed):
    Z = -np.array([10 ** a, 10 ** b, 10 ** min(a, b) * 0.5, 0.0])
    truth = Bingham(random_orthogonal(seed), Z)
    fitted = Bingham.fit(truth.sample(20_000, rng=seed))
    assert Q.angle(fitted.mode(), truth.mode()) < 0.1
    np.testing.assert_allclose(np.sort(fitted.Z), np.sort(truth.Z), rtol=0.1, atol=0.05)


def test_fit_equal_concentrations_is_isotropic():
    truth = IsotropicBingham(Q.random(rng=21), 40.0)
    x = truth.sample(50_000, rng=22)
    fitted = Bingham.fit(x)
    np.testing.assert_allclose(fitted.Z[:3], -40.0, rtol=0.05)
    iso = IsotropicBingham.fit(x)
    assert iso.kappa == pytest.approx(40.0, rel=0.03)
    assert Q.angle(iso.mean(), truth.mean()) < 0.02
    fixed = IsotropicBingham.fit(x, mode=truth.mean())
    assert fixed.kappa == pytest.approx(40.0, rel=0.03)


def test_from_scatter_roundtrip():
    d = Bingham(random_orthogonal(23), [-80, -20, -4, 0])
    back = Bingham.from_scatter(d.scatter())
    np.testing.assert_allclose(back.Z, d.Z, rtol=1e-6, atol=1e-8)
    q = Q.random(50, rng=24)
    np.testing.assert_allclose(back.log_prob(q), d.log_prob(q), atol=1e-6)


def test_compose_scatter_against_monte_carlo():
    a = Bingham(random_orthogonal(25), [-20, -5, -1, 0])
    b = Bingham(random_orthogonal(26), [-30, -30, -2, 0])
    x = Q.multiply(a.sample(100_000, rng=27), b.sample(100_000, rng=28))
    mc = scatter_matrix(x)
    np.testing.assert_allclose(compose_scatter(a.scatter(), b.scatter()), mc, atol=6e-3)


def test_compose_isotropic_matches_monte_carlo_concentration():
    a = IsotropicBingham(Q.random(rng=29), 200.0)
    b = IsotropicBingham(Q.random(rng=30), 100.0)
    c = a.compose(b)
    assert isinstance(c, IsotropicBingham)
    np.testing.assert_allclose(c.mean(), Q.canonical(Q.multiply(a.mean(), b.mean())), atol=1e-12)
    x = Q.multiply(a.sample(50_000, rng=31), b.sample(50_000, rng=32))
    mc = IsotropicBingham.fit(x, mode=c.mean())
    assert c.kappa == pytest.approx(mc.kappa, rel=0.03)
    # small-noise limit: variances add, 2/k = 2/k1 + 2/k2
    assert c.kappa == pytest.approx(1 / (1 / 200 + 1 / 100), rel=0.05)


def test_compose_with_uniform():
    assert isinstance(IsotropicBingham(Q.identity(), 3.0).compose(Uniform()), Uniform)


def test_entropy_of_uniform():
    assert Bingham(np.eye(4), np.zeros(4)).entropy() == pytest.approx(math.log(math.pi**2))


def test_serialisation_roundtrip(tmp_path):
    from orienttrack.distributions.base import from_dict, load
    import json

    for d in [Bingham(random_orthogonal(33), [-9, -4, -1, 0]), IsotropicBingham(Q.random(rng=34), 12.0)]:
        back = from_dict(json.loads(json.dumps(d.to_dict())))
        assert type(back) is type(d)
        q = Q.random(10, rng=35)
        np.testing.assert_allclose(back.log_prob(q), d.log_prob(q), atol=1e-14)
        path = d.save(tmp_path / "d.npz")
        np.testing.assert_allclose(load(path).log_prob(q), d.log_prob(q), atol=1e-14)


@pytest.mark.parametrize(
    "args, err, match",
    [
        ((np.eye(4) * 2, [0, 0, 0, 0]), ValueError, "orthogonal"),
        ((np.eye(3), [0, 0, 0, 0]), ValueError, r"\(4, 4\)"),
        ((np.eye(4), [0, 0, 0]), ValueError, r"Z must have shape"),
        ((np.eye(4), [np.nan, 0, 0, 0]), ValueError, "finite"),
        ((np.where(np.eye(4) > 0, np.nan, 0.0), [0, 0, 0, 0]), ValueError, "M must be finite"),
        ((np.where(np.eye(4) > 0, np.inf, 0.0), [0, 0, 0, 0]), ValueError, "M must be finite"),
        (("abcd", [0, 0, 0, 0]), TypeError, "M must be a numeric array"),
        ((np.eye(4), [-3.0, -1.0, -2.0, 0.0]), None, None),  # unsorted Z is fine
    ],
)
def test_bingham_bad_input(args, err, match):
    if err is None:
        b = Bingham(*args)
        np.testing.assert_array_equal(b.Z, [-3.0, -2.0, -1.0, 0.0])
        np.testing.assert_array_equal(b.M, np.eye(4)[:, [0, 2, 1, 3]])
        return
    with pytest.raises(err, match=match):
        Bingham(*args)


def test_isotropic_bad_input():
    with pytest.raises(ValueError, match="kappa"):
        IsotropicBingham(Q.identity(), -1.0)
    with pytest.raises(ValueError, match="unit"):
        IsotropicBingham([2.0, 0, 0, 0], 1.0)
    with pytest.raises(TypeError, match="kappa"):
        IsotropicBingham(Q.identity(), "big")
    with pytest.raises(ValueError, match="trace"):
        Bingham.from_scatter(np.eye(4))


def test_huge_concentration_density_is_exact():
    # exp(kappa ((mu·q)² - 1)) with kappa = 1e300: log density 2/F at the mode, where
    # F = 2 pi² e^{-x}(I0 - I1)(x), x = kappa/2, has the exact asymptotic form below
    kappa = 1e300
    d = IsotropicBingham(Q.identity(), kappa)
    x = kappa / 2
    log_F = math.log(2 * math.pi**2) - 0.5 * math.log(2 * math.pi * x) + math.log(0.5 / x)
    assert float(d.log_prob(Q.identity())) == pytest.approx(math.log(2.0) - log_F, rel=1e-14)
    assert float(d.log_prob(np.array([0.6, 0.8, 0.0, 0.0]))) == pytest.approx(-0.64 * kappa, rel=1e-14)
    with pytest.raises(ValueError, match=r"kappa.*1e\+300"):
        IsotropicBingham(Q.identity(), 2e300)


@pytest.mark.parametrize("kappa", [1e6, 1e8, 1e12, 1e200])
def test_compose_of_very_concentrated_isotropic_binghams(kappa):
    # the small moments compose exactly: t = 1/(2 kappa - 1) of each (Gaussian limit) gives
    # t_c = 2t - 4t², i.e. kappa_c = (1/t_c + 1)/2 = kappa/2 + 3/4 up to O(1/kappa)
    a = IsotropicBingham(Q.identity(), kappa)
    c = a.compose(a)
    assert isinstance(c, IsotropicBingham)
    assert c.kappa == pytest.approx(kappa / 2 + 0.75, rel=1e-9)


def test_fit_of_no_samples_raises():
    with pytest.raises(ValueError, match="at least one"):
        Bingham.fit(np.zeros((0, 4)))
    with pytest.raises(ValueError, match="at least one"):
        IsotropicBingham.fit(np.zeros((0, 4)))
