"""Average distance (ADD) and average closest-point distance (ADD-S) of model points."""

from __future__ import annotations


import numpy as np
from scipy.spatial import cKDTree

from .. import quaternion as quat
from .._validation import as_finite_array
from .inputs import as_model_points


def _relative(estimate, truth, translation_estimate, translation_truth):
    """``R_t^T R_e`` (..., 3, 3) and ``R_t^T (t_e - t_t)`` (..., 3) in the truth's object frame."""
    e = quat.as_quaternion(estimate, "estimate")
    t = quat.as_quaternion(truth, "truth")
    try:
        shape = np.broadcast_shapes(e.shape, t.shape)
    except ValueError:
        raise ValueError(f"estimate and truth shapes do not broadcast: {e.shape} vs {t.shape}") from None
    rel = quat.multiply(quat.conjugate(t), e)
    R = quat.to_matrix(np.broadcast_to(rel, shape))
    if translation_estimate is None and translation_truth is None:
        return R, None
    te = np.zeros(3) if translation_estimate is None else as_finite_array(
        translation_estimate, "translation_estimate", last_dim=3)
    tt = np.zeros(3) if translation_truth is None else as_finite_array(
        translation_truth, "translation_truth", last_dim=3)
    d = te - tt
    Rt = quat.to_matrix(np.broadcast_to(t, shape))
    offset = np.einsum("...ji,...j->...i", Rt, np.broadcast_to(d, shape[:-1] + (3,)))
    return R, offset


_CHUNK_POINTS = 1 << 20  # points transformed at once, bounds memory


def add(estimate, truth, points, *, translation_estimate=None, translation_truth=None) -> np.ndarray:
    """Average distance of model points (ADD, Hinterstoisser et al.; PoseCNN).

    ``ADD = mean_p || (R_e p + t_e) - (R_t p + t_t) ||`` over the model points.

    Parameters
    ----------
    estimate, truth : array_like of shape (..., 4)
        Estimated and true rotations (object to camera), unit quaternions, either sign;
        batch shapes broadcast.
    points : array_like of shape (P, 3), or an object with ``.model_points``
        Model points in the object frame (metres for the built-in objects).
    translation_estimate, translation_truth : array_like of shape (..., 3), optional
        Translations; both default to zero, so that by default ADD measures the
        orientation only (as this library estimates orientation distributions).

    Returns
    -------
    numpy.ndarray of shape (batch,)
        In the units of ``points``.
    """
    p = as_model_points(points)
    R, offset = _relative(estimate, truth, translation_estimate, translation_truth)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    of = None if offset is None else offset.reshape(-1, 3)
    out = np.empty(Rf.shape[0])
    step = max(1, _CHUNK_POINTS // p.shape[0])
    for s in range(0, Rf.shape[0], step):
        # || R_t^T(R_e p + t_e - R_t p - t_t) || = || (R_rel - I) p + offset ||
        diff = np.einsum("nij,pj->npi", Rf[s:s + step], p) - p[None]
        if of is not None:
            diff = diff + of[s:s + step, None, :]
        out[s:s + step] = np.linalg.norm(diff, axis=-1).mean(axis=-1)
    return out.reshape(batch)


def add_s(estimate, truth, points, *, translation_estimate=None, translation_truth=None) -> np.ndarray:
    """Average closest-point distance (ADD-S, PoseCNN), for symmetric objects.

    ``ADD-S = mean_p min_p' || (R_e p + t_e) - (R_t p' + t_t) ||`` over the model points.
    Computed in the truth's object frame with one k-d tree over the model points.

    Parameters
    ----------
    estimate, truth, points, translation_estimate, translation_truth
        As in :func:`add`.

    Returns
    -------
    numpy.ndarray of shape (batch,)
        In the units of ``points``; ``add_s <= add`` always.
    """
    p = as_model_points(points)
    R, offset = _relative(estimate, truth, translation_estimate, translation_truth)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    of = None if offset is None else offset.reshape(-1, 3)
    tree = cKDTree(p)
    out = np.empty(Rf.shape[0])
    step = max(1, _CHUNK_POINTS // p.shape[0])
    for s in range(0, Rf.shape[0], step):
        x = np.einsum("nij,pj->npi", Rf[s:s + step], p)
        if of is not None:
            x = x + of[s:s + step, None, :]
        dist, _ = tree.query(x.reshape(-1, 3))
        out[s:s + step] = dist.reshape(x.shape[:2]).mean(axis=-1)
    return out.reshape(batch)
