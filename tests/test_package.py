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


def test_plain_imports_stay_light_up_to_the_package_boundary():
    # every module imported plainly by the experiments, metrics and plots: torch, gtsam and
    # matplotlib load only when a learned estimator, a smoother or a figure is used
    modules = ["orienttrack.metrics", "orienttrack.plot", "orienttrack.plot_beliefs", "orienttrack.hdr",
               "orienttrack.distributions.algebra", "orienttrack.experiments.tracking",
               "orienttrack.experiments.reproduce", "orienttrack.experiments.pipeline",
               "orienttrack.experiments.demo", "orienttrack.cli"]
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "print(','.join(m for m in ('torch', 'gtsam', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
