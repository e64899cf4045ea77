"""Tests of the renderers and the rendering front end."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from orienttrack import quaternion as quat
from orienttrack.data import OBJECTS, RenderSettings, canonical_pose, render, render_full
from orienttrack.data import gl_available
from orienttrack.data.render import resolve_backend

BACKENDS = ["numpy", pytest.param("gl", marks=pytest.mark.skipif(not gl_available(),
                                                                  reason="no headless OpenGL context"))]
SYMMETRIC = ["block", "tetrahedron", "cube", "icosahedron", "can", "bowl", "cone", "cylinder"]


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_shapes_dtype_and_batch(backend):
    q = quat.random((2, 3), rng=0)
    im = render("mug", q, size=32, rng=0, backend=backend)
    assert im.shape == (2, 3, 32, 32, 3) and im.dtype == np.uint8
    one = render("mug", q[0, 0], size=32, rng=0, backend=backend)
    assert one.shape == (32, 32, 3)
    im, depth = render("mug", q[0], size=32, rng=0, backend=backend, return_depth=True)
    assert depth.shape == (3, 32, 32) and depth.dtype == np.float32


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_images_and_scene_independent_of_batch(backend):
    q = quat.random(4, rng=1)
    a = render("box", q, size=32, rng=7, backend=backend)
    b = render("box", q, size=32, rng=7, backend=backend)
    np.testing.assert_array_equal(a, b)
    c = render("box", q, size=32, rng=8, backend=backend)
    assert (a != c).any()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", SYMMETRIC)
def test_symmetric_poses_render_identically(name, backend):
    """render(q) == render(q ⊗ g) with the same seed, clutter and occluders on (random angles for continuous)."""
    o = OBJECTS[name]
    g = o.symmetry_elements(n_continuous=6, rng=3)
    rng = np.random.default_rng(11)
    g = g[rng.choice(len(g), size=min(len(g), 8), replace=False)]
    q = quat.random(len(g), rng=4)
    a = render(name, q, size=48, rng=5, backend=backend)
    b = render(name, quat.multiply(q, g), size=48, rng=5, backend=backend)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["block", "tetrahedron", "cube", "icosahedron"])
def test_finite_symmetry_holds_for_the_raw_mesh(name):
    """Without the canonical representative the numpy rasteriser still gives identical images."""
    o = OBJECTS[name]
    g = o.symmetry.elements[:: max(1, len(o.symmetry.elements) // 6)]
    q = quat.random(len(g), rng=6)
    a = render(name, q, size=48, rng=1, backend="numpy", canonical_symmetry=False)
    b = render(name, quat.multiply(q, g), size=48, rng=1, backend="numpy", canonical_symmetry=False)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["can", "bowl", "cone", "cylinder"])
def test_continuous_symmetry_holds_for_the_raw_mesh_up_to_facets(name):
    """Raw faceted mesh: turning about the axis changes only facet-level detail; other turns change a lot."""
    q = quat.random(3, rng=2)
    about = quat.from_axis_angle([0, 0, 1], [0.37, 1.9, 4.1])
    across = quat.from_axis_angle([1, 0, 0], [0.37, 1.0, 2.0])
    kw = dict(size=64, clean=True, backend="numpy", canonical_symmetry=False)
    a = render_full(name, q, **kw)
    b = render_full(name, quat.multiply(q, about), **kw)
    c = render_full(name, quat.multiply(q, across), **kw)
    for i in range(3):
        assert _iou(a.mask[i], b.mask[i]) > 0.97
        diff_b = np.abs(a.images[i].astype(int) - b.images[i]).mean()
        diff_c = np.abs(a.images[i].astype(int) - c.images[i]).mean()
        assert diff_b < 2.0 and diff_c > 3 * diff_b


def test_asymmetric_objects_change_under_rotation():
    q = quat.random(3, rng=9)
    for name in ["mug", "box"]:
        a = render(name, q, size=48, clean=True, backend="numpy")
        b = render(name, quat.multiply(q, quat.from_axis_angle([0, 0, 1], np.pi)), size=48, clean=True,
                   backend="numpy")
        assert all(np.abs(a[i].astype(int) - b[i]).mean() > 1.0 for i in range(3))


@pytest.mark.skipif(not gl_available(), reason="no headless OpenGL context")
@pytest.mark.parametrize("name", ["mug", "box", "block", "can", "bowl", "icosahedron"])
def test_gl_and_numpy_silhouettes_agree(name):
    q = quat.random(4, rng=21)
    kw = dict(size=64, rng=3, occlusion=0.0)
    a = render_full(name, q, backend="gl", **kw)
    b = render_full(name, q, backend="numpy", **kw)
    for i in range(4):
        assert _iou(a.mask[i], b.mask[i]) > 0.98
        both = a.mask[i] & b.mask[i]
        # same shading model: colours agree to a grey level or two on shared pixels
        assert np.median(np.abs(a.images[i][both].astype(int) - b.images[i][both])) <= 2


def test_camera_convention():
    """Object-to-camera rotation, camera looking down +z with x right and y down."""
    o = OBJECTS["box"]
    # identity: the mug's handle (+x) is on the right half of the image
    m = render_full("mug", quat.identity(), size=64, clean=True, backend="numpy").mask
    cols = np.nonzero(m.any(axis=0))[0]
    assert cols.max() - 31.5 > 31.5 - cols.min() + 4
    # a quarter turn about +y takes the box's +x face (red) to -z, facing the camera
    im = render("box", quat.from_axis_angle([0, 1, 0], np.pi / 2), size=64, clean=True, backend="numpy")
    r, g, b = im[32, 32].astype(int)
    red = o.mesh.colors[0]
    assert red[0] > 0.8 and r > 2 * g and r > 2 * b
    # the head-light shades it at ambient + intensity (0.35 + 0.75) times its colour
    assert r == int(round(min(1.0, red[0] * 1.1) * 255))


def test_depth_matches_the_object_distance():
    from orienttrack.data.render import object_distance

    res = render_full("block", quat.from_axis_angle([0, 1, 0], np.pi / 2), size=64, clean=True, backend="numpy")
    # the block's +x face (half width 42.5 mm) faces the camera at distance d - 0.0425
    assert res.depth[32, 32] == pytest.approx(object_distance("block") - 0.0425, abs=1e-5)
    assert (res.depth[~res.mask] == 0).all()


def test_clean_flags_and_overrides():
    q = quat.random(2, rng=0)
    res = render_full("cube", q, size=32, clean=True, backend="numpy")
    bg = res.images[~res.mask]
    assert (bg == 128).all()  # plain mid-grey, no noise
    noisy = render("cube", q, size=32, clean=True, noise=0.05, rng=0, backend="numpy")
    assert (noisy != res.images).any()
    st = RenderSettings(background="plain", distractors=0, occlusion=1.0, noise=0.0)
    q10 = quat.random(10, rng=1)
    occ = render_full("cube", q10, size=32, settings=st, rng=0, backend="numpy")
    assert (occ.visible_fraction < 1).mean() >= 0.7 and occ.visible_fraction.min() > 0.2
    free = render_full("cube", q10, size=32, settings=st, occlusion=0.0, rng=0, backend="numpy")
    assert (free.visible_fraction == 1).all()


def test_scipy_rotation_is_accepted_as_scalar_last():
    r = Rotation.from_rotvec([0.3, -0.2, 1.0])
    a = render("mug", r, size=32, rng=0, backend="numpy")
    b = render("mug", quat.from_scipy(r), size=32, rng=0, backend="numpy")
    np.testing.assert_array_equal(a, b)


def test_canonical_pose_is_constant_on_orbits():
    for name in ["block", "can", "bowl"]:
        o = OBJECTS[name]
        g = o.symmetry_elements(5, rng=1)
        q = np.broadcast_to(quat.random(rng=2), g.shape)
        rep = canonical_pose(name, quat.multiply(q, g))
        assert np.abs(np.abs(np.sum(rep * rep[0], axis=1)) - 1).max() < 1e-9


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(quaternions=np.ones((2, 3))), ValueError, "quaternions"),
    (dict(quaternions=[2.0, 0, 0, 0]), ValueError, "quaternions"),
    (dict(size=4), ValueError, "size"),
    (dict(backend="vulkan"), ValueError, "backend"),
    (dict(background="stars"), ValueError, "background"),
    (dict(occlusion=1.5), ValueError, "occlusion"),
    (dict(noise=-1.0), ValueError, "noise"),
    (dict(obj="teapot"), ValueError, "object"),
    (dict(settings="clean"), TypeError, "settings"),
])
def test_bad_input_raises(kwargs, exc, match):
    args = dict(obj="mug", quaternions=[1.0, 0, 0, 0], size=16, backend="numpy")
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        render(args.pop("obj"), args.pop("quaternions"), **args)


def test_auto_backend_resolves():
    assert resolve_backend("auto") in ("gl", "numpy")
    assert resolve_backend("numpy") == "numpy"


def test_auto_falls_back_to_numpy_without_opengl(monkeypatch, caplog):
    from orienttrack.data import renderer_gl

    def broken():
        raise RuntimeError("OpenGL rendering unavailable: no EGL")

    monkeypatch.setattr(renderer_gl, "get_renderer", broken)
    with caplog.at_level("INFO", logger="orienttrack.data.render"):
        assert resolve_backend("auto") == "numpy"
    assert "numpy rasteriser" in caplog.text
    assert not any(r.levelname == "WARNING" for r in caplog.records)
    with pytest.raises(RuntimeError, match="backend='gl'"):
        resolve_backend("gl")
    im = render("mug", quat.identity(), size=16, clean=True)  # auto still renders
    assert im.shape == (16, 16, 3)
