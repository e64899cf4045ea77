"""The synthetic pose world: objects with exact symmetries, rendering, datasets, videos.

* :data:`OBJECTS` -- name -> :class:`SyntheticObject` (mesh, ``symmetry``, ``model_points``).
* :func:`render` -- images of an object at object-to-camera rotations (OpenGL through
  moderngl/EGL when available, else a pure-numpy rasteriser).
* :func:`make_dataset`, :func:`render_grid`, :func:`make_video` -- cached generators.
* :class:`PoseNet`, :func:`train_pose_net`, :func:`load_pose_net` -- the base pose CNN
  (torch; imported on first use only; :mod:`.pose_net` gathers :mod:`.pose_cnn`,
  :mod:`.pose_losses` and :mod:`.pose_training`; :func:`torch_threads` runs a block with a
  given number of torch threads).

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions, active rotations.
"""

from ..errors import missing_dependency
from .datasets import GridRenders, PoseDataset, make_dataset, render_grid, stratified_orientations
from .objects import OBJECTS, SyntheticObject, get_object, object_names
from .render import RenderResult, RenderSettings, canonical_pose, gl_available, render, render_full
from .videos import GyroReadings, Video, gyro_readings, make_video

__all__ = [
    "OBJECTS",
    "SyntheticObject",
    "get_object",
    "object_names",
    "render",
    "render_full",
    "RenderSettings",
    "RenderResult",
    "canonical_pose",
    "gl_available",
    "make_dataset",
    "render_grid",
    "stratified_orientations",
    "PoseDataset",
    "GridRenders",
    "make_video",
    "Video",
    "gyro_readings",
    "GyroReadings",
    "PoseNet",
    "train_pose_net",
    "load_pose_net",
    "symmetry_loss",
    "rotation_loss",
    "evaluate_pose_net",
    "torch_threads",
]

_TORCH_NAMES = {"PoseNet", "train_pose_net", "load_pose_net", "symmetry_loss", "rotation_loss", "evaluate_pose_net",
                "torch_threads"}


def __getattr__(name):
    if name in _TORCH_NAMES:
        with missing_dependency(f"orienttrack.data.{name}"):
            from . import pose_net

        return getattr(pose_net, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
