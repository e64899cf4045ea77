"""Independent quadrature over rotations for the tests.

Integrals are w.r.t. the rotation measure of total volume pi^2. In exponential coordinates
``q = centre ⊗ exp(v)`` with ``theta = |v|`` in ``[0, pi]``, that measure is
``sin^2(theta/2) / (2 theta^2) d^3v``; a tensor Gauss-Legendre rule in (theta, cos(polar),
azimuth), with the radial nodes split at ``r_split`` to resolve concentrated densities,
integrates smooth densities to near machine precision without using any library code
beyond quaternion algebra.
"""

import numpy as np

from orienttrack import quaternion as Q


def _gauss(a, b, n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w


def rotation_quadrature(centre=None, r_split=None, n_radial=80, n_polar=48, n_azimuth=96):
    """Nodes ``(m, 4)`` and weights ``(m,)`` whose sum is pi^2."""
    centre = Q.identity() if centre is None else Q.as_quaternion(centre)
    if r_split is None or r_split >= np.pi:
        t, wt = _gauss(0.0, np.pi, n_radial)
    else:
        t1, w1 = _gauss(0.0, r_split, n_radial)
        t2, w2 = _gauss(r_split, np.pi, n_radial)
        t, wt = np.r_[t1, t2], np.r_[w1, w2]
    c, wc = _gauss(-1.0, 1.0, n_polar)
    phi = (np.arange(n_azimuth) + 0.5) * 2 * np.pi / n_azimuth
    wphi = np.full(n_azimuth, 2 * np.pi / n_azimuth)
    T, C, P = np.meshgrid(t, c, phi, indexing="ij")
    W = (wt[:, None, None] * wc[None, :, None] * wphi[None, None, :]) * (np.sin(T / 2) ** 2 / 2)
    s = np.sqrt(1 - C**2)
    axis = np.stack([s * np.cos(P), s * np.sin(P), C], axis=-1)
    q = np.concatenate([np.cos(T / 2)[..., None], np.sin(T / 2)[..., None] * axis], axis=-1)
    q = Q.multiply(centre, q.reshape(-1, 4))
    return q, W.ravel()


def integrate(dist, centre=None, r_split=None, **kw):
    """∫ dist.prob dμ over rotations."""
    q, w = rotation_quadrature(centre, r_split, **kw)
    return float(np.sum(w * dist.prob(q)))
