"""Orientation distributions sharing one interface (:class:`Distribution`).

Densities are with respect to the rotation measure of total volume ``pi**2``; the uniform
density is ``1/pi**2``.
"""

from . import algebra
from .base import LOG_UNIFORM_DENSITY, UNIFORM_DENSITY, Distribution, from_dict, load
from .normalizer import (
    bingham_log_normalizer,
    bingham_moment_hessian,
    bingham_moments,
    isotropic_bingham_log_normalizer,
)
from .concentration_fit import fit_bingham_concentrations, fit_isotropic_concentration
from .bingham_sampling import sample_bingham
from .bingham import AmbiguousModeWarning, Bingham, IsotropicBingham
from .mixture import Mixture
from .uniform import Uniform
from .histogram import GridHistogram
from .particles import Particles

__all__ = [
    "Distribution",
    "AmbiguousModeWarning",
    "algebra",
    "Bingham",
    "IsotropicBingham",
    "Mixture",
    "GridHistogram",
    "Particles",
    "Uniform",
    "bingham_log_normalizer",
    "bingham_moments",
    "bingham_moment_hessian",
    "fit_bingham_concentrations",
    "fit_isotropic_concentration",
    "isotropic_bingham_log_normalizer",
    "sample_bingham",
    "from_dict",
    "load",
    "UNIFORM_DENSITY",
    "LOG_UNIFORM_DENSITY",
]
