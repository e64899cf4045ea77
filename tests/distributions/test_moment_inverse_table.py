"""The tabulated inverse of the Bingham moment map (the moment fit's starting point)."""

import numpy as np

from orienttrack.distributions import bingham_moments, fit_bingham_concentrations
from orienttrack.distributions import moment_inverse_table as T
from orienttrack.distributions import normalizer


def _descending_moments(Z):
    _, s = bingham_moments(Z)
    return -np.sort(-s, axis=-1)


def test_shipped_table_matches_a_fresh_build():
    # the file's values are the MLE at the nodes (stored as float32)
    assert T._cube() is not None
    nodes = T.wedge_nodes()
    rng = np.random.default_rng(0)
    pick = nodes[rng.choice(nodes.shape[0], 150, replace=False)]
    fresh = T.build_table(pick)
    n = T.N_NODES
    stored = T._cube()[(pick[:, 0] * n + pick[:, 1]) * n + pick[:, 2]]
    np.testing.assert_allclose(stored, fresh, rtol=2e-6, atol=1e-7)
    # w = z s stays bounded (-1/2 in the Gaussian limit, 0 at the uniform)
    assert np.all(T._cube() <= 0.0) and np.all(T._cube() >= -0.61)


def test_cube_is_symmetric_under_axis_permutations():
    n = T.N_NODES
    cube = T._cube().reshape(n, n, n, 3)
    # swapping two ratios swaps their concentrations
    np.testing.assert_array_equal(cube.transpose(1, 0, 2, 3)[..., [1, 0, 2]], cube)
    np.testing.assert_array_equal(cube.transpose(0, 2, 1, 3)[..., [0, 2, 1]], cube)


def test_start_is_close_to_the_mle():
    rng = np.random.default_rng(1)
    weak = -rng.uniform(0.0, 15.0, size=(400, 3))
    wide = -(10.0 ** rng.uniform(-2, 4, size=(400, 3)))
    for Zfree, bound in ((weak, 5e-3), (wide, 5e-2)):
        Z = np.concatenate([np.zeros((Zfree.shape[0], 1)), -np.sort(-Zfree, axis=1)], axis=1)
        s = _descending_moments(Z)
        start = T.initial_concentrations(s, -normalizer.MAX_CONCENTRATION)
        rel = np.abs(start - Z[:, 1:]) / np.maximum(np.abs(Z[:, 1:]), 1.0)
        assert np.max(rel) < bound
        analytic = normalizer._analytic_start(s, -normalizer.MAX_CONCENTRATION)
        rel_a = np.abs(analytic - Z[:, 1:]) / np.maximum(np.abs(Z[:, 1:]), 1.0)
        assert np.median(rel) < 0.1 * np.median(rel_a)


def test_one_row_start_equals_the_vectorised_one():
    rng = np.random.default_rng(2)
    s = -np.sort(-rng.dirichlet(np.full(4, 0.7), size=500), axis=1)
    s[::50, 3] = 0.0  # a zero moment gives the bound
    lo = -normalizer.MAX_CONCENTRATION
    batch = T.initial_concentrations(s, lo)
    one = np.array([T.initial_concentrations_one(row.tolist(), lo) for row in s])
    np.testing.assert_allclose(one, batch, rtol=1e-13, atol=1e-12)
    assert np.all(np.diff(batch, axis=1) <= 0.0) and np.all(batch[::50, 2] == lo)


def test_fit_without_the_table_falls_back_to_the_analytic_start(monkeypatch):
    Z = np.array([0.0, -2.0, -7.5, -40.0])
    s = bingham_moments(Z)[1]
    with_table = fit_bingham_concentrations(s)
    monkeypatch.setattr(T, "_cube", lambda: None)
    monkeypatch.setattr(T, "_cube_list", lambda: None)
    assert T.initial_concentrations(s[None], -1e6) is None
    for moments in (s, np.stack([s, s[::-1]])):
        got = fit_bingham_concentrations(moments)
        np.testing.assert_allclose(got.reshape(-1, 4)[0], with_table, rtol=1e-9, atol=1e-9)
