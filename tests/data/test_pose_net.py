"""Tests of the base pose CNN (torch)."""

import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from orienttrack import quaternion as quat  # noqa: E402
from orienttrack import symmetry as sym  # noqa: E402
from orienttrack.data import OBJECTS, make_dataset  # noqa: E402
from orienttrack.data.pose_net import (PoseNet, evaluate_pose_net, load_pose_net, rotation_loss,  # noqa: E402
                                       symmetry_loss, train_pose_net)
from orienttrack.data.pose_losses import matrix_to_quaternion, six_d_to_matrix  # noqa: E402
from orienttrack.data.pose_training import augment_images  # noqa: E402


def test_importing_the_data_package_does_not_import_torch():
    code = "import sys, orienttrack.data; assert 'torch' not in sys.modules; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr


def test_forward_shapes_and_normalisation():
    net = PoseNet(width=8, feature_dim=32, n_hypotheses=5)
    out = net(torch.zeros(3, 3, 32, 32))
    assert out["quaternion"].shape == (3, 4) and out["features"].shape == (3, 32)
    assert out["hypotheses"].shape == (3, 5, 4) and out["confidences"].shape == (3, 5)
    torch.testing.assert_close(out["quaternion"].norm(dim=-1), torch.ones(3))
    torch.testing.assert_close(out["confidences"].sum(-1), torch.ones(3))
    # 128x128 input gives the same feature size
    assert net(torch.zeros(1, 3, 128, 128))["features"].shape == (1, 32)


@pytest.mark.parametrize("name", ["mug", "block", "cube", "can", "bowl"])
def test_symmetry_loss_against_the_symmetric_angle(name):
    """loss = sin^2(theta/2) with theta the core's symmetric angle (closed form)."""
    o = OBJECTS[name]
    p, t = quat.random(64, rng=0), quat.random(64, rng=1)
    loss = symmetry_loss(torch.as_tensor(p), torch.as_tensor(t), o.symmetry).numpy()
    theta = sym.symmetric_angle(p, t, o.symmetry)
    np.testing.assert_allclose(loss, np.sin(theta / 2) ** 2, atol=1e-9)
    # zero at any symmetric copy of the truth, either sign
    g = o.symmetry_elements(4, rng=2)
    tt = np.array(np.broadcast_to(t[0], g.shape))
    z = symmetry_loss(torch.as_tensor(-quat.multiply(tt, g)), torch.as_tensor(tt), o.symmetry)
    assert float(z.abs().max()) < 1e-9


def test_six_d_outputs_are_rotations_and_match_their_quaternions():
    R = six_d_to_matrix(torch.randn(200, 6, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(200, 3, 3)
    torch.testing.assert_close(R.transpose(-1, -2) @ R, eye)
    assert (torch.det(R) > 0).all()
    q = matrix_to_quaternion(R).numpy()
    np.testing.assert_allclose(quat.to_matrix(q), R.numpy(), atol=1e-12)


@pytest.mark.parametrize("name", ["mug", "block", "can", "bowl"])
def test_rotation_loss_equals_the_quaternion_loss(name):
    s = OBJECTS[name].symmetry
    p, t = quat.random(50, rng=3), quat.random(50, rng=4)
    a = rotation_loss(torch.as_tensor(quat.to_matrix(p)), torch.as_tensor(t), s)
    b = symmetry_loss(torch.as_tensor(p), torch.as_tensor(t), s)
    torch.testing.assert_close(a, b)


@pytest.mark.parametrize("kw", [dict(rotation="quaternion"), dict(batch_norm=False), dict(residual=True),
                                dict(residual=True, batch_norm=False)])
def test_variants_forward(kw):
    net = PoseNet(width=4, feature_dim=8, **kw).eval()
    out = net(torch.zeros(2, 3, 32, 32))
    torch.testing.assert_close(out["quaternion"].norm(dim=-1), torch.ones(2))
    assert out["rotation"].shape == (2, 3, 3)


def test_training_decreases_the_loss_and_save_load_round_trips(tmp_path):
    ds = make_dataset("box", 64, seed=0, size=32, clean=True, progress=False)
    net = train_pose_net(ds, epochs=5, seed=0, progress=False, width=8, feature_dim=32, batch_size=16, lr=3e-3)
    h = net.metadata["history"]
    assert len(h) == 5 and h[-1] < h[0]
    assert net.metadata["object"] == "box" and net.metadata["image_size"] == 32
    pred = net.predict(ds.images[:5], mc_dropout=3, seed=1)
    assert pred["quaternion"].shape == (5, 4) and (pred["quaternion"][:, 0] >= 0).all()
    assert pred["mc_quaternions"].shape == (5, 3, 4)
    assert np.ptp(pred["mc_quaternions"], axis=1).max() > 0  # dropout is active
    again = net.predict(ds.images[:5], mc_dropout=3, seed=1)
    np.testing.assert_array_equal(again["mc_quaternions"], pred["mc_quaternions"])
    pt, js = net.save(tmp_path / "box_net")
    assert pt.suffix == ".pt" and js.suffix == ".json"
    loaded = load_pose_net(tmp_path / "box_net.pt")
    out = loaded.predict(ds.images[:5])
    for k in ("quaternion", "features", "hypotheses", "confidences"):
        np.testing.assert_array_equal(out[k], pred[k])
    assert loaded.metadata["history"] == h
    # the state dict alone loads with weights_only=True
    state = torch.load(pt, weights_only=True)
    assert set(state) == set(net.state_dict())


def test_training_is_seeded_and_respects_the_time_budget():
    ds = make_dataset("mug", 32, seed=0, size=32, clean=True, progress=False)
    kw = dict(epochs=2, progress=False, width=4, feature_dim=16, batch_size=16)
    a = train_pose_net(ds, seed=3, **kw)
    b = train_pose_net(ds, seed=3, **kw)
    np.testing.assert_array_equal(a.predict(ds.images)["quaternion"], b.predict(ds.images)["quaternion"])
    c = train_pose_net(ds, seed=3, epochs=1000, time_budget_s=0.5, progress=False, width=4, feature_dim=16)
    assert c.metadata["epochs_run"] < 1000
    before = torch.get_num_threads()
    d = train_pose_net(ds, seed=3, num_threads=1, **kw)
    e = train_pose_net(ds, seed=3, num_threads=1, **kw)
    assert torch.get_num_threads() == before and d.metadata["num_threads"] == 1
    # seeded training repeats exactly at one thread count; float32 training with another
    # thread count rounds differently, so across thread counts only the kind of result is compared
    one = d.predict(ds.images, num_threads=1)["quaternion"]
    np.testing.assert_array_equal(one, e.predict(ds.images, num_threads=1)["quaternion"])
    assert one.shape == a.predict(ds.images)["quaternion"].shape
    np.testing.assert_allclose(np.linalg.norm(one, axis=1), 1.0, rtol=1e-5)
    with pytest.raises(ValueError, match="num_threads"):
        train_pose_net(ds, num_threads=0, **kw)


def test_evaluate_reports_symmetric_errors():
    ds = make_dataset("block", 16, seed=0, size=32, progress=False)
    net = PoseNet(width=4, feature_dim=16)
    r = evaluate_pose_net(net, ds)
    assert r["errors_deg"].shape == (16,) and 0 <= r["median_deg"] <= 180


def test_bad_input():
    with pytest.raises(ValueError, match="width"):
        PoseNet(width=0)
    with pytest.raises(ValueError, match="dropout"):
        PoseNet(dropout=1.0)
    with pytest.raises(ValueError, match="rotation"):
        PoseNet(rotation="euler")
    net = PoseNet(width=4, feature_dim=8)
    with pytest.raises(ValueError, match="images"):
        net.predict(np.zeros((2, 16, 16), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        net.predict(np.zeros((2, 16, 16, 3)))
    with pytest.raises(ValueError, match="mc_dropout"):
        net.predict(np.zeros((2, 16, 16, 3), np.uint8), mc_dropout=-1)
    ds = make_dataset("mug", 4, seed=0, size=16, progress=False)
    with pytest.raises(ValueError, match="epochs"):
        train_pose_net(ds, epochs=0)
    with pytest.raises(FileNotFoundError):
        load_pose_net("/nonexistent/net")


def test_corrupt_pose_net_files_raise_format_error(tmp_path):
    from orienttrack import FormatError

    pt, js = PoseNet(width=8, n_conv=2, feature_dim=16, n_hypotheses=2).save(tmp_path / "net")
    good = pt.read_bytes()
    pt.write_bytes(b"")  # EOFError from torch.load before
    with pytest.raises(FormatError, match="net.pt: not a readable torch file"):
        load_pose_net(pt)
    pt.write_bytes(good[: len(good) // 2])
    with pytest.raises(FormatError, match="net.pt"):
        load_pose_net(pt)
    pt.write_bytes(good)
    js_text = js.read_text()
    js.write_text("{")
    with pytest.raises(FormatError, match="net.json: metadata is not valid JSON"):
        load_pose_net(pt)
    js.write_text('{"metadata": {}}')  # KeyError before
    with pytest.raises(FormatError, match="no 'config'"):
        load_pose_net(pt)
    js.write_text(js_text.replace('"width": 8', '"width": 16'))
    with pytest.raises(FormatError, match="does not fit the configuration"):
        load_pose_net(pt)


def test_patience_holds_out_images_and_restores_the_best_epoch(tmp_path):
    ds = make_dataset("box", 60, seed=0, size=32, clean=True, progress=False)
    net = train_pose_net(ds, epochs=12, seed=1, progress=False, width=4, feature_dim=16, batch_size=16, lr=3e-3,
                         patience=2, residual=True, device="cpu")
    m = net.metadata
    assert m["n_val"] == 6 and m["n_train"] == 54  # a seeded 10% held out
    assert m["stopped_by"] in ("patience", "epochs") and len(m["val_history"]) == m["epochs_run"]
    assert m["best_epoch"] == int(np.argmin(m["val_history"]))
    if m["stopped_by"] == "patience":
        assert m["epochs_run"] == m["best_epoch"] + 1 + 2
    assert next(net.parameters()).device.type == "cpu"
    net.save(tmp_path / "n")
    back = load_pose_net(tmp_path / "n")
    assert back.config["residual"] is True
    np.testing.assert_array_equal(back.predict(ds.images[:4])["quaternion"], net.predict(ds.images[:4])["quaternion"])
    with pytest.raises(ValueError, match="patience"):
        train_pose_net(ds, epochs=1, patience=0, progress=False, width=4, feature_dim=8)
    with pytest.raises(ValueError, match="val_fraction"):
        train_pose_net(ds, epochs=1, patience=1, val_fraction=1.5, progress=False, width=4, feature_dim=8)


def test_device_argument():
    net = PoseNet(width=4, feature_dim=8)
    out = net.predict(np.zeros((2, 32, 32, 3), np.uint8), device="cpu")
    assert out["quaternion"].shape == (2, 4)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            net.predict(np.zeros((2, 32, 32, 3), np.uint8), device="cuda")
    with pytest.raises(TypeError, match="device"):
        net.predict(np.zeros((2, 32, 32, 3), np.uint8), device=0)


def test_augmentation_keeps_shape_and_range_and_is_seeded():
    x = torch.rand(5, 3, 16, 16) - 0.5
    a = augment_images(x, torch.Generator().manual_seed(0))
    b = augment_images(x, torch.Generator().manual_seed(0))
    assert a.shape == x.shape and a.min() >= -0.5 and a.max() <= 0.5
    torch.testing.assert_close(a, b)
    assert not torch.equal(a, x)


def test_plateau_schedule_lowers_the_rate_on_stalls_and_stops_on_patience():
    ds = make_dataset("box", 60, seed=0, size=32, clean=True, progress=False)
    net = train_pose_net(ds, epochs=200, seed=1, progress=False, width=4, feature_dim=16, batch_size=16, lr=3e-3,
                         patience=4, schedule="plateau")
    m = net.metadata
    assert m["schedule"] == "plateau" and m["stopped_by"] == "patience" and m["epochs_run"] < 200
    assert m["best_epoch"] == int(np.argmin(m["val_history"])) and m["epochs_run"] == m["best_epoch"] + 5
    # replay the rule: the rate is divided by PLATEAU_FACTOR after every max(1, 4 // 2) = 2 stalled epochs
    from orienttrack.data.pose_training import PLATEAU_FACTOR
    rate, best, stale, expected = 3e-3, np.inf, 0, []
    for v in m["val_history"]:
        expected.append(rate)
        if v < best:
            best, stale = v, 0
        else:
            stale += 1
            if stale % 2 == 0:
                rate /= PLATEAU_FACTOR
    np.testing.assert_allclose(m["lr_history"], expected, rtol=1e-12)
    with pytest.raises(ValueError, match="schedule"):
        train_pose_net(ds, epochs=1, schedule="step", progress=False, width=4, feature_dim=8)
    with pytest.raises(ValueError, match="patience"):
        train_pose_net(ds, epochs=1, schedule="plateau", progress=False, width=4, feature_dim=8)

