"""Tests of orienttrack.experiments.pipeline helpers that need no training."""

import io

import numpy as np

from orienttrack import quaternion as quat
from orienttrack.distributions.bingham import IsotropicBingham
from orienttrack.distributions.mixture import Mixture
from orienttrack.experiments.pipeline import Progress, fast_modes


def test_fast_modes_match_exact_modes():
    rng = np.random.default_rng(0)
    dists = []
    for _ in range(3):
        means = quat.random(4, rng=rng)
        dists.append(Mixture([IsotropicBingham(m, 40.0) for m in means], rng.uniform(0.5, 1.5, 4)))
    dists.append(IsotropicBingham(quat.random(rng=rng), 10.0))
    fast = fast_modes(dists)
    exact = np.stack([d.mode() for d in dists])
    # separated equal-concentration components: the component mode is the mixture mode to < 1 degree
    assert np.all(np.degrees(quat.angle(fast, exact)) < 1.0)
    assert fast_modes([]).shape == (0, 4)


def test_progress_prints_timestamped_lines():
    buf = io.StringIO()
    log = Progress(True, stream=buf)
    log("hello")
    Progress(False, stream=buf)("hidden")
    out = buf.getvalue()
    assert out.endswith("] hello\n") and out.startswith("[") and "hidden" not in out


def test_torch_threads_sets_and_restores():
    import pytest
    import torch

    from orienttrack.experiments.pipeline import torch_threads

    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
    with pytest.raises(ValueError, match="threads must be a positive integer"):
        with torch_threads(0):
            pass


def test_base_estimator_reports_the_epochs_run_not_the_maximum():
    import pytest

    pytest.importorskip("torch")
    from orienttrack.experiments.pipeline import BaseEstimatorSettings, base_estimator

    s = BaseEstimatorSettings(n_train=24, image_size=32, epochs=30, patience=1, width=4, feature_dim=8,
                              scene="simple", schedule="plateau")
    net, info = base_estimator("box", s, cache=False)
    assert info["max_epochs"] == 30 and info["schedule"] == "plateau" and info["cached"] is False
    assert info["epochs"] == net.metadata["epochs_run"] == len(net.metadata["val_history"])
    assert info["stopped_by"] == net.metadata["stopped_by"]
    if info["stopped_by"] == "patience":
        assert info["epochs"] < 30
    with pytest.raises(ValueError, match="schedule"):
        BaseEstimatorSettings(schedule="step")
