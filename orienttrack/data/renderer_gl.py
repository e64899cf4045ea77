"""OpenGL rasteriser through moderngl with a headless EGL context.

Runs on Mesa's software rasteriser (llvmpipe) without a GPU or display; the system needs
``libegl1``, ``libegl-mesa0`` and ``libgl1-mesa-dri``. The projection, coverage, depth
test and shading follow :mod:`.scene` exactly like :mod:`.renderer_numpy`.

Each instance is one draw call. Its vertices are moved into the camera frame in float64 on
the CPU before the float32 upload, so that poses of a symmetry orbit (whose vertex sets
agree to 1e-16) give bit-identical GPU input; buffers are cached per mesh and rewritten.
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from .scene import Camera, Instance, Light, RasterOutput, snap

__all__ = ["GLRenderer", "available", "get_renderer"]

log = logging.getLogger(__name__)

_VERTEX = """
#version 330
uniform float focal;
uniform float center;
uniform float size;
uniform vec2 near_far;
in vec3 in_pos;
in vec3 in_nrm;
in vec3 in_col;
out vec3 v_nrm;
out vec3 v_col;
out float v_z;
void main() {
    vec3 p = in_pos;
    float uz = focal * p.x + center * p.z;
    float vz = focal * p.y + center * p.z;
    float n = near_far.x, f = near_far.y;
    float A = (f + n) / (f - n);
    float B = -2.0 * f * n / (f - n);
    gl_Position = vec4(2.0 * uz / size - p.z, p.z - 2.0 * vz / size, A * p.z + B, p.z);
    v_nrm = in_nrm;
    v_col = in_col;
    v_z = p.z;
}
"""

_FRAGMENT = """
#version 330
uniform vec3 light_dir;
uniform float intensity;
uniform float ambient;
uniform vec3 tint;
uniform float label;
in vec3 v_nrm;
in vec3 v_col;
in float v_z;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec2 out_aux;
void main() {
    vec3 n = normalize(v_nrm);
    if (!gl_FrontFacing) n = -n;
    float lam = max(dot(n, light_dir), 0.0);
    out_color = vec4(v_col * tint * (ambient + intensity * lam), 1.0);
    out_aux = vec2(v_z, label + 1.0);
}
"""


class GLRenderer:
    """A moderngl context with cached mesh buffers and framebuffers.

    Parameters
    ----------
    backend : str
        moderngl context backend, ``"egl"`` for headless rendering.

    Raises
    ------
    RuntimeError
        If no OpenGL 3.3 context can be created.
    """

    def __init__(self, backend: str = "egl"):
        import moderngl

        try:
            self.ctx = moderngl.create_standalone_context(backend=backend)
        except Exception as exc:  # moderngl raises plain Exceptions for missing libraries
            raise RuntimeError(f"cannot create a headless OpenGL context ({exc})") from exc
        self.prog = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self._vaos: dict = {}
        self._fbos: dict = {}
        self._lock = threading.Lock()

    @property
    def renderer_name(self) -> str:
        """The OpenGL renderer string (``llvmpipe ...`` for Mesa's software path)."""
        return self.ctx.info.get("GL_RENDERER", "unknown")

    def _vao(self, mesh):
        entry = self._vaos.get(id(mesh))
        if entry is not None and entry[0] is mesh:
            return entry[1], entry[2]
        vbo = self.ctx.buffer(reserve=mesh.n_faces * 3 * 9 * 4)
        vao = self.ctx.vertex_array(self.prog, [(vbo, "3f 3f 3f", "in_pos", "in_nrm", "in_col")])
        self._vaos[id(mesh)] = (mesh, vbo, vao)
        return vbo, vao

    def _fbo(self, size: int):
        if size not in self._fbos:
            color = self.ctx.texture((size, size), 4, dtype="f4")
            aux = self.ctx.texture((size, size), 2, dtype="f4")
            depth = self.ctx.depth_renderbuffer((size, size))
            fbo = self.ctx.framebuffer(color_attachments=[color, aux], depth_attachment=depth)
            self._fbos[size] = (fbo, color, aux)
        return self._fbos[size]

    def render_scene(self, instances: list[Instance], camera: Camera, light: Light) -> RasterOutput:
        """Rasterise mesh instances; same contract as :func:`.renderer_numpy.render_scene`."""
        import moderngl

        S = int(camera.size)
        with self._lock:
            fbo, color, aux = self._fbo(S)
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.disable(moderngl.CULL_FACE)
            p = self.prog
            p["focal"].value = float(camera.focal)
            p["center"].value = float(camera.center)
            p["size"].value = float(S)
            p["near_far"].value = (float(camera.near), float(camera.far))
            p["light_dir"].value = tuple(float(x) for x in light.direction)
            p["intensity"].value = float(light.intensity)
            p["ambient"].value = float(light.ambient)
            for inst in instances:
                R = np.asarray(inst.rotation, dtype=np.float64)
                mesh = inst.mesh
                pos = mesh.triangles.reshape(-1, 3) @ R.T + np.asarray(inst.translation, dtype=np.float64)
                nrm = mesh.normals.reshape(-1, 3) @ R.T
                data = np.concatenate([snap(pos), snap(nrm), np.repeat(mesh.colors, 3, axis=0)], axis=1)
                vbo, vao = self._vao(mesh)
                vbo.write(data.astype("f4").tobytes())
                p["tint"].value = tuple(float(x) for x in inst.tint)
                p["label"].value = float(inst.label)
                vao.render(moderngl.TRIANGLES)
            rgb = np.frombuffer(color.read(), dtype="f4").reshape(S, S, 4)[::-1, :, :3]
            ax = np.frombuffer(aux.read(), dtype="f4").reshape(S, S, 2)[::-1]
        lab = np.rint(ax[..., 1]).astype(np.int16) - 1
        drawn = lab >= 0
        return RasterOutput(np.where(drawn[..., None], rgb, 0).astype(np.float32),
                            np.where(drawn, ax[..., 0], 0).astype(np.float32), lab)


_RENDERER: GLRenderer | None = None
_FAILED: str | None = None


def get_renderer() -> GLRenderer:
    """The process-wide :class:`GLRenderer`, created on first use.

    Raises
    ------
    RuntimeError
        If no context can be made (the reason is remembered and re-raised).
    """
    global _RENDERER, _FAILED
    if _RENDERER is not None:
        return _RENDERER
    if _FAILED is not None:
        raise RuntimeError(_FAILED)
    try:
        _RENDERER = GLRenderer()
    except Exception as exc:  # ImportError, RuntimeError, driver errors
        _FAILED = f"OpenGL rendering unavailable: {exc}"
        log.info("%s; using the numpy rasteriser", _FAILED)
        raise RuntimeError(_FAILED) from exc
    return _RENDERER


def available() -> bool:
    """Whether a headless OpenGL context can be created here."""
    try:
        get_renderer()
    except RuntimeError:
        return False
    return True
