"""Rendering front end: scenes around an object, backend choice, compositing.

An image of an object at object-to-camera rotation ``q`` (scalar-first quaternion) puts
the object's origin on the optical axis at a fixed, object-specific distance (its
bounding sphere fills 80% of the half-width; camera conventions in :mod:`.scene`) and
adds, each drawn from the image's own random stream and **independent of the pose**:

* a light (random direction on the camera side, random diffuse and ambient intensities),
* a background (random colour, gradient, rectangles and low-frequency texture),
* distractor clutter (random primitives with random colours behind the object),
* an occluder (a random textured convex polygon in front of the object, with some
  probability),
* Gaussian sensor noise.

Because nothing but the mesh depends on ``q``, images of ``q`` and ``q ⊗ g`` for a
symmetry ``g`` of the object show the same surface. To make them identical bit for bit,
the pose is first reduced to a canonical representative of its symmetry orbit
(:func:`canonical_pose`): for a finite group the OpenGL rasteriser can otherwise flip a
pixel on an edge between faces (its result depends on the order of a triangle's
vertices), and for a continuous symmetry the mesh is a faceted approximation of the ideal
solid of revolution, which only the representative makes exactly invariant.
``canonical_symmetry=False`` renders the given pose as is (the tests use it to check
that every mesh has its symmetry group).
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, replace

import numpy as np

from .. import quaternion as quat
from .._validation import as_rng
from . import meshes
from .objects import SyntheticObject, flip_quaternion, get_object
from .scene import Camera, Instance, Light, RasterOutput

__all__ = [
    "RenderSettings",
    "SceneParams",
    "RenderResult",
    "render",
    "render_full",
    "render_scenes",
    "sample_scene",
    "camera_for",
    "object_distance",
    "canonical_pose",
    "resolve_backend",
    "gl_available",
    "random_background",
    "random_light",
    "random_distractors",
    "child_rngs",
    "upsample",
]

log = logging.getLogger(__name__)

_BACKENDS = ("auto", "gl", "numpy")
# a generic direction deciding which half of the axis directions is kept under a flip
_HALF_SPACE = np.array([0.26726124, 0.53452248, 0.80178373])


@dataclass(frozen=True)
class RenderSettings:
    """What goes into an image besides the object.

    Attributes
    ----------
    background : {"random", "plain"}
        Random textured backgrounds, or a uniform mid-grey.
    distractors : int
        Maximum number of clutter objects behind the target (uniform in ``0..distractors``).
    occlusion : float
        Probability in ``[0, 1]`` that an occluder covers part of the object.
    occlusion_size : tuple of float
        Range of the occluder's radius as a fraction of the object's projected radius.
    noise : float
        Standard deviation of the additive Gaussian pixel noise, in units of the
        full intensity range (0.02 is about 5 grey levels).
    lighting : {"random", "uniform"}
        Random light per image, or the fixed head-light (from the camera).
    """

    background: str = "random"
    distractors: int = 3
    occlusion: float = 0.3
    occlusion_size: tuple = (0.35, 0.75)
    noise: float = 0.02
    lighting: str = "random"

    def __post_init__(self):
        if self.background not in ("random", "plain"):
            raise ValueError(f"background must be 'random' or 'plain', got {self.background!r}")
        if self.lighting not in ("random", "uniform"):
            raise ValueError(f"lighting must be 'random' or 'uniform', got {self.lighting!r}")
        if not isinstance(self.distractors, (int, np.integer)) or self.distractors < 0:
            raise ValueError(f"distractors must be an int >= 0, got {self.distractors!r}")
        if not 0.0 <= float(self.occlusion) <= 1.0:
            raise ValueError(f"occlusion must be a probability in [0, 1], got {self.occlusion!r}")
        lo, hi = self.occlusion_size
        if not 0 < lo <= hi:
            raise ValueError(f"occlusion_size must be (lo, hi) with 0 < lo <= hi, got {self.occlusion_size!r}")
        if not np.isfinite(self.noise) or self.noise < 0:
            raise ValueError(f"noise must be a finite std >= 0, got {self.noise!r}")

    @classmethod
    def clean(cls) -> "RenderSettings":
        """Plain background, no clutter, no occlusion, no noise, head-light."""
        return cls(background="plain", distractors=0, occlusion=0.0, noise=0.0, lighting="uniform")

    def as_dict(self) -> dict:
        """JSON-friendly dictionary of the settings."""
        return {"background": self.background, "distractors": int(self.distractors),
                "occlusion": float(self.occlusion), "occlusion_size": [float(x) for x in self.occlusion_size],
                "noise": float(self.noise), "lighting": self.lighting}


@dataclass(frozen=True, eq=False)
class SceneParams:
    """Everything of one image except the object's rotation.

    Attributes
    ----------
    light : Light
    background : ndarray, shape (S, S, 3), float32
        Linear colour behind everything.
    distractors : list of Instance
        Clutter meshes (labels >= 1) placed in the camera frame.
    occluder : ndarray of shape (k, 2) or None
        Convex polygon in image coordinates ``(u, v)`` (pixels), counter-clockwise in
        angle, drawn in front of everything.
    occluder_texture : ndarray of shape (S, S, 3) or None
        Colour of the occluder at each pixel.
    noise : ndarray of shape (S, S, 3) or None
        Additive noise image.
    """

    light: Light
    background: np.ndarray
    distractors: list
    occluder: np.ndarray | None
    occluder_texture: np.ndarray | None
    noise: np.ndarray | None


@dataclass(frozen=True)
class RenderResult:
    """Images and per-pixel ground truth.

    Attributes
    ----------
    images : ndarray, shape (..., S, S, 3), uint8
    depth : ndarray, shape (..., S, S), float32
        Camera-frame depth in metres of the visible surface (occluders sit at half the
        object distance), 0 on the background.
    mask : ndarray, shape (..., S, S), bool
        Visible pixels of the target object.
    visible_fraction : ndarray, shape (...)
        Visible object pixels over the object's pixels without the occluder.
    quaternions : ndarray, shape (..., 4)
        The object-to-camera rotations as given.
    """

    images: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    visible_fraction: np.ndarray
    quaternions: np.ndarray


def camera_for(size: int = 64) -> Camera:
    """The library's square camera (30 degree field of view) at ``size`` pixels."""
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or size < 8:
        raise ValueError(f"size must be an int >= 8 (pixels), got {size!r}")
    return Camera(size=int(size))


def object_distance(obj) -> float:
    """Distance (metres) of the object's origin from the camera along ``+z``."""
    return Camera().distance_for(get_object(obj).radius, fill=0.8)


# ----------------------------------------------------------------------------- backends


def gl_available() -> bool:
    """Whether the OpenGL backend can be used here."""
    try:
        from . import renderer_gl
    except ImportError:  # moderngl missing
        return False
    return renderer_gl.available()


def resolve_backend(backend: str = "auto") -> str:
    """Return ``"gl"`` or ``"numpy"`` for ``backend`` in ``{"auto", "gl", "numpy"}``.

    ``"auto"`` picks OpenGL when a headless context can be made and otherwise the numpy
    rasteriser (logged at INFO level). Asking for ``"gl"`` where it is unavailable raises
    ``RuntimeError``.
    """
    if backend not in _BACKENDS:
        raise ValueError(f"backend must be one of {_BACKENDS}, got {backend!r}")
    if backend == "numpy":
        return "numpy"
    ok = gl_available()
    if backend == "gl" and not ok:
        raise RuntimeError("backend='gl' requested but no headless OpenGL context can be created "
                           "(install moderngl and the EGL/Mesa libraries)")
    if not ok:
        log.info("OpenGL unavailable; rendering with the numpy rasteriser")
    return "gl" if ok else "numpy"


def _rasterizer(backend: str):
    if backend == "gl":
        from . import renderer_gl

        return renderer_gl.get_renderer().render_scene
    from . import renderer_numpy

    return renderer_numpy.render_scene


# ----------------------------------------------------------------------------- scenes

_PRIMITIVES: list | None = None


def _primitives() -> list:
    global _PRIMITIVES
    if _PRIMITIVES is None:
        white = (1.0, 1.0, 1.0)
        _PRIMITIVES = [
            meshes.box((1.0, 0.7, 0.5), white),
            meshes.cylinder(0.4, 1.0, segments=16, side_color=white),
            meshes.icosphere(0.55, 1, white),
            meshes.cone(0.5, 1.0, segments=16, color=white),
        ]
    return _PRIMITIVES


def child_rngs(rng: np.random.Generator, n: int) -> list:
    """``n`` independent generators seeded from ``rng`` (one draw of ``n`` seeds), so that
    each part of a scene has its own stream whatever the others consume."""
    return [np.random.default_rng(s) for s in rng.integers(0, 2**63 - 1, size=n)]


def random_light(gen: np.random.Generator) -> Light:
    """A random directional light on the camera side (intensity 0.5-1.1, ambient 0.15-0.45)."""
    d = gen.standard_normal(3)
    d /= np.linalg.norm(d)
    d[2] = -abs(d[2]) - 0.3  # keep the light on the camera side
    d /= np.linalg.norm(d)
    return Light(d, float(gen.uniform(0.5, 1.1)), float(gen.uniform(0.15, 0.45)))


@functools.lru_cache(maxsize=16)
def _upsample_weights(k: int, size: int):
    x = (np.arange(size) + 0.5) / size * (k - 1)
    i0 = np.clip(np.floor(x).astype(int), 0, k - 2)
    return i0, (x - i0)[:, None]


@functools.lru_cache(maxsize=16)
def _pixel_centres(size: int):
    yy, xx = (np.mgrid[0:size, 0:size] + 0.5) / size
    return yy, xx


def upsample(low: np.ndarray, size: int) -> np.ndarray:
    """Bilinear upsampling of a (k, k, c) array to (size, size, c)."""
    i0, w = _upsample_weights(low.shape[0], size)
    rows = low[i0] * (1 - w[..., None]) + low[i0 + 1] * w[..., None]
    return rows[:, i0] * (1 - w[None, :, :]) + rows[:, i0 + 1] * w[None, :, :]


def random_background(size: int, rng) -> np.ndarray:
    """A random textured background, shape (size, size, 3), float32 in [0, 1].

    Base colour, a linear gradient, 2-6 coloured rectangles and low-frequency colour
    noise, all from ``rng``.
    """
    gen = as_rng(rng)
    yy, xx = _pixel_centres(size)
    base = gen.uniform(0.1, 0.9, 3)
    g = gen.normal(0, 0.25, (2, 3))
    img = base + (xx[..., None] - 0.5) * g[0] + (yy[..., None] - 0.5) * g[1]
    for _ in range(gen.integers(2, 7)):
        x0, y0 = gen.uniform(-0.2, 1.0, 2)
        w, h = gen.uniform(0.1, 0.6, 2)
        # pixels whose centres (c + 0.5) / size lie in [x0, x0 + w) x [y0, y0 + h)
        c0, c1 = (int(np.clip(np.ceil(v * size - 0.5), 0, size)) for v in (x0, x0 + w))
        r0, r1 = (int(np.clip(np.ceil(v * size - 0.5), 0, size)) for v in (y0, y0 + h))
        img[r0:r1, c0:c1] = gen.uniform(0.05, 0.95, 3)
    img = img + upsample(gen.normal(0, 0.08, (6, 6, 3)), size)
    return np.clip(img, 0, 1).astype(np.float32)


def random_distractors(obj: SyntheticObject, camera: Camera, gen, n_max: int) -> list:
    """Up to ``n_max`` random primitive shapes placed behind ``obj`` as clutter (their count
    drawn from ``gen`` too), as a list of posed, labelled :class:`Instance` meshes."""
    if n_max <= 0:
        return []
    k = int(gen.integers(0, n_max + 1))
    prims = _primitives()
    d = object_distance(obj)
    tan = np.tan(np.radians(0.5 * camera.fov_deg))
    out = []
    for j in range(k):
        mesh = prims[int(gen.integers(len(prims)))]
        scale = obj.radius * gen.uniform(0.5, 1.2)
        z = d + obj.radius + scale + gen.uniform(0.0, 2.0) * obj.radius
        xy = gen.uniform(-0.9, 0.9, 2) * tan * z
        R = quat.to_matrix(quat.random(rng=gen)) * scale
        out.append(Instance(mesh, R, np.array([xy[0], xy[1], z]), gen.uniform(0.1, 1.0, 3), label=j + 1))
    return out


def _random_occluder(obj: SyntheticObject, camera: Camera, gen, settings: RenderSettings):
    """Polygon (k, 2) in pixels and its texture, or (None, None)."""
    if settings.occlusion <= 0 or gen.random() >= settings.occlusion:
        return None, None
    S = camera.size
    r_obj = camera.focal * obj.radius / object_distance(obj)
    ang = gen.uniform(0, 2 * np.pi)
    centre = camera.center + r_obj * gen.uniform(0.0, 0.7) * np.array([np.cos(ang), np.sin(ang)])
    radius = r_obj * gen.uniform(*settings.occlusion_size)
    k = int(gen.integers(3, 7))
    phi = np.sort(gen.uniform(0, 2 * np.pi, k))
    rad = radius * gen.uniform(0.7, 1.3, k)
    poly = centre + np.stack([rad * np.cos(phi), rad * np.sin(phi)], 1)
    tex = gen.uniform(0.05, 0.95, 3) + upsample(gen.normal(0, 0.12, (4, 4, 3)), S)
    return poly, np.clip(tex, 0, 1).astype(np.float32)


def polygon_mask(poly: np.ndarray, size: int) -> np.ndarray:
    """Pixels (size, size) whose centres lie inside the polygon (vertices sorted by angle)."""
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    inside = np.ones((size, size), dtype=bool)
    a, b = poly, np.roll(poly, -1, axis=0)
    for (ax, ay), (bx, by) in zip(a, b):
        inside &= (bx - ax) * (yy - ay) - (by - ay) * (xx - ax) >= 0
    return inside


def sample_scene(obj, camera: Camera, rng, settings: RenderSettings | None = None) -> SceneParams:
    """Draw the pose-independent parts of one image.

    Each component (light, background, clutter, occluder, noise) has its own stream
    split off ``rng``, so switching one off does not change the others.
    """
    obj = get_object(obj)
    st = RenderSettings() if settings is None else settings
    gen = as_rng(rng)
    g_light, g_bg, g_clutter, g_occ, g_noise = child_rngs(gen, 5)
    S = camera.size
    light = random_light(g_light) if st.lighting == "random" else Light.headlight()
    if st.background == "random":
        bg = random_background(S, g_bg)
    else:
        bg = np.full((S, S, 3), 0.5, dtype=np.float32)
    distractors = random_distractors(obj, camera, g_clutter, st.distractors)
    poly, tex = _random_occluder(obj, camera, g_occ, st)
    noise = (g_noise.normal(0, st.noise, (S, S, 3)).astype(np.float32) if st.noise > 0 else None)
    return SceneParams(light, bg, distractors, poly, tex, noise)


# ----------------------------------------------------------------------------- poses


def canonical_pose(obj, quaternions) -> np.ndarray:
    """The representative of each pose's symmetry orbit that is rasterised, shape (..., 4).

    For a finite group ``G``: the ``q ⊗ g`` (``g`` in ``G``) with the largest ``|w|``,
    canonical sign. For a continuous symmetry about ``a``: the shortest-arc rotation
    taking ``a`` to ``x = R(q) a``; with a flip, ``x`` is first replaced by ``-x`` when it
    points into the lower half-space of a fixed generic direction. All poses ``q ⊗ g`` of
    an orbit map to the same representative (up to rounding, which the rasterisers'
    coordinate snapping absorbs).
    """
    obj = get_object(obj)
    q = quat.as_quaternion(quaternions, name="quaternions")
    if not obj.is_continuous:
        g = np.asarray(obj.symmetry.elements, dtype=np.float64)
        if len(g) == 1:
            return q
        cand = quat.multiply(q[..., None, :], g)
        best = np.argmax(np.abs(cand[..., 0]), axis=-1)
        rep = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
        return quat.canonical(rep)
    a = obj.continuous_axis
    x = quat.rotate_vectors(q, np.broadcast_to(a, q.shape[:-1] + (3,)))
    if obj.continuous_flip:
        x = np.where((x @ _HALF_SPACE)[..., None] < 0, -x, x)
    c = x @ a
    w = np.cross(np.broadcast_to(a, x.shape), x)
    rep = np.concatenate([(1.0 + c)[..., None], w], axis=-1)
    # x == -a: any half turn about an axis perpendicular to a
    anti = (1.0 + c) < 1e-12
    rep = np.where(anti[..., None], flip_quaternion(a), rep)
    return quat.normalize(rep)


# ----------------------------------------------------------------------------- rendering


def _composite(obj, ras: RasterOutput, scene: SceneParams, camera: Camera):
    S = camera.size
    drawn = ras.label >= 0
    img = np.where(drawn[..., None], ras.rgb, scene.background)
    depth = ras.depth.copy()
    obj_mask = ras.label == 0
    n_obj = int(obj_mask.sum())
    if scene.occluder is not None:
        occ = polygon_mask(scene.occluder, S)
        img = np.where(occ[..., None], scene.occluder_texture, img)
        depth[occ] = 0.5 * object_distance(obj)
        obj_mask = obj_mask & ~occ
    if scene.noise is not None:
        img = img + scene.noise
    img8 = np.rint(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)
    vis = float(obj_mask.sum()) / n_obj if n_obj else 0.0
    return img8, depth, obj_mask, vis


def render_scenes(obj, quaternions, scenes, size: int = 64, backend: str = "auto",
                  canonical_symmetry: bool = True, progress: bool = False) -> RenderResult:
    """Render poses with given scene parameters (one :class:`SceneParams` per pose).

    Parameters
    ----------
    obj : str or SyntheticObject
    quaternions : array_like, shape (n, 4)
        Object-to-camera rotations (scalar-first, either sign).
    scenes : sequence of SceneParams, length n
        Made for a camera of ``size`` pixels.
    size, backend, canonical_symmetry, progress
        As in :func:`render`.

    Returns
    -------
    RenderResult
    """
    obj = get_object(obj)
    camera = camera_for(size)
    q = quat.as_quaternion(quaternions, name="quaternions")
    if q.ndim != 2:
        raise ValueError(f"quaternions must have shape (n, 4) here, got {q.shape}")
    if len(scenes) != len(q):
        raise ValueError(f"need one scene per quaternion, got {len(scenes)} scenes for {len(q)} poses")
    raster = _rasterizer(resolve_backend(backend))
    qr = canonical_pose(obj, q) if canonical_symmetry else q
    R = quat.to_matrix(qr)
    t = np.array([0.0, 0.0, object_distance(obj)])
    n = len(q)
    images = np.empty((n, size, size, 3), dtype=np.uint8)
    depth = np.empty((n, size, size), dtype=np.float32)
    mask = np.empty((n, size, size), dtype=bool)
    vis = np.empty(n)
    it = range(n)
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc=f"render {obj.name}", unit="img")
    for i in it:  # one rasterisation per image
        sc = scenes[i]
        if sc.background.shape[0] != size:
            raise ValueError(f"scene {i} was made for size {sc.background.shape[0]}, not {size}")
        inst = [Instance(obj.mesh, R[i], t, np.ones(3), 0)] + list(sc.distractors)
        images[i], depth[i], mask[i], vis[i] = _composite(obj, raster(inst, camera, sc.light), sc, camera)
    return RenderResult(images, depth, mask, vis, q)


def _settings_from(clean, settings, overrides) -> RenderSettings:
    if settings is not None and not isinstance(settings, RenderSettings):
        raise TypeError(f"settings must be a RenderSettings, got {type(settings).__name__}")
    st = settings if settings is not None else (RenderSettings.clean() if clean else RenderSettings())
    given = {k: v for k, v in overrides.items() if v is not None}
    return replace(st, **given) if given else st


def render_full(obj, quaternions, size: int = 64, rng=None, *, backend: str = "auto", clean: bool = False,
                settings: RenderSettings | None = None, background=None, distractors=None, occlusion=None,
                noise=None, lighting=None, canonical_symmetry: bool = True, progress: bool = False) -> RenderResult:
    """Like :func:`render` but return a :class:`RenderResult` with depth and masks."""
    obj = get_object(obj)
    st = _settings_from(clean, settings, dict(background=background, distractors=distractors,
                                              occlusion=occlusion, noise=noise, lighting=lighting))
    q = quat.as_quaternion(quaternions, name="quaternions")
    batch = q.shape[:-1]
    flat = q.reshape(-1, 4)
    camera = camera_for(size)
    gens = child_rngs(as_rng(rng), len(flat))
    scenes = [sample_scene(obj, camera, g, st) for g in gens]
    res = render_scenes(obj, flat, scenes, size=size, backend=backend,
                        canonical_symmetry=canonical_symmetry, progress=progress)
    return RenderResult(res.images.reshape(batch + res.images.shape[1:]),
                        res.depth.reshape(batch + res.depth.shape[1:]),
                        res.mask.reshape(batch + res.mask.shape[1:]),
                        res.visible_fraction.reshape(batch), q)


def render(obj, quaternions, size: int = 64, rng=None, *, backend: str = "auto", clean: bool = False,
           settings: RenderSettings | None = None, background=None, distractors=None, occlusion=None,
           noise=None, lighting=None, return_depth: bool = False, canonical_symmetry: bool = True,
           progress: bool = False):
    """Render RGB images of an object at given orientations.

    Parameters
    ----------
    obj : str or SyntheticObject
        A key of :data:`orienttrack.data.OBJECTS` or an object.
    quaternions : array_like, shape (..., 4), or scipy Rotation
        Object-to-camera rotations, scalar-first unit quaternions (either sign).
    size : int
        Image side in pixels (64 by default; 128 on request).
    rng : None, int or numpy.random.Generator
        Seed of everything random in the scenes; image ``i`` gets its own stream, so the
        same seed gives the same images and scenes do not depend on the poses.
    backend : {"auto", "gl", "numpy"}
        Rasteriser (see :func:`resolve_backend`).
    clean : bool
        Start from :meth:`RenderSettings.clean` (plain background, head-light, no clutter,
        occlusion or noise) instead of the realistic defaults.
    settings : RenderSettings, optional
        Full settings; the keyword flags below override single fields.
    background, distractors, occlusion, noise, lighting : optional
        Per-flag overrides of :class:`RenderSettings` fields.
    return_depth : bool
        Also return the depth maps (metres, shape (..., size, size)).
    canonical_symmetry : bool
        Render the canonical representative of each pose's symmetry orbit (see the
        module notes); the image is that of the given pose either way.
    progress : bool
        Show a progress bar.

    Returns
    -------
    images : ndarray, shape (..., size, size, 3), uint8
    depth : ndarray, shape (..., size, size), float32
        Only with ``return_depth=True``.

    Raises
    ------
    ValueError
        For bad quaternions, an unknown object or backend, or a bad size or setting.
    """
    res = render_full(obj, quaternions, size, rng, backend=backend, clean=clean, settings=settings,
                      background=background, distractors=distractors, occlusion=occlusion, noise=noise,
                      lighting=lighting, canonical_symmetry=canonical_symmetry, progress=progress)
    return (res.images, res.depth) if return_depth else res.images
