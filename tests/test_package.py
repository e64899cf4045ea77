"""The package's public surface and its light import."""

import subprocess
import sys

import orienttrack


def test_import_is_light():
    # no heavy dependency, and no compiled kernel: numba and the orienttrack._kernels modules
    # load when a kernel is first needed
    code = ("import sys, orienttrack\n"
            "heavy = ('torch', 'gtsam', 'matplotlib', 'numba', 'llvmlite')\n"
            "print(','.join(m for m in sys.modules if m.split('.')[0] in heavy\n"
            "               or m.startswith('orienttrack._kernels.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_kernels_load_on_first_use():
    code = ("import sys, orienttrack\n"
            "v = float(orienttrack.bingham_log_normalizer([0.0, -1.0, -2.0, -3.0]))\n"
            "print('numba' in sys.modules, 'orienttrack._kernels.bingham_normaliser' in sys.modules, repr(v))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded_numba, loaded_kernel, value = out.stdout.split()
    assert loaded_numba == "True" and loaded_kernel == "True"
    assert float(value) == float(orienttrack.bingham_log_normalizer([0.0, -1.0, -2.0, -3.0]))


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
