"""EstimatorInputs and GridFeatures: validation, slicing, files."""

import numpy as np
import pytest

from orienttrack import quaternion as Q
from orienttrack.grids import so3_grid
from orienttrack.learn.record import EstimatorInputs, GridFeatures


def _record(n=5, H=3, S=4, F=6, rng=0):
    r = np.random.default_rng(rng)
    return EstimatorInputs(
        features=r.normal(size=(n, F)),
        point=Q.random(n, rng=r),
        hypotheses=Q.random((n, H), rng=r),
        confidences=r.random((n, H)),
        truth=Q.random(n, rng=r),
        dropout_samples=Q.random((n, S), rng=r),
    )


def test_fields_are_float64_read_only_copies():
    feats = np.ones((2, 3))
    rec = EstimatorInputs(features=feats, point=Q.identity((2,)))
    feats[0, 0] = 5.0
    assert rec.features[0, 0] == 1.0
    assert rec.features.dtype == np.float64
    with pytest.raises(ValueError):
        rec.features[0, 0] = 2.0
    assert rec.truth is None and len(rec) == 2 and rec.n_features == 3


def test_slicing_selects_frames_of_every_field():
    rec = _record()
    for index in (slice(1, 4), np.array([4, 0]), np.array([True, False, True, False, False]), 2, -1):
        sub = rec[index]
        rows = np.arange(5)[index] if not isinstance(index, int) else np.array([index % 5])
        for name in ("features", "point", "hypotheses", "confidences", "truth", "dropout_samples"):
            np.testing.assert_array_equal(getattr(sub, name), getattr(rec, name)[np.atleast_1d(rows)])


def test_npz_round_trip(tmp_path):
    rec = _record()
    path = rec.to_npz(tmp_path / "frames")
    back = EstimatorInputs.from_npz(path)
    for name in ("features", "point", "hypotheses", "confidences", "truth", "dropout_samples"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name))
    partial = EstimatorInputs(features=rec.features, point=rec.point)
    back = EstimatorInputs.from_npz(partial.to_npz(tmp_path / "p.npz"))
    assert back.truth is None and back.hypotheses is None


def test_concatenate_and_normalized_confidences():
    a, b = _record(3, rng=1), _record(2, rng=2)
    both = EstimatorInputs.concatenate([a, b])
    assert len(both) == 5
    np.testing.assert_array_equal(both.point[3:], b.point)
    c = EstimatorInputs(features=np.zeros((2, 1)), point=Q.identity((2,)), hypotheses=Q.identity((2, 2)),
                        confidences=np.array([[1.0, 3.0], [0.0, 0.0]]))
    np.testing.assert_allclose(c.normalized_confidences(), [[0.25, 0.75], [0.5, 0.5]])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(features=np.zeros(3), point=Q.identity((3,))), "features must have 2 dimensions"),
        (dict(features=np.zeros((3, 2)), point=Q.identity((2,))), "point has 2 frames"),
        (dict(features=np.zeros((2, 2)), point=np.ones((2, 4))), "point"),
        (dict(features=np.zeros((2, 2)), point=Q.identity((2,)), truth=Q.identity((2,))[:, :3]), "truth"),
        (dict(features=np.full((2, 2), np.nan), point=Q.identity((2,))), "features must be finite"),
        (dict(features=np.zeros((2, 2)), point=Q.identity((2,)), confidences=np.ones((2, 1))), "without hypotheses"),
        (dict(features=np.zeros((2, 2)), point=Q.identity((2,)), hypotheses=Q.identity((2, 3)),
              confidences=np.ones((2, 2))), "confidences must have shape"),
        (dict(features=np.zeros((2, 2)), point=Q.identity((2,)), hypotheses=Q.identity((2, 3)),
              confidences=-np.ones((2, 3))), "non-negative"),
        (dict(features=np.zeros((2, 2)), point=Q.identity((2,)), hypotheses=Q.identity((2,))), "hypotheses"),
        (dict(features=np.zeros((0, 2)), point=Q.identity((0,))), "at least one frame"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EstimatorInputs(**kwargs)


def test_require_names_missing_field():
    rec = EstimatorInputs(features=np.zeros((1, 1)), point=Q.identity((1,)))
    with pytest.raises(ValueError, match="dropout_samples"):
        rec.require("dropout_samples", who="X")


def test_grid_features(tmp_path):
    g = so3_grid(0)
    f = np.arange(len(g) * 2, dtype=float).reshape(len(g), 2)
    gf = GridFeatures(g, f)
    assert len(gf) == len(g) and gf.n_features == 2
    back = GridFeatures.from_npz(gf.to_npz(tmp_path / "gf"))
    assert back.grid == g
    np.testing.assert_array_equal(back.grid.vertices, g.vertices)
    np.testing.assert_array_equal(back.features, f)
    with pytest.raises(ValueError, match="one row per grid vertex"):
        GridFeatures(g, f[:-1])
    with pytest.raises(TypeError, match="Grid"):
        GridFeatures(g.vertices, f)


def test_npz_round_trip_keeps_quaternions_exactly(tmp_path):
    # quaternions unit to 1e-7, not to rounding: the docstring promises they are not renormalised
    rec = _record(20, rng=5)
    r = np.random.default_rng(6)
    scaled = {name: getattr(rec, name) * (1.0 + 1e-7 * r.uniform(-1, 1, getattr(rec, name).shape[:-1] + (1,)))
              for name in ("point", "hypotheses", "truth", "dropout_samples")}
    off = EstimatorInputs(features=rec.features, confidences=rec.confidences, **scaled)
    for name, arr in scaled.items():
        assert getattr(off, name).tobytes() == arr.tobytes()
    back = EstimatorInputs.from_npz(off.to_npz(tmp_path / "r.npz"))
    for name in ("features", "point", "hypotheses", "confidences", "truth", "dropout_samples"):
        assert getattr(back, name).tobytes() == getattr(off, name).tobytes(), name


def test_corrupt_record_files_raise_format_error(tmp_path):
    from orienttrack import FormatError

    path = _record().to_npz(tmp_path / "r.npz")
    data = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 3])
    (tmp_path / "empty.npz").write_bytes(b"")
    np.savez(tmp_path / "nopoint.npz", features=np.zeros((2, 3)))
    np.savez(tmp_path / "odd.npz", features=np.zeros((2, 3)), point=np.zeros((2, 4)), extra=np.ones(1))
    np.savez(tmp_path / "bad.npz", features=np.zeros((2, 3)), point=np.zeros((2, 4)))
    for name, match in [("cut.npz", "not a readable"), ("empty.npz", "not a readable"),
                        ("nopoint.npz", "missing entries"), ("odd.npz", "unknown entries"),
                        ("bad.npz", "unit quaternions")]:
        with pytest.raises(FormatError, match=match) as info:
            EstimatorInputs.from_npz(tmp_path / name)
        assert name in str(info.value)
    g = so3_grid(0)
    gf = GridFeatures(g, np.zeros((len(g), 2))).to_npz(tmp_path / "gf.npz")
    (tmp_path / "gfcut.npz").write_bytes(gf.read_bytes()[:100])
    np.savez(tmp_path / "gfmeta.npz", vertices=g.vertices, features=np.zeros((len(g), 2)), meta=np.array("{"))
    for name, match in [("gfcut.npz", "not a readable"), ("gfmeta.npz", "not valid JSON"), ("nopoint.npz", "missing")]:
        with pytest.raises(FormatError, match=match):
            GridFeatures.from_npz(tmp_path / name)


def test_grid_features_pickle_round_trip():
    # a run's objects travel between worker processes by pickle
    import pickle

    gf = GridFeatures(so3_grid(0), np.random.default_rng(0).normal(size=(60, 5)))
    back = pickle.loads(pickle.dumps(gf))
    assert back.grid == gf.grid
    np.testing.assert_array_equal(back.features, gf.features)
    assert not back.features.flags.writeable
    with pytest.raises(AttributeError, match="immutable"):
        back.features = None
