"""Grid-matched process noise (kept here for the filters' users): see
:mod:`orienttrack.distributions.grid_noise`."""

from ..distributions.grid_noise import (  # noqa: F401
    grid_matched_noise,
    kernel_mean_squared_angle,
    mean_squared_angle,
)

__all__ = ["grid_matched_noise", "mean_squared_angle", "kernel_mean_squared_angle"]
