"""orienttrack: probabilistic orientation estimation and tracking on SO(3).

Conventions: quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions of active
rotations, in arrays of shape ``(..., 4)``; ``q`` and ``-q`` are the same rotation;
densities are w.r.t. the rotation measure of total volume ``pi**2`` (uniform = ``1/pi**2``,
log ``-2.2895``); ``a.compose(b)`` is the distribution of ``q_a ⊗ q_b``.

``import orienttrack`` loads numpy and scipy only. The learned estimators
(:mod:`orienttrack.learn`, torch), the gtsam smoother and the plots import their heavy
dependencies when they are used.
"""

from . import metrics, quaternion
from .distributions import (
    LOG_UNIFORM_DENSITY,
    UNIFORM_DENSITY,
    Bingham,
    Distribution,
    GridHistogram,
    IsotropicBingham,
    Mixture,
    Particles,
    Uniform,
    bingham_log_normalizer,
)
from .filters import (AttitudeFilter, BinghamFilter, HistogramFilter, ParticleFilter, fuse_views, simulate_imu,
                      simulate_sequence)
from .errors import FormatError
from .grids import Grid, healpix_so3_grid, so3_grid
from .symmetry import ContinuousSymmetry, FiniteSymmetry, symmetric_angle, symmetrize

__version__ = "0.1.0"

__all__ = [
    "quaternion",
    "metrics",
    "FormatError",
    "Distribution",
    "Bingham",
    "IsotropicBingham",
    "Mixture",
    "GridHistogram",
    "Particles",
    "Uniform",
    "bingham_log_normalizer",
    "UNIFORM_DENSITY",
    "LOG_UNIFORM_DENSITY",
    "Grid",
    "so3_grid",
    "healpix_so3_grid",
    "FiniteSymmetry",
    "ContinuousSymmetry",
    "symmetric_angle",
    "symmetrize",
    "BinghamFilter",
    "AttitudeFilter",
    "simulate_imu",
    "HistogramFilter",
    "ParticleFilter",
    "GtsamSmoother",
    "fuse_views",
    "simulate_sequence",
]


def __getattr__(name):
    # the gtsam smoother imports gtsam, so it is loaded on first access only
    if name == "GtsamSmoother":
        from .filters.gtsam_smoother import GtsamSmoother

        return GtsamSmoother
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
