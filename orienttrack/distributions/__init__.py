"""Orientation distributions sharing one interface (:class:`Distribution`).

Densities are with respect to the rotation measure of total volume ``pi**2``; the uniform
density is ``1/pi**2``.
"""

from .base import LOG_UNIFORM_DENSITY, UNIFORM_DENSITY, Distribution, from_dict, load
from .normalizer import bingham_log_normalizer, bingham_moments
from .bingham import Bingham, IsotropicBingham
from .mixture import Mixture
from .uniform import Uniform
from .histogram import GridHistogram
from .particles import Particles

__all__ = [
    "Distribution",
    "Bingham",
    "IsotropicBingham",
    "Mixture",
    "GridHistogram",
    "Particles",
    "Uniform",
    "bingham_log_normalizer",
    "bingham_moments",
    "from_dict",
    "load",
    "UNIFORM_DENSITY",
    "LOG_UNIFORM_DENSITY",
]
