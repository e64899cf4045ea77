import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from orienttrack import grids
from orienttrack.grids import construction
from orienttrack import quaternion as quat

SO3_COUNTS = {0: 60, 1: 420, 2: 3240, 3: 25680}
# Deep hole of the 600-cell: a cell's circumcentre. Neighbouring vertices are 36 degrees
# apart on S^3 (chord 2 sin 18deg); the flat regular tetrahedron of edge a has
# circumradius a sqrt(6) / 4, whose arcsine is the quaternion arc to the centre.
LEVEL0_COVERING_DEG = 2.0 * np.degrees(np.arcsin(np.sqrt(6.0) / 4.0 * 2.0 * np.sin(np.pi / 10.0)))


def brute_nearest(vertices, q, k):
    absdot = np.abs(q.reshape(-1, 4) @ vertices.T)
    order = np.argsort(-absdot, axis=1, kind="stable")[:, :k]
    d = np.minimum(np.take_along_axis(absdot, order, axis=1), 1.0)
    return order, 2.0 * np.arccos(d)


def min_pairwise_angle(v):
    absdot = np.abs(v @ v.T)
    np.fill_diagonal(absdot, -1.0)
    return 2.0 * np.arccos(min(absdot.max(), 1.0))


# ------------------------------------------------------------------ so3_grid


@pytest.mark.parametrize("level, count", sorted(SO3_COUNTS.items()))
def test_so3_grid_counts(level, count):
    g = grids.so3_grid(level)
    assert len(g) == count
    assert g.vertices.shape == (count, 4)
    assert g.name == "so3" and g.level == level


@pytest.mark.parametrize("level", [0, 1, 2, 3])
def test_so3_grid_unit_canonical(level):
    v = grids.so3_grid(level).vertices
    assert v.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(quat.canonical(v), v, rtol=0, atol=1e-15)
    assert np.all(v[:, 0] >= 0.0)


@pytest.mark.parametrize("level, expected_deg", [(0, 72.0), (1, None), (2, None)])
def test_so3_grid_no_duplicates_up_to_sign(level, expected_deg):
    v = grids.so3_grid(level).vertices
    theta = np.degrees(min_pairwise_angle(v))
    assert theta > 1.0
    if expected_deg is not None:
        # Neighbouring 600-cell vertices are 36 degrees apart on S^3: 72 degree rotations.
        assert theta == pytest.approx(expected_deg, abs=1e-9)


def test_so3_grid_level3_no_duplicates():
    v = grids.so3_grid(3).vertices
    from scipy.spatial import cKDTree

    both = np.concatenate([v, -v])
    d, _ = cKDTree(both).query(v, k=2)
    assert d[:, 1].min() > 0.02  # chord; about 1.3 degrees of rotation at the least


def test_level0_is_600_cell_mod_sign():
    v = grids.so3_grid(0).vertices
    phi = (1 + np.sqrt(5)) / 2
    absdot = np.abs(v @ v.T)
    # Each rotation has 12 neighbours at 72 degrees (|<p,q>| = cos 36deg = phi/2).
    assert np.all(np.sum(np.isclose(absdot, phi / 2, atol=1e-12), axis=1) == 12)
    # The 60 rotations form a group (the icosahedral rotation group).
    prod = quat.multiply(v[:, None, :], v[None, :, :]).reshape(-1, 4)
    assert np.all(np.max(np.abs(prod @ v.T), axis=1) > 1 - 1e-12)
    # Values are the documented ones.
    vals = np.unique(np.round(np.abs(v), 12))
    np.testing.assert_allclose(vals, np.round([0, 1 / (2 * phi), 0.5, phi / 2, 1], 12))


def test_600_cell_cells_and_euler_characteristic():
    cells = construction.cells_600()
    v = construction.binary_icosahedral()
    assert cells.shape == (600, 4)
    phi = (1 + np.sqrt(5)) / 2
    for a, b in itertools.combinations(range(4), 2):
        np.testing.assert_allclose(np.sum(v[cells[:, a]] * v[cells[:, b]], axis=1), phi / 2)
    assert len({tuple(sorted(c)) for c in cells.tolist()}) == 600


def _euler_characteristic(cells):
    c = np.sort(cells, axis=1)
    edges = {tuple(c[:, list(p)][i]) for p in itertools.combinations(range(4), 2) for i in range(len(c))}
    faces = {tuple(c[:, list(p)][i]) for p in itertools.combinations(range(4), 3) for i in range(len(c))}
    verts = np.unique(c)
    return len(verts) - len(edges) + len(faces) - len(c)


@pytest.mark.parametrize("level", [0, 1])
def test_refined_mesh_is_a_3_sphere(level):
    v, antipode, cells = construction.sphere_mesh(level)
    assert cells.shape == (600 * 8**level, 4)
    assert _euler_characteristic(cells) == 0
    np.testing.assert_array_equal(v[antipode], -v)
    # Every cell is non-degenerate and small.
    centre = v[cells].mean(axis=1)
    assert np.all(np.linalg.norm(centre, axis=1) > 0.9)


def test_so3_grid_levels_are_nested():
    for level in range(3):
        coarse = grids.so3_grid(level).vertices
        fine = grids.so3_grid(level + 1).vertices
        np.testing.assert_array_equal(fine[: len(coarse)], coarse)


def test_so3_grid_cached_and_equal():
    assert grids.so3_grid(2) is grids.so3_grid(2)
    assert grids.so3_grid(1) == grids.so3_grid(1)
    assert grids.so3_grid(1) != grids.so3_grid(2)
    assert grids.so3_grid(1) != grids.healpix_so3_grid(1)
    assert hash(grids.so3_grid(1)) == hash(grids.Grid(grids.so3_grid(1).vertices, "so3", 1))
    assert len({grids.so3_grid(0), grids.so3_grid(0), grids.so3_grid(1)}) == 2


@pytest.mark.parametrize("bad, exc, match", [
    (-1, ValueError, "level must be between 0 and"),
    (99, ValueError, "level must be between 0 and"),
    (1.0, TypeError, "level must be an integer"),
    ("2", TypeError, "level must be an integer"),
    (True, TypeError, "level must be an integer"),
])
def test_so3_grid_bad_level(bad, exc, match):
    with pytest.raises(exc, match=match):
        grids.so3_grid(bad)
    with pytest.raises(exc, match=match):
        grids.healpix_so3_grid(bad)


# ------------------------------------------------------------------ Grid


def test_grid_is_immutable():
    g = grids.so3_grid(0)
    with pytest.raises(AttributeError):
        g.level = 3
    with pytest.raises(ValueError):
        g.vertices[0, 0] = 0.5


def test_grid_canonicalises_input_and_validates():
    q = quat.random(10, rng=3)
    g = grids.Grid(-q, name="custom", level=0)
    np.testing.assert_allclose(g.vertices, quat.canonical(q))
    assert repr(g).startswith("Grid(name='custom', level=0, n=10, fingerprint=")
    with pytest.raises(ValueError, match="vertices must be unit quaternions"):
        grids.Grid(2 * q, name="custom", level=0)
    with pytest.raises(ValueError, match=r"vertices must have shape \(\.\.\., 4\)"):
        grids.Grid(q[:, :3], name="custom", level=0)
    with pytest.raises(ValueError, match=r"vertices must have shape \(N, 4\)"):
        grids.Grid(q[0], name="custom", level=0)
    with pytest.raises(TypeError, match="name must be a non-empty string"):
        grids.Grid(q, name="", level=0)
    with pytest.raises(TypeError, match="level must be an integer"):
        grids.Grid(q, name="x", level=0.5)


@pytest.mark.parametrize("make", [grids.so3_grid, grids.healpix_so3_grid])
@pytest.mark.parametrize("level", [0, 2])
@pytest.mark.parametrize("k", [1, 4])
def test_nearest_matches_brute_force(make, level, k):
    g = make(level)
    q = quat.random(500, rng=11)
    idx, ang = g.nearest(q, k=k)
    assert idx.shape == (500, k) and ang.shape == (500, k)
    ref_idx, ref_ang = brute_nearest(g.vertices, q, k)
    np.testing.assert_allclose(ang, ref_ang, atol=1e-7)
    # Indices agree wherever neighbours are not tied.
    gaps = np.diff(np.concatenate([ref_ang, np.full((500, 1), np.inf)], axis=1), axis=1)
    clear = gaps[:, :k] > 1e-9
    clear[:, 1:] &= gaps[:, :-1] > 1e-9
    assert np.array_equal(idx[clear], ref_idx[clear])
    # The reported angle is the angle to the reported vertex.
    np.testing.assert_allclose(quat.angle(q[:, None, :], g.vertices[idx]), ang, atol=1e-10)
    assert np.all(np.diff(ang, axis=1) >= 0)


def test_nearest_batch_shapes_and_antipodes():
    g = grids.so3_grid(1)
    q = quat.random((2, 3, 5), rng=5)
    idx, ang = g.nearest(q, k=3)
    assert idx.shape == (2, 3, 5, 3) and ang.shape == (2, 3, 5, 3)
    assert idx.dtype == np.int64
    idx_neg, ang_neg = g.nearest(-q, k=3)
    np.testing.assert_array_equal(idx_neg, idx)
    np.testing.assert_allclose(ang_neg, ang, atol=1e-15)
    i0, a0 = g.nearest(q[0, 0, 0])
    assert i0.shape == (1,) and a0.shape == (1,)
    np.testing.assert_array_equal(i0, idx[0, 0, 0, :1])


def test_nearest_accepts_scipy_rotation():
    g = grids.so3_grid(1)
    q = quat.random(20, rng=8)
    idx, _ = g.nearest(quat.to_scipy(q))
    np.testing.assert_array_equal(idx, g.nearest(q)[0])


def test_nearest_of_vertices_is_themselves():
    g = grids.so3_grid(2)
    idx, ang = g.nearest(g.vertices, k=2)
    np.testing.assert_array_equal(idx[:, 0], np.arange(len(g)))
    assert np.all(ang[:, 0] < 1e-7)
    assert np.all(ang[:, 1] > np.radians(5))


def test_nearest_all_vertices_falls_back_exactly():
    g = grids.so3_grid(0)
    q = quat.random(50, rng=2)
    idx, ang = g.nearest(q, k=len(g))
    assert np.all(np.sort(idx, axis=1) == np.arange(len(g)))
    _, ref_ang = brute_nearest(g.vertices, q, len(g))
    np.testing.assert_allclose(ang, ref_ang, atol=1e-7)


@pytest.mark.parametrize("k, exc, match", [
    (0, ValueError, "k must be between 1 and"),
    (61, ValueError, "k must be between 1 and"),
    (1.5, TypeError, "k must be an integer"),
])
def test_nearest_bad_k(k, exc, match):
    with pytest.raises(exc, match=match):
        grids.so3_grid(0).nearest(quat.identity(), k=k)


def test_nearest_bad_queries():
    g = grids.so3_grid(0)
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\)"):
        g.nearest(np.zeros(3))
    with pytest.raises(ValueError, match="q must be unit quaternions"):
        g.nearest([1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="q must be finite"):
        g.nearest([np.nan, 0.0, 0.0, 0.0])


unit4 = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@settings(max_examples=60, deadline=None)
@given(unit4)
def test_level0_covering_bound_holds_everywhere(v):
    q = np.asarray(v) / np.linalg.norm(v)
    _, ang = grids.so3_grid(0).nearest(q)
    assert np.degrees(ang[0]) <= LEVEL0_COVERING_DEG + 1e-9


# ------------------------------------------------------------------ covering radius


@pytest.mark.parametrize("level, max_deg, mean_deg", [(0, 44.0, 29.5), (1, 26.0, 15.4), (2, 13.0, 7.8)])
def test_so3_covering_radius_matches_design(level, max_deg, mean_deg):
    mx, mean = grids.covering_radius(grids.so3_grid(level), n=10_000, rng=1)
    assert 0.93 * max_deg < mx < 1.03 * max_deg
    assert mean == pytest.approx(mean_deg, rel=0.03)


def test_covering_radius_level0_against_closed_form():
    mx, _ = grids.covering_radius(grids.so3_grid(0), n=10_000, rng=4)
    assert mx <= LEVEL0_COVERING_DEG + 1e-9
    assert mx > LEVEL0_COVERING_DEG - 2.0
    # The deep holes are the cell centres: exactly the closed form there.
    v = construction.binary_icosahedral()
    centres = v[construction.cells_600()].sum(axis=1)
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    _, ang = grids.so3_grid(0).nearest(centres)
    np.testing.assert_allclose(np.degrees(ang[:, 0]), LEVEL0_COVERING_DEG, atol=1e-9)


def test_covering_radius_reproducible_and_validates():
    g = grids.so3_grid(1)
    assert grids.covering_radius(g, n=2000, rng=7) == grids.covering_radius(g, n=2000, rng=7)
    with pytest.raises(TypeError, match="grid must be a Grid"):
        grids.covering_radius(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="n must be a positive integer"):
        grids.covering_radius(g, n=0)


# ------------------------------------------------------------------ HEALPix


@pytest.mark.parametrize("level", [0, 1, 2, 3])
def test_healpix_counts_unit_canonical(level):
    g = grids.healpix_so3_grid(level)
    assert len(g) == 72 * 8**level
    assert g.name == "healpix" and g.level == level
    np.testing.assert_allclose(np.linalg.norm(g.vertices, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(quat.canonical(g.vertices), g.vertices, rtol=0, atol=1e-15)
    assert np.all(g.vertices[:, 0] >= 0.0)


@pytest.mark.parametrize("level", [0, 1, 2])
def test_healpix_no_coincident_rotations(level):
    assert np.degrees(min_pairwise_angle(grids.healpix_so3_grid(level).vertices)) > 1.0


def test_pix2ang_nside1_closed_form():
    theta, phi = grids.healpix_pix2ang(1, np.arange(12), nest=True)
    z = np.cos(theta)
    np.testing.assert_allclose(z, np.repeat([2 / 3, 0, -2 / 3], 4), atol=1e-15)
    np.testing.assert_allclose(phi[:4], np.pi / 4 * np.array([1, 3, 5, 7]))
    np.testing.assert_allclose(phi[4:8], np.pi / 2 * np.arange(4), atol=1e-15)
    np.testing.assert_allclose(phi[8:], np.pi / 4 * np.array([1, 3, 5, 7]))


@pytest.mark.parametrize("nside", [1, 2, 4, 16])
def test_pix2ang_nest_and_ring_give_same_points(nside):
    n = 12 * nside**2
    pts = []
    for nest in (True, False):
        theta, phi = grids.healpix_pix2ang(nside, np.arange(n), nest=nest)
        assert np.all((theta > 0) & (theta < np.pi))
        assert np.all((phi >= 0) & (phi < 2 * np.pi))
        pts.append(np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1))
    a = pts[0][np.lexsort(np.round(pts[0], 9).T)]
    b = pts[1][np.lexsort(np.round(pts[1], 9).T)]
    np.testing.assert_allclose(a, b, atol=1e-12)
    # Distinct points, 4 nside - 1 rings of the documented heights.
    assert len(np.unique(np.round(a, 9), axis=0)) == n
    z = np.unique(np.round(pts[1][:, 2], 12))
    i = np.arange(1, 4 * nside)
    ring_z = np.where(i < nside, 1 - i**2 / (3 * nside**2),
                      np.where(i > 3 * nside, (4 * nside - i) ** 2 / (3 * nside**2) - 1,
                               4 / 3 - 2 * i / (3 * nside)))
    np.testing.assert_allclose(np.sort(z), np.sort(np.round(ring_z, 12)), atol=1e-12)


def test_pix2ang_equal_area_rings():
    # Equal-area pixels: the fraction of pixels above each ring boundary matches the
    # spherical-cap area fraction (1 - z) / 2 at the boundary between rings.
    nside = 8
    theta, _ = grids.healpix_pix2ang(nside, np.arange(12 * nside**2), nest=True)
    z = np.cos(theta)
    levels = np.unique(np.round(z, 12))[::-1]
    counts = np.array([np.sum(np.isclose(z, lv, atol=1e-10)) for lv in levels])
    # Ring sizes: 4 i in the caps, 4 nside in the belt.
    i = np.arange(1, 4 * nside)
    expected = np.where(i < nside, 4 * i, np.where(i > 3 * nside, 4 * (4 * nside - i), 4 * nside))
    np.testing.assert_array_equal(counts, expected)


def test_pix2ang_bad_input():
    with pytest.raises(ValueError, match="nside must be a positive power of two"):
        grids.healpix_pix2ang(3, [0])
    with pytest.raises(TypeError, match="nside must be an integer"):
        grids.healpix_pix2ang(2.0, [0])
    with pytest.raises(ValueError, match=r"ipix must lie in \[0, 48\)"):
        grids.healpix_pix2ang(2, [48])
    with pytest.raises(TypeError, match="ipix must be an integer array"):
        grids.healpix_pix2ang(2, [0.5])


@pytest.mark.parametrize("level", [0, 1, 2])
def test_healpix_matches_implicit_pdf_construction(level):
    # Implicit-PDF: R = Rx(azimuth) Rz(polar) Rx(tilt) from the pixel centre vectors.
    nside = 2**level
    theta, phi = grids.healpix_pix2ang(nside, np.arange(12 * nside**2), nest=False)
    xyz = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1)
    az = np.arctan2(xyz[:, 1], xyz[:, 0])
    pol = np.arccos(xyz[:, 2])
    tilts = np.linspace(0, 2 * np.pi, 6 * 2**level, endpoint=False)
    r12 = Rotation.from_euler("X", az[:, None]) * Rotation.from_euler("Z", pol[:, None])
    r3 = Rotation.from_euler("X", tilts[:, None])
    mats = np.einsum("bij,tjk->tbik", r12.as_matrix(), r3.as_matrix())
    ref = quat.from_scipy(Rotation.from_matrix(mats.reshape(-1, 3, 3)))
    g = grids.healpix_so3_grid(level)
    idx, ang = g.nearest(ref)
    assert np.all(ang[:, 0] < 1e-6)
    assert len(np.unique(idx[:, 0])) == len(g)


def test_healpix_is_conjugate_of_zyz_grid():
    level = 1
    nside = 2**level
    theta, phi = grids.healpix_pix2ang(nside, np.arange(12 * nside**2))
    tilts = np.linspace(0, 2 * np.pi, 6 * 2**level, endpoint=False)
    a, b, c = np.broadcast_arrays(phi[None, :], theta[None, :], tilts[:, None])
    zyz = Rotation.from_euler("ZYZ", np.stack([a.ravel(), b.ravel(), c.ravel()], 1))
    perm = Rotation.from_matrix(np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float))
    ref = quat.from_scipy(perm * zyz * perm.inv())
    _, ang = grids.healpix_so3_grid(level).nearest(ref)
    assert np.all(ang[:, 0] < 1e-6)


def _voronoi_chi2_per_dof(g, per_cell, seed):
    n = per_cell * len(g)
    idx, _ = g.nearest(quat.random(n, rng=seed))
    counts = np.bincount(idx[:, 0], minlength=len(g))
    expected = n / len(g)
    return np.sum((counts - expected) ** 2 / expected) / (len(g) - 1)


@pytest.mark.parametrize("make", [grids.healpix_so3_grid, grids.so3_grid])
def test_grids_are_near_uniform(make):
    # Voronoi-cell counts of uniform samples: close to multinomial (chi2/dof near 1)
    # for a near-equal-volume grid; an Euler-angle grid of similar size is far off.
    chi2 = _voronoi_chi2_per_dof(make(1), 100, seed=0)
    assert chi2 < 1.6
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    b = np.linspace(0, np.pi, 6)[1:-1]
    e = np.stack(np.meshgrid(a, b, a, indexing="ij"), -1).reshape(-1, 3)
    euler = grids.Grid(quat.from_scipy(Rotation.from_euler("ZYZ", e)), "euler", 0)
    assert _voronoi_chi2_per_dof(euler, 100, seed=0) > 3.0


def test_healpix_covering_radius():
    for level, mx_ref, mean_ref in [(0, 50.3, 28.4), (1, 26.4, 14.1), (2, 13.3, 7.0)]:
        mx, mean = grids.covering_radius(grids.healpix_so3_grid(level), n=10_000, rng=1)
        # A sampled maximum underestimates the covering radius.
        assert 0.85 * mx_ref < mx < 1.03 * mx_ref
        assert mean == pytest.approx(mean_ref, rel=0.03)


def test_so3_grid_level4():
    g = grids.so3_grid(4)
    assert len(g) == 204960
    np.testing.assert_array_equal(g.vertices[:25680], grids.so3_grid(3).vertices)
    mx, mean = grids.covering_radius(g, n=20_000, rng=0)
    assert 3.0 < mx < 3.4 and mean == pytest.approx(1.96, rel=0.03)
