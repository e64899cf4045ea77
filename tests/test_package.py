"""The package's public surface and its light import."""

import subprocess
import sys

import orienttrack


def test_import_is_light():
    code = "import sys, orienttrack; print(','.join(m for m in ('torch', 'gtsam', 'matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_public_names():
    for name in [
        "quaternion", "so3_grid", "healpix_so3_grid", "bingham_log_normalizer", "Bingham",
        "IsotropicBingham", "Mixture", "GridHistogram", "Particles", "Uniform",
        "FiniteSymmetry", "ContinuousSymmetry", "symmetric_angle", "symmetrize",
        "BinghamFilter", "HistogramFilter", "ParticleFilter", "fuse_views", "simulate_sequence",
        "GtsamSmoother",
    ]:
        assert hasattr(orienttrack, name), name
    assert orienttrack.Uniform().log_prob(orienttrack.quaternion.identity()) == -__import__("math").log(__import__("math").pi ** 2)
