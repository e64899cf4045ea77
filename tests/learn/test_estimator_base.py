"""The shared estimator machinery: early stopping, budgets, progress, persistence, lazy imports."""

import pickle
import subprocess
import sys

import numpy as np
import pytest
import torch

from orienttrack import FormatError, learn
from orienttrack.learn.base import Estimator, load_estimator, resolve_device, validation_split
from orienttrack.learn.bingham_regression import IsotropicBinghamRegression
from orienttrack.learn.record import EstimatorInputs
from orienttrack.learn.synthetic import SyntheticFeatures


@pytest.fixture(scope="module")
def frames():
    syn = SyntheticFeatures(n_features=4, kappa_easy=50.0, kappa_hard=5.0, seed=0)
    return syn.frames(200, rng=0), syn.frames(100, rng=1)


def test_early_stopping_restores_the_best_epoch(frames):
    train, val = frames
    est = IsotropicBinghamRegression(hidden=(16,), lr=3e-2, patience=3).fit(train, val, epochs=200, progress=False)
    h = [r["val_log_likelihood"] for r in est.history_]
    assert len(h) < 200  # stopped early
    best = int(np.argmax(h))
    assert est.best_epoch_ == best and len(h) == best + 1 + 3
    assert est.mean_log_likelihood(val, clip=None) == pytest.approx(h[best], abs=1e-4)


def test_time_budget_stops_training(frames):
    train, val = frames
    est = IsotropicBinghamRegression(hidden=(16,), patience=10**6).fit(train, val, epochs=10**6, time_budget_s=1e-9,
                                                                       progress=False)
    assert len(est.history_) == 1


def test_time_budget_is_checked_per_minibatch(frames):
    train, val = frames  # 200 frames in batches of 8: 25 steps per epoch
    est = IsotropicBinghamRegression(hidden=(16,), batch_size=8, patience=10**6)
    est.fit(train, val, epochs=10**6, time_budget_s=0, progress=False)
    # a zero budget runs exactly one optimiser step, then scores the partial epoch
    assert est.n_steps_ == 1 and est.n_epochs_ == 1 and est.stop_reason_ == "budget"
    assert est.training_summary() == {"epochs": 1, "stopped_by": "budget", "best_epoch": 0}
    (rec,) = est.history_
    assert rec["steps"] == 1 and rec["complete"] is False and np.isfinite(rec["train_nll"])
    assert est.best_epoch_ == 0
    assert est.mean_log_likelihood(val, clip=None) == pytest.approx(rec["val_log_likelihood"], abs=1e-4)


def test_unreached_time_budget_changes_nothing(frames):
    train, val = frames
    kw = dict(hidden=(16,), lr=3e-2, batch_size=16, patience=3)
    plain = IsotropicBinghamRegression(**kw).fit(train, val, epochs=40, seed=2, progress=False)
    budgeted = IsotropicBinghamRegression(**kw).fit(train, val, epochs=40, seed=2, time_budget_s=1e6, progress=False)
    assert [r["val_log_likelihood"] for r in budgeted.history_] == [r["val_log_likelihood"] for r in plain.history_]
    assert budgeted.best_epoch_ == plain.best_epoch_ and budgeted.n_steps_ == plain.n_steps_
    assert plain.n_steps_ == len(plain.history_) * 13  # ceil(200 / 16) steps per full epoch
    assert all(r["complete"] and r["steps"] == 13 for r in plain.history_)
    assert plain.stop_reason_ in ("patience", "epochs")
    assert plain.training_summary()["stopped_by"] == plain.stop_reason_
    np.testing.assert_array_equal(budgeted.log_likelihood(val), plain.log_likelihood(val))


def test_progress_bar_runs(frames, capsys):
    train, val = frames
    IsotropicBinghamRegression(hidden=(4,)).fit(train, val, epochs=2, progress=True)


def test_fit_leaves_the_global_torch_rng_alone(frames):
    train, val = frames
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    IsotropicBinghamRegression(hidden=(4,)).fit(train, val, epochs=2, progress=False, seed=5)
    assert torch.equal(torch.rand(3), expected)


def test_clipped_mean_log_likelihood(frames):
    _, val = frames
    est = learn.FixedIsotropicBingham(kappa=1e4)  # far too confident: many likelihoods below 1e-6
    ll = est.log_likelihood(val)
    assert ll.min() < np.log(1e-6)
    assert est.mean_log_likelihood(val) == pytest.approx(np.mean(np.maximum(ll, np.log(1e-6))))


def test_load_rejects_foreign_files(tmp_path):
    torch.save({"a": torch.zeros(1)}, tmp_path / "x.pt")
    with pytest.raises(FormatError, match="x.pt: not an orienttrack estimator"):
        load_estimator(tmp_path / "x.pt")
    with pytest.raises(RuntimeError, match="not fitted"):
        IsotropicBinghamRegression().save(tmp_path / "y.pt")
    assert issubclass(IsotropicBinghamRegression, Estimator)


def test_fit_argument_checks(frames):
    train, val = frames
    est = IsotropicBinghamRegression(hidden=(4,))
    with pytest.raises(ValueError, match="time_budget_s"):
        est.fit(train, epochs=1, time_budget_s=-1)
    with pytest.raises(ValueError, match="time_budget_s"):
        est.fit(train, epochs=1, time_budget_s=True)
    with pytest.raises(TypeError, match="seed"):
        est.fit(train, epochs=1, seed=1.5)
    with pytest.raises(ValueError, match="val has 2 features"):
        est.fit(train, EstimatorInputs(features=np.zeros((2, 2)), point=val.point[:2], truth=val.truth[:2]), epochs=1)
    with pytest.raises(ValueError, match="batch_size"):
        IsotropicBinghamRegression(batch_size=0)


def test_import_orienttrack_does_not_import_torch_or_learn():
    code = "import sys, orienttrack; print('torch' in sys.modules, 'orienttrack.learn' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
    assert "LearnedComparisonHistogram" in dir(learn)
    with pytest.raises(AttributeError, match="no attribute"):
        learn.NotAThing  # noqa: B018


class _Payload:
    def __reduce__(self):  # would run on unpickling
        return (open, ("/nonexistent/should-never-be-created", "w"))


def test_corrupt_estimator_files_raise_format_error(frames, tmp_path):
    good = IsotropicBinghamRegression(hidden=(4,)).fit(*frames, epochs=1, progress=False).save(tmp_path / "good.pt")
    data = good.read_bytes()
    payload = torch.load(good, weights_only=True)
    (tmp_path / "empty.pt").write_bytes(b"")  # EOFError before the fix
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    (tmp_path / "hostile.pt").write_bytes(pickle.dumps(_Payload(), protocol=2))
    torch.save({k: v for k, v in payload.items() if k != "config"}, tmp_path / "nokey.pt")  # KeyError before
    torch.save({**payload, "class": "Nosuch"}, tmp_path / "class.pt")
    torch.save({**payload, "config": "{"}, tmp_path / "json.pt")
    torch.save({**payload, "state": {}}, tmp_path / "state.pt")
    for name, match in [("empty.pt", "not a readable torch file"), ("cut.pt", "not a readable torch file"),
                        ("hostile.pt", "not a readable torch file"), ("nokey.pt", "missing entries"),
                        ("class.pt", "unknown estimator class"), ("json.pt", "not valid JSON"),
                        ("state.pt", "invalid IsotropicBinghamRegression state")]:
        with pytest.raises(FormatError, match=match) as info:
            load_estimator(tmp_path / name)
        assert name in str(info.value)
    with pytest.raises(FileNotFoundError):
        load_estimator(tmp_path / "absent.pt")
    assert isinstance(load_estimator(good), IsotropicBinghamRegression)


@pytest.mark.parametrize("kwargs, err, match", [
    ({"weight_decay": -1.0}, ValueError, "weight_decay must be >= 0"),
    ({"weight_decay": float("nan")}, ValueError, "weight_decay must be a finite number"),
    ({"weight_decay": "0"}, TypeError, "weight_decay must be a real number"),
    ({"lr": 0.0}, ValueError, "lr must be > 0"),
    ({"lr": True}, TypeError, "lr must be a real number"),
    ({"batch_size": True}, TypeError, "batch_size must be a positive integer"),
    ({"patience": 0}, ValueError, "patience must be a positive integer"),
])
def test_training_settings_are_validated(kwargs, err, match):
    with pytest.raises(err, match=match):
        IsotropicBinghamRegression(**kwargs)


def test_fit_without_val_holds_out_a_seeded_split(frames):
    train, _ = frames
    kw = dict(hidden=(8,), lr=3e-2, patience=2)
    own = IsotropicBinghamRegression(**kw).fit(train, epochs=30, seed=4, progress=False)
    part, held = validation_split(train, seed=4)
    assert len(held) == 40 and len(part) == 160
    # the held-out frames are disjoint from the fitted ones and together they are the record
    rows = {tuple(r) for r in part.truth} | {tuple(r) for r in held.truth}
    assert len(rows) == 200 and not ({tuple(r) for r in part.truth} & {tuple(r) for r in held.truth})
    explicit = IsotropicBinghamRegression(**kw).fit(part, held, epochs=30, seed=4, progress=False)
    assert [r["val_log_likelihood"] for r in own.history_] == [r["val_log_likelihood"] for r in explicit.history_]
    with pytest.raises(ValueError, match="fraction"):
        validation_split(train, fraction=1.0)
    with pytest.raises(ValueError, match="at least 2 frames"):
        validation_split(train[:1])


def test_patience_and_epochs_are_the_default_stops(frames):
    train, val = frames
    est = IsotropicBinghamRegression(hidden=(8,), lr=3e-2, patience=2).fit(train, val, epochs=200, progress=False)
    assert est.training_summary()["stopped_by"] == "patience"
    capped = IsotropicBinghamRegression(hidden=(8,), patience=50).fit(train, val, epochs=2, progress=False)
    assert capped.training_summary() == {"epochs": 2, "stopped_by": "epochs", "best_epoch": capped.best_epoch_}
    assert learn.FixedIsotropicBingham(search_m=3).fit(train, val).training_summary() == {
        "epochs": 0, "stopped_by": "closed_form"}
    assert set(learn.STOPPED_BY) == {"patience", "epochs", "budget", "closed_form"}


def test_device_is_cpu_by_default_and_checked(frames, tmp_path):
    train, val = frames
    est = IsotropicBinghamRegression(hidden=(8,), device="cpu").fit(train, val, epochs=2, progress=False)
    assert est.device == torch.device("cpu") and next(est.net.parameters()).device.type == "cpu"
    assert isinstance(est.concentration(val), np.ndarray)
    est.save(tmp_path / "e.pt")
    back = load_estimator(tmp_path / "e.pt", device="cpu")
    np.testing.assert_array_equal(back.concentration(val), est.concentration(val))
    assert back.training_summary() == est.training_summary()
    assert resolve_device(None) == torch.device("cpu")
    with pytest.raises(TypeError, match="device"):
        IsotropicBinghamRegression(device=3)
    with pytest.raises(ValueError, match="device"):
        IsotropicBinghamRegression(device="not-a-device")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            IsotropicBinghamRegression(device="cuda")
