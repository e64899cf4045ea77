"""Datasets of rendered images with ground-truth orientations, and grid renders.

* :func:`make_dataset` -- ``n`` images of one object at uniformly random orientations
  (``orientations="uniform"``), or at orientations resampled so that every cell of a
  coarse grid gets the same number of images (``"stratified"``, the paper's
  resampling over its coarse grid), with the realistic scene defaults of :func:`render`.
* :func:`render_grid` -- one clean image (plain background, head-light, no clutter,
  occlusion or noise) per vertex of a rotation grid: the reference images of the
  learned-comparison estimator.

Both are deterministic given their arguments and cached as npz files (see :mod:`.cache`).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

from .. import grids
from .. import quaternion as quat
from .._validation import as_rng
from . import cache as _cache
from .objects import get_object
from .render import RenderSettings, render_full, resolve_backend

__all__ = ["PoseDataset", "GridRenders", "make_dataset", "render_grid", "stratified_orientations"]


@dataclass(frozen=True, eq=False)
class PoseDataset:
    """Images of one object with their ground-truth rotations.

    Attributes
    ----------
    object_name : str
        Key of :data:`orienttrack.data.OBJECTS`.
    images : ndarray, shape (n, S, S, 3), uint8
    quaternions : ndarray, shape (n, 4)
        Object-to-camera rotations, scalar-first, canonical sign.
    visible_fraction : ndarray, shape (n,)
        Fraction of the object's pixels not hidden by the occluder.
    params : dict
        The generation parameters (JSON-friendly).
    """

    object_name: str
    images: np.ndarray
    quaternions: np.ndarray
    visible_fraction: np.ndarray
    params: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(len(self.images))

    @property
    def object(self):
        """The :class:`~.objects.SyntheticObject`."""
        return get_object(self.object_name)

    @property
    def symmetry(self):
        """The object's symmetry group."""
        return self.object.symmetry

    @property
    def size(self) -> int:
        """Image side, pixels."""
        return int(self.images.shape[1])

    def subset(self, index) -> "PoseDataset":
        """The images selected by ``index`` (slice, integer array or boolean mask)."""
        return PoseDataset(self.object_name, self.images[index], self.quaternions[index],
                           self.visible_fraction[index], dict(self.params))

    def split(self, test_fraction: float = 0.2) -> tuple["PoseDataset", "PoseDataset"]:
        """``(train, test)``: the last ``round(test_fraction * n)`` images are the test set.

        The images are independent draws, so a split by position is a random split.
        """
        if not 0.0 < test_fraction < 1.0:
            raise ValueError(f"test_fraction must lie in (0, 1), got {test_fraction}")
        n_test = int(round(test_fraction * len(self)))
        if n_test == 0 or n_test == len(self):
            raise ValueError(f"test_fraction {test_fraction} leaves an empty split of {len(self)} images")
        cut = len(self) - n_test
        return self.subset(slice(0, cut)), self.subset(slice(cut, None))


@dataclass(frozen=True, eq=False)
class GridRenders:
    """Clean renders of every vertex of a rotation grid.

    Attributes
    ----------
    object_name : str
    images : ndarray, shape (N, S, S, 3), uint8
    quaternions : ndarray, shape (N, 4)
        The grid vertices (object-to-camera rotations), in grid order.
    grid : str
        ``"so3"`` (600-cell subdivision) or ``"healpix"``.
    level : int
    """

    object_name: str
    images: np.ndarray
    quaternions: np.ndarray
    grid: str
    level: int

    def __len__(self) -> int:
        return int(len(self.images))


def _check_int(x, name, minimum):
    if not isinstance(x, (numbers.Integral, np.integer)) or isinstance(x, bool) or x < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {x!r}")
    return int(x)


def _grid(kind: str, level: int):
    if kind == "so3":
        return grids.so3_grid(level)
    if kind == "healpix":
        return grids.healpix_so3_grid(level)
    raise ValueError(f"grid must be 'so3' or 'healpix', got {kind!r}")


def stratified_orientations(n: int, rng=None, grid_level: int = 1, grid: str = "so3") -> np.ndarray:
    """Random rotations with (almost) equal counts in every cell of a grid.

    Each of the ``N`` Voronoi cells of the grid receives ``floor(n/N)`` or ``ceil(n/N)``
    rotations drawn uniformly within the cell (by rejection from the uniform
    distribution); the cells getting the extra ones are random. The order is shuffled.

    Parameters
    ----------
    n : int
        Number of rotations.
    rng : None, int or numpy.random.Generator
    grid_level : int
        Level of the grid (``so3`` level 1: 420 cells, about 26 degrees).
    grid : {"so3", "healpix"}

    Returns
    -------
    ndarray, shape (n, 4)
        Canonical-sign unit quaternions.
    """
    n = _check_int(n, "n", 1)
    gen = as_rng(rng)
    g = _grid(grid, grid_level)
    N = len(g)
    quota = np.full(N, n // N)
    quota[gen.choice(N, size=n % N, replace=False)] += 1
    out = np.empty((n, 4))
    filled = 0
    need = quota.copy()
    while filled < n:
        cand = quat.random(max(4 * (n - filled), 1024), rng=gen)
        cell = g.nearest(cand)[0][:, 0]
        order = np.argsort(cell, kind="stable")
        cell_sorted = cell[order]
        # rank of each candidate among candidates of its cell
        first = np.searchsorted(cell_sorted, cell_sorted, side="left")
        rank = np.arange(len(cell_sorted)) - first
        take = rank < need[cell_sorted]
        chosen = order[take]
        k = min(len(chosen), n - filled)
        chosen = chosen[:k]
        out[filled:filled + k] = cand[chosen]
        np.subtract.at(need, cell[chosen], 1)
        filled += k
    return out[gen.permutation(n)]


def make_dataset(obj, n: int, seed: int = 0, size: int = 64, *, orientations: str = "uniform",
                 grid_level: int = 1, settings: RenderSettings | None = None, clean: bool = False,
                 backend: str = "auto", cache: bool = True, progress: bool = True) -> PoseDataset:
    """Render ``n`` images of an object at random orientations, cached on disk.

    Parameters
    ----------
    obj : str or SyntheticObject
        A registered object.
    n : int
        Number of images.
    seed : int
        Seed of the orientations and of every scene.
    size : int
        Image side, pixels.
    orientations : {"uniform", "stratified"}
        Independent uniform rotations, or rotations with equal counts per cell of the
        ``so3`` grid of ``grid_level`` (see :func:`stratified_orientations`).
    grid_level : int
        Grid level for ``"stratified"``.
    settings : RenderSettings, optional
        Scene settings; the realistic defaults (or clean ones with ``clean=True``).
    backend : {"auto", "gl", "numpy"}
        Rasteriser; the one actually used is part of the cache key.
    cache : bool
        Read from and write to the cache.
    progress : bool
        Show a progress bar while rendering.

    Returns
    -------
    PoseDataset
    """
    o = get_object(obj)
    n = _check_int(n, "n", 1)
    if not isinstance(seed, (numbers.Integral, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    if orientations not in ("uniform", "stratified"):
        raise ValueError(f"orientations must be 'uniform' or 'stratified', got {orientations!r}")
    st = settings if settings is not None else (RenderSettings.clean() if clean else RenderSettings())
    used = resolve_backend(backend)
    params = {"object": o.name, "n": n, "seed": int(seed), "size": int(size), "orientations": orientations,
              "grid_level": int(grid_level) if orientations == "stratified" else None,
              "settings": st.as_dict(), "backend": used}
    if cache:
        hit = _cache.load("dataset", o.name, params, required=("images", "quaternions", "visible_fraction"))
        if hit is not None:
            return PoseDataset(o.name, hit["images"], hit["quaternions"], hit["visible_fraction"], params)
    gen = np.random.default_rng(int(seed))
    if orientations == "uniform":
        q = quat.random(n, rng=gen)
    else:
        q = stratified_orientations(n, gen, grid_level)
    res = render_full(o, q, size, gen, backend=used, settings=st, progress=progress)
    ds = PoseDataset(o.name, res.images, q, res.visible_fraction, params)
    if cache:
        _cache.store("dataset", o.name, params, {"images": ds.images, "quaternions": q,
                                                 "visible_fraction": ds.visible_fraction})
    return ds


def render_grid(obj, level: int = 1, size: int = 64, *, grid: str = "so3", backend: str = "auto",
                cache: bool = True, progress: bool = True) -> GridRenders:
    """Render every vertex of a rotation grid cleanly (head-light, plain background).

    Parameters
    ----------
    obj : str or SyntheticObject
    level : int
        Grid level (``so3`` level 1: 420 rotations; level 2: 3,240).
    size : int
        Image side, pixels.
    grid : {"so3", "healpix"}
        Which grid of :mod:`orienttrack.grids`.
    backend, cache, progress
        As in :func:`make_dataset`.

    Returns
    -------
    GridRenders
        Images in the order of the grid's vertices.
    """
    o = get_object(obj)
    level = _check_int(level, "level", 0)
    g = _grid(grid, level)
    used = resolve_backend(backend)
    params = {"object": o.name, "grid": grid, "level": level, "size": int(size), "backend": used}
    if cache:
        hit = _cache.load("grid", o.name, params, required=("images", "quaternions"))
        if hit is not None:
            return GridRenders(o.name, hit["images"], hit["quaternions"], grid, level)
    q = np.asarray(g.vertices, dtype=np.float64)
    res = render_full(o, q, size, 0, backend=used, clean=True, progress=progress)
    out = GridRenders(o.name, res.images, q, grid, level)
    if cache:
        _cache.store("grid", o.name, params, {"images": out.images, "quaternions": q})
    return out
