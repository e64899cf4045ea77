"""The HEALPix-based SO(3) grid of Yershova et al., as built by Implicit-PDF
(:func:`healpix_so3_grid`), and a pure-numpy ``pix2ang`` (:func:`healpix_pix2ang`).

Quaternions are scalar-first ``(w, x, y, z)``; angles in radians.
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

from .. import quaternion as quat
from .grid import Grid, check_level

__all__ = ["healpix_so3_grid", "healpix_pix2ang"]

_MAX_HEALPIX_LEVEL = 6

_JRLL = np.array([2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4], dtype=np.int64)
_JPLL = np.array([1, 3, 5, 7, 0, 2, 4, 6, 1, 3, 5, 7], dtype=np.int64)


def _compact_bits(v: np.ndarray) -> np.ndarray:
    """Gather the even bits of ``v`` into a contiguous integer."""
    v = v & 0x5555555555555555
    v = (v | (v >> 1)) & 0x3333333333333333
    v = (v | (v >> 2)) & 0x0F0F0F0F0F0F0F0F
    v = (v | (v >> 4)) & 0x00FF00FF00FF00FF
    v = (v | (v >> 8)) & 0x0000FFFF0000FFFF
    v = (v | (v >> 16)) & 0x00000000FFFFFFFF
    return v


def healpix_pix2ang(nside: int, ipix, nest: bool = True):
    """Pixel centres of a HEALPix sphere tessellation (pure numpy, as ``healpy.pix2ang``).

    Parameters
    ----------
    nside : int
        Resolution parameter, a power of two ``>= 1``; there are ``12 nside**2`` pixels.
    ipix : array_like of int
        Pixel indices in ``[0, 12 nside**2)``, any shape.
    nest : bool
        Nested (``True``) or ring (``False``) pixel ordering.

    Returns
    -------
    theta, phi : numpy.ndarray of float64, shape of ``ipix``
        Colatitude in ``[0, pi]`` and longitude in ``[0, 2 pi)``, radians.

    Raises
    ------
    TypeError, ValueError
        If ``nside`` is not a positive power of two or a pixel index is out of range.
    """
    if isinstance(nside, bool) or not isinstance(nside, (numbers.Integral, np.integer)):
        raise TypeError(f"nside must be an integer, got {nside!r}")
    nside = int(nside)
    if nside < 1 or nside & (nside - 1):
        raise ValueError(f"nside must be a positive power of two, got {nside}")
    pix = np.asarray(ipix)
    if pix.dtype.kind not in "iu":
        raise TypeError(f"ipix must be an integer array, got dtype {pix.dtype}")
    pix = pix.astype(np.int64)
    npix = 12 * nside * nside
    if pix.size and (pix.min() < 0 or pix.max() >= npix):
        raise ValueError(f"ipix must lie in [0, {npix}) for nside={nside}")
    if nest:
        return _pix2ang_nest(nside, pix)
    return _pix2ang_ring(nside, pix)


def _pix2ang_nest(nside: int, pix: np.ndarray):
    npface = nside * nside
    face = pix // npface
    ipf = pix % npface
    ix = _compact_bits(ipf)
    iy = _compact_bits(ipf >> 1)
    jr = _JRLL[face] * nside - ix - iy - 1
    nr = np.where(jr < nside, jr, np.where(jr > 3 * nside, 4 * nside - jr, nside))
    z = np.where(
        jr < nside,
        1.0 - nr * nr / (3.0 * npface),
        np.where(jr > 3 * nside, nr * nr / (3.0 * npface) - 1.0, (2 * nside - jr) * 2.0 / (3.0 * nside)),
    )
    tmp = _JPLL[face] * nr + ix - iy
    tmp = np.where(tmp < 0, tmp + 8 * nr, tmp)
    phi = (np.pi / 4.0) * tmp / nr
    phi = np.mod(phi, 2.0 * np.pi)
    return np.arccos(np.clip(z, -1.0, 1.0)), phi


def _pix2ang_ring(nside: int, pix: np.ndarray):
    npix = 12 * nside * nside
    ncap = 2 * nside * (nside - 1)
    z = np.empty(pix.shape)
    phi = np.empty(pix.shape)
    north = pix < ncap
    south = pix >= npix - ncap
    equator = ~(north | south)
    # North polar cap.
    p = pix[north]
    iring = (1 + np.floor(np.sqrt(1 + 2 * p)).astype(np.int64)) >> 1
    iring = np.where(2 * iring * (iring - 1) > p, iring - 1, iring)
    iring = np.where(2 * (iring + 1) * iring <= p, iring + 1, iring)
    iphi = p + 1 - 2 * iring * (iring - 1)
    z[north] = 1.0 - iring * iring / (3.0 * nside * nside)
    phi[north] = (iphi - 0.5) * np.pi / (2.0 * iring)
    # Equatorial belt.
    p = pix[equator] - ncap
    iring = p // (4 * nside) + nside
    iphi = p % (4 * nside) + 1
    fodd = np.where((iring + nside) % 2 == 1, 1.0, 0.5)
    z[equator] = (2 * nside - iring) * 2.0 / (3.0 * nside)
    phi[equator] = (iphi - fodd) * np.pi / (2.0 * nside)
    # South polar cap.
    p = npix - pix[south]
    iring = (1 + np.floor(np.sqrt(2 * p - 1)).astype(np.int64)) >> 1
    iring = np.where(2 * iring * (iring - 1) >= p, iring - 1, iring)
    iring = np.where(2 * (iring + 1) * iring < p, iring + 1, iring)
    iphi = 4 * iring + 1 - (p - 2 * iring * (iring - 1))
    z[south] = iring * iring / (3.0 * nside * nside) - 1.0
    phi[south] = (iphi - 0.5) * np.pi / (2.0 * iring)
    return np.arccos(np.clip(z, -1.0, 1.0)), phi


def _axis_quaternion(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(np.shape(angle) + (4,))
    q[..., 0] = np.cos(angle / 2.0)
    q[..., 1 + axis] = np.sin(angle / 2.0)
    return q


@functools.lru_cache(maxsize=None)
def _healpix_grid_cached(level: int) -> Grid:
    nside = 2**level
    theta, phi = healpix_pix2ang(nside, np.arange(12 * nside * nside), nest=True)
    # Implicit-PDF takes azimuth = arctan2(y, x) of the pixel centre, in (-pi, pi].
    azimuth = np.where(phi > np.pi, phi - 2.0 * np.pi, phi)
    tilts = np.linspace(0.0, 2.0 * np.pi, 6 * 2**level, endpoint=False)
    first = quat.multiply(_axis_quaternion(0, azimuth), _axis_quaternion(2, theta))  # (P, 4)
    third = _axis_quaternion(0, tilts)  # (T, 4)
    q = quat.multiply(first[None, :, :], third[:, None, :]).reshape(-1, 4)
    return Grid(q, name="healpix", level=level)


def healpix_so3_grid(level: int) -> Grid:
    """The HEALPix-based SO(3) grid of Yershova et al., as built by Implicit-PDF.

    Construction, following Implicit-PDF's ``generate_healpix_grid``: take the
    ``12 * 4**level`` HEALPix pixel centres at ``nside = 2**level`` with colatitude
    ``theta`` and azimuth ``a`` (in ``(-pi, pi]``), and ``6 * 2**level`` equally spaced
    tilts ``t = 2 pi j / (6 * 2**level)``. Each pair gives the rotation matrix
    ``R = Rx(a) Rz(theta) Rx(t)`` (intrinsic X-Z-X Euler angles; Implicit-PDF composes
    ``from_euler`` factors of tensorflow-graphics, which are rotations about x, z and x).
    This equals the Yershova Z-Y-Z grid ``Rz(a) Ry(theta) Rz(t)`` conjugated by the
    cyclic axis permutation ``(x, y, z) -> (y, z, x)``, so the grid's quality is that
    of the Yershova grid.

    Parameters
    ----------
    level : int
        Recursion level, 0 to 6 (``72 * 8**level`` rotations: 72, 576, 4,608, 36,864,
        ...). Cached in memory after first use.

    Returns
    -------
    Grid
        ``name="healpix"``, canonical-sign quaternions ordered tilt-major, then by
        nested HEALPix pixel index. Implicit-PDF uses ring order from ``pix2vec``; the
        set of rotations is the same, only the order differs. No two points of this
        grid coincide as rotations (pixel centres never sit on the poles, where the
        Euler parameterisation degenerates), so nothing is merged.

    Raises
    ------
    TypeError, ValueError
        If ``level`` is not an integer in range.
    """
    level = check_level(level, "level", _MAX_HEALPIX_LEVEL)
    return _healpix_grid_cached(level)

