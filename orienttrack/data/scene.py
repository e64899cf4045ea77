"""Camera, light and mesh instances: the scene description handed to a rasteriser.

Camera convention (OpenCV-like): a pinhole camera at the origin looking down ``+z``,
``x`` to the right and ``y`` down in the image; pixel ``(row, col)`` has its centre at
image coordinates ``(u, v) = (col + 0.5, row + 0.5)``, with
``u = f x / z + c`` and ``v = f y / z + c``. A mesh instance maps object-frame points
``p`` to camera-frame points ``R p + t``.

Shading is two-sided Lambertian: ``albedo * tint * (ambient + intensity * max(0, n·l))``,
with ``n`` the interpolated shading normal turned towards the camera side of the face and
``l`` the unit direction towards the light in the camera frame. Both rasterisers
(:mod:`.renderer_gl`, :mod:`.renderer_numpy`) implement exactly this model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .meshes import Mesh

__all__ = ["Camera", "Light", "Instance", "RasterOutput", "snap"]

_SNAP = 2.0**30


def snap(x: np.ndarray) -> np.ndarray:
    """Round camera-frame coordinates to multiples of 2**-30 (about 1e-9 m).

    Poses of one symmetry orbit give vertex sets that agree to ~1e-16 but not bit for bit;
    rounding them to a fixed grid makes the rasteriser input identical (except with
    probability ~1e-8 per coordinate), so the images are too.
    """
    return np.round(np.asarray(x, dtype=np.float64) * _SNAP) / _SNAP


@dataclass(frozen=True)
class Camera:
    """Square pinhole camera.

    Attributes
    ----------
    size : int
        Image width and height, pixels.
    fov_deg : float
        Full field of view, degrees.
    near, far : float
        Clipping distances, metres.
    """

    size: int = 64
    fov_deg: float = 30.0
    near: float = 0.01
    far: float = 10.0

    @property
    def focal(self) -> float:
        """Focal length in pixels."""
        return 0.5 * self.size / np.tan(np.radians(0.5 * self.fov_deg))

    @property
    def center(self) -> float:
        """Principal point coordinate (both axes), pixels."""
        return 0.5 * self.size

    def distance_for(self, radius: float, fill: float = 0.8) -> float:
        """Distance (metres) at which a sphere of ``radius`` spans ``fill`` of the half-width."""
        return float(radius) / (fill * np.tan(np.radians(0.5 * self.fov_deg)))

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project camera-frame points ``(..., 3)`` to image coordinates ``(..., 2)`` (u, v)."""
        p = np.asarray(points, dtype=np.float64)
        return self.focal * p[..., :2] / p[..., 2:3] + self.center


@dataclass(frozen=True)
class Light:
    """Directional light in the camera frame.

    Attributes
    ----------
    direction : ndarray, shape (3,)
        Unit vector from the surface towards the light, camera frame.
    intensity : float
        Diffuse intensity.
    ambient : float
        Ambient term.
    """

    direction: np.ndarray
    intensity: float = 0.8
    ambient: float = 0.3

    @staticmethod
    def headlight(intensity: float = 0.75, ambient: float = 0.35) -> "Light":
        """Light from the camera (direction ``-z``): the uniform lighting of grid renders."""
        return Light(np.array([0.0, 0.0, -1.0]), intensity, ambient)


@dataclass(frozen=True, eq=False)
class Instance:
    """A mesh placed in the camera frame.

    Attributes
    ----------
    mesh : Mesh
    rotation : ndarray, shape (3, 3)
        Object-to-camera rotation matrix.
    translation : ndarray, shape (3,)
        Object origin in the camera frame, metres.
    tint : ndarray, shape (3,)
        Multiplier of the face colours.
    label : int
        Non-negative id written to the label image (0 is the target object).
    """

    mesh: Mesh
    rotation: np.ndarray
    translation: np.ndarray
    tint: np.ndarray = field(default_factory=lambda: np.ones(3))
    label: int = 0


@dataclass(frozen=True)
class RasterOutput:
    """What a rasteriser returns for one scene.

    Attributes
    ----------
    rgb : ndarray, shape (H, W, 3), float32
        Shaded linear colour; 0 where nothing was drawn.
    depth : ndarray, shape (H, W), float32
        Camera-frame ``z`` of the visible surface, metres; 0 where nothing was drawn.
    label : ndarray, shape (H, W), int16
        Instance label of the visible surface, ``-1`` where nothing was drawn.
    """

    rgb: np.ndarray
    depth: np.ndarray
    label: np.ndarray
