import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orienttrack import quaternion as quat
from orienttrack import symmetry as sym

PHI = (1 + np.sqrt(5)) / 2

GROUPS = {
    "C1": (sym.trivial, 1),
    "C3": (lambda: sym.cyclic(3), 3),
    "C6y": (lambda: sym.cyclic(6, axis=(0, 1, 0)), 6),
    "D1": (lambda: sym.dihedral(1), 2),
    "D2": (lambda: sym.dihedral(2), 4),
    "D5": (lambda: sym.dihedral(5, axis=(1, 1, 0), flip_axis=(0, 0, 1)), 10),
    "T": (sym.tetrahedral, 12),
    "O": (sym.octahedral, 24),
    "I": (sym.icosahedral, 60),
}


def contains(elements, q, tol=1e-9):
    return np.max(np.abs(np.asarray(q) @ elements.T), axis=-1) > 1 - tol


def maps_point_set_to_itself(group, points):
    rotated = quat.rotate_vectors(group.elements[:, None, :], points[None, :, :])
    d = np.linalg.norm(rotated[:, :, None, :] - points[None, None, :, :], axis=-1)
    return np.max(np.min(d, axis=-1)) < 1e-9


# ------------------------------------------------------------------ groups


@pytest.mark.parametrize("key", sorted(GROUPS))
def test_group_axioms(key):
    make, order = GROUPS[key]
    g = make()
    e = g.elements
    assert g.order == order and len(g) == order and e.shape == (order, 4)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-14)
    np.testing.assert_array_equal(e[0], [1, 0, 0, 0])
    np.testing.assert_allclose(quat.canonical(e), e, atol=1e-15)
    # Closure and inverses.
    prod = quat.multiply(e[:, None, :], e[None, :, :])
    assert np.all(contains(e, prod))
    assert np.all(contains(e, quat.conjugate(e)))
    # Distinct rotations.
    absdot = np.abs(e @ e.T)
    np.fill_diagonal(absdot, 0)
    assert np.all(absdot < 1 - 1e-9)
    with pytest.raises(AttributeError):
        g.name = "x"
    with pytest.raises(ValueError):
        e[0, 0] = 0.0


def test_order_is_deterministic_and_input_order_free():
    g = sym.octahedral()
    shuffled = np.random.default_rng(0).permutation(g.elements)
    g2 = sym.FiniteSymmetry(-shuffled)
    np.testing.assert_allclose(g2.elements, g.elements, atol=1e-15)
    assert g2 == g and hash(g2) == hash(g)
    assert sym.tetrahedral() != g
    assert sym.cyclic(4) != sym.cyclic(4, axis=(1, 0, 0))


@pytest.mark.parametrize("n", [1, 2, 5, 12])
@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 2, -2)])
def test_cyclic_elements_closed_form(n, axis):
    g = sym.cyclic(n, axis=axis)
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    for k in range(n):
        half = np.pi * k / n
        expected = np.concatenate([[np.cos(half)], np.sin(half) * u])
        assert contains(g.elements, expected)
    # Every element fixes the axis.
    np.testing.assert_allclose(quat.rotate_vectors(g.elements, u), np.broadcast_to(u, (n, 3)), atol=1e-12)


def test_dihedral_structure():
    g = sym.dihedral(4)
    e = g.elements
    # n rotations fix the axis, n flip it.
    z = quat.rotate_vectors(e, [0, 0, 1])[:, 2]
    assert np.sum(np.isclose(z, 1)) == 4 and np.sum(np.isclose(z, -1)) == 4
    # A box (D2 in this orientation) maps its corner set to itself.
    box = np.array(list(itertools.product([-1, 1], [-2, 2], [-3, 3])), float)
    assert maps_point_set_to_itself(sym.dihedral(2), box)
    with pytest.raises(ValueError, match="flip_axis must be perpendicular to axis"):
        sym.dihedral(3, axis=(0, 0, 1), flip_axis=(1, 0, 1))


def test_tetrahedral_maps_tetrahedron_to_itself():
    tet = np.array([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)], float)
    assert maps_point_set_to_itself(sym.tetrahedral(), tet)
    assert not maps_point_set_to_itself(sym.octahedral(), tet)


def test_octahedral_maps_cube_to_itself():
    cube = np.array(list(itertools.product([-1, 1], repeat=3)), float)
    assert maps_point_set_to_itself(sym.octahedral(), cube)
    # And it is all of them: brute force over the 48 signed permutation matrices,
    # keeping those of determinant +1.
    mats = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product([-1, 1], repeat=3):
            m = np.zeros((3, 3))
            m[range(3), perm] = signs
            if np.linalg.det(m) > 0:
                mats.append(m)
    ref = quat.from_matrix(np.array(mats))
    assert len(ref) == 24 and np.all(contains(sym.octahedral().elements, ref))


def test_icosahedral_maps_icosahedron_to_itself():
    base = []
    for s1, s2 in itertools.product([-1, 1], repeat=2):
        v = np.array([0.0, s1, s2 * PHI])
        base += [np.roll(v, k) for k in range(3)]
    ico = np.array(base)
    g = sym.icosahedral()
    assert maps_point_set_to_itself(g, ico)
    # 12 vertices, 20 faces, 30 edges: 6 five-fold, 10 three-fold, 15 two-fold axes.
    angles = np.degrees(2 * np.arccos(np.clip(np.abs(g.elements[:, 0]), 0, 1)))
    counts = {a: int(np.sum(np.isclose(angles, a))) for a in (0, 72, 144, 120, 180)}
    assert counts == {0: 1, 72: 12, 144: 12, 120: 20, 180: 15}
    # The mirror image is not a symmetry of this icosahedron.
    mirror = ico[:, [1, 0, 2]]
    assert not maps_point_set_to_itself(g, mirror)


@pytest.mark.parametrize("elements, match", [
    ([[1, 0, 0, 0], [np.cos(0.5), 0, 0, np.sin(0.5)]], "elements are not closed under multiplication"),
    ([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "elements do not contain the identity"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, -1, 0, 0]], "elements contain the same rotation more than once"),
    ([[1, 0, 0, 0], [1, 1, 0, 0]], "elements must be unit quaternions"),
    ([[1, 0, 0]], r"elements must have shape \(\.\.\., 4\)"),
])
def test_finite_symmetry_validation(elements, match):
    with pytest.raises(ValueError, match=match):
        sym.FiniteSymmetry(np.asarray(elements, float))


def test_constructor_argument_errors():
    with pytest.raises(ValueError, match="n must be a positive integer"):
        sym.cyclic(0)
    with pytest.raises(TypeError, match="n must be a positive integer"):
        sym.dihedral(2.5)
    with pytest.raises(ValueError, match="axis must be a non-zero 3-vector"):
        sym.cyclic(3, axis=(0, 0, 0))
    with pytest.raises(ValueError, match=r"axis must have shape \(\.\.\., 3\)"):
        sym.cyclic(3, axis=(0, 1))
    with pytest.raises(TypeError, match="name must be a string or None"):
        sym.FiniteSymmetry(quat.identity((1,)), name=3)
    with pytest.raises(TypeError, match="flip must be a bool"):
        sym.ContinuousSymmetry(flip="yes")


def test_continuous_discretize():
    c = sym.ContinuousSymmetry(axis=(0, 2, 0))
    np.testing.assert_allclose(c.axis, [0, 1, 0])
    assert c.discretize(8) == sym.cyclic(8, axis=(0, 1, 0))
    cf = sym.ContinuousSymmetry(axis=(0, 0, 1), flip=True)
    d = cf.discretize(6)
    assert d.order == 12
    assert cf.discretize(6, flip_axis=(1, 0, 0)) == sym.dihedral(6)
    with pytest.raises(ValueError, match="flip_axis is only meaningful"):
        c.discretize(4, flip_axis=(1, 0, 0))
    with pytest.raises(ValueError, match="flip_axis must be perpendicular"):
        cf.discretize(4, flip_axis=(0, 1, 1))


# ------------------------------------------------------------------ symmetric_angle

FINITE = [sym.trivial(), sym.cyclic(4), sym.dihedral(3), sym.tetrahedral(), sym.octahedral(), sym.icosahedral()]


@pytest.mark.parametrize("group", FINITE, ids=lambda g: g.name)
def test_symmetric_angle_finite_properties(group):
    rng = np.random.default_rng(1)
    e = quat.random(200, rng=rng)
    t = quat.random(200, rng=rng)
    a = sym.symmetric_angle(e, t, group)
    assert a.shape == (200,)
    # Brute force over the group.
    tg = quat.multiply(t[:, None, :], group.elements[None, :, :])
    ref = quat.angle(e[:, None, :], tg).min(axis=1)
    np.testing.assert_allclose(a, ref, atol=1e-12)
    # Symmetric in its arguments, never more than the plain angle, zero on the orbit.
    np.testing.assert_allclose(sym.symmetric_angle(t, e, group), a, atol=1e-12)
    assert np.all(a <= quat.angle(e, t) + 1e-12)
    for g in group.elements[:: max(1, group.order // 5)]:
        assert np.all(sym.symmetric_angle(quat.multiply(t, g), t, group) < 1e-7)
    # Sign of either argument does not matter.
    np.testing.assert_allclose(sym.symmetric_angle(-e, t, group), a, atol=1e-12)


def test_symmetric_angle_bounds_and_small_angles():
    # The largest symmetric error for the octahedral group is well below pi.
    e = quat.random(20000, rng=2)
    a = sym.symmetric_angle(e, quat.identity(), sym.octahedral())
    assert a.max() < np.radians(62.81)  # covering radius of the 24 cube rotations
    # Accurate near zero (no arccos cancellation).
    small = quat.from_axis_angle([0.3, -0.2, 0.9], 1e-9)
    assert sym.symmetric_angle(small, quat.identity(), sym.octahedral()) == pytest.approx(1e-9, rel=1e-6)


def test_symmetric_angle_broadcasting_and_none():
    e = quat.random((3, 1), rng=0)
    t = quat.random(5, rng=1)
    a = sym.symmetric_angle(e, t, None)
    assert a.shape == (3, 5)
    np.testing.assert_allclose(a, quat.angle(e, t), atol=1e-12)
    a = sym.symmetric_angle(e, t, sym.ContinuousSymmetry())
    assert a.shape == (3, 5)
    assert np.ndim(sym.symmetric_angle(e[0, 0], t[0], sym.cyclic(2))) == 0
    with pytest.raises(ValueError, match="do not broadcast"):
        sym.symmetric_angle(quat.random(3, rng=0), quat.random(4, rng=0), None)
    with pytest.raises(TypeError, match="symmetry must be a FiniteSymmetry"):
        sym.symmetric_angle(e, t, "C2")
    with pytest.raises(ValueError, match="estimate must be unit quaternions"):
        sym.symmetric_angle([1, 1, 0, 0], t, None)


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, -1, 0.5)])
def test_continuous_symmetric_angle_equals_min_over_twist(axis):
    # The paper's axis angle equals the minimum rotation angle over all symmetric
    # equivalents truth ⊗ rot(axis, phi) (swing-twist decomposition).
    rng = np.random.default_rng(3)
    e = quat.random(40, rng=rng)
    t = quat.random(40, rng=rng)
    c = sym.ContinuousSymmetry(axis)
    a = sym.symmetric_angle(e, t, c)
    phi = np.linspace(0, 2 * np.pi, 4001)
    twist = quat.from_axis_angle(np.broadcast_to(np.asarray(axis, float), (phi.size, 3)), phi)
    brute = quat.angle(e[:, None, :], quat.multiply(t[:, None, :], twist[None])).min(axis=1)
    # Sweep step 2 pi / 4000: the brute-force minimum is above the exact one by a second
    # order amount.
    assert np.all(brute >= a - 1e-12)
    np.testing.assert_allclose(brute, a, atol=1e-5)
    # Axis-angle form of the paper.
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    x, xh = quat.rotate_vectors(t, u), quat.rotate_vectors(e, u)
    np.testing.assert_allclose(a, np.arccos(np.clip(np.sum(x * xh, -1), -1, 1)), atol=1e-7)
    # Symmetric in its arguments as well.
    np.testing.assert_allclose(sym.symmetric_angle(t, e, c), a, atol=1e-12)


def test_continuous_flip_equals_min_over_dihedral_sweep():
    rng = np.random.default_rng(4)
    e = quat.random(40, rng=rng)
    t = quat.random(40, rng=rng)
    c = sym.ContinuousSymmetry((0, 0, 1), flip=True)
    a = sym.symmetric_angle(e, t, c)
    assert np.all(a <= np.pi / 2 + 1e-12)
    d = sym.dihedral(2000)
    brute = sym.symmetric_angle(e, t, d)
    assert np.all(brute >= a - 1e-12)
    np.testing.assert_allclose(brute, a, atol=1e-5)
    plain = sym.symmetric_angle(e, t, sym.ContinuousSymmetry((0, 0, 1)))
    np.testing.assert_allclose(a, np.minimum(plain, np.pi - plain), atol=1e-12)


def test_continuous_symmetric_angle_zero_on_orbit():
    t = quat.random(10, rng=5)
    twist = quat.from_axis_angle([0, 0, 1], np.linspace(0, 6, 10))
    c = sym.ContinuousSymmetry()
    assert np.all(sym.symmetric_angle(quat.multiply(t, twist), t, c) < 1e-7)
    flipped = quat.multiply(quat.multiply(t, twist), [0, np.cos(0.4), np.sin(0.4), 0])
    assert np.all(sym.symmetric_angle(flipped, t, sym.ContinuousSymmetry(flip=True)) < 1e-7)
    assert np.all(sym.symmetric_angle(flipped, t, c) > np.pi - 1e-7)


unit4 = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-2
)


@settings(max_examples=50, deadline=None)
@given(unit4, unit4, st.sampled_from(range(len(FINITE))))
def test_symmetric_angle_triangle_inequality(a, b, gi):
    # d_G(e, t) <= d(e, t ⊗ g) for all g, and d_G is a metric on the quotient.
    group = FINITE[gi]
    e = np.asarray(a) / np.linalg.norm(a)
    t = np.asarray(b) / np.linalg.norm(b)
    m = quat.random(1, rng=0)[0]
    d_et = sym.symmetric_angle(e, t, group)
    d_em = sym.symmetric_angle(e, m, group)
    d_mt = sym.symmetric_angle(m, t, group)
    assert d_et <= d_em + d_mt + 1e-9
    assert 0 <= d_et <= np.pi + 1e-12


# ------------------------------------------------------------------ canonicalize


@pytest.mark.parametrize("group", FINITE[1:], ids=lambda g: g.name)
def test_canonicalize_finite(group):
    q = quat.random(100, rng=6)
    c = sym.canonicalize(q, group)
    assert c.shape == q.shape
    assert np.all(sym.symmetric_angle(c, q, group) < 1e-7)
    for g in group.elements[:: max(1, group.order // 4)]:
        np.testing.assert_allclose(sym.canonicalize(quat.multiply(q, g), group), c, atol=1e-9)
    # It is the orbit element nearest the identity.
    orbit = quat.multiply(q[:, None, :], group.elements[None])
    best = quat.angle(orbit, quat.identity()).min(axis=1)
    np.testing.assert_allclose(quat.angle(c, quat.identity()), best, atol=1e-9)


@pytest.mark.parametrize("flip", [False, True])
def test_canonicalize_continuous(flip):
    c = sym.ContinuousSymmetry((1, 2, 3), flip=flip)
    q = quat.random(50, rng=7)
    rep = sym.canonicalize(q, c)
    assert np.all(sym.symmetric_angle(rep, q, c) < 1e-7)
    moved = quat.multiply(q, c.discretize(7).elements[3])
    np.testing.assert_allclose(sym.canonicalize(moved, c), rep, atol=1e-9)
    # Nearest to identity over a fine discretisation.
    d = c.discretize(3000)
    ref = quat.angle(sym.canonicalize(q, d), quat.identity())
    got = quat.angle(rep, quat.identity())
    assert np.all(got <= ref + 1e-12)
    np.testing.assert_allclose(got, ref, atol=1e-5)


def test_canonicalize_none_is_canonical_sign():
    q = quat.random(5, rng=8)
    np.testing.assert_allclose(sym.canonicalize(-q, None), quat.canonical(q))


# ------------------------------------------------------------------ symmetrize


class _Rotated:
    """A minimal distribution: a point mass used only to record rotate() calls."""

    def __init__(self, q):
        self.q = np.asarray(q, float)

    def rotate(self, left=None, right=None):
        q = self.q
        if left is not None:
            q = quat.multiply(left, q)
        if right is not None:
            q = quat.multiply(q, right)
        return _Rotated(q)


def test_symmetrize_trivial_returns_input_and_rejects_continuous():
    d = _Rotated(quat.identity())
    assert sym.symmetrize(d, None) is d
    assert sym.symmetrize(d, sym.trivial()) is d
    with pytest.raises(TypeError, match="continuous symmetry can be symmetrised only approximately"):
        sym.symmetrize(d, sym.ContinuousSymmetry())
    with pytest.raises(TypeError, match=r"distribution must provide rotate\(right=\.\.\.\)"):
        sym.symmetrize(object(), sym.cyclic(2))


def test_symmetrize_mixture_of_rotated_copies():
    mixture = pytest.importorskip("orienttrack.distributions.mixture")
    iso = pytest.importorskip("orienttrack.distributions.bingham")
    mode = quat.from_axis_angle([1, 0, 0], 0.3)
    base = iso.IsotropicBingham(mode, 20.0)
    group = sym.dihedral(2)
    m = sym.symmetrize(base, group)
    assert isinstance(m, mixture.Mixture)
    q = quat.random(200, rng=9)
    ref = np.mean([base.prob(quat.multiply(q, quat.conjugate(g))) for g in group.elements], axis=0)
    np.testing.assert_allclose(m.prob(q), ref, rtol=1e-10)
    for g in group.elements:
        np.testing.assert_allclose(m.prob(quat.multiply(q, g)), m.prob(q), rtol=1e-10)
