"""Bring orienttrack into a codebase that already uses scipy and gtsam rotations.

An existing pipeline keeps orientations as ``scipy.spatial.transform.Rotation`` objects
(scalar-last quaternions) and optimises them with gtsam (``Rot3``). This script shows the
boundary conversions and checks them:

1. scipy -> orienttrack and back (``from_scipy`` / ``to_scipy``), and why reordering
   ``as_quat()`` by hand is the bug to avoid;
2. orienttrack distributions evaluated directly on scipy rotations;
3. a distribution turned into a gtsam prior (``to_gtsam`` and the Gaussian tangent
   approximation ``sigma = sqrt(2 / kappa)``), optimised, and read back (``from_gtsam``).

Run: ``python examples/convert_scipy_gtsam.py`` (a few seconds).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from orienttrack import quaternion as Q
from orienttrack.distributions.bingham import IsotropicBingham


def main() -> None:
    rng = np.random.default_rng(0)

    # --- 1. scipy <-> orienttrack -----------------------------------------------------
    # The existing code base: a batch of IMU attitudes as a scipy Rotation.
    attitudes = Rotation.from_euler("zyx", rng.uniform(-60, 60, size=(5, 3)), degrees=True)
    q = Q.from_scipy(attitudes)  # (5, 4), scalar-first (w, x, y, z), canonical sign
    print("scipy as_quat() (x, y, z, w):", np.round(attitudes.as_quat()[0], 4))
    print("orienttrack      (w, x, y, z):", np.round(q[0], 4))

    # Same rotation matrices and the same action on vectors:
    np.testing.assert_allclose(Q.to_matrix(q), attitudes.as_matrix(), atol=1e-12)
    v = rng.standard_normal((5, 3))
    np.testing.assert_allclose(Q.rotate_vectors(q, v), attitudes.apply(v), atol=1e-12)
    # ... the same composition order (p ⊗ q applies q first, like scipy's p * q) ...
    np.testing.assert_allclose(Q.multiply(q[0], q[1]), Q.from_scipy(attitudes[0] * attitudes[1]),
                               atol=1e-12)
    # ... and a lossless round trip (up to the sign q ~ -q).
    back = Q.to_scipy(q)
    assert np.all((back.inv() * attitudes).magnitude() < 1e-12)

    # The bug the helpers prevent: a scalar-last array is still a unit 4-vector, so reading it
    # as scalar-first "works" but is a different rotation.
    wrong = attitudes.as_quat()[0]  # (x, y, z, w) taken as (w, x, y, z)
    err = np.degrees(Q.angle(wrong, q[0]))
    print(f"reading as_quat() as scalar-first would be off by {err:.1f} degrees")
    assert err > 1.0

    # --- 2. distributions accept scipy rotations directly -----------------------------
    estimate = IsotropicBingham(attitudes[0], kappa=200.0)  # mean given as a Rotation
    logp_scipy = estimate.log_prob(attitudes)  # (5,), evaluated on a Rotation batch
    np.testing.assert_allclose(logp_scipy, estimate.log_prob(q), atol=1e-12)
    print("log density of the five attitudes:", np.round(logp_scipy, 2))
    draws = Q.to_scipy(estimate.sample(1000, rng=1))  # samples back to scipy for the old code
    spread = np.degrees(np.median((attitudes[0].inv() * draws).magnitude()))
    print(f"median angle of 1000 draws from the mean: {spread:.2f} deg")

    # --- 3. gtsam ------------------------------------------------------------------------
    try:
        import gtsam
    except ImportError:
        print("gtsam is not installed; skipping the gtsam part")
        return
    rot3 = Q.to_gtsam(q[0])
    np.testing.assert_allclose(rot3.matrix(), attitudes[0].as_matrix(), atol=1e-12)
    assert Q.angle(Q.from_gtsam(rot3), q[0]) < 1e-9
    # gtsam.Rot3.Quaternion takes (w, x, y, z): the same order as orienttrack.
    np.testing.assert_allclose(gtsam.Rot3.Quaternion(*q[0]).matrix(), rot3.matrix(), atol=1e-12)
    np.testing.assert_allclose(rot3.rotate(gtsam.Point3(*v[0])), attitudes[0].apply(v[0]), atol=1e-12)

    # A Bingham belief as a gtsam prior: the rotation-vector error about the mode is close to
    # Gaussian with variance 2/kappa per axis (IsotropicBingham.tangent_std).
    sigma = estimate.tangent_std()
    prior_a = gtsam.PriorFactorRot3(1, Q.to_gtsam(estimate.mode()),
                                    gtsam.noiseModel.Isotropic.Sigma(3, sigma))
    # a second, independent estimate of the same attitude (a second sensor), 6 degrees off
    second = attitudes[0] * Rotation.from_rotvec(np.radians([6.0, 0.0, 0.0]))
    other = IsotropicBingham(second, kappa=50.0)
    prior_b = gtsam.PriorFactorRot3(1, Q.to_gtsam(other.mode()),
                                    gtsam.noiseModel.Isotropic.Sigma(3, other.tangent_std()))
    graph = gtsam.NonlinearFactorGraph()
    graph.add(prior_a)
    graph.add(prior_b)
    init = gtsam.Values()
    init.insert(1, gtsam.Rot3())
    result = gtsam.LevenbergMarquardtOptimizer(graph, init).optimize()
    fused_gtsam = Q.from_gtsam(result.atRot3(1))

    # The exact answer: the product of the two Bingham densities (exponents add).
    fused_exact = estimate.multiply(other).mode()
    gap = np.degrees(Q.angle(fused_gtsam, fused_exact))
    print(f"gtsam fusion vs exact Bingham product: modes {gap:.3f} deg apart")
    assert gap < 0.05
    print("all conversions agree")


if __name__ == "__main__":
    main()
