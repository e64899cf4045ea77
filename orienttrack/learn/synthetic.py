"""Synthetic base-estimator outputs where the right answer is known.

:class:`SyntheticFeatures` simulates a pose estimator looking at an object (optionally
symmetric): for a true orientation ``q*`` and an observed difficulty ``d`` in ``[0, 1]`` the
estimator's point estimate is ``q̂ = q* ⊗ g ⊗ e`` with ``g`` a random element of the object's
symmetry group and ``e`` an isotropic-Bingham error of concentration ``kappa(d)``,
log-linear from ``kappa_easy`` (``d = 0``) to ``kappa_hard`` (``d = 1``). Its features are
random Fourier features of the point estimate's rotation matrix (averaged over the symmetry
group, so that symmetric equivalents look identical) followed by ``d`` itself. A rendered
image at vertex ``q_j`` has the clean features of ``q_j`` with difficulty 0.

Without symmetry the exact posterior of ``q*`` given the frame (uniform prior) is
``IsotropicBingham(q̂, kappa(d))``; with a finite symmetry group ``G`` it is the equal-weight
mixture over ``g`` of ``IsotropicBingham(q̂ ⊗ g, kappa(d))``. These are what the estimators
should recover.

Quaternions are scalar-first ``(w, x, y, z)`` (Hamilton, active).
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_positive_int, as_real_number, as_rng
from ..distributions.bingham import IsotropicBingham
from ..symmetry import ContinuousSymmetry, FiniteSymmetry
from .record import EstimatorInputs, GridFeatures

__all__ = ["SyntheticFeatures", "sample_isotropic_bingham"]


def sample_isotropic_bingham(mean, kappa, rng=None) -> np.ndarray:
    """One draw from ``IsotropicBingham(mean[i], kappa[i])`` per row, each with its own concentration.

    Exact rejection sampling from an angular central Gaussian envelope (Kent, Ganeiber and
    Mardia 2013), vectorised over rows with different ``kappa``.

    Parameters
    ----------
    mean : array_like of shape (n, 4)
        Unit quaternions (scalar-first).
    kappa : array_like of shape (n,)
        Concentrations ``>= 0``.
    rng : None, int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of shape (n, 4)
        Canonical-sign unit quaternions.
    """
    mean = Q.as_quaternion(mean, "mean")
    if mean.ndim != 2:
        raise ValueError(f"mean must have shape (n, 4), got {mean.shape}")
    kappa = np.asarray(kappa, dtype=np.float64)
    if kappa.shape != mean.shape[:1]:
        raise ValueError(f"kappa must have shape ({mean.shape[0]},), got {kappa.shape}")
    if not np.all(np.isfinite(kappa)) or np.any(kappa < 0):
        raise ValueError("kappa must be finite and >= 0")
    rng = as_rng(rng)
    n = len(kappa)
    # density exp(-x^T A x) on S^3 with A = kappa (I - e0 e0^T): eigenvalues (0, k, k, k)
    # b solves 1/b + 3/(b + 2k) = 1, i.e. b^2 + (2k - 4) b - 2k = 0
    b = 0.5 * (-(2 * kappa - 4) + np.sqrt((2 * kappa - 4) ** 2 + 8 * kappa))
    scale = 1.0 + 2.0 * kappa / b
    out = np.empty((n, 4))
    todo = np.arange(n)
    while todo.size:
        y = rng.standard_normal((todo.size, 4))
        y[:, 1:] /= np.sqrt(scale[todo])[:, None]
        x = y / np.linalg.norm(y, axis=1, keepdims=True)
        t = 1.0 - x[:, 0] ** 2
        kk, bb = kappa[todo], b[todo]
        log_acc = -kk * t + 2.0 * np.log1p(2.0 * kk / bb * t) + 0.5 * (4.0 - bb) + 2.0 * np.log(bb / 4.0)
        ok = np.log(rng.random(todo.size)) < log_acc
        out[todo[ok]] = x[ok]
        todo = todo[~ok]
    return Q.canonical(Q.multiply(mean, out))


def _symmetry_elements(symmetry, n_continuous: int) -> np.ndarray:
    if symmetry is None:
        return Q.identity((1,))
    if isinstance(symmetry, ContinuousSymmetry):
        return np.array(symmetry.discretize(n_continuous).elements)
    if isinstance(symmetry, FiniteSymmetry):
        return np.array(symmetry.elements)
    raise TypeError(f"symmetry must be a FiniteSymmetry, a ContinuousSymmetry or None, got {type(symmetry).__name__}")


class SyntheticFeatures:
    """A simulated base pose estimator with known, difficulty-dependent error (see module docs).

    Parameters
    ----------
    n_features : int
        Number of random Fourier features ``F`` (the feature vector has ``F + 1`` entries,
        the last being the difficulty).
    bandwidth : float
        Standard deviation of the Fourier frequencies applied to the 9 rotation-matrix
        entries: larger is sharper (kernel ``exp(-bandwidth² |R1 - R2|_F² / 2)``).
    kappa_easy, kappa_hard : float
        Concentrations of the point-estimate error at difficulty 0 and 1.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        Object symmetry (right action, :mod:`orienttrack.symmetry`); a continuous one is
        discretised into ``n_continuous`` rotations for the feature average.
    feature_noise : float
        Standard deviation of Gaussian noise added to the Fourier features of frames.
    n_hypotheses : int
        Hypotheses per frame; each is ``q* ⊗ g_h ⊗ e_h`` with independent ``g_h``, ``e_h``
        (the first is the point estimate) and confidence ``exp(-angle_error)`` times a
        uniform(0.5, 1) factor.
    n_dropout : int
        MC-dropout samples per frame: ``q̂ ⊗ e_s`` with ``e_s`` of concentration
        ``dropout_factor · kappa(d)``.
    dropout_factor : float
        How over-confident the dropout samples are (> 1: tighter than the true error).
    seed : int
        Seeds the Fourier frequencies (the "network"); frames get their own ``rng``.
    n_continuous : int
        Discretisation of a continuous symmetry.
    """

    def __init__(self, n_features: int = 64, bandwidth: float = 2.0, kappa_easy: float = 400.0,
                 kappa_hard: float = 10.0, symmetry=None, feature_noise: float = 0.0, n_hypotheses: int = 4,
                 n_dropout: int = 50, dropout_factor: float = 4.0, seed: int = 0, n_continuous: int = 36):
        self.n_features = as_positive_int(n_features, "n_features")
        self.bandwidth = as_real_number(bandwidth, "bandwidth", minimum=0.0, strict=True)
        self.kappa_easy = as_real_number(kappa_easy, "kappa_easy", minimum=0.0)
        self.kappa_hard = as_real_number(kappa_hard, "kappa_hard", minimum=0.0)
        self.elements = _symmetry_elements(symmetry, as_positive_int(n_continuous, "n_continuous"))
        self.symmetry = symmetry
        self.feature_noise = as_real_number(feature_noise, "feature_noise", minimum=0.0)
        self.n_hypotheses = as_positive_int(n_hypotheses, "n_hypotheses")
        self.n_dropout = as_positive_int(n_dropout, "n_dropout")
        self.dropout_factor = as_real_number(dropout_factor, "dropout_factor", minimum=0.0, strict=True)
        r = np.random.default_rng(seed)
        self._W = r.normal(0.0, self.bandwidth, (self.n_features, 9))
        self._b = r.uniform(0.0, 2 * math.pi, self.n_features)

    def kappa(self, difficulty) -> np.ndarray:
        """True error concentration at ``difficulty`` (array in [0, 1]), log-linear in ``d``."""
        d = np.asarray(difficulty, dtype=np.float64)
        lo, hi = math.log(max(self.kappa_easy, 1e-300)), math.log(max(self.kappa_hard, 1e-300))
        return np.exp(lo + (hi - lo) * d)

    def encode(self, q) -> np.ndarray:
        """Symmetry-averaged random Fourier features (..., F) of rotations ``q`` (..., 4)."""
        q = Q.as_quaternion(q, "q")
        qs = Q.multiply(q[..., None, :], self.elements)  # (..., G, 4)
        r = Q.to_matrix(qs).reshape(qs.shape[:-1] + (9,))
        f = math.sqrt(2.0 / self.n_features) * np.cos(r @ self._W.T + self._b)
        return f.mean(axis=-2)

    def frames(self, n: int, rng=None, difficulty=None) -> EstimatorInputs:
        """Draw ``n`` frames with uniform true orientations.

        Parameters
        ----------
        n : int
        rng : None, int or numpy.random.Generator
        difficulty : array_like of shape (n,), optional
            Fixed difficulties (default uniform in [0, 1]).

        Returns
        -------
        EstimatorInputs
            With features (n, F + 1), point, hypotheses, confidences, truth and
            dropout_samples.
        """
        n = as_positive_int(n, "n")
        rng = as_rng(rng)
        truth = Q.random(n, rng=rng)
        if difficulty is None:
            d = rng.random(n)
        else:
            d = np.asarray(difficulty, dtype=np.float64)
            if d.shape != (n,) or np.any((d < 0) | (d > 1)):
                raise ValueError(f"difficulty must have shape ({n},) with values in [0, 1]")
        kap = self.kappa(d)
        H = self.n_hypotheses
        g = self.elements[rng.integers(0, len(self.elements), (n, H))]
        base = Q.multiply(truth[:, None, :], g).reshape(-1, 4)
        hyps = sample_isotropic_bingham(base, np.repeat(kap, H), rng).reshape(n, H, 4)
        point = hyps[:, 0]
        err = self._symmetric_error(hyps, truth)
        conf = np.exp(-err) * rng.uniform(0.5, 1.0, (n, H))
        S = self.n_dropout
        drop = sample_isotropic_bingham(np.repeat(point, S, axis=0), np.repeat(self.dropout_factor * kap, S), rng)
        feats = self.encode(point)
        if self.feature_noise > 0:
            feats = feats + rng.normal(0.0, self.feature_noise, feats.shape)
        feats = np.concatenate([feats, d[:, None]], axis=1)
        return EstimatorInputs(features=feats, point=point, hypotheses=hyps, confidences=conf, truth=truth,
                               dropout_samples=drop.reshape(n, S, 4))

    def _symmetric_error(self, q, truth):
        qs = Q.multiply(truth[:, None, None, :], self.elements[None, None])  # (n, 1, G, 4)
        dots = np.abs(np.einsum("nhi,nxgi->nhg", q, qs))
        return 2.0 * np.arccos(np.clip(dots.max(axis=-1), 0.0, 1.0))

    def grid_features(self, grid) -> GridFeatures:
        """Clean features of images "rendered" at each vertex of ``grid`` (difficulty 0)."""
        f = self.encode(grid.vertices)
        return GridFeatures(grid, np.concatenate([f, np.zeros((len(grid), 1))], axis=1))

    def posterior_modes(self, point) -> np.ndarray:
        """The symmetric equivalents ``q̂ ⊗ g`` (n, G, 4) of point estimates (n, 4): the posterior's modes."""
        point = Q.as_quaternion(point, "point")
        return Q.canonical(Q.multiply(point[:, None, :], self.elements[None]))

    def posterior_log_prob(self, batch: EstimatorInputs) -> np.ndarray:
        """Exact log posterior density of ``batch.truth`` given each frame (finite symmetry), shape (n,).

        For a finite group: ``log mean_g IsotropicBingham(q̂ ⊗ g, kappa(d)).log_prob(q*)``;
        the difficulty is read from the last feature.
        """
        from scipy.special import logsumexp


        batch.require("truth", who="posterior_log_prob")
        kap = self.kappa(batch.features[:, -1])
        modes = self.posterior_modes(batch.point)
        out = np.empty(len(batch))
        for i in range(len(batch)):
            lp = [IsotropicBingham(m, kap[i]).log_prob(batch.truth[i]) for m in modes[i]]
            out[i] = logsumexp(lp) - math.log(len(lp))
        return out
