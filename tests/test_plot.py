"""Tests for orienttrack.plot: every view builds for every distribution kind and draws
the values it should (radii = rotation angles, colours = densities, sizes = densities,
tilts = ZYZ angles from scipy, error lines = scipy rotation magnitudes)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, optimize

from orienttrack import plot
from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import Bingham, IsotropicBingham
from orienttrack.distributions.mixture import Mixture
from orienttrack.distributions.uniform import Uniform
from orienttrack.grids import so3_grid
from orienttrack.symmetry import cyclic

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.figure import Figure

MU = Q.from_rotvec([0.4, -0.9, 0.5])
LEVEL = 1  # 420 rotations: enough to exercise every path quickly


def _bingham():
    M, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((4, 4)))
    return Bingham(M, [-40.0, -15.0, -3.0, 0.0])


def _histogram():
    from orienttrack.distributions.histogram import GridHistogram

    grid = so3_grid(LEVEL)
    return GridHistogram(grid, IsotropicBingham(MU, 8.0).prob(grid.vertices))


def _particles():
    from orienttrack.distributions.particles import Particles

    pts = IsotropicBingham(MU, 30.0).sample(200, rng=1)
    return Particles(pts, weights=np.linspace(1.0, 2.0, 200))


FACTORIES = {
    "uniform": Uniform,
    "bingham": _bingham,
    "isotropic": lambda: IsotropicBingham(MU, 20.0),
    "mixture": lambda: Mixture(
        [IsotropicBingham(MU, 20.0), IsotropicBingham(Q.from_rotvec([-2.0, 0.3, 0.1]), 50.0)],
        [0.7, 0.3],
    ),
    "histogram": _histogram,
    "particles": _particles,
}


@pytest.fixture(params=sorted(FACTORIES))
def distribution(request):
    try:
        return FACTORIES[request.param]()
    except ImportError as exc:  # a kind whose module has not landed
        pytest.skip(f"{request.param} unavailable: {exc}")


def _collection(fig, gid, index=0):
    found = [c for ax in fig.axes for c in ax.collections if c.get_gid() == gid]
    assert found, f"no collection with gid {gid!r}"
    return found[index]


def _offsets3d(coll) -> np.ndarray:
    return np.column_stack([np.asarray(a, dtype=float) for a in coll._offsets3d])


# ---------------------------------------------------------------- import hygiene


def test_importing_the_package_does_not_import_matplotlib():
    code = "import sys, orienttrack, orienttrack.plot; assert 'matplotlib' not in sys.modules, 'mpl'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# -------------------------------------------------------------- axis-angle heat map


def test_heatmap_3d_draws_each_rotation_at_its_rotation_vector(distribution, tmp_path):
    fig = plot.axis_angle_heatmap(distribution, level=LEVEL)
    assert isinstance(fig, Figure)
    coll = _collection(fig, "density")
    xyz = _offsets3d(coll)
    q = Q.from_rotvec(xyz)
    # radius = rotation angle from the identity (independently, via scipy)
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), Q.to_scipy(q).magnitude(), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1).max() <= math.pi + 1e-9, True)
    # colour = density at that rotation
    np.testing.assert_allclose(coll.get_array(), distribution.prob(q), rtol=1e-7, atol=1e-12)
    # drawn in order of increasing density
    assert np.all(np.diff(np.asarray(coll.get_array())) >= -1e-12)
    out = tmp_path / "heat.png"
    fig.savefig(out, dpi=40)
    assert out.stat().st_size > 1000


def test_heatmap_2d_projections_are_pairs_of_rotation_vector_components(distribution, tmp_path):
    fig = plot.axis_angle_heatmap(distribution, level=LEVEL, projection="2d")
    assert isinstance(fig, Figure)
    dens = [c for ax in fig.axes for c in ax.collections if c.get_gid() == "density"]
    assert len(dens) == 3
    xy, xz, yz = (np.asarray(c.get_offsets()) for c in dens)
    np.testing.assert_allclose(xy[:, 0], xz[:, 0])
    np.testing.assert_allclose(xy[:, 1], yz[:, 0])
    np.testing.assert_allclose(xz[:, 1], yz[:, 1])
    rotvec = np.column_stack([xy, xz[:, 1]])
    np.testing.assert_allclose(dens[0].get_array(), distribution.prob(Q.from_rotvec(rotvec)),
                               rtol=1e-7, atol=1e-12)
    fig.savefig(tmp_path / "heat2d.png", dpi=40)


def test_heatmap_on_explicit_points_radii_equal_rotation_angles():
    q = Q.random(300, rng=0)
    d = IsotropicBingham(MU, 5.0)
    fig = plot.axis_angle_heatmap(d, q)
    xyz = _offsets3d(_collection(fig, "density"))
    got = np.sort(np.linalg.norm(xyz, axis=1))
    want = np.sort(Q.angle(q, Q.identity()))
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_heatmap_log_colours_are_log_densities():
    d = IsotropicBingham(MU, 20.0)
    fig = plot.axis_angle_heatmap(d, level=LEVEL, log=True)
    coll = _collection(fig, "density")
    q = Q.from_rotvec(_offsets3d(coll))
    np.testing.assert_allclose(coll.get_array(), d.log_prob(q), rtol=1e-9, atol=1e-9)


def test_heatmap_values_override_and_samples_source():
    q = Q.random(50, rng=1)
    vals = np.linspace(0.0, 1.0, 50)
    fig = plot.axis_angle_heatmap(points=q, values=vals, mode=False)
    assert sorted(np.asarray(_collection(fig, "density").get_array())) == pytest.approx(sorted(vals))
    d = IsotropicBingham(MU, 50.0)
    fig = plot.axis_angle_heatmap(d, "samples", n_samples=120, rng=4)
    xyz = _offsets3d(_collection(fig, "density"))
    assert xyz.shape == (120, 3)
    # every sample is near the mean for a concentrated distribution
    assert np.max(Q.angle(Q.from_rotvec(xyz), MU)) < 1.5


def test_heatmap_marks_mode_and_truth():
    d = IsotropicBingham(MU, 20.0)
    truth = Q.from_rotvec([0.1, 0.2, 0.3])
    fig = plot.axis_angle_heatmap(d, level=LEVEL, truth=truth)
    np.testing.assert_allclose(_offsets3d(_collection(fig, "mode"))[0], Q.to_rotvec(MU), atol=1e-9)
    ring = _collection(fig, "truth")
    np.testing.assert_allclose(_offsets3d(ring)[0], [0.1, 0.2, 0.3], atol=1e-9)
    assert np.all(ring.get_facecolor()[:, 3] == 0)  # a ring: no fill
    fig = plot.axis_angle_heatmap(d, level=LEVEL, mode=False)
    assert not [c for c in fig.axes[0].collections if c.get_gid() == "mode"]


def test_heatmap_into_existing_3d_axes():
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    out = plot.axis_angle_heatmap(IsotropicBingham(MU, 5.0), level=0, ax=ax)
    assert out is fig
    assert _collection(fig, "density").get_gid() == "density"


# -------------------------------------------------------------------------- HDR


def _isotropic_hdr_reference(kappa: float, mass: float) -> float:
    """Density at the edge of the HDR of an isotropic Bingham, by 1-D quadrature.

    With the rotation angle theta from the mean, the volume-pi^2 measure has
    dV = pi (1 - cos theta) d theta and the unnormalised density is
    exp(kappa cos^2(theta/2)).
    """
    def f(t):
        return math.exp(kappa * (math.cos(t / 2) ** 2 - 1))

    def mass_density(t):
        return f(t) * math.pi * (1 - math.cos(t))

    total = integrate.quad(mass_density, 0, math.pi, epsabs=0, epsrel=1e-12)[0]

    def held(a):
        return integrate.quad(mass_density, 0, a, epsabs=0, epsrel=1e-12)[0] / total

    edge = optimize.brentq(lambda a: held(a) - mass, 1e-9, math.pi)
    return f(edge) / total


@pytest.mark.parametrize("mass", [0.5, 0.9])
def test_hdr_threshold_matches_quadrature_on_a_grid_and_on_samples(mass):
    kappa = 20.0
    d = IsotropicBingham(MU, kappa)
    want = _isotropic_hdr_reference(kappa, mass)
    grid = so3_grid(3)
    got_grid = plot.hdr_threshold(d.prob(grid.vertices), mass, source="grid")
    assert got_grid == pytest.approx(want, rel=0.03)
    samples = d.sample(40_000, rng=7)
    got_samples = plot.hdr_threshold(d.prob(samples), mass, source="samples")
    assert got_samples == pytest.approx(want, rel=0.04)


def test_hdr_threshold_brute_force_on_a_small_table():
    p = np.array([1.0, 4.0, 2.0, 3.0])  # masses 0.1 0.4 0.2 0.3
    assert plot.hdr_threshold(p, 0.4) == 4.0
    assert plot.hdr_threshold(p, 0.7) == 3.0
    assert plot.hdr_threshold(p, 0.75) == 2.0
    assert plot.hdr_threshold(p, 1.0) == 1.0
    # with volumes the masses become 1*4, 4*1, 2*1, 3*1 of 13; by density: 4, 3, 2, then 4
    assert plot.hdr_threshold(p, 0.5, weights=[4, 1, 1, 1]) == 3.0
    assert plot.hdr_threshold(p, 0.7, weights=[4, 1, 1, 1]) == 1.0


def test_heatmap_hdr_overlay_splits_points_at_the_threshold():
    d = IsotropicBingham(MU, 20.0)
    fig = plot.axis_angle_heatmap(d, level=2, hdr=0.8)
    inside = _collection(fig, "density")
    outside = _collection(fig, "outside_hdr")
    p_in = d.prob(Q.from_rotvec(_offsets3d(inside)))
    p_out = d.prob(Q.from_rotvec(_offsets3d(outside)))
    assert p_in.min() > p_out.max()
    share = p_in.sum() / (p_in.sum() + p_out.sum())
    assert 0.8 <= share < 0.81
    assert len(p_in) + len(p_out) == len(so3_grid(2))


# ------------------------------------------------------------------- swing-twist


unit4 = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
)


@settings(max_examples=60, deadline=None)
@given(unit4)
def test_axis_angle_coordinates_have_the_rotation_angle_as_radius(v):
    q = Q.normalize(v)
    x = plot.axis_angle_coordinates(q)
    assert np.linalg.norm(x) == pytest.approx(float(Q.to_scipy(q).magnitude()), abs=1e-9)
    assert np.linalg.norm(x) <= math.pi + 1e-12
    assert Q.angle(Q.from_rotvec(x), q) < 1e-7  # the point is the rotation itself
    np.testing.assert_allclose(plot.axis_angle_coordinates(-q), x, atol=1e-12)  # sign-invariant


@settings(max_examples=60, deadline=None)
@given(unit4, st.lists(st.floats(-1, 1, allow_nan=False), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 0.1))
def test_swing_twist_factorises_the_rotation(v, axis):
    q = Q.normalize(v)
    a = np.asarray(axis) / np.linalg.norm(axis)
    direction, tilt = plot.swing_twist(q, a)
    twist = Q.from_axis_angle(a, tilt)
    swing = Q.multiply(q, Q.inverse(twist))
    assert abs(np.dot(swing[1:], a)) < 1e-9  # swing axis is perpendicular to the body axis
    np.testing.assert_allclose(Q.rotate_vectors(swing, a), direction, atol=1e-9)
    np.testing.assert_allclose(Q.rotate_vectors(q, a), direction, atol=1e-9)
    assert -math.pi < tilt <= math.pi
    d2, t2 = plot.swing_twist(-q, a)  # sign-invariant
    np.testing.assert_allclose(d2, direction, atol=1e-12)
    assert abs(math.remainder(t2 - tilt, 2 * math.pi)) < 1e-9


def test_mollweide_coordinates_match_scipy_zyz_angles():
    q = Q.random(500, rng=2)
    r = Q.to_scipy(q)
    alpha, beta, gamma = r.as_euler("ZYZ").T
    ok = (beta > 1e-3) & (beta < math.pi - 1e-3)
    lon, lat, tilt = plot.mollweide_coordinates(q)
    d = r.apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(lat, np.arcsin(d[:, 2]), atol=1e-9)
    np.testing.assert_allclose(np.remainder(lon[ok] - alpha[ok] + 1, 2 * math.pi) - 1, 0, atol=1e-9)
    np.testing.assert_allclose(np.remainder(tilt[ok] - (alpha + gamma)[ok] + 1, 2 * math.pi) - 1, 0,
                               atol=1e-9)


# --------------------------------------------------------------------- Mollweide


def _from_mollweide(lon, lat, tilt):
    d = np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    n = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(n > 1e-12, axis / np.maximum(n, 1e-300), [1.0, 0.0, 0.0])
    swing = Q.from_axis_angle(axis, np.arccos(np.clip(d[:, 2], -1, 1)))
    return Q.multiply(swing, Q.from_axis_angle(z, tilt))


def test_mollweide_positions_colours_and_sizes(distribution, tmp_path):
    fig = plot.mollweide(distribution, level=LEVEL, hide_below=0.0, max_size=300.0)
    assert isinstance(fig, Figure)
    coll = _collection(fig, "density")
    lon, lat = np.asarray(coll.get_offsets()).T
    tilt = np.asarray(coll.get_array())
    sizes = np.asarray(coll.get_sizes())
    assert len(lon) == len(so3_grid(LEVEL))
    ok = lat > -math.pi / 2 + 1e-6  # the south pole has no defined tilt
    q = _from_mollweide(lon[ok], lat[ok], tilt[ok])
    p = distribution.prob(q)
    np.testing.assert_allclose(sizes[ok], 300.0 * p / distribution.prob(_from_mollweide(lon, lat, tilt)).max(),
                               rtol=1e-6, atol=1e-9)
    fig.savefig(tmp_path / "moll.png", dpi=40)


def test_mollweide_truth_ring_mode_and_hidden_points():
    d = IsotropicBingham(MU, 50.0)
    truth = Q.from_rotvec([0.3, -0.8, 0.6])
    fig = plot.mollweide(d, level=2, truth=truth, hide_below=0.01)
    ring = _collection(fig, "truth")
    tl, tb, tt = plot.mollweide_coordinates(truth)
    np.testing.assert_allclose(ring.get_offsets()[0], [tl, tb], atol=1e-9)
    assert np.all(ring.get_facecolor()[:, 3] == 0)
    cmap = _collection(fig, "density").cmap
    np.testing.assert_allclose(ring.get_edgecolor()[0], cmap((tt + math.pi) / (2 * math.pi)), atol=1e-6)
    ml, mb, _ = plot.mollweide_coordinates(MU)
    np.testing.assert_allclose(_collection(fig, "mode").get_offsets()[0], [ml, mb], atol=1e-9)
    shown = len(_collection(fig, "density").get_offsets())
    p = d.prob(so3_grid(2).vertices)
    assert shown == int(np.sum(p >= 0.01 * p.max()))


def test_mollweide_hdr_and_existing_axes(tmp_path):
    d = IsotropicBingham(MU, 10.0)
    fig = Figure()
    ax = fig.add_subplot(projection="mollweide")
    out = plot.mollweide(d, level=2, hdr=0.5, ax=ax, title="50% HDR")
    assert out is fig
    n_in = len(_collection(fig, "density").get_offsets())
    n_out = len(_collection(fig, "outside_hdr").get_offsets())
    assert 0 < n_in < n_out
    fig.savefig(tmp_path / "m.pdf")


# ---------------------------------------------------------------------- tracking


def _line(fig, gid):
    found = [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == gid]
    assert found, gid
    return found[0]


def test_tracking_plots_errors_and_log_likelihoods_of_posteriors(tmp_path):
    T = 30
    truth = Q.slerp(Q.identity(), MU, np.linspace(0, 1, T))
    offset = Q.from_rotvec([0.05, 0.0, 0.0])
    posts = [IsotropicBingham(Q.multiply(q, offset), 40.0) for q in truth]
    fig = plot.tracking(posteriors={"bingham": posts}, errors={"const": np.full(T, 0.1)}, truth=truth)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 2
    err = _line(fig, "error:bingham").get_ydata()
    want = np.degrees((Q.to_scipy(truth).inv() * Q.to_scipy([p.mode() for p in posts])).magnitude())
    np.testing.assert_allclose(err, want, atol=1e-7)
    np.testing.assert_allclose(_line(fig, "error:const").get_ydata(), np.degrees(0.1))
    ll = _line(fig, "loglik:bingham").get_ydata()
    np.testing.assert_allclose(ll, [p.log_prob(t) for p, t in zip(posts, truth)])
    assert _line(fig, "uniform").get_ydata()[0] == pytest.approx(-2.2894597, abs=1e-6)
    fig.savefig(tmp_path / "track.png", dpi=40)


def test_tracking_accepts_posteriors_of_every_kind(distribution):
    truth = Q.random(3, rng=9)
    fig = plot.tracking(posteriors={"d": [distribution] * 3}, truth=truth)
    np.testing.assert_allclose(_line(fig, "loglik:d").get_ydata(), distribution.log_prob(truth), rtol=1e-9)
    want = np.degrees(Q.angle(distribution.mode(), truth))
    np.testing.assert_allclose(_line(fig, "error:d").get_ydata(), want, atol=1e-7)


def test_tracking_estimates_with_symmetry_and_radians():
    T = 10
    truth = Q.random(T, rng=5)
    g = cyclic(4).elements[1]
    est = Q.multiply(truth, g)  # a symmetric equivalent: zero symmetric error
    fig = plot.tracking(estimates={"sym": est}, truth=truth, symmetry=cyclic(4), degrees=False,
                        times=np.arange(T) * 0.1)
    assert len(fig.axes) == 1
    np.testing.assert_allclose(_line(fig, "error:sym").get_ydata(), 0.0, atol=1e-7)
    fig = plot.tracking(estimates={"plain": est}, truth=truth)
    np.testing.assert_allclose(_line(fig, "error:plain").get_ydata(), 90.0, atol=1e-6)
    fig = plot.tracking(log_likelihoods={"a": np.zeros(T)}, uniform_reference=False)
    assert not [ln for ln in fig.axes[0].lines if ln.get_gid() == "uniform"]


# -------------------------------------------------------------------- bad input


def test_bad_input_raises_clear_errors():
    d = IsotropicBingham(MU, 5.0)
    with pytest.raises(ValueError, match="projection must be"):
        plot.axis_angle_heatmap(d, level=0, projection="4d")
    with pytest.raises(ValueError, match="hdr must be"):
        plot.axis_angle_heatmap(d, level=0, hdr=1.5)
    with pytest.raises(ValueError, match="hide_below"):
        plot.mollweide(d, level=0, hide_below=2.0)
    with pytest.raises(ValueError, match="values must have shape"):
        plot.axis_angle_heatmap(points=Q.random(5, rng=0), values=np.ones(4))
    with pytest.raises(ValueError, match="values need explicit points"):
        plot.axis_angle_heatmap(values=np.ones(4))
    with pytest.raises(TypeError, match="Distribution"):
        plot.axis_angle_heatmap(np.eye(4))
    with pytest.raises(TypeError, match="give a distribution"):
        plot.mollweide()
    with pytest.raises(ValueError, match="points must be"):
        plot.mollweide(d, "everywhere")
    with pytest.raises(ValueError, match="points must be unit quaternions"):
        plot.mollweide(d, np.ones((3, 4)))
    with pytest.raises(ValueError, match="densities must be finite"):
        plot.mollweide(points=Q.random(3, rng=0), values=[1.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="ax must be a Mollweide"):
        plot.mollweide(d, level=0, ax=Figure().add_subplot())
    with pytest.raises(ValueError, match="ax can only be given"):
        plot.axis_angle_heatmap(d, level=0, projection="2d", ax=Figure().add_subplot())
    with pytest.raises(ValueError, match="axis must be a finite 3-vector"):
        plot.swing_twist(MU, axis=(1.0, 0.0))
    with pytest.raises(ValueError, match="mass must be probabilities"):
        plot.hdr_threshold([1.0, 2.0], 0.0)
    with pytest.raises(ValueError, match="source must be"):
        plot.hdr_threshold([1.0, 2.0], 0.5, source="magic")
    with pytest.raises(TypeError, match="nothing to plot"):
        plot.tracking()
    with pytest.raises(ValueError, match="same number of frames"):
        plot.tracking(errors={"a": np.zeros(3), "b": np.zeros(4)})
    with pytest.raises(ValueError, match="need truth"):
        plot.tracking(estimates={"a": Q.random(3, rng=0)})
    with pytest.raises(TypeError, match="mapping"):
        plot.tracking(errors=[0.1, 0.2])
    with pytest.raises(ValueError, match="estimates and truth must both have shape"):
        plot.tracking_errors(Q.random(3, rng=0), Q.random(4, rng=0))
