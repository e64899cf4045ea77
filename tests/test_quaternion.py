"""Tests of orienttrack.quaternion against scipy, gtsam and closed forms."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from orienttrack import quaternion as Q

finite = st.floats(-10, 10, allow_nan=False)
vec4 = arrays(np.float64, 4, elements=finite).filter(lambda v: np.linalg.norm(v) > 1e-3)
vec3 = arrays(np.float64, 3, elements=st.floats(-3, 3)).filter(lambda v: np.linalg.norm(v) > 1e-6)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_multiply_matches_scipy_composition():
    p, q = Q.random(50, rng=0), Q.random(50, rng=1)
    ours = Q.to_matrix(Q.multiply(p, q))
    ref = (Q.to_scipy(p) * Q.to_scipy(q)).as_matrix()
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_hamilton_units():
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_allclose(Q.multiply(i, j), k)
    np.testing.assert_allclose(Q.multiply(j, i), -k)


def test_to_matrix_matches_scipy_and_roundtrip():
    q = Q.random((3, 7), rng=2)
    R = Q.to_matrix(q)
    np.testing.assert_allclose(R.reshape(-1, 3, 3), Q.to_scipy(q).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(Q.from_matrix(R), Q.canonical(q), atol=1e-12)


def test_from_matrix_rejects_non_rotation():
    with pytest.raises(ValueError, match="rotation matrix"):
        Q.from_matrix(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        Q.from_matrix(np.eye(4))


def test_scipy_roundtrip_and_order():
    r = Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
    q = Q.from_scipy(r)
    xyzw = r.as_quat()
    np.testing.assert_allclose(np.abs(q), np.abs(np.r_[xyzw[3], xyzw[:3]]))
    np.testing.assert_allclose(Q.to_scipy(q).as_matrix(), r.as_matrix(), atol=1e-12)
    # a scipy Rotation is accepted wherever a rotation is an argument
    np.testing.assert_allclose(Q.angle(r, q), 0.0, atol=1e-7)


def test_gtsam_roundtrip():
    gtsam = pytest.importorskip("gtsam")
    q = Q.random(5, rng=3)
    rots = Q.to_gtsam(q)
    for qi, r in zip(q, rots):
        np.testing.assert_allclose(r.matrix(), Q.to_matrix(qi), atol=1e-12)
        gq = r.toQuaternion()
        np.testing.assert_allclose(Q.canonical(np.array([gq.w(), gq.x(), gq.y(), gq.z()])), Q.canonical(qi), atol=1e-12)
    np.testing.assert_allclose(Q.from_gtsam(rots), Q.canonical(q), atol=1e-12)
    np.testing.assert_allclose(Q.from_gtsam(gtsam.Rot3.Quaternion(*q[0])), Q.canonical(q[0]), atol=1e-12)


@given(vec3)
def test_rotvec_roundtrip_matches_scipy(v):
    if np.linalg.norm(v) >= np.pi:
        v = v / np.linalg.norm(v) * (np.pi - 1e-3)
    q = Q.from_rotvec(v)
    np.testing.assert_allclose(Q.to_rotvec(q), v, atol=1e-9)
    np.testing.assert_allclose(Q.to_matrix(q), Rotation.from_rotvec(v).as_matrix(), atol=1e-12)


def test_rotvec_tiny_angles():
    v = np.array([1e-12, -2e-12, 3e-13])
    np.testing.assert_allclose(Q.to_rotvec(Q.from_rotvec(v)), v, rtol=1e-9)


def test_axis_angle():
    q = Q.from_axis_angle([0, 0, 2.0], np.pi / 3)
    np.testing.assert_allclose(q, [np.cos(np.pi / 6), 0, 0, np.sin(np.pi / 6)])
    axis, ang = Q.to_axis_angle(q)
    np.testing.assert_allclose(axis, [0, 0, 1])
    np.testing.assert_allclose(ang, np.pi / 3)
    axis, ang = Q.to_axis_angle(Q.identity())
    assert ang == 0 and np.allclose(axis, [1, 0, 0])


@given(vec4, vec4)
def test_angle_sign_invariant_and_matches_scipy(a, b):
    p, q = unit(a), unit(b)
    ref = (Q.to_scipy(p).inv() * Q.to_scipy(q)).magnitude()
    np.testing.assert_allclose(Q.angle(p, q), ref, atol=1e-7)
    np.testing.assert_allclose(Q.angle(-p, q), Q.angle(p, q), atol=1e-12)
    assert 0 <= Q.angle(p, q) <= np.pi + 1e-12


@given(vec4)
def test_canonical_is_sign_invariant(a):
    q = unit(a)
    np.testing.assert_array_equal(Q.canonical(q), Q.canonical(-q))
    assert Q.canonical(q)[np.argmax(Q.canonical(q) != 0)] > 0


def test_canonical_ties():
    np.testing.assert_array_equal(Q.canonical([0.0, -1.0, 0.0, 0.0]), [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(Q.canonical([0.0, 0.0, -0.6, 0.8]), [0.0, 0.0, 0.6, -0.8])


def test_rotate_vectors_matches_product():
    q = Q.random(10, rng=4)
    v = np.random.default_rng(5).standard_normal((10, 3))
    pure = np.concatenate([np.zeros((10, 1)), v], axis=-1)
    ref = Q.hamilton_product(Q.hamilton_product(q, pure), Q.conjugate(q))[..., 1:]
    np.testing.assert_allclose(Q.rotate_vectors(q, v), ref, atol=1e-12)


def test_left_right_matrices():
    p, q = Q.random(6, rng=6), Q.random(6, rng=7)
    pq = Q.multiply(p, q)
    np.testing.assert_allclose(np.einsum("...ij,...j", Q.left_matrix(p), q), pq, atol=1e-12)
    np.testing.assert_allclose(np.einsum("...ij,...j", Q.right_matrix(q), p), pq, atol=1e-12)
    # one quaternion takes a float path: the same matrices as the batch
    for i in range(6):
        np.testing.assert_array_equal(Q.left_matrix(p[i]), Q.left_matrix(p[i:i + 1])[0])
        np.testing.assert_array_equal(Q.right_matrix(q[i]), Q.right_matrix(q[i:i + 1])[0])


def test_random_is_uniform_and_seeded():
    q = Q.random(20000, rng=8)
    np.testing.assert_array_equal(q, Q.random(20000, rng=8))
    assert Q.random().shape == (4,)
    # second moments of a uniform rotation: E[q q^T] = I/4 (CLT tolerance, ~6 sigma)
    S = q.T @ q / len(q)
    assert np.max(np.abs(S - np.eye(4) / 4)) < 6 * np.sqrt(1 / 12 / len(q))
    # rotation angle of a uniform rotation has density (1 - cos t)/pi
    t = Q.angle(q, Q.identity())
    np.testing.assert_allclose(np.mean(t), np.pi / 2 + 2 / np.pi, atol=0.02)


def test_average_is_sign_invariant_and_weighted():
    base = Q.from_axis_angle([1, 2, 3], 0.7)
    noise = Q.from_rotvec(0.05 * np.random.default_rng(9).standard_normal((200, 3)))
    pts = Q.multiply(base, noise)
    pts[::2] *= -1
    assert Q.angle(Q.average(pts), base) < 0.02
    w = np.zeros(200)
    w[3] = 1.0
    np.testing.assert_allclose(Q.average(pts, w), Q.canonical(pts[3]), atol=1e-12)
    with pytest.raises(ValueError, match="weights"):
        Q.average(pts, -np.ones(200))


def test_slerp():
    p = Q.identity()
    q = Q.from_axis_angle([0, 1, 0], 1.0)
    mid = Q.slerp(p, -q, 0.5)
    np.testing.assert_allclose(mid, Q.from_axis_angle([0, 1, 0], 0.5), atol=1e-12)
    ends = Q.slerp(p, q, np.array([0.0, 1.0]))
    np.testing.assert_allclose(ends, np.stack([p, q]), atol=1e-12)
    np.testing.assert_allclose(Q.slerp(q, q, 0.3), q, atol=1e-12)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.array([1.0, 0, 0]), r"\(\.\.\., 4\)"),
        (np.array([np.nan, 0, 0, 1]), "finite"),
        (np.array([2.0, 0, 0, 0]), "unit quaternions"),
        ("abc", "numeric"),
    ],
)
def test_bad_input_raises(bad, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Q.multiply(bad, Q.identity())


def test_normalize_errors_and_values():
    np.testing.assert_allclose(Q.normalize([2.0, 0, 0, 0]), [1, 0, 0, 0])
    with pytest.raises(ValueError, match="zero-norm"):
        Q.normalize(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        Q.normalize([np.inf, 0, 0, 0])


def test_rng_type_checked():
    with pytest.raises(TypeError, match="rng"):
        Q.random(3, rng="seed")


# ------------------------------------------------------------- input gaps
_ENTRY_POINTS = {
    "as_quaternion": lambda q: Q.as_quaternion(q),
    "normalize": lambda q: Q.normalize(q),
    "multiply": lambda q: Q.multiply(q, Q.identity()),
    "multiply (second)": lambda q: Q.multiply(Q.identity(), q),
    "conjugate": lambda q: Q.conjugate(q),
    "canonical": lambda q: Q.canonical(q),
    "angle": lambda q: Q.angle(q, Q.identity()),
    "to_matrix": lambda q: Q.to_matrix(q),
    "to_rotvec": lambda q: Q.to_rotvec(q),
    "to_axis_angle": lambda q: Q.to_axis_angle(q),
    "rotate_vectors": lambda q: Q.rotate_vectors(q, [1.0, 0.0, 0.0]),
    "left_matrix": lambda q: Q.left_matrix(q),
    "right_matrix": lambda q: Q.right_matrix(q),
    "to_scipy": lambda q: Q.to_scipy(q),
    "average": lambda q: Q.average(np.stack([q, q])),
    "slerp": lambda q: Q.slerp(q, Q.identity(), 0.5),
    "from_rotvec": lambda q: Q.from_rotvec(q[1:]),
    "exp": lambda q: Q.exp(q[1:]),
    "from_matrix": lambda q: Q.from_matrix(np.eye(3).astype(q.dtype)),
    "from_axis_angle": lambda q: Q.from_axis_angle(np.array([1, 0, 0]).astype(q.dtype), 0.5),
    "from_axis_angle (angle)": lambda q: Q.from_axis_angle([1.0, 0.0, 0.0], q[:1]),
    "slerp (t)": lambda q: Q.slerp(Q.identity(), Q.identity(), q[:1]),
    "average (weights)": lambda q: Q.average(Q.identity((2,)), q[:2]),
}


@pytest.mark.parametrize("name", sorted(_ENTRY_POINTS))
@pytest.mark.parametrize("dtype", [complex, bool, object, str])
def test_non_real_input_is_refused_not_truncated(name, dtype):
    # numpy would silently drop the imaginary part (or read True as 1.0)
    q = np.array([1.0, 0.0, 0.0, 0.0]).astype(dtype)
    with pytest.raises(TypeError, match="must be a numeric array"):
        _ENTRY_POINTS[name](q)


def test_random_sizes_are_validated():
    assert Q.random(0, rng=1).shape == (0, 4)
    assert Q.random((2, 3), rng=1).shape == (2, 3, 4)
    assert Q.random(np.int64(2), rng=1).shape == (2, 4)
    for bad in [1.5, "3", True, [1.5], 2 + 0j]:
        with pytest.raises(TypeError, match=r"n(\[0\])? must be"):
            Q.random(bad)
    with pytest.raises(ValueError, match="n must be an integer >= 0, got -1"):
        Q.random(-1)
    with pytest.raises(ValueError, match=r"n\[1\] must be an integer >= 0"):
        Q.random((2, -1))


def test_average_of_nothing_is_refused():
    with pytest.raises(ValueError, match="at least one rotation"):
        Q.average(np.zeros((0, 4)))
    with pytest.raises(ValueError, match="weights must have shape"):
        Q.average(Q.random(3, rng=1), weights=np.ones(2))
    # weights whose sum overflows still average correctly
    q = Q.random(2, rng=2)
    np.testing.assert_allclose(Q.average(q, [1e308, 1e308]), Q.average(q), atol=1e-12)


def test_normalize_does_not_overflow_or_underflow():
    np.testing.assert_allclose(Q.normalize([1e300, 1e300, 0, 0]), [2**-0.5, 2**-0.5, 0, 0], rtol=1e-15)
    np.testing.assert_allclose(Q.normalize([0, -1e-310, 0, 0]), [0, -1, 0, 0])
    with pytest.raises(ValueError, match="zero-norm"):
        Q.normalize([0.0, 0.0, 0.0, 0.0])


def test_as_quaternion_is_idempotent():
    q = Q.normalize(np.random.default_rng(4).normal(size=(2000, 4)))
    once = Q.as_quaternion(q)
    assert Q.as_quaternion(once).tobytes() == once.tobytes()
    assert Q.canonical(Q.canonical(q)).tobytes() == Q.canonical(q).tobytes()


def test_huge_axes_and_rotation_vectors():
    np.testing.assert_allclose(Q.from_axis_angle([1e308, 0, 0], np.pi), [0, 1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(Q.from_axis_angle([0, 1e-320, 0], np.pi), [0, 0, 1, 0], atol=1e-15)
    with pytest.raises(ValueError, match="rotvec must have a finite norm"):
        Q.from_rotvec([1e308, 1e308, 0])  # was NaN
