"""Synthetic videos: an object turning along a smooth trajectory, with occlusion events.

The ground-truth motion is :func:`orienttrack.trajectory.random_trajectory` (body-frame
AR(1) angular velocity, the filters' simulator model). The scene is static for the whole
video -- one background, one set of distractors, one light -- and each frame gets its own
sensor noise. An *occlusion event* is a textured polygon that slides across the object
over a contiguous run of frames (entering on one side and leaving on the other), so the
visible fraction dips and recovers.

:func:`gyro_readings` turns a video's true body rates into those of a gyroscope filming
along: white noise per axis and a constant bias unknown to the filters.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..trajectory import random_trajectory
from . import cache as _cache
from .objects import get_object
from .render import (RenderSettings, SceneParams, camera_for, child_rngs, object_distance, random_background,
                     random_distractors, random_light, render_scenes, resolve_backend, upsample)
from .scene import Light

__all__ = ["GyroReadings", "Video", "gyro_readings", "make_video", "occlusion_schedule"]


@dataclass(frozen=True, eq=False)
class Video:
    """A rendered sequence with its ground truth.

    Attributes
    ----------
    object_name : str
    frames : ndarray, shape (T, S, S, 3), uint8
    quaternions : ndarray, shape (T, 4)
        Object-to-camera rotations, sign-continuous, ``q[t+1] = q[t] ⊗ deltas[t]``.
    deltas : ndarray, shape (T-1, 4)
        Body-frame increments.
    angular_velocities : ndarray, shape (T-1, 3)
        Body-frame rotation vectors, radians per frame.
    visible_fraction : ndarray, shape (T,)
        Fraction of the object's pixels not hidden by an occluder.
    occluded : ndarray, shape (T,), bool
        Frames during an occlusion event.
    params : dict
        Generation parameters.
    """

    object_name: str
    frames: np.ndarray
    quaternions: np.ndarray
    deltas: np.ndarray
    angular_velocities: np.ndarray
    visible_fraction: np.ndarray
    occluded: np.ndarray
    params: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(len(self.frames))


def occlusion_schedule(n_frames: int, n_events: int, length: tuple, rng) -> list[tuple[int, int]]:
    """Random non-overlapping ``(start, stop)`` frame ranges of occlusion events.

    Parameters
    ----------
    n_frames : int
    n_events : int
        Number of events wanted; fewer are returned when they do not fit.
    length : (int, int)
        Range of event lengths in frames (inclusive).
    rng : numpy.random.Generator
    """
    lo, hi = int(length[0]), int(length[1])
    if not 1 <= lo <= hi:
        raise ValueError(f"occlusion_length must be (lo, hi) with 1 <= lo <= hi, got {length!r}")
    taken = np.zeros(n_frames, dtype=bool)
    events = []
    for _ in range(n_events):
        for _attempt in range(20):
            L = int(rng.integers(lo, hi + 1))
            if L > n_frames:
                break
            s = int(rng.integers(0, n_frames - L + 1))
            if not taken[max(s - 1, 0):s + L + 1].any():
                taken[s:s + L] = True
                events.append((s, s + L))
                break
    return sorted(events)


def _event_polygons(obj, camera, start, stop, gen):
    """Per-frame polygons of one event sliding across the object, and its texture."""
    r_obj = camera.focal * obj.radius / object_distance(obj)
    k = int(gen.integers(4, 7))
    phi = np.sort(gen.uniform(0, 2 * np.pi, k))
    rad = r_obj * gen.uniform(0.45, 0.8) * gen.uniform(0.75, 1.25, k)
    shape = np.stack([rad * np.cos(phi), rad * np.sin(phi)], 1)
    heading = gen.uniform(0, 2 * np.pi)
    d = np.array([np.cos(heading), np.sin(heading)])
    offset = gen.uniform(-0.4, 0.4) * r_obj * np.array([-d[1], d[0]])
    travel = 2.2 * r_obj
    s = np.linspace(-1.0, 1.0, stop - start)
    centres = camera.center + offset + s[:, None] * travel * d
    tex = gen.uniform(0.05, 0.95, 3) + upsample(gen.normal(0, 0.12, (4, 4, 3)), camera.size)
    return [c + shape for c in centres], np.clip(tex, 0, 1).astype(np.float32)


def make_video(obj, n_frames: int = 100, seed: int = 0, size: int = 64, *, angular_speed: float = 0.05,
               smoothness: float = 0.9, occlusion_events: int = 1, occlusion_length: tuple = (10, 25),
               settings: RenderSettings | None = None, backend: str = "auto", cache: bool = True,
               progress: bool = False) -> Video:
    """Render a video of an object along a smooth random trajectory.

    Parameters
    ----------
    obj : str or SyntheticObject
    n_frames : int
        Number of frames ``T``.
    seed : int
        Seed of the trajectory, the scene and the noise.
    size : int
        Frame side, pixels.
    angular_speed : float
        Mean rotation per frame, radians.
    smoothness : float
        AR(1) coefficient of the body-frame angular velocity, in ``[0, 1)``.
    occlusion_events : int
        Number of occluders sliding across the object (non-overlapping in time).
    occlusion_length : (int, int)
        Range of the events' lengths, frames.
    settings : RenderSettings, optional
        Background, clutter, noise and lighting settings (its per-image ``occlusion``
        probability is ignored; occlusion comes from the events).
    backend, cache, progress
        As in :func:`orienttrack.data.make_dataset`.

    Returns
    -------
    Video
    """
    o = get_object(obj)
    if not isinstance(n_frames, (numbers.Integral, np.integer)) or n_frames < 1:
        raise ValueError(f"n_frames must be an int >= 1, got {n_frames!r}")
    if not isinstance(occlusion_events, (numbers.Integral, np.integer)) or occlusion_events < 0:
        raise ValueError(f"occlusion_events must be an int >= 0, got {occlusion_events!r}")
    st = settings if settings is not None else RenderSettings()
    used = resolve_backend(backend)
    params = {"object": o.name, "n_frames": int(n_frames), "seed": int(seed), "size": int(size),
              "angular_speed": float(angular_speed), "smoothness": float(smoothness),
              "occlusion_events": int(occlusion_events), "occlusion_length": [int(x) for x in occlusion_length],
              "settings": st.as_dict(), "backend": used}
    gen = np.random.default_rng(int(seed))
    g_traj, g_scene, g_occ, g_noise = child_rngs(gen, 4)
    traj = random_trajectory(int(n_frames), g_traj, angular_speed=angular_speed, smoothness=smoothness)
    events = occlusion_schedule(int(n_frames), int(occlusion_events), occlusion_length, g_occ)
    if cache:
        hit = _cache.load("video", o.name, params, required=("frames", "visible_fraction", "occluded"))
        if hit is not None:
            return Video(o.name, hit["frames"], traj.quaternions, traj.deltas, traj.angular_velocities,
                         hit["visible_fraction"], hit["occluded"], params)
    camera = camera_for(size)
    g_light, g_bg, g_clutter = child_rngs(g_scene, 3)
    light = random_light(g_light) if st.lighting == "random" else Light.headlight()
    bg = random_background(size, g_bg) if st.background == "random" else np.full((size, size, 3), 0.5, np.float32)
    distractors = random_distractors(o, camera, g_clutter, st.distractors)
    polys: list = [None] * int(n_frames)
    texs: list = [None] * int(n_frames)
    occluded = np.zeros(int(n_frames), dtype=bool)
    for s, e in events:
        ps, tex = _event_polygons(o, camera, s, e, g_occ)
        for t, p in zip(range(s, e), ps):
            polys[t], texs[t] = p, tex
        occluded[s:e] = True
    scenes = []
    for t in range(int(n_frames)):
        noise = g_noise.normal(0, st.noise, (size, size, 3)).astype(np.float32) if st.noise > 0 else None
        scenes.append(SceneParams(light, bg, distractors, polys[t], texs[t], noise))
    res = render_scenes(o, traj.quaternions, scenes, size=size, backend=used, progress=progress)
    video = Video(o.name, res.images, traj.quaternions, traj.deltas, traj.angular_velocities,
                  res.visible_fraction, occluded, params)
    if cache:
        _cache.store("video", o.name, params, {"frames": video.frames, "visible_fraction": video.visible_fraction,
                                               "occluded": occluded})
    return video


@dataclass(frozen=True)
class GyroReadings:
    """Measured body rates of a video (a simulated gyroscope).

    Attributes
    ----------
    rates : ndarray, shape (T-1, 3)
        ``angular_velocities + bias + noise``, radians per frame (body frame).
    bias : ndarray, shape (3,)
        The constant bias, radians per frame.
    noise_sigma : float
        Per-axis standard deviation of the white noise, radians per frame.
    """

    rates: np.ndarray
    bias: np.ndarray
    noise_sigma: float


def gyro_readings(video, noise_deg: float = 1.0, bias_deg: float = 0.5, seed: int = 0) -> GyroReadings:
    """Simulate a gyroscope on a video: true body rates plus white noise and a constant bias.

    Parameters
    ----------
    video : Video or array_like of shape (T-1, 3)
        A video (its ``angular_velocities``) or the true body rates, radians per frame.
    noise_deg : float
        Per-axis standard deviation of the white noise, degrees per frame (default 1).
    bias_deg : float
        Magnitude of the bias on each axis, degrees per frame (default 0.5), with a random
        sign per axis (so ``|bias| = sqrt(3) bias_deg``).
    seed : int
        Seed of the signs and the noise.

    Returns
    -------
    GyroReadings
    """
    omega = np.asarray(getattr(video, "angular_velocities", video), dtype=np.float64)
    if omega.ndim != 2 or omega.shape[1] != 3 or not np.all(np.isfinite(omega)):
        raise ValueError(f"video must be a Video or finite rates of shape (T-1, 3), got shape {omega.shape}")
    for name, v in (("noise_deg", noise_deg), ("bias_deg", bias_deg)):
        if isinstance(v, bool) or not isinstance(v, (numbers.Real, np.floating, np.integer)) \
                or not (math.isfinite(float(v)) and float(v) >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 (degrees per frame), got {v!r}")
    gen = np.random.default_rng(int(seed))
    bias = math.radians(float(bias_deg)) * gen.choice([-1.0, 1.0], size=3)
    sigma = math.radians(float(noise_deg))
    rates = omega + bias + sigma * gen.standard_normal(omega.shape)
    return GyroReadings(rates, bias, sigma)
