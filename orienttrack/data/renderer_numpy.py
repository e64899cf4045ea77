"""Pure-numpy z-buffer rasteriser (the fallback that needs no system libraries).

Same projection, coverage rule (pixel centres inside or on a triangle), perspective-correct
interpolation and shading model as :mod:`.renderer_gl`; see :mod:`.scene` for the
conventions. Work is vectorised over triangles in chunks of similar screen size and over
the pixels of their bounding boxes; the depth test keeps the nearest candidate per pixel
(ties to the earlier triangle, as a ``GL_LESS`` depth test does).
"""

from __future__ import annotations

import numpy as np

from .scene import Camera, Instance, Light, RasterOutput, snap

__all__ = ["render_scene"]

_CHUNK_PIXELS = 1 << 18


def _gather(instances: list[Instance]):
    pos, nrm, col, lab = [], [], [], []
    for inst in instances:
        R = np.asarray(inst.rotation, dtype=np.float64)
        t = np.asarray(inst.translation, dtype=np.float64)
        tri = inst.mesh.triangles
        pos.append(snap(tri @ R.T + t))
        nrm.append(snap(inst.mesh.normals @ R.T))
        col.append(inst.mesh.colors * np.asarray(inst.tint, dtype=np.float64))
        lab.append(np.full(len(tri), inst.label, dtype=np.int64))
    if not pos:
        return np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, np.int64)
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(col), np.concatenate(lab)


def render_scene(instances: list[Instance], camera: Camera, light: Light) -> RasterOutput:
    """Rasterise mesh instances.

    Parameters
    ----------
    instances : list of Instance
        Meshes placed in the camera frame; draw order breaks exact depth ties.
    camera : Camera
    light : Light

    Returns
    -------
    RasterOutput
        ``rgb`` (H, W, 3) float32, ``depth`` (H, W) float32 metres, ``label`` (H, W) int16.
    """
    S = int(camera.size)
    f, c = camera.focal, camera.center
    pos, nrm, col, lab = _gather(instances)
    z = pos[..., 2]
    keep = np.all((z > camera.near) & (z < camera.far), axis=1)
    pos, nrm, col, lab, z = pos[keep], nrm[keep], col[keep], lab[keep], z[keep]
    uv = f * pos[..., :2] / z[..., None] + c  # (F, 3, 2)
    u, v = uv[..., 0], uv[..., 1]
    area = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (v[:, 1] - v[:, 0]) * (u[:, 2] - u[:, 0])
    x0 = np.clip(np.ceil(u.min(1) - 0.5), 0, S).astype(np.int64)
    x1 = np.clip(np.floor(u.max(1) - 0.5), -1, S - 1).astype(np.int64)
    y0 = np.clip(np.ceil(v.min(1) - 0.5), 0, S).astype(np.int64)
    y1 = np.clip(np.floor(v.max(1) - 0.5), -1, S - 1).astype(np.int64)
    ok = (np.abs(area) > 1e-12) & (x1 >= x0) & (y1 >= y0)
    idx = np.nonzero(ok)[0]
    bw, bh = (x1 - x0 + 1)[idx], (y1 - y0 + 1)[idx]
    order = idx[np.lexsort((bw, bh))]

    cand_pix, cand_z, cand_tri, cand_l = [], [], [], []
    start = 0
    while start < len(order):
        # grow the chunk while the padded box stays within budget
        end = start + 1
        mh, mw = (y1 - y0 + 1)[order[start]], (x1 - x0 + 1)[order[start]]
        while end < len(order):
            t = order[end]
            nh, nw = max(mh, y1[t] - y0[t] + 1), max(mw, x1[t] - x0[t] + 1)
            if (end - start + 1) * nh * nw > _CHUNK_PIXELS:
                break
            mh, mw, end = nh, nw, end + 1
        tri = order[start:end]
        start = end
        px = x0[tri, None, None] + np.arange(mw)[None, None, :]
        py = y0[tri, None, None] + np.arange(mh)[None, :, None]
        valid = (px <= x1[tri, None, None]) & (py <= y1[tri, None, None])
        pu, pv = px + 0.5, py + 0.5
        tu, tv = u[tri][:, :, None, None], v[tri][:, :, None, None]
        a = area[tri][:, None, None]
        e0 = ((tu[:, 2] - tu[:, 1]) * (pv - tv[:, 1]) - (tv[:, 2] - tv[:, 1]) * (pu - tu[:, 1])) / a
        e1 = ((tu[:, 0] - tu[:, 2]) * (pv - tv[:, 2]) - (tv[:, 0] - tv[:, 2]) * (pu - tu[:, 2])) / a
        e2 = 1.0 - e0 - e1
        inside = valid & (e0 >= 0) & (e1 >= 0) & (e2 >= 0)
        k, yy, xx = np.nonzero(inside)
        l = np.stack([e0[k, yy, xx], e1[k, yy, xx], e2[k, yy, xx]], 1)
        tk = tri[k]
        inv_z = np.einsum("nk,nk->n", l, 1.0 / z[tk])
        cand_pix.append(py[k, yy, 0] * S + px[k, 0, xx])
        cand_z.append(1.0 / inv_z)
        cand_tri.append(tk)
        cand_l.append(l)

    rgb = np.zeros((S * S, 3), dtype=np.float32)
    depth = np.zeros(S * S, dtype=np.float32)
    label = np.full(S * S, -1, dtype=np.int16)
    if cand_pix:
        pix = np.concatenate(cand_pix)
        cz = np.concatenate(cand_z)
        ct = np.concatenate(cand_tri)
        cl = np.concatenate(cand_l)
        srt = np.lexsort((ct, cz, pix))
        first = np.ones(len(srt), dtype=bool)
        first[1:] = pix[srt[1:]] != pix[srt[:-1]]
        win = srt[first]
        p, t, l, zz = pix[win], ct[win], cl[win], cz[win]
        # perspective-correct barycentrics
        b = l / z[t] * zz[:, None]
        n = np.einsum("nk,nkd->nd", b, nrm[t])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        front = area[t] < 0  # counter-clockwise in a y-up window is clockwise here
        n[~front] *= -1.0
        lam = np.maximum(n @ np.asarray(light.direction, dtype=np.float64), 0.0)
        shade = light.ambient + light.intensity * lam
        rgb[p] = col[t] * shade[:, None]
        depth[p] = zz
        label[p] = lab[t]
    return RasterOutput(rgb.reshape(S, S, 3), depth.reshape(S, S), label.reshape(S, S))
