"""The K-nearest interpolated histogram log-likelihood and the loss of equation (1).

A histogram distribution holds unnormalised values ``f_j > 0`` at the ``N`` vertices of a
near-uniform grid. Its density at ``q`` (w.r.t. the volume-``pi**2`` rotation measure) is the
paper's appendix formula with inverse-distance weights over the ``K`` nearest vertices::

    p(q) = N / (pi^2 Σ_j f_j) · Σ_k w_k f_k / Σ_k w_k,      w_k = 1 / d(q, q_k)

where ``d`` is the rotation angle (radians). The appendix writes ``w_k = d``; the main text's
``1/d`` (inverse distance weighting) is the intent and is used here. When ``q`` lies on a
vertex (``d <= 1e-12`` rad, as in
:class:`~orienttrack.distributions.histogram.GridHistogram`) all weight goes to that vertex.

The loss of equation (1) is the negative of ``log p(q*)`` averaged over a batch, keeping the
constant terms so that its value is an honest negative log-likelihood (uniform values give
``log(pi^2) = 2.2895``).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .. import quaternion as Q

__all__ = [
    "DISTANCE_EPS",
    "grid_log_likelihood",
    "histogram_log_likelihood",
    "histogram_log_likelihood_from_logits",
    "knn_loss",
    "knn_loss_from_logits",
    "knn_weights",
]

#: Rotation angle (radians) below which a query counts as lying on a vertex.
DISTANCE_EPS = 1e-12
_LOG_PI2 = math.log(math.pi**2)


def knn_weights(grid, q, k: int = 4):
    """Indices of the ``k`` nearest vertices of ``grid`` to ``q`` and normalised inverse-distance weights.

    Parameters
    ----------
    grid : orienttrack.grids.Grid
        ``N`` vertices.
    q : array_like of shape (..., 4) or scipy Rotation
        Query rotations (scalar-first unit quaternions, either sign).
    k : int
        Number of neighbours (the paper uses 4).

    Returns
    -------
    index : numpy.ndarray of int64, shape (..., k)
        Vertex indices, nearest first.
    weights : numpy.ndarray of float64, shape (..., k)
        ``(1/d_k) / Σ (1/d_k)`` with ``d`` the rotation angle; one-hot on a vertex closer
        than :data:`DISTANCE_EPS` to its nearest vertex. Rows sum to 1.
    """
    q = Q.as_quaternion(q, "q")
    idx, d = grid.nearest(q, k)
    hit = d[..., :1] <= DISTANCE_EPS
    first = np.zeros_like(d)
    first[..., 0] = 1.0
    inv = np.where(hit, first, 1.0 / np.where(hit, 1.0, np.maximum(d, DISTANCE_EPS)))
    return idx, inv / inv.sum(axis=-1, keepdims=True)


def _as_index_weights(index, weights, n_vertices: int, device, dtype):
    index = torch.as_tensor(index if isinstance(index, torch.Tensor) else np.array(index)).to(device, torch.long)
    weights = torch.as_tensor(weights if isinstance(weights, torch.Tensor) else np.array(weights)).to(device, dtype)
    if index.shape != weights.shape or index.ndim != 2:
        raise ValueError(f"index and weights must both have shape (n, K), got {tuple(index.shape)} and {tuple(weights.shape)}")
    if index.numel() and (int(index.min()) < 0 or int(index.max()) >= n_vertices):
        raise ValueError(f"index must lie in [0, {n_vertices}), got values outside")
    return index, weights


def _rows(rows, name: str, index, weights):
    """``rows`` (n, N) checked, with ``index`` and ``weights`` as tensors (n, K) on its device.

    Returns ``(N, index, weights)``; a ``ValueError`` names the argument that is wrong.
    """
    if not isinstance(rows, torch.Tensor) or rows.ndim != 2:
        raise ValueError(f"{name} must be a torch.Tensor of shape (n, N)")
    n, N = rows.shape
    index, weights = _as_index_weights(index, weights, N, rows.device, rows.dtype)
    if index.shape[0] != n:
        raise ValueError(f"index has {index.shape[0]} rows but {name} has {n}")
    return N, index, weights


def histogram_log_likelihood(values: torch.Tensor, index, weights) -> torch.Tensor:
    """Log density of the interpolated histogram at the queries, differentiable in ``values``.

    Parameters
    ----------
    values : torch.Tensor of shape (n, N)
        Positive unnormalised values ``f_j`` per frame and vertex.
    index, weights : array_like of shape (n, K)
        From :func:`knn_weights` (weights summing to 1 per row).

    Returns
    -------
    torch.Tensor of shape (n,)
        ``log p(q_i)`` w.r.t. the volume-``pi**2`` measure.
    """
    N, index, weights = _rows(values, "values", index, weights)
    local = torch.gather(values, 1, index)
    return math.log(N) - _LOG_PI2 - torch.log(values.sum(dim=1)) + torch.log((local * weights).sum(dim=1))


def histogram_log_likelihood_from_logits(logits: torch.Tensor, index, weights) -> torch.Tensor:
    """As :func:`histogram_log_likelihood` with ``f = sigmoid(logits)``, computed in log space.

    ``log Σ f_j = logsumexp(logsigmoid(logits))``, stable for logits of any size.

    Parameters
    ----------
    logits : torch.Tensor of shape (n, N)
    index, weights : array_like of shape (n, K)

    Returns
    -------
    torch.Tensor of shape (n,)
    """
    N, index, weights = _rows(logits, "logits", index, weights)
    logf = torch.nn.functional.logsigmoid(logits)
    local = torch.gather(logf, 1, index) + torch.log(weights.clamp_min(1e-300 if weights.dtype == torch.float64 else 1e-38))
    local = torch.where(weights > 0, local, torch.full_like(local, -math.inf))
    return math.log(N) - _LOG_PI2 - torch.logsumexp(logf, dim=1) + torch.logsumexp(local, dim=1)


def knn_loss(values: torch.Tensor, index, weights) -> torch.Tensor:
    """Equation (1): mean negative interpolated log-likelihood of the ground truth (scalar)."""
    return -histogram_log_likelihood(values, index, weights).mean()


def knn_loss_from_logits(logits: torch.Tensor, index, weights) -> torch.Tensor:
    """Equation (1) for sigmoid outputs ``f = sigmoid(logits)``, in log space (scalar)."""
    return -histogram_log_likelihood_from_logits(logits, index, weights).mean()


def grid_log_likelihood(grid, log_values, q, k: int = 4) -> np.ndarray:
    """Log density at ``q`` of histograms on ``grid`` given by their log values (numpy, float64).

    Parameters
    ----------
    grid : orienttrack.grids.Grid
        ``N`` vertices.
    log_values : array_like of shape (n, N)
        ``log f_j`` per histogram (any additive constant per row; ``-inf`` allowed for
        zero values, but not a whole row).
    q : array_like of shape (n, 4)
        One query rotation per histogram.
    k : int
        Interpolation neighbours.

    Returns
    -------
    numpy.ndarray of shape (n,)
        ``log p(q_i)`` w.r.t. the volume-``pi**2`` measure (the density of
        ``GridHistogram(grid, exp(log_values[i]), k)``).
    """
    from scipy.special import logsumexp

    lv = np.asarray(log_values, dtype=np.float64)
    if lv.ndim != 2 or lv.shape[1] != len(grid):
        raise ValueError(f"log_values must have shape (n, {len(grid)}), got {lv.shape}")
    q = Q.as_quaternion(q, "q")
    if q.shape != (lv.shape[0], 4):
        raise ValueError(f"q must have shape ({lv.shape[0]}, 4), got {q.shape}")
    idx, w = knn_weights(grid, q, k)
    local = np.take_along_axis(lv, idx, axis=1)
    with np.errstate(divide="ignore"):
        log_w = np.log(w)
    return math.log(lv.shape[1]) - _LOG_PI2 - logsumexp(lv, axis=1) + logsumexp(local + log_w, axis=1)
