"""Tests of the object registry: meshes have exactly their declared symmetry."""

import numpy as np
import pytest

from orienttrack import quaternion as quat
from orienttrack import symmetry as sym
from orienttrack.data import OBJECTS, SyntheticObject, get_object
from orienttrack.data import meshes

REQUIRED = ["mug", "box", "block", "can", "bowl", "tetrahedron", "cube", "icosahedron", "cone", "cylinder"]


def _surface_signature(mesh, R=np.eye(3)):
    """Sorted (centroid, colour) rows of the triangles, rounded: invariant to face order."""
    tri = mesh.triangles @ R.T
    rows = np.concatenate([tri.mean(axis=1), mesh.colors], axis=1)
    return rows


def _same_rows(a, b, tol=1e-9):
    """Brute force: every row of a has a row of b within tol and vice versa."""
    d = np.abs(a[:, None, :] - b[None, :, :]).max(-1)
    return bool(np.all(d.min(1) < tol) and np.all(d.min(0) < tol))


def test_registry_holds_the_required_objects():
    assert set(REQUIRED) <= set(OBJECTS)
    for name in REQUIRED:
        o = OBJECTS[name]
        assert isinstance(o, SyntheticObject) and o.name == name
        assert o.model_points.shape == (2048, 3)
        assert 0.05 < o.diameter < 0.3  # metres, YCB-like


@pytest.mark.parametrize("name, order", [("mug", 1), ("box", 1), ("block", 8), ("tetrahedron", 12),
                                         ("cube", 24), ("icosahedron", 60)])
def test_finite_symmetry_orders(name, order):
    o = OBJECTS[name]
    assert isinstance(o.symmetry, sym.FiniteSymmetry)
    assert len(o.symmetry.elements) == order == o.n_symmetries


@pytest.mark.parametrize("name, flip", [("can", True), ("bowl", False), ("cone", False), ("cylinder", True)])
def test_continuous_symmetries(name, flip):
    o = OBJECTS[name]
    assert isinstance(o.symmetry, sym.ContinuousSymmetry)
    assert o.symmetry.flip is flip and o.continuous_flip is flip
    np.testing.assert_allclose(o.symmetry.axis, [0, 0, 1])


@pytest.mark.parametrize("name", ["block", "tetrahedron", "cube", "icosahedron"])
def test_finite_group_maps_the_coloured_mesh_onto_itself(name):
    o = OBJECTS[name]
    ref = _surface_signature(o.mesh)
    for g in o.symmetry.elements:
        # triangulations of a square face may differ: compare vertex sets and face planes
        R = quat.to_matrix(g)
        assert _same_rows(o.mesh.vertices @ R.T, o.mesh.vertices)
        n = o.mesh.normals[:, 0] @ R.T
        assert _same_rows(np.concatenate([n, o.mesh.colors], 1),
                          np.concatenate([o.mesh.normals[:, 0], o.mesh.colors], 1), 1e-9)
    assert ref.shape[0] == o.mesh.n_faces


@pytest.mark.parametrize("name", ["mug", "box"])
def test_non_symmetric_objects_have_no_hidden_rotation_symmetry(name):
    """No half or quarter turn about the principal axes, nor a random rotation, maps the mesh to itself."""
    o = OBJECTS[name]
    ref = _surface_signature(o.mesh)
    cands = [quat.from_axis_angle(ax, a) for ax in np.eye(3) for a in (np.pi / 2, np.pi, 3 * np.pi / 2)]
    cands += list(quat.random(5, rng=0))
    for g in cands:
        assert not _same_rows(_surface_signature(o.mesh, quat.to_matrix(g)), ref, 1e-6)


@pytest.mark.parametrize("name", ["can", "bowl", "cone", "cylinder"])
def test_continuous_meshes_are_surfaces_of_revolution(name):
    """Random turns about the axis keep (r, z) of every vertex on the profile; the flip mirrors z."""
    o = OBJECTS[name]
    v = o.mesh.vertices
    prof = np.unique(np.round(np.stack([np.hypot(v[:, 0], v[:, 1]), v[:, 2]], 1), 9), axis=0)
    for ang in np.random.default_rng(0).uniform(0, 2 * np.pi, 5):
        w = v @ quat.to_matrix(quat.from_axis_angle([0, 0, 1], ang)).T
        p2 = np.unique(np.round(np.stack([np.hypot(w[:, 0], w[:, 1]), w[:, 2]], 1), 9), axis=0)
        np.testing.assert_allclose(p2, prof, atol=1e-9)
    mirrored = np.unique(prof * [1, -1], axis=0)
    same = prof.shape == mirrored.shape and np.allclose(mirrored, prof, atol=1e-9)
    assert same is o.continuous_flip


def test_model_points_lie_on_the_surface():
    o = OBJECTS["block"]
    h = np.array([0.0425, 0.0425, 0.1])
    p = o.model_points
    on_face = np.isclose(np.abs(p), h, atol=1e-9).any(axis=1)
    assert on_face.all() and (np.abs(p) <= h + 1e-9).all()
    # uniform by area: the two square end faces hold 2*a^2 / total of the points
    a, b = 0.085, 0.2
    frac = 2 * a * a / (2 * a * a + 4 * a * b)
    ends = np.isclose(np.abs(p[:, 2]), 0.1).mean()
    assert ends == pytest.approx(frac, abs=0.03)


def test_symmetry_elements_helper():
    o = OBJECTS["can"]
    g = o.symmetry_elements(6, rng=0)
    assert g.shape == (12, 4)
    # all are symmetries according to the core's symmetric distance
    q = quat.random(12, rng=1)
    np.testing.assert_allclose(sym.symmetric_angle(quat.multiply(q, g), q, o.symmetry), 0, atol=1e-6)


def test_get_object_validates():
    assert get_object("mug") is OBJECTS["mug"]
    with pytest.raises(ValueError, match="object must be one of"):
        get_object("teapot")
    with pytest.raises(TypeError, match="object must be a name"):
        get_object(3)
    with pytest.raises(KeyError, match="unknown object"):
        OBJECTS["teapot"]


def test_mesh_validation():
    with pytest.raises(ValueError, match="vertices"):
        meshes.Mesh(np.zeros((3, 2)), np.array([[0, 1, 2]]), (1, 1, 1))
    with pytest.raises(ValueError, match="out of range"):
        meshes.Mesh(np.zeros((3, 3)), np.array([[0, 1, 5]]), (1, 1, 1))
    with pytest.raises(ValueError, match="colors"):
        meshes.Mesh(np.eye(3), np.array([[0, 1, 2]]), (2, 1, 1))


def test_winding_agrees_with_normals():
    for name in REQUIRED:
        m = OBJECTS[name].mesh
        t = m.triangles
        geo = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        assert (np.einsum("fi,fi->f", geo, m.normals.sum(1)) >= 0).all()
