"""The causal gtsam fixed-lag smoother over orientation and angular velocity."""

import math

import numpy as np
import pytest

pytest.importorskip("gtsam")

from orienttrack import quaternion as Q  # noqa: E402
from orienttrack.distributions import Bingham, IsotropicBingham  # noqa: E402
from orienttrack.filters.gtsam_fixed_lag import FixedLagSmoother  # noqa: E402
from orienttrack.filters.motion import sigma_to_kappa  # noqa: E402
from orienttrack.trajectory import integrate_angular_velocities  # noqa: E402


def _spin(n=50, sigma_deg=6.0, seed=0):
    gen = np.random.default_rng(seed)
    omega = np.tile([0.05, -0.02, 0.03], (n - 1, 1))
    q, _ = integrate_angular_velocities(Q.random(rng=gen), omega)
    s = math.radians(sigma_deg)
    z = Q.multiply(q, Q.from_rotvec(s * gen.standard_normal((n, 3))))
    return q, [IsotropicBingham(m, sigma_to_kappa(s)) for m in z]


def test_fixed_lag_smoother_follows_a_spin_better_than_the_frames():
    q, zs = _spin()
    beliefs = FixedLagSmoother(0.005, 0.002, initial_velocity_sigma=0.05).run(zs)
    assert len(beliefs) == len(zs) and all(isinstance(b, Bingham) for b in beliefs)
    est = np.degrees(Q.angle(np.stack([b.mode() for b in beliefs[20:]]), q[20:])).mean()
    raw = np.degrees(Q.angle(np.stack([z.mode() for z in zs[20:]]), q[20:])).mean()
    assert est < 0.6 * raw
    # the belief narrows as frames accumulate: its tangent variance ends below one frame's
    from orienttrack.filters.gtsam_smoother import bingham_tangent_covariance

    assert np.trace(bingham_tangent_covariance(beliefs[-1])[1]) < np.trace(bingham_tangent_covariance(zs[-1])[1])


def test_fixed_lag_smoother_is_causal():
    q, zs = _spin(30)
    full = FixedLagSmoother(0.01, 0.005).run(zs)
    part = FixedLagSmoother(0.01, 0.005).run(zs[:15])
    np.testing.assert_allclose(Q.canonical(np.stack([b.mode() for b in part])),
                               Q.canonical(np.stack([b.mode() for b in full[:15]])), atol=1e-9)


def test_fixed_lag_smoother_carries_missing_frames_and_rejects_bad_input():
    q, zs = _spin(20)
    zs[5:8] = [None] * 3
    assert len(FixedLagSmoother(0.01, 0.005).run(zs)) == 20
    with pytest.raises(ValueError, match="start with a measured frame"):
        FixedLagSmoother(0.01, 0.005).run([None] + zs[1:])
    with pytest.raises(TypeError, match=r"measurements\[1\] must be a Bingham"):
        FixedLagSmoother(0.01, 0.005).run([zs[0], "x"])
    with pytest.raises(ValueError, match="rotation_sigma must be a positive finite number"):
        FixedLagSmoother(0.0, 0.005)
    with pytest.raises(ValueError, match="lag must be at least 2"):
        FixedLagSmoother(0.01, 0.005, lag=1)
    with pytest.raises(ValueError, match=r"power must lie in \(0, 1\]"):
        FixedLagSmoother(0.01, 0.005, power=2.0)
