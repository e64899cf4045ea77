"""Procedural triangle meshes with per-face colours and shading normals.

Everything is in metres in the object frame. A :class:`Mesh` stores triangles with
per-corner shading normals, so curved surfaces (cylinder sides, cones, bowls) can be
shaded smoothly while flat faces stay flat. Faces are wound counter-clockwise seen from
the side their shading normals point to; renderers use the winding to tell which side
of a surface faces the camera (two-sided Lambertian lighting).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_rng

__all__ = [
    "Mesh",
    "merge",
    "box",
    "cylinder",
    "cone",
    "revolution",
    "tube",
    "convex_hull",
    "icosphere",
]


def _unit(v: np.ndarray, axis: int = -1) -> np.ndarray:
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A coloured triangle mesh.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Vertex positions, metres, object frame.
    faces : array_like of int, shape (F, 3)
        Vertex indices of each triangle.
    colors : array_like, shape (F, 3)
        Linear RGB albedo of each face in ``[0, 1]``.
    normals : array_like, shape (F, 3, 3), optional
        Unit shading normal at each face corner; the geometric face normal if omitted.

    Notes
    -----
    On construction the winding of every face is made to agree with its shading
    normals (counter-clockwise seen from the normal side), so builders need not care.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    normals: np.ndarray = field(default=None)

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must have shape (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise ValueError(f"faces must be an integer array of shape (F, 3), got {f.shape} {f.dtype}")
        f = f.astype(np.int64)
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("faces index vertices out of range")
        c = np.broadcast_to(np.asarray(self.colors, dtype=np.float64), (len(f), 3)).copy()
        if np.any(c < 0) or np.any(c > 1):
            raise ValueError("colors must lie in [0, 1]")
        tri = v[f]
        geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        if self.normals is None:
            n = np.repeat(_unit(geo)[:, None, :], 3, axis=1)
        else:
            n = _unit(np.asarray(self.normals, dtype=np.float64))
            if n.shape != (len(f), 3, 3):
                raise ValueError(f"normals must have shape (F, 3, 3), got {n.shape}")
        flip = np.einsum("fi,fi->f", geo, n.sum(axis=1)) < 0
        f = f.copy()
        f[flip] = f[flip][:, ::-1]
        n = n.copy()
        n[flip] = n[flip][:, ::-1]
        for name, arr in (("vertices", v), ("faces", f), ("colors", c), ("normals", n)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def triangles(self) -> np.ndarray:
        """Corner positions of every face, shape (F, 3, 3), metres."""
        return self.vertices[self.faces]

    @property
    def n_faces(self) -> int:
        """Number of triangles."""
        return int(len(self.faces))

    @property
    def areas(self) -> np.ndarray:
        """Triangle areas, shape (F,), square metres."""
        t = self.triangles
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    @property
    def radius(self) -> float:
        """Radius of the smallest origin-centred sphere holding the mesh, metres."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    def sample_surface(self, n: int, rng=None) -> np.ndarray:
        """Points drawn uniformly by area on the surface, shape (n, 3), metres."""
        gen = as_rng(rng)
        a = self.areas
        idx = gen.choice(len(a), size=n, p=a / a.sum())
        r1, r2 = gen.random((2, n))
        s = np.sqrt(r1)
        bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
        return np.einsum("nk,nkd->nd", bary, self.triangles[idx])

    def transformed(self, rotation=None, translation=None, scale: float = 1.0) -> "Mesh":
        """A copy with vertices mapped ``x -> scale * R x + t`` (normals rotated)."""
        R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        t = np.zeros(3) if translation is None else np.asarray(translation, dtype=np.float64)
        return Mesh(scale * self.vertices @ R.T + t, self.faces, self.colors, self.normals @ R.T)

    def recolored(self, colors) -> "Mesh":
        """A copy with new face colours (broadcast to (F, 3))."""
        return Mesh(self.vertices, self.faces, colors, self.normals)


def merge(*meshes: Mesh) -> Mesh:
    """Concatenate meshes into one."""
    verts, faces, cols, norms, off = [], [], [], [], 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces + off)
        cols.append(m.colors)
        norms.append(m.normals)
        off += len(m.vertices)
    return Mesh(np.concatenate(verts), np.concatenate(faces), np.concatenate(cols), np.concatenate(norms))


def box(extents, colors=(0.7, 0.7, 0.7)) -> Mesh:
    """Axis-aligned box centred at the origin.

    Parameters
    ----------
    extents : array_like, shape (3,)
        Side lengths along x, y, z, metres.
    colors : array_like, shape (3,) or (6, 3)
        One colour, or one per face in the order +x, -x, +y, -y, +z, -z.
    """
    h = 0.5 * np.asarray(extents, dtype=np.float64)
    cols = np.broadcast_to(np.asarray(colors, dtype=np.float64), (6, 3))
    verts, faces, fcols, norms = [], [], [], []
    for k, (axis, sign) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)]):
        u, w = [(1, 2), (2, 0), (0, 1)][axis]
        n = np.zeros(3)
        n[axis] = sign
        corners = []
        for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]:
            p = np.zeros(3)
            p[axis] = sign * h[axis]
            p[u] = a * h[u]
            p[w] = b * h[w]
            corners.append(p)
        base = len(verts)
        verts.extend(corners)
        for tri in ([0, 1, 2], [0, 2, 3]):
            faces.append([base + i for i in tri])
            fcols.append(cols[k])
            norms.append([n, n, n])
    return Mesh(np.array(verts), np.array(faces), np.array(fcols), np.array(norms))


def revolution(profile, segments: int = 48, color=(0.7, 0.7, 0.7), smooth: bool = True) -> Mesh:
    """Surface of revolution about the z axis.

    Parameters
    ----------
    profile : array_like, shape (m, 2)
        Points ``(r, z)`` (metres, ``r >= 0``) of the generating curve, in order.
        Points with ``r == 0`` become poles.
    segments : int
        Number of angular segments.
    color : array_like, shape (3,) or (m-1, 3)
        One colour, or one per profile segment.
    smooth : bool
        Smooth shading normals across the angular direction (the profile direction
        is smoothed too, except at corners sharper than 30 degrees).
    """
    prof = np.asarray(profile, dtype=np.float64)
    m = len(prof)
    cols = np.broadcast_to(np.asarray(color, dtype=np.float64), (m - 1, 3))
    phi = 2 * np.pi * np.arange(segments) / segments
    c, s = np.cos(phi), np.sin(phi)
    ring = np.stack([prof[:, 0, None] * c, prof[:, 0, None] * s, np.repeat(prof[:, 1, None], segments, 1)], -1)
    verts = ring.reshape(-1, 3)
    # profile-plane normals of each segment: tangent (dr, dz) -> (dz, -dr)
    d = np.diff(prof, axis=0)
    seg_n = _unit(np.stack([d[:, 1], -d[:, 0]], axis=1))
    faces, fcols, norms = [], [], []
    for i in range(m - 1):
        ni = seg_n[i]
        # per-end normals: average with the neighbour segment when the bend is gentle
        ends = []
        for j, nb in ((i, i - 1), (i + 1, i + 1)):
            nn = ni
            if smooth and 0 <= nb < m - 1 and np.dot(seg_n[nb], ni) > np.cos(np.radians(30)):
                nn = _unit(ni + seg_n[nb])
            ends.append(nn)
        for k in range(segments):
            k2 = (k + 1) % segments
            a, b = i * segments + k, i * segments + k2
            cc, dd = (i + 1) * segments + k2, (i + 1) * segments + k
            ang = [phi[k], phi[k2], phi[k2], phi[k]]
            if not smooth:
                mid = 0.5 * (phi[k] + phi[k2] + (2 * np.pi if k2 == 0 else 0))
                ang = [mid] * 4
            en = [ends[0], ends[0], ends[1], ends[1]]
            cn = [np.array([e[0] * np.cos(t), e[0] * np.sin(t), e[1]]) for e, t in zip(en, ang)]
            quad = [a, b, cc, dd]
            for tri in ([0, 1, 2], [0, 2, 3]):
                p = verts[[quad[t] for t in tri]]
                if np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0])) < 1e-14:
                    continue  # degenerate triangle at a pole
                faces.append([quad[t] for t in tri])
                fcols.append(cols[i])
                norms.append([cn[t] for t in tri])
    return Mesh(verts, np.array(faces), np.array(fcols), np.array(norms))


def cylinder(radius: float, height: float, segments: int = 48, side_color=(0.7, 0.7, 0.7),
             top_color=None, bottom_color=None) -> Mesh:
    """Closed cylinder about z, centred at the origin, metres.

    ``top_color`` / ``bottom_color`` default to ``side_color``.
    """
    top = side_color if top_color is None else top_color
    bot = side_color if bottom_color is None else bottom_color
    r, h = float(radius), 0.5 * float(height)
    prof = [(0.0, -h), (r, -h), (r, h), (0.0, h)]
    return revolution(prof, segments, color=[bot, side_color, top])


def cone(radius: float, height: float, segments: int = 48, color=(0.7, 0.7, 0.7)) -> Mesh:
    """Closed cone about z: base disc at ``z = -height/4`` and apex at ``z = 3 height/4``.

    The origin is the centroid of the solid cone.
    """
    r, h = float(radius), float(height)
    prof = [(0.0, -0.25 * h), (r, -0.25 * h), (0.0, 0.75 * h)]
    return revolution(prof, segments, color=color)


def tube(path, radius: float, sides: int = 12, color=(0.7, 0.7, 0.7)) -> Mesh:
    """A tube of circular section along a polyline (open ends), metres.

    Parameters
    ----------
    path : array_like, shape (k, 3)
        Centre-line points.
    radius : float
        Tube radius.
    sides : int
        Vertices around the section.
    """
    p = np.asarray(path, dtype=np.float64)
    k = len(p)
    tang = np.gradient(p, axis=0)
    tang = _unit(tang)
    ref = np.array([0.0, 1.0, 0.0])
    u = _unit(np.cross(tang, ref))
    w = np.cross(tang, u)
    ang = 2 * np.pi * np.arange(sides) / sides
    dirs = np.cos(ang)[None, :, None] * u[:, None, :] + np.sin(ang)[None, :, None] * w[:, None, :]
    verts = (p[:, None, :] + radius * dirs).reshape(-1, 3)
    vn = dirs.reshape(-1, 3)
    faces = []
    for i in range(k - 1):
        for j in range(sides):
            j2 = (j + 1) % sides
            a, b, c, d = i * sides + j, i * sides + j2, (i + 1) * sides + j2, (i + 1) * sides + j
            faces += [[a, b, c], [a, c, d]]
    faces = np.array(faces)
    return Mesh(verts, faces, color, vn[faces])


def convex_hull(points, color=(0.7, 0.7, 0.7)) -> Mesh:
    """Flat-shaded convex hull of ``points`` (shape (k, 3)), faces wound outwards."""
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, dtype=np.float64)
    hull = ConvexHull(pts)
    faces = hull.simplices.copy()
    tri = pts[faces]
    geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = hull.equations[:, :3]
    flip = np.einsum("fi,fi->f", geo, outward) < 0
    faces[flip] = faces[flip][:, ::-1]
    n = np.repeat(outward[:, None, :], 3, axis=1)
    return Mesh(pts, faces, color, n)


def icosphere(radius: float = 1.0, subdivisions: int = 1, color=(0.7, 0.7, 0.7)) -> Mesh:
    """Smooth-shaded sphere from a subdivided icosahedron, metres."""
    g = (1 + 5**0.5) / 2
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
                  [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], float)
    v = _unit(v)
    from scipy.spatial import ConvexHull

    f = ConvexHull(v).simplices
    for _ in range(subdivisions):
        edges = {}
        verts = list(v)
        new_faces = []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in edges:
                verts.append(_unit(verts[a] + verts[b]))
                edges[key] = len(verts) - 1
            return edges[key]

        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        v, f = np.array(verts), np.array(new_faces)
    return Mesh(radius * v, f, color, v[f])
