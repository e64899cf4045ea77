"""Rotation representations and the symmetry-aware losses of the base pose CNN (torch).

* :func:`six_d_to_matrix`, :func:`matrix_to_quaternion` -- the network's continuous 6-D
  rotation output to rotation matrices (..., 3, 3), and matrices to unit quaternions;
* :func:`symmetry_loss`, :func:`rotation_loss` -- per-sample losses in ``[0, 1]`` that are
  zero on every orientation the object's symmetry makes indistinguishable (``sin^2`` of half
  the symmetric rotation angle, or of half the axis angle for a continuous symmetry);
* :func:`symmetry_spec` -- the JSON-friendly description of a symmetry the losses take.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions of active rotations;
symmetries act on the right (object frame), as in :mod:`orienttrack.symmetry`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from .. import symmetry as sym

__all__ = ["six_d_to_matrix", "matrix_to_quaternion", "quaternion_to_matrix", "symmetry_spec", "symmetry_loss",
           "rotation_loss"]


def _qmul(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``p ⊗ q`` of quaternions (..., 4) (broadcast)."""
    pw, px, py, pz = p.unbind(-1)
    qw, qx, qy, qz = q.unbind(-1)
    return torch.stack([pw * qw - px * qx - py * qy - pz * qz,
                        pw * qx + px * qw + py * qz - pz * qy,
                        pw * qy - px * qz + py * qw + pz * qx,
                        pw * qz + px * qy - py * qx + pz * qw], -1)


def _rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate 3-vectors ``v`` by unit quaternions ``q`` (broadcast)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(u, v.expand_as(u), dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).reshape(q.shape[:-1] + (3, 3))


def six_d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """Gram-Schmidt map of the continuous 6-D representation (Zhou et al. 2019) to (..., 3, 3)."""
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4), scalar-first, of rotation matrices (..., 3, 3) (Shepperd's method)."""
    m = R
    t = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = torch.stack([
        torch.stack([1 + t, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - t, m[..., 0, 1] + m[..., 1, 0],
                     m[..., 0, 2] + m[..., 2, 0]], -1),
        torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - t,
                     m[..., 1, 2] + m[..., 2, 1]], -1),
        torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                     1 + 2 * m[..., 2, 2] - t], -1)], -2)  # (..., 4 candidates, 4)
    diag = torch.stack([t, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = diag.argmax(-1, keepdim=True)
    q = torch.gather(cands, -2, best.unsqueeze(-1).expand(best.shape + (4,))).squeeze(-2)
    return F.normalize(q, dim=-1)


def rotation_loss(R_pred: torch.Tensor, q_true: torch.Tensor, symmetry) -> torch.Tensor:
    """:func:`symmetry_loss` computed from predicted rotation matrices (..., 3, 3).

    Finite group: ``min_g (3 - tr(R_pred^T R(q_true ⊗ g))) / 4``, which equals
    ``min_g 1 - <q_pred, q_true ⊗ g>^2 = sin^2(θ/2)``; continuous symmetry: the axis loss
    of :func:`symmetry_loss` with ``x_pred = R_pred a``.
    """
    spec = symmetry_spec(symmetry) if not isinstance(symmetry, dict) else symmetry
    if spec["kind"] == "continuous":
        a = torch.as_tensor(spec["axis"], dtype=R_pred.dtype)
        c = ((R_pred @ a) * _rotate(q_true, a)).sum(-1)
        if spec["flip"]:
            c = c.abs()
        return 0.5 * (1.0 - c)
    g = torch.as_tensor(np.asarray(spec["elements"]), dtype=R_pred.dtype)
    Rt = quaternion_to_matrix(_qmul(q_true.unsqueeze(-2), g))  # (..., m, 3, 3)
    tr = (R_pred.unsqueeze(-3) * Rt).sum((-1, -2))
    return ((3.0 - tr) / 4.0).min(dim=-1).values


def symmetry_spec(symmetry) -> dict:
    """JSON-friendly description of a symmetry group (as stored in a :class:`~orienttrack.data.pose_cnn.PoseNet`'s metadata).

    Returns ``{"kind": "finite", "elements": (m, 4) list}`` for a :class:`FiniteSymmetry`
    (the identity alone for ``None``) or ``{"kind": "continuous", "axis": [x, y, z], "flip":
    bool}`` for a :class:`ContinuousSymmetry`; raises ``TypeError`` for anything else.
    """
    if symmetry is None:
        return {"kind": "finite", "elements": [[1.0, 0.0, 0.0, 0.0]]}
    if isinstance(symmetry, sym.ContinuousSymmetry):
        return {"kind": "continuous", "axis": [float(a) for a in symmetry.axis], "flip": bool(symmetry.flip)}
    if isinstance(symmetry, sym.FiniteSymmetry):
        return {"kind": "finite", "elements": np.asarray(symmetry.elements).tolist()}
    raise TypeError(f"symmetry must be a FiniteSymmetry, ContinuousSymmetry or None, got {type(symmetry).__name__}")



def symmetry_loss(q_pred: torch.Tensor, q_true: torch.Tensor, symmetry) -> torch.Tensor:
    """Per-sample symmetry-aware orientation loss in ``[0, 1]``.

    Parameters
    ----------
    q_pred : Tensor, shape (..., 4)
        Unit quaternions (either sign), scalar-first.
    q_true : Tensor, shape (..., 4)
        Ground truth, broadcastable against ``q_pred``.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        The object's symmetry (right action, object frame).

    Returns
    -------
    Tensor, shape (...)
        Finite group ``G``: ``min_g 1 - <q_pred, q_true ⊗ g>^2`` (``= sin^2(θ/2)`` of
        the symmetric rotation angle ``θ``). Continuous symmetry about ``a``:
        ``(1 - x_pred · x_true) / 2`` with ``x = R(q) a`` (``sin^2(φ/2)`` of the axis
        angle ``φ``), and ``(1 - |x_pred · x_true|) / 2`` with a flip.
    """
    spec = symmetry_spec(symmetry) if not isinstance(symmetry, dict) else symmetry
    if spec["kind"] == "continuous":
        a = torch.as_tensor(spec["axis"], dtype=q_pred.dtype)
        c = (_rotate(q_pred, a) * _rotate(q_true, a)).sum(-1)
        if spec["flip"]:
            c = c.abs()
        return 0.5 * (1.0 - c)
    g = torch.as_tensor(np.asarray(spec["elements"]), dtype=q_pred.dtype)
    targets = _qmul(q_true.unsqueeze(-2), g)  # (..., m, 4)
    dots = (q_pred.unsqueeze(-2) * targets).sum(-1)
    return (1.0 - dots.pow(2)).min(dim=-1).values
