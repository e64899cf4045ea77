"""Serialisation shared by every distribution: exact round trips and safe, clear loading."""

import json
import pickle
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import orienttrack.quaternion as Q
from orienttrack import FormatError
from orienttrack.distributions import (
    Bingham,
    GridHistogram,
    IsotropicBingham,
    Mixture,
    Particles,
    Uniform,
)
from orienttrack.distributions.base import MAX_NESTING, from_dict, load
from orienttrack.grids import Grid, so3_grid


def _arrays(d):
    """Every array that defines ``d``, in a fixed order (for bit-for-bit comparison)."""
    if isinstance(d, Particles):
        return [d.quats, d.weights, np.array(d.bandwidth)]
    if isinstance(d, Mixture):
        return [d.weights] + [a for c in d.components for a in _arrays(c)]
    if isinstance(d, GridHistogram):
        return [d.probabilities, d.grid.vertices, d.left, d.right]
    if isinstance(d, IsotropicBingham):
        return [d.mean(), np.array(d.kappa), d.M, d.Z]
    if isinstance(d, Bingham):
        return [d.M, d.Z]
    return []


def _assert_bit_identical(a, b):
    assert type(a) is type(b)
    for x, y in zip(_arrays(a), _arrays(b), strict=True):
        assert x.shape == y.shape
        assert x.tobytes() == y.tobytes()


def _cycles(d, tmp_path, n=3):
    """``d`` after ``n`` save/load cycles and after ``n`` JSON dict cycles."""
    a = b = d
    for i in range(n):
        a = load(a.save(tmp_path / f"c{i}.npz"))
        b = from_dict(json.loads(json.dumps(b.to_dict())))
    return a, b


_seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=25, deadline=None)
@given(seed=_seeds, n=st.integers(1, 40))
def test_particles_round_trip_bit_identical(tmp_path_factory, seed, n):
    rng = np.random.default_rng(seed)
    w = rng.random(n) * 10.0 ** rng.uniform(-300, 300)
    p = Particles(Q.random(n, rng=rng), w, bandwidth=[None, 50.0][seed % 2])
    for back in _cycles(p, tmp_path_factory.mktemp("p")):
        _assert_bit_identical(back, p)


@settings(max_examples=25, deadline=None)
@given(seed=_seeds, k=st.integers(1, 5))
def test_mixture_round_trip_bit_identical(tmp_path_factory, seed, k):
    rng = np.random.default_rng(seed)
    comps = [IsotropicBingham(Q.random(rng=rng), rng.uniform(0, 100)) for _ in range(k)]
    mix = Mixture(comps, rng.random(k) + 1e-3)
    for back in _cycles(mix, tmp_path_factory.mktemp("m")):
        _assert_bit_identical(back, mix)


@settings(max_examples=50, deadline=None)
@given(seed=_seeds)
def test_isotropic_bingham_round_trip_bit_identical(tmp_path_factory, seed):
    rng = np.random.default_rng(seed)
    ib = IsotropicBingham(Q.normalize(rng.normal(size=4)), rng.uniform(0, 1e4))
    for back in _cycles(ib, tmp_path_factory.mktemp("ib")):
        _assert_bit_identical(back, ib)


def test_isotropic_bingham_means_survive_many_cycles(tmp_path):
    # many random means, one archive each way: none may move by a rounding step
    rng = np.random.default_rng(3)
    means = Q.normalize(rng.normal(size=(300, 4)))
    mix = Mixture([IsotropicBingham(m, 5.0) for m in means])
    for back in _cycles(mix, tmp_path, n=2):
        _assert_bit_identical(back, mix)


@settings(max_examples=15, deadline=None)
@given(seed=_seeds)
def test_histogram_round_trip_bit_identical(tmp_path_factory, seed):
    rng = np.random.default_rng(seed)
    grid = so3_grid(1) if seed % 2 else Grid(Q.random(200, rng=rng), name="custom", level=0)
    h = GridHistogram(grid, rng.random(len(grid)) ** 3, k=int(rng.integers(1, 5)))
    if seed % 3 == 0:
        h = h.rotate(Q.random(rng=rng), Q.random(rng=rng))
    for back in _cycles(h, tmp_path_factory.mktemp("h")):
        _assert_bit_identical(back, h)


def test_bingham_and_uniform_round_trip(tmp_path):
    b = Bingham(np.linalg.qr(np.random.default_rng(2).normal(size=(4, 4)))[0], [-9.0, -4.0, -1.0, 0.0])
    for back in _cycles(b, tmp_path):
        _assert_bit_identical(back, b)
    assert isinstance(load(Uniform().save(tmp_path / "u.npz")), Uniform)


def test_stored_weights_are_validated_not_rewritten():
    d = Particles(Q.random(3, rng=1)).to_dict()
    d["state"]["weights"]["__array__"] = [1.0, 2.0, 3.0]  # not a saved (normalised) state
    with pytest.raises(FormatError, match="weights must sum to 1"):
        from_dict(d)
    d["state"]["weights"]["__array__"] = [0.5, 0.5, -0.0 - 1e-3]
    with pytest.raises(FormatError, match="non-negative"):
        from_dict(d)


# ------------------------------------------------------------- hostile files
def _write(path, header, **arrays):
    np.savez(path, __header__=np.array(header if isinstance(header, str) else json.dumps(header)), **arrays)
    return path


def test_tiny_file_naming_a_huge_grid_fails_before_building_it(tmp_path):
    import tracemalloc

    # so3 level 5 holds 1.6 million rotations (52 MB of vertices, 1.5 GB to build) and
    # healpix level 6 19 million: a load that built either would allocate far beyond 4 MiB
    tracemalloc.start()
    try:
        for name, level in [("so3", 5), ("healpix", 6), ("so3", 99), ("healpix", -1)]:
            header = {"kind": "grid_histogram", "version": 1,
                      "state": {"grid": {"name": name, "level": level}, "probabilities": {"__npz__": "a0"}, "k": 4}}
            path = _write(tmp_path / f"{name}{level}.npz", header, a0=np.full(3, 1 / 3))
            assert path.stat().st_size < 2000
            tracemalloc.reset_peak()
            with pytest.raises(FormatError, match=f"{path.name}.*(vertices but 3 probabilities|grid level)"):
                load(path)
            assert tracemalloc.get_traced_memory()[1] < 4 << 20
    finally:
        tracemalloc.stop()
    # a consistent file still loads: a library grid is stored by name and level and rebuilt
    h = GridHistogram(so3_grid(0), np.ones(60))
    path = h.save(tmp_path / "ok.npz")
    header = json.loads(str(np.load(path)["__header__"]))
    assert header["state"]["grid"] == {"name": "so3", "level": 0}
    loaded = load(path)
    _assert_bit_identical(loaded, h)
    assert loaded.grid == so3_grid(0)


def test_corrupt_files_raise_format_error_naming_the_file(tmp_path):
    good = Particles(Q.random(5, rng=1)).save(tmp_path / "good.npz")
    data = good.read_bytes()
    cases = {}
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])  # zipfile.BadZipFile
    cases["truncated.npz"] = "not a readable .npz"
    (tmp_path / "empty.npz").write_bytes(b"")  # EOFError
    cases["empty.npz"] = "not a readable .npz"
    (tmp_path / "text.npz").write_text("hello")
    cases["text.npz"] = "not a readable .npz"
    np.savez(tmp_path / "noheader.npz", x=np.ones(3))
    cases["noheader.npz"] = "no '__header__'"
    _write(tmp_path / "badjson.npz", "{not json")
    cases["badjson.npz"] = "not valid JSON"
    _write(tmp_path / "nokind.npz", {"state": {}})
    cases["nokind.npz"] = "no 'kind'"
    _write(tmp_path / "unknown.npz", {"kind": "nosuch", "state": {}})
    cases["unknown.npz"] = "unknown distribution kind"
    _write(tmp_path / "future.npz", {"kind": "uniform", "version": 99, "state": {}})
    cases["future.npz"] = "version 99"
    _write(tmp_path / "missingkey.npz", {"kind": "particles", "state": {"quats": {"__npz__": "a0"}}}, a0=Q.random(2, rng=1))
    cases["missingkey.npz"] = "missing entry 'weights'"
    _write(tmp_path / "missingarray.npz", {"kind": "particles", "state": {"quats": {"__npz__": "a7"}, "weights": [0.5, 0.5]}})
    cases["missingarray.npz"] = "array entry 'a7' is missing"
    _write(tmp_path / "complex.npz", {"kind": "particles", "state": {"quats": {"__npz__": "a0"}, "weights": {"__npz__": "a1"}}},
           a0=Q.random(2, rng=1).astype(complex), a1=np.full(2, 0.5))
    cases["complex.npz"] = "not allowed"
    _write(tmp_path / "wrongtype.npz", {"kind": "isotropic_bingham", "state": {"mean": [1, 0, 0, 0], "kappa": "5"}})
    cases["wrongtype.npz"] = "kappa must be a real number"
    _write(tmp_path / "notunit.npz", {"kind": "isotropic_bingham", "state": {"mean": [2, 0, 0, 0], "kappa": 5}})
    cases["notunit.npz"] = "unit quaternions"
    for name, match in cases.items():
        with pytest.raises(FormatError, match=match) as info:
            load(tmp_path / name)
        assert name in str(info.value) and isinstance(info.value, ValueError)
        assert info.value.source.endswith(name)
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "absent.npz")


def test_deep_nesting_is_refused(tmp_path):
    # a mixture nested 2,000 deep, written as JSON text (json.dumps itself would recurse)
    def nested(depth):
        head = '{"__distribution__": "mixture", "state": {"components": ['
        core = '{"__distribution__": "uniform", "state": {}}'
        return head * depth + core + '], "weights": [1.0]}}' * depth

    path = _write(tmp_path / "deep.npz", '{"kind": "mixture", "version": 1, "state": {"components": [' + nested(2000) + '], "weights": [1.0]}}')
    with pytest.raises(FormatError, match="deep.npz.*nest"):
        load(path)
    with pytest.raises(FormatError, match="dict.*nest"):
        from_dict(json.loads('{"kind": "mixture", "state": {"components": [' + nested(60) + '], "weights": [1.0]}}'))
    # moderate nesting (a few mixtures inside each other) is fine
    d = Uniform()
    for _ in range(MAX_NESTING // 4):
        d = Mixture([d, Uniform()])
    assert isinstance(from_dict(d.to_dict()), Mixture)


class _Payload:
    def __reduce__(self):  # would run on unpickling
        return (open, ("/nonexistent/should-never-be-created", "w"))


def test_pickle_payloads_are_refused(tmp_path):
    # a raw pickle, an .npy holding an object array and an .npz whose entry is a pickle
    (tmp_path / "raw.npz").write_bytes(pickle.dumps(_Payload()))
    np.save(tmp_path / "obj.npy", np.array([_Payload()], dtype=object), allow_pickle=True)
    (tmp_path / "obj.npz").write_bytes((tmp_path / "obj.npy").read_bytes())
    with zipfile.ZipFile(tmp_path / "entry.npz", "w") as zf:
        zf.writestr("__header__.npy", (tmp_path / "obj.npy").read_bytes())
    for name in ["raw.npz", "obj.npz", "entry.npz"]:
        with pytest.raises(FormatError):
            load(tmp_path / name)


def test_from_dict_errors_are_format_errors():
    for bad in [None, [], {"kind": "particles"}, {"kind": "particles", "state": {"quats": [[1, 0, 0, 0]]}},
                {"kind": "bingham", "state": {"M": {"__array__": [["a"]], "dtype": "object"}, "Z": [0, 0, 0, 0]}}]:
        with pytest.raises(FormatError, match="dict"):
            from_dict(bad)


# ------------------------------------------------------- shared behaviour
def _one_of_each():
    ib = IsotropicBingham(Q.from_rotvec([0.1, 0.2, 0.3]), 20.0)
    return [
        Uniform(),
        Bingham(np.eye(4), [-5.0, -2.0, -1.0, 0.0]),
        ib,
        Mixture([ib, Uniform()], [0.7, 0.3]),
        GridHistogram.from_distribution(ib, so3_grid(1)),
        Particles(ib.sample(50, rng=1)),
    ]


@pytest.mark.parametrize("dist", _one_of_each(), ids=lambda d: type(d).__name__)
def test_sample_zero_is_empty_and_bad_counts_are_refused(dist):
    out = dist.sample(0, rng=1)
    assert out.shape == (0, 4) and out.dtype == np.float64
    for bad, err in [(-1, ValueError), (1.5, TypeError), ("3", TypeError), (True, TypeError), (None, TypeError)]:
        with pytest.raises(err, match="n"):
            dist.sample(bad, rng=1)


def test_weights_whose_sum_overflows_normalise_correctly():
    q = Q.random(2, rng=5)
    p = Particles(q, [1e308, 1e308])
    np.testing.assert_array_equal(p.weights, [0.5, 0.5])
    assert np.all(np.isfinite(p.log_prob(q)))
    ib = [IsotropicBingham(x, 10.0) for x in q]
    m = Mixture(ib, [1e308, 1e308])
    np.testing.assert_array_equal(m.weights, [0.5, 0.5])
    assert np.all(np.isfinite(m.log_prob(q)))
    g = so3_grid(0)
    h = GridHistogram(g, np.full(len(g), 1e308))
    np.testing.assert_allclose(h.probabilities, 1.0 / len(g), rtol=1e-15)


@pytest.mark.parametrize("kappa, err", [("5", TypeError), (True, TypeError), (1j, TypeError), (None, TypeError),
                                        (np.nan, ValueError), (np.inf, ValueError), (-1.0, ValueError)])
def test_isotropic_bingham_kappa_must_be_a_real_number(kappa, err):
    with pytest.raises(err, match="kappa must be"):
        IsotropicBingham(Q.identity(), kappa)
