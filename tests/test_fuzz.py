"""Fuzzing the public API with bad input.

Every public constructor and method below gets, for one argument at a time, values of the
wrong shape, of a wrong dtype (complex, object, bool, str), NaN/inf, empty and huge values.
Each call must either raise a ``ValueError``/``TypeError`` whose message names that argument,
or return a finite result (NaN never; ``-inf`` only for log densities, where it means a
density of zero). Any other exception (a numpy-internal ``IndexError``, a
``ZeroDivisionError``, ``LinAlgError``, ...) fails the test.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import orienttrack.quaternion as Q
from orienttrack import metrics
from orienttrack.distributions import (
    Bingham,
    GridHistogram,
    IsotropicBingham,
    Mixture,
    Particles,
    Uniform,
)
from orienttrack.filters import BinghamFilter, HistogramFilter, ParticleFilter
from orienttrack.grids import Grid, healpix_so3_grid, so3_grid
from orienttrack.symmetry import cyclic, symmetric_angle

_I = np.array([1.0, 0.0, 0.0, 0.0])
_Q3 = Q.random(3, rng=0)

# ------------------------------------------------------------------ value pools
#: Values for an argument that takes rotations of shape (..., 4).
QUATERNIONS = {
    "complex": _Q3.astype(complex),
    "complex scalar-imag": _Q3 + 1e-3j,
    "bool": np.array([True, False, False, False]),
    "object": np.array(_I, dtype=object),
    "str": "abc",
    "str list": ["1", "0", "0", "0"],
    "None": None,
    "dict": {},
    "nan": np.array([np.nan, 0.0, 0.0, 0.0]),
    "inf": np.array([np.inf, 0.0, 0.0, 0.0]),
    "huge": np.full(4, 1e308),
    "tiny": np.full(4, 1e-308),
    "not unit": np.array([2.0, 0.0, 0.0, 0.0]),
    "zero": np.zeros(4),
    "shape (3,)": np.ones(3),
    "shape (2, 3)": np.ones((2, 3)),
    "scalar": 1.0,
    "ragged": [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0]],
    "empty (0,)": np.zeros(0),
}
#: Valid rotations: results must be finite.
GOOD_QUATERNIONS = {
    "one": _I,
    "batch": _Q3,
    "negative": -_Q3,
    "2-d batch": Q.random((2, 2), rng=1),
    "near unit": _Q3 * (1 + 1e-8),
}
#: Values for a real-number argument (a concentration, a bandwidth, a weight...).
REALS = {
    "negative": -1.0,
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "str": "5",
    "bool": True,
    "None": None,
    "complex": 1j,
    "list": [1.0, 2.0],
    "array": np.ones(2),
}
#: Values for a count or a level.
INTS = {
    "negative": -1,
    "float": 1.5,
    "str": "3",
    "bool": True,
    "complex": 2 + 0j,
    "list": [2],
    "nan": math.nan,
}
#: Values for an argument that takes a weight vector of shape (n,).
WEIGHTS = {
    "complex": np.ones(3, dtype=complex),
    "bool": np.ones(3, dtype=bool),
    "object": np.ones(3, dtype=object),
    "str": ["a", "b", "c"],
    "nan": np.array([1.0, np.nan, 1.0]),
    "inf": np.array([1.0, np.inf, 1.0]),
    "negative": np.array([1.0, -1.0, 1.0]),
    "zeros": np.zeros(3),
    "wrong length": np.ones(4),
    "2-d": np.ones((3, 1)),
    "empty": np.zeros(0),
    "None-filled": [None, None, None],
}
#: Values where a Distribution is expected.
NOT_DISTRIBUTIONS = {"array": _I, "str": "uniform", "None": None, "number": 3.0, "class": Uniform}

_SETTINGS = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _finite(out, log=False):
    """Assert ``out`` (arrays, numbers, distributions, tuples of them) holds no NaN and no inf."""
    if isinstance(out, (tuple, list)):
        for o in out:
            _finite(o, log)
        return
    if hasattr(out, "mode") and hasattr(out, "log_prob"):
        _finite(out.mode())
        return
    if out is None or isinstance(out, (str, bool)):
        return
    arr = np.asarray(out)
    if arr.dtype.kind in "fc":
        assert not np.any(np.isnan(arr)), f"NaN in result {arr}"
        bad = np.isinf(arr) & ~((arr < 0) if log else np.zeros_like(arr, bool))
        assert not np.any(bad), f"inf in result {arr}"


def _check(call, value, names, log=False):
    """``call(value)`` raises ValueError/TypeError naming one of ``names``, or returns finite values."""
    try:
        out = call(value)
    except (ValueError, TypeError) as exc:
        message = str(exc)
        assert any(re.search(rf"(?<![\w.]){re.escape(n)}(?!\w)", message) for n in names), \
            f"{type(exc).__name__} does not name {names}: {message!r}"
        return None
    _finite(out, log)
    return out


def _pool(*pools):
    merged = {}
    for p in pools:
        merged.update(p)
    return st.sampled_from(sorted(merged.items(), key=lambda kv: kv[0]))


# ------------------------------------------------------------------ fixtures
_GRID = so3_grid(1)


def _distributions():
    ib = IsotropicBingham(Q.from_rotvec([0.2, -0.1, 0.3]), 30.0)
    return {
        "uniform": Uniform(),
        "bingham": Bingham(np.eye(4), [-8.0, -3.0, -1.0, 0.0]),
        "isotropic": ib,
        "mixture": Mixture([ib, Bingham(np.eye(4), [-2.0, -2.0, -1.0, 0.0])], [0.3, 0.7]),
        "histogram": GridHistogram.from_distribution(ib, _GRID),
        "particles": Particles(ib.sample(40, rng=2), bandwidth=50.0),
    }


DISTS = _distributions()
KINDS = sorted(DISTS)


# ------------------------------------------------------------ quaternion module
_Q_FUNCTIONS = {
    "as_quaternion": (lambda q: Q.as_quaternion(q), ("q",)),
    "normalize": (lambda q: Q.normalize(q), ("q",)),
    "multiply p": (lambda q: Q.multiply(q, _I), ("p",)),
    "multiply q": (lambda q: Q.multiply(_I, q), ("q",)),
    "conjugate": (lambda q: Q.conjugate(q), ("q",)),
    "canonical": (lambda q: Q.canonical(q), ("q",)),
    "dot": (lambda q: Q.dot(q, _I), ("p", "q")),
    "angle p": (lambda q: Q.angle(q, _I), ("p",)),
    "angle q": (lambda q: Q.angle(_I, q), ("q",)),
    "to_matrix": (lambda q: Q.to_matrix(q), ("q",)),
    "to_axis_angle": (lambda q: Q.to_axis_angle(q), ("q",)),
    "to_rotvec": (lambda q: Q.to_rotvec(q), ("q",)),
    "log": (lambda q: Q.log(q), ("q",)),
    "rotate_vectors": (lambda q: Q.rotate_vectors(q, [1.0, 2.0, 3.0]), ("q",)),
    "left_matrix": (lambda q: Q.left_matrix(q), ("p", "q")),
    "right_matrix": (lambda q: Q.right_matrix(q), ("q",)),
    "average": (lambda q: Q.average(np.stack([np.asarray(q)] * 2, axis=-2)) if isinstance(q, np.ndarray) else Q.average(q),
                ("q",)),
    "slerp p": (lambda q: Q.slerp(q, _I, 0.3), ("p",)),
    "slerp q": (lambda q: Q.slerp(_I, q, 0.3), ("q",)),
}


@pytest.mark.parametrize("name", sorted(_Q_FUNCTIONS))
@_SETTINGS
@given(case=_pool(QUATERNIONS, GOOD_QUATERNIONS))
def test_quaternion_functions(name, case):
    label, value = case
    call, names = _Q_FUNCTIONS[name]
    if name == "normalize" and label in ("not unit", "huge", "tiny"):
        np.testing.assert_allclose(np.linalg.norm(call(value), axis=-1), 1.0, rtol=1e-15)
        return
    out = _check(call, value, names)
    if label in GOOD_QUATERNIONS:
        assert out is not None, f"{name} refused valid rotations ({label})"


_VECTOR_FUNCTIONS = {
    "from_rotvec": (lambda v: Q.from_rotvec(v), ("rotvec",)),
    "exp": (lambda v: Q.exp(v), ("rotvec", "v")),
    "from_axis_angle axis": (lambda v: Q.from_axis_angle(v, 0.3), ("axis",)),
    "from_axis_angle angle": (lambda v: Q.from_axis_angle([0.0, 0.0, 1.0], v), ("angle",)),
    "from_matrix": (lambda v: Q.from_matrix(v), ("matrix",)),
    "rotate_vectors v": (lambda v: Q.rotate_vectors(_I, v), ("v",)),
    "slerp t": (lambda v: Q.slerp(_I, _Q3[0], v), ("t",)),
    "average weights": (lambda v: Q.average(_Q3, v), ("weights",)),
}
_VECTORS = {
    "complex": np.ones(3, dtype=complex),
    "bool": np.ones(3, dtype=bool),
    "object": np.ones(3, dtype=object),
    "str": "abc",
    "nan": np.array([np.nan, 0.0, 1.0]),
    "inf": np.array([np.inf, 0.0, 1.0]),
    "huge": np.full(3, 1e308),
    "wrong shape": np.ones(5),
    "empty": np.zeros(0),
    "None": None,
}


@pytest.mark.parametrize("name", sorted(_VECTOR_FUNCTIONS))
@_SETTINGS
@given(case=_pool(_VECTORS))
def test_vector_arguments(name, case):
    call, names = _VECTOR_FUNCTIONS[name]
    _check(call, case[1], names)


@_SETTINGS
@given(case=_pool(INTS, {"huge": 10**30, "tuple with float": (2, 1.5), "tuple negative": (2, -1)}))
def test_random_sizes(case):
    _check(lambda n: Q.random(n, rng=0), case[1], ("n",))


@_SETTINGS
@given(case=_pool({"str": "seed", "float": 1.5, "negative": -3, "bool": True, "list": [1], "array": np.ones(2)}))
def test_rng_arguments(case):
    _check(lambda r: Q.random(2, rng=r), case[1], ("rng",))
    _check(lambda r: DISTS["bingham"].sample(2, rng=r), case[1], ("rng",))


# ------------------------------------------------------------ distributions
@pytest.mark.parametrize("kind", KINDS)
@_SETTINGS
@given(case=_pool(QUATERNIONS, GOOD_QUATERNIONS))
def test_log_prob(kind, case):
    label, value = case
    d = DISTS[kind]
    out = _check(d.log_prob, value, ("q",), log=True)
    if label in GOOD_QUATERNIONS:
        assert out is not None and np.shape(out) == np.shape(value)[:-1]
    _check(d.prob, value, ("q",))


@pytest.mark.parametrize("kind", KINDS)
@_SETTINGS
@given(case=_pool(QUATERNIONS), side=st.sampled_from(["left", "right"]))
def test_rotate(kind, case, side):
    label, value = case
    if label in ("near unit",):
        return
    out = _check(lambda v: DISTS[kind].rotate(**{side: v}), value, (side,))
    assert out is None or label == "None", f"rotate accepted {label}"


@pytest.mark.parametrize("kind", KINDS)
@_SETTINGS
@given(case=_pool(INTS, {"huge": 10**30, "None": None}))
def test_sample_counts(kind, case):
    out = _check(lambda n: DISTS[kind].sample(n, rng=0), case[1], ("n",))
    assert out is None, f"sample accepted n={case[1]!r}"


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("op", ["compose", "multiply"])
@_SETTINGS
@given(case=_pool(NOT_DISTRIBUTIONS))
def test_products_with_non_distributions(kind, op, case):
    out = _check(lambda o: getattr(DISTS[kind], op)(o), case[1], ("other", "Distribution", "left"))
    assert out is None


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("other", KINDS)
def test_products_between_kinds_are_finite_or_refused(kind, other):
    for op in ("compose", "multiply"):
        try:
            out = getattr(DISTS[kind], op)(DISTS[other])
        except TypeError as exc:
            assert "not defined" in str(exc) or "Distribution" in str(exc), str(exc)
            continue
        _finite(out.log_prob(_Q3), log=True)


_CONSTRUCTORS = {
    "Bingham M": (lambda v: Bingham(v, [-1.0, -1.0, -1.0, 0.0]), ("M",), "matrix"),
    "Bingham Z": (lambda v: Bingham(np.eye(4), v), ("Z",), "vector4"),
    "IsotropicBingham mean": (lambda v: IsotropicBingham(v, 1.0), ("mean",), "quaternion"),
    "IsotropicBingham kappa": (lambda v: IsotropicBingham(_I, v), ("kappa",), "real"),
    "Mixture components": (lambda v: Mixture(v), ("components",), "components"),
    "Mixture weights": (lambda v: Mixture([Uniform()] * 3, v), ("weights",), "weights"),
    "GridHistogram grid": (lambda v: GridHistogram(v, np.ones(60)), ("grid",), "grid"),
    "GridHistogram values": (lambda v: GridHistogram(Grid(_Q3, "three", 0), v), ("values",), "weights"),
    "GridHistogram k": (lambda v: GridHistogram(_GRID, np.ones(len(_GRID)), k=v), ("k",), "int"),
    "Particles quats": (lambda v: Particles(v), ("quats",), "quaternion"),
    "Particles weights": (lambda v: Particles(_Q3, v), ("weights",), "weights"),
    "Particles bandwidth": (lambda v: Particles(_Q3, bandwidth=v), ("bandwidth",), "real"),
    "Grid vertices": (lambda v: Grid(v, "g", 0), ("vertices",), "quaternion"),
    "Grid name": (lambda v: Grid(_Q3, v, 0), ("name",), "name"),
    "Grid level": (lambda v: Grid(_Q3, "g", v), ("level",), "int"),
    "so3_grid level": (lambda v: so3_grid(v), ("level",), "int"),
    "healpix_so3_grid level": (lambda v: healpix_so3_grid(v), ("level",), "int"),
    "Bingham.fit samples": (lambda v: Bingham.fit(v), ("samples", "q"), "quaternion"),
    "Bingham.fit weights": (lambda v: Bingham.fit(_Q3, v), ("weights",), "weights"),
    "IsotropicBingham.fit samples": (lambda v: IsotropicBingham.fit(v), ("samples", "q"), "quaternion"),
}
_POOLS = {
    "matrix": {"complex": np.eye(4, dtype=complex), "bool": np.eye(4, dtype=bool), "str": "eye",
               "nan": np.full((4, 4), np.nan), "huge": np.full((4, 4), 1e308), "not orthogonal": np.ones((4, 4)),
               "shape": np.eye(3), "empty": np.zeros((0, 4)), "None": None},
    "vector4": {"complex": np.zeros(4, dtype=complex), "bool": np.zeros(4, dtype=bool), "str": "abcd",
                "nan": np.array([np.nan, 0, 0, 0]), "inf": np.array([-np.inf, 0, 0, 0]), "shape": np.zeros(3),
                "empty": np.zeros(0), "None": None, "object": np.zeros(4, dtype=object)},
    "quaternion": {k: v for k, v in QUATERNIONS.items() if k != "tiny"},
    "real": REALS,
    "int": {**INTS, "huge": 10**30, "None": None, "zero": 0},
    "weights": WEIGHTS,
    "components": {"empty": [], "not distributions": [1, 2], "str": "ab", "None": None, "mixed": [Uniform(), _I]},
    "grid": {"array": _Q3, "None": None, "str": "so3"},
    "name": {"empty": "", "None": None, "int": 3, "bytes": b"g"},
}


@pytest.mark.parametrize("name", sorted(_CONSTRUCTORS))
@_SETTINGS
@given(data=st.data())
def test_constructors(name, data):
    call, names, pool = _CONSTRUCTORS[name]
    label, value = data.draw(_pool(_POOLS[pool]))
    out = _check(call, value, names)
    # every value in these pools is invalid except the few documented to work
    documented = {("Particles bandwidth", "None"), ("IsotropicBingham mean", "None"), ("so3_grid level", "zero"),
                  ("healpix_so3_grid level", "zero"), ("Grid level", "huge"), ("Grid level", "negative"),
                  ("Grid level", "zero")}
    assert out is None or (name, label) in documented, f"{name} accepted {label}"


def test_empty_and_huge_batches_are_fine():
    for d in DISTS.values():
        assert d.log_prob(np.zeros((0, 4))).shape == (0,)
        assert d.sample(0).shape == (0, 4)
    big = Q.random(200_000, rng=3)
    for d in DISTS.values():
        _finite(d.log_prob(big), log=True)


# ------------------------------------------------------------ filters
_FILTER_ARGS = {
    "BinghamFilter": (BinghamFilter, {"spread": "real", "n_tracks": "int", "noise": "dist", "outlier_weight": "real",
                                      "frame": "name", "prior": "dist"}),
    "HistogramFilter": (HistogramFilter, {"k": "int", "tol": "real", "noise": "dist", "outlier_weight": "real",
                                          "frame": "name", "grid": "grid", "prior": "dist"}),
    "ParticleFilter": (ParticleFilter, {"n_particles": "int", "bandwidth": "real", "ess_threshold": "real",
                                        "roughening": "real", "resampler": "name", "noise": "dist",
                                        "outlier_weight": "real", "frame": "name", "rng": "rng", "prior": "dist"}),
}
_FILTER_BASE = {"BinghamFilter": {}, "HistogramFilter": {"grid": so3_grid(0)},
                "ParticleFilter": {"n_particles": 50, "rng": 0}}
_FILTER_POOLS = {**_POOLS, "dist": {k: v for k, v in NOT_DISTRIBUTIONS.items() if k != "None"},
                 "name": {"unknown": "nosuch", "int": 3, "list": ["body"], "array": np.array(["body", "world"]),
                          "bool": True},
                 "rng": {"str": "seed", "float": 1.5, "bool": True, "negative": -3, "list": [1]}}


@pytest.mark.parametrize("filt", sorted(_FILTER_ARGS))
@_SETTINGS
@given(data=st.data())
def test_filter_constructors(filt, data):
    cls, args = _FILTER_ARGS[filt]
    arg = data.draw(st.sampled_from(sorted(args)))
    label, value = data.draw(_pool(_FILTER_POOLS[args[arg]]))
    if args[arg] == "real" and arg == "spread" and label == "None":
        return
    if value is None and arg in ("n_tracks", "bandwidth", "outlier_weight", "grid", "rng"):
        return  # documented default
    if arg == "outlier_weight" and label == "bool":
        pass
    out = _check(lambda v: cls(**{**_FILTER_BASE[filt], arg: v}), value, (arg,))
    assert out is None, f"{filt}({arg}={value!r}) was accepted"


@pytest.mark.parametrize("filt", sorted(_FILTER_ARGS))
@pytest.mark.filterwarnings("ignore::orienttrack.distributions.bingham.AmbiguousModeWarning")  # a uniform belief
@_SETTINGS
@given(case=_pool(QUATERNIONS, {"good": _Q3[0]}))
def test_filter_steps(filt, case):
    label, value = case
    f = _FILTER_ARGS[filt][0](**_FILTER_BASE[filt])
    if filt == "ParticleFilter":
        f = ParticleFilter(n_particles=50, rng=0)
    out = _check(lambda v: f.predict(v), value, ("delta",))
    if label == "good":
        _finite(f.belief.mode())
    for bad in ["abc", _I, 3.0]:
        _check(lambda m: f.update(m), bad, ("measurement",))
    for bad, _ in REALS.items():
        if REALS[bad] is None:
            continue
        _check(lambda w: f.update(Uniform(), outlier_weight=w), REALS[bad], ("outlier_weight",))
    _finite(f.belief.mode())
    del out


# ------------------------------------------------------------ symmetry and metrics
@_SETTINGS
@given(case=_pool(QUATERNIONS), which=st.sampled_from(["estimate", "truth"]))
def test_symmetric_angle(case, which):
    args = {"estimate": _Q3, "truth": _Q3}
    args[which] = case[1]
    _check(lambda _: symmetric_angle(args["estimate"], args["truth"], cyclic(3)), None, (which,))


@_SETTINGS
@given(case=_pool(QUATERNIONS), which=st.sampled_from(["estimate", "truth"]))
def test_angular_error(case, which):
    args = {"estimate": _Q3, "truth": _Q3}
    args[which] = case[1]
    _check(lambda _: metrics.angular_error(args["estimate"], args["truth"]), None, (which,))


@_SETTINGS
@given(case=_pool(QUATERNIONS))
def test_log_likelihood_metric(case):
    dists = [DISTS["isotropic"]] * 3
    _check(lambda t: metrics.log_likelihood(dists, t), case[1], ("truth", "q"), log=True)


# ------------------------------------------------------------ other real-array arguments
def _real_array_calls():
    from orienttrack.distributions.bingham import compose_scatter
    from orienttrack.distributions.measurements import davenport_matrix
    from orienttrack.distributions.particles import rule_of_thumb_bandwidth
    from orienttrack.trajectory import integrate_angular_velocities

    S = np.eye(4) / 4
    return {
        "Bingham.from_scatter": (lambda v: Bingham.from_scatter(v), ("scatter",), S),
        "compose_scatter a": (lambda v: compose_scatter(v, S), ("scatter_a",), S),
        "compose_scatter b": (lambda v: compose_scatter(S, v), ("scatter_b",), S),
        "rule_of_thumb_bandwidth": (lambda v: rule_of_thumb_bandwidth(_Q3, v), ("weights",), np.ones(3) / 3),
        "davenport_matrix body": (lambda v: davenport_matrix(v, [0.0, 0.0, 1.0]), ("body",), np.array([0.0, 0, 1])),
        "davenport_matrix world": (lambda v: davenport_matrix([0.0, 0.0, 1.0], v), ("world",), np.array([0.0, 0, 1])),
        "integrate_angular_velocities": (lambda v: integrate_angular_velocities(_I, v), ("angular_velocities",),
                                         np.zeros((2, 3))),
        "angular_auc": (lambda v: metrics.angular_auc(v), ("angles", "errors"), np.ones(3)),
    }


@pytest.mark.parametrize("dtype", [complex, bool, object, str])
def test_real_array_arguments_refuse_other_dtypes(dtype):
    for name, (call, names, good) in _real_array_calls().items():
        with pytest.raises(TypeError) as info:
            call(np.asarray(good).astype(dtype))
        assert any(n in str(info.value) for n in names), (name, str(info.value))
