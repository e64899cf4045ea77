"""The Bingham filter: a Kalman-like recursive filter on unit quaternions, batched.

The belief of each track is a Bingham distribution ``p(q) ∝ exp(qᵀ M diag(Z) Mᵀ q)``
(Kurz, Gilitschenski, Julier and Hanebeck, "Recursive Bingham filter for directional
estimation involving 180 degree symmetry", 2014; as in libDirectional):

* **predict** composes the belief with a known rotation (exact: the axes ``M`` rotate)
  and with Bingham process noise by moment matching: the scatter matrix of ``q ⊗ w``
  (body frame) or ``w ⊗ q`` (world frame) is exactly bilinear in the two scatter
  matrices, and the maximum-likelihood Bingham for it is refitted;
* **update** with a Bingham likelihood is the exact product (the exponent matrices add).
  A likelihood that is a mixture of Binghams (an outlier-robust likelihood, a symmetric
  object's measurement) gives an exact mixture posterior, which is collapsed to one
  Bingham by matching its scatter matrix (assumed-density filtering). Any other likelihood
  (a histogram, particles) goes through the deterministic-sampling update of the Unscented
  Bingham Filter (Gilitschenski, Kurz, Julier and Hanebeck, "Unscented orientation
  estimation based on the Bingham distribution", 2016): sigma points of the prior whose
  weights are multiplied by the likelihood, then refitted. It is applied progressively
  (Hanebeck's progressive Bayes): the likelihood enters as ``l^g`` in steps sized so that
  no sigma point's factor drops below 0.8 of the largest, with fresh sigma points each
  step; with the centre weight 0.4 each step is exact in the concentrated (Gaussian) limit,
  so a likelihood narrower than the prior does not collapse the belief onto one sigma
  point. Checked against the exact product: within 3% in the concentrations for
  likelihoods up to half the prior's concentration, about 9% at five times it.

Normaliser, moments and fits are the exact ones of
:mod:`orienttrack.distributions.normalizer` and
:mod:`orienttrack.distributions.concentration_fit` (compiled row kernels, one call for all
tracks). Isotropic noise about the identity keeps the axes, so its prediction needs no
eigendecomposition.

``B`` independent tracks are filtered as one vectorised filter: the state is the arrays
``M`` of shape ``(B, 4, 4)`` and ``Z`` of shape ``(B, 4)`` (ascending, ``Z[:, -1] == 0``,
mode ``M[:, :, -1]``).

Outlier-robust update
---------------------
With outlier weight ``eps`` the likelihood ``(1 - eps) p(z|q) + eps / pi**2`` gives the
posterior mixture ``a · (prior × p) + (1 - a) · prior`` with
``a ∝ (1 - eps) ∫ prior p`` and ``1 - a ∝ eps / pi**2`` (exact evidences from the Bingham
normaliser). It is collapsed by scatter-matrix matching. For a frame far from the belief
the evidence ``∫ prior p`` is exponentially small, so the collapsed posterior is the
prior to within ``a``: a lone outlier barely moves the estimate. For a consistent frame
``a ≈ 1`` and the update is the exact product.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_positive_int, as_real_array, as_real_number
from ..distributions.base import Distribution
from ..distributions.bingham import Bingham
from ..distributions.concentration_fit import fit_bingham_concentrations
from ..distributions.normalizer import bingham_log_normalizer, bingham_moments
from ..distributions.uniform import Uniform
from .base import Filter, as_delta

__all__ = ["BinghamFilter", "sigma_points"]

_LOG2 = math.log(2.0)
_LOG_PI2 = math.log(math.pi**2)
# L(a) = sum_i a_i E_i (left-multiplication matrices are linear in a)
_E = Q.left_matrix(np.eye(4))
# collapse a mixture exactly onto one component when the others weigh less than this
_EXACT_WEIGHT = 1.0 - 1e-12
# progressive update: smallest factor l^g / max l^g allowed at a sigma point in one step
_PROGRESSIVE_RATIO = 0.8
# smallest scatter eigenvalue handed to the concentration fit (caps |Z| near 1e9)
_MIN_MOMENT = 1e-10
# relative tolerance of the refit moments: far below the moment matching's own approximation
_FIT_TOL = 1e-9


def _fit(S):
    """Maximum-likelihood Bingham ``(M, Z)`` for scatter matrices ``S`` (..., 4, 4).

    ``Z`` ascending with ``Z[..., -1] == 0``, ``M`` columns matching.
    """
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    evals, evecs = np.linalg.eigh(S)
    evals = np.clip(evals, _MIN_MOMENT, None)
    evals = evals / evals.sum(axis=-1, keepdims=True)
    return _sorted(evecs, fit_bingham_concentrations(evals, tol=_FIT_TOL))


def _sorted(M, Z):
    """Sort concentrations ascending (columns of ``M`` alike) and shift so ``max Z = 0``."""
    order = np.argsort(Z, axis=-1, kind="stable")
    Z = np.take_along_axis(Z, order, axis=-1)
    M = np.take_along_axis(M, order[..., None, :], axis=-1)
    return M, Z - Z[..., -1:]


def _scatter(M, Z):
    """Scatter matrices ``M diag(E[(M_iᵀq)^2]) Mᵀ`` (..., 4, 4)."""
    m = bingham_moments(Z)[1]
    return np.einsum("...ik,...k,...jk->...ij", M, m, M)


def _compose_right_operator(S_w):
    """Linear map ``S -> E[(q⊗w)(q⊗w)ᵀ]`` as a (16, 16) matrix acting on ``vec(S)``.

    ``q ⊗ w = L(q) w`` with ``L(q) = Σ_i q_i E_i``, so the result is
    ``Σ_ij S_ij E_i S_w E_jᵀ``.
    """
    T = np.einsum("iab,bc,jdc->ijad", _E, S_w, _E)  # (4,4,4,4): (i,j) -> (a,d)
    return T.reshape(16, 16)


def _compose_left_operator(S_w):
    """Linear map ``S -> E[(w⊗q)(w⊗q)ᵀ] = Σ_ij (S_w)_ij E_i S E_jᵀ`` as a (16, 16) matrix."""
    T = np.einsum("ij,iab,jdc->bcad", S_w, _E, _E)  # (b,c) -> (a,d)
    return T.reshape(16, 16)


def _isotropic_noise_moment(noise):
    """``E[w0²]`` if ``noise`` is one isotropic Bingham term about the identity, else ``None``."""
    terms = noise.bingham_terms()
    if terms is None or len(terms[0]) != 1:
        return None
    Z, M = np.linalg.eigh(terms[1][0])
    Z = Z - Z[-1]
    if np.ptp(Z[:3]) > 1e-12 * max(1.0, abs(Z[0])):
        return None
    if abs(abs(M[0, -1]) - 1.0) > 1e-12:
        return None
    return float(bingham_moments(Z)[1][-1])


def _noise_scatter(noise) -> np.ndarray:
    """Scatter matrix ``E[w wᵀ]`` of process noise (any distribution: the composition keeps
    the exact second moments whatever the noise's kind)."""
    return np.asarray(noise.scatter(), dtype=float)


def sigma_points(M, Z, spread: float = 0.4):
    """Deterministic samples of Bingham distributions matching their scatter matrices.

    The ``2·3 + 1 = 7`` points of Gilitschenski et al. (2016): the mode ``m = M[:, -1]``
    with weight ``lambda``, and ``cos(a_i) m ± sin(a_i) M[:, i]`` for the other three axes
    with weights ``(1 - lambda) / 6``, where ``sin^2 a_i = 3 s_i / (1 - lambda)`` and
    ``s_i = E[(M_iᵀ q)^2]``. Their weighted scatter matrix equals the Bingham's exactly.

    Parameters
    ----------
    M : array_like of shape (..., 4, 4)
        Orthogonal axes (columns), the last being the mode.
    Z : array_like of shape (..., 4)
        Concentrations ascending, last the largest.
    spread : float
        Requested centre weight ``lambda`` in ``(0, 1)``. It is lowered per distribution to
        ``1 - 3 max_i s_i`` where needed (a broad Bingham), so that every ``sin^2 a_i <= 1``.

    Returns
    -------
    points : numpy.ndarray of shape (..., 7, 4)
        Unit quaternions (mode first).
    weights : numpy.ndarray of shape (..., 7)
        Positive, summing to 1.
    """
    M = np.asarray(M, dtype=float)
    s = bingham_moments(Z)[1][..., :3]
    lam = np.minimum(spread, 1.0 - 3.0 * s.max(axis=-1))
    lam = np.clip(lam, 0.0, None)
    sin2 = np.clip(3.0 * s / (1.0 - lam)[..., None], 0.0, 1.0)
    sa, ca = np.sqrt(sin2), np.sqrt(1.0 - sin2)
    mode = M[..., :, 3]
    axes = np.swapaxes(M[..., :, :3], -1, -2)  # (..., 3, 4)
    plus = ca[..., None] * mode[..., None, :] + sa[..., None] * axes
    minus = ca[..., None] * mode[..., None, :] - sa[..., None] * axes
    points = np.concatenate([mode[..., None, :], plus, minus], axis=-2)
    side = ((1.0 - lam) / 6.0)[..., None] * np.ones(s.shape[:-1] + (6,))
    weights = np.concatenate([lam[..., None], side], axis=-1)
    return points, weights


class BinghamFilter(Filter):
    """Bingham filter for ``B`` independent orientation tracks (``B = 1`` by default).

    Parameters
    ----------
    prior : Bingham, Uniform, or sequence of Bingham, optional
        Initial belief: one distribution for every track, or one per track (then
        ``n_tracks`` is its length). ``Uniform()`` (the default) is the Bingham with
        ``Z = 0``.
    noise : Distribution, optional
        Default process noise ``w`` (any kind: the prediction matches its exact second
        moments, :meth:`~orienttrack.distributions.Distribution.scatter`); typically an
        :class:`~orienttrack.distributions.IsotropicBingham` with identity mean.
    outlier_weight : float, optional
        Default outlier weight ``eps`` in ``[0, 1)`` of :meth:`update`.
    frame : {"body", "world"}
        Default frame of the motion model (``q ⊗ delta ⊗ w`` or ``w ⊗ delta ⊗ q``).
    n_tracks : int, optional
        Number of tracks when ``prior`` is a single distribution.
    spread : float
        Centre weight of the sigma points used for non-Bingham likelihoods
        (see :func:`sigma_points`). 0.4 makes each progressive step exact in the Gaussian
        (concentrated) limit.
    max_progressive_steps : int
        Most reweighting steps of the progressive sigma-point update (1: the plain
        one-step update of the Unscented Bingham Filter).

    Attributes
    ----------
    M : numpy.ndarray of shape (B, 4, 4)
        Principal axes of each track's belief; ``M[b, :, -1]`` is its mode.
    Z : numpy.ndarray of shape (B, 4)
        Concentrations, ascending, ``Z[:, -1] == 0``.

    Notes
    -----
    :attr:`belief` is the one track's :class:`~orienttrack.distributions.Bingham`;
    :attr:`beliefs` lists every track's (see also :meth:`modes`). Isotropic process noise is handled exactly (no special case: the
    concentration fit works with repeated eigenvalues).
    """

    def __init__(self, prior=None, noise=None, outlier_weight=None, frame: str = "body",
                 n_tracks: int | None = None, spread: float = 0.4, max_progressive_steps: int = 50):
        super().__init__(noise=noise, outlier_weight=outlier_weight, frame=frame)
        if noise is not None:
            self._check_noise_kind(noise)
        self.spread = as_real_number(spread, "spread", minimum=0.0, strict=True)
        if not self.spread < 1.0:
            raise ValueError(f"spread must be a number in (0, 1), got {spread!r}")
        self.max_progressive_steps = as_positive_int(max_progressive_steps, "max_progressive_steps")
        if prior is None:
            prior = Uniform()
        if isinstance(prior, Distribution):
            if n_tracks is None:
                n_tracks, self._batched = 1, False
            else:
                n_tracks, self._batched = as_positive_int(n_tracks, "n_tracks"), True
            M, Z = self._prior_arrays(prior, "prior")
            self._M = np.repeat(M[None], n_tracks, axis=0)
            self._Z = np.repeat(Z[None], n_tracks, axis=0)
        else:
            if isinstance(prior, (str, bytes, type)) or not hasattr(prior, "__iter__"):
                raise TypeError(f"prior must be a Distribution or a sequence of them, got {type(prior).__name__}")
            priors = list(prior)
            if not priors:
                raise ValueError("prior must be a distribution or a non-empty sequence of them")
            if n_tracks is not None and n_tracks != len(priors):
                raise ValueError(f"n_tracks ({n_tracks}) does not match the {len(priors)} priors")
            arrays = [self._prior_arrays(p, f"prior[{i}]") for i, p in enumerate(priors)]
            self._M = np.stack([a[0] for a in arrays])
            self._Z = np.stack([a[1] for a in arrays])
            self._batched = True
        self._ops: dict = {}

    @classmethod
    def from_arrays(cls, M, Z, **kwargs) -> "BinghamFilter":
        """A batched filter whose ``B`` priors are given as arrays ``M`` (B, 4, 4), ``Z`` (B, 4)."""
        M = as_real_array(M, "M")
        Z = as_real_array(Z, "Z")
        if M.ndim != 3 or M.shape[1:] != (4, 4) or Z.shape != (M.shape[0], 4):
            raise ValueError(f"M must have shape (B, 4, 4) and Z shape (B, 4), got {M.shape} and {Z.shape}")
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(Z))):
            raise ValueError("M and Z must be finite")
        if np.max(np.abs(np.swapaxes(M, 1, 2) @ M - np.eye(4))) > 1e-8:
            raise ValueError("M must be orthogonal (each M[b].T @ M[b] = I within 1e-8)")
        f = cls(Uniform(), n_tracks=M.shape[0], **kwargs)
        f._M, f._Z = _sorted(M.copy(), Z.copy())
        return f

    @staticmethod
    def _prior_arrays(prior, name):
        terms = prior.bingham_terms() if isinstance(prior, Distribution) else None
        if terms is None or len(terms[0]) != 1:
            raise TypeError(f"{name} must be a Bingham or Uniform, got {type(prior).__name__}")
        Z, M = np.linalg.eigh(terms[1][0])
        return M, Z - Z[-1]

    @staticmethod
    def _check_noise_kind(noise):
        if not isinstance(noise, Distribution):
            raise TypeError(f"noise must be a Distribution, got {type(noise).__name__}")

    # ----------------------------------------------------------------- state
    @property
    def n_tracks(self) -> int:
        """Number of tracks ``B``."""
        return self._M.shape[0]

    @property
    def M(self) -> np.ndarray:
        """Principal axes ``(B, 4, 4)`` (a copy); the last column of each is the mode."""
        return self._M.copy()

    @property
    def Z(self) -> np.ndarray:
        """Concentrations ``(B, 4)`` (a copy), ascending, last zero."""
        return self._Z.copy()

    @property
    def beliefs(self) -> list:
        """Each track's belief as a :class:`~orienttrack.distributions.Bingham` (list of ``B``)."""
        return [Bingham(M, Z) for M, Z in zip(self._M, self._Z)]

    @property
    def belief(self) -> Bingham:
        """The belief of a filter of one track, a :class:`~orienttrack.distributions.Bingham`.

        Raises
        ------
        ValueError
            For a filter of several tracks: their beliefs are :attr:`beliefs`.
        """
        if self.n_tracks != 1:
            raise ValueError(f"this filter holds {self.n_tracks} tracks: read their beliefs from .beliefs")
        return Bingham(self._M[0], self._Z[0])

    def modes(self) -> np.ndarray:
        """Modes of the tracks' beliefs, shape ``(B, 4)`` (``(4,)`` for one track), canonical sign."""
        m = Q.canonical(self._M[:, :, -1])
        return m if self._batched else m[0]

    def scatter(self) -> np.ndarray:
        """Scatter matrices ``E[q qᵀ]`` of the beliefs, shape ``(B, 4, 4)``."""
        return _scatter(self._M, self._Z)

    # --------------------------------------------------------------- predict
    def predict(self, delta=None, noise=None, frame=None) -> None:
        """Motion step for every track.

        Parameters
        ----------
        delta : None, array_like of shape (4,) or (B, 4), or scipy Rotation
            Known relative rotation, one for all tracks or one per track.
        noise : Distribution, optional
            Process noise (default: the filter's ``noise``; ``None`` there means none).
        frame : {"body", "world"}, optional
            ``q ⊗ delta ⊗ w`` (body) or ``w ⊗ delta ⊗ q`` (world).

        Notes
        -----
        The rotation by ``delta`` is exact (``M -> R(delta) M`` or ``L(delta) M``); the
        composition with the noise matches the exact scatter matrix and refits the
        concentrations by maximum likelihood.
        """
        frame = self._frame(frame)
        noise = self._noise(noise)
        d = as_delta(delta, "delta", batch=self.n_tracks)
        if d is not None:
            T = Q.right_matrix(d) if frame == "body" else Q.left_matrix(d)
            self._M = np.matmul(T, self._M)
        if noise is None:
            return
        iso = self._cached(("iso", id(noise)), noise, lambda: _isotropic_noise_moment(noise))
        if iso is not None:
            # w isotropic about the identity, S_w = diag(a, b, b, b): E[L(q) S_w L(q)ᵀ] =
            # (a - b) S + b I in either frame (L(q) e0 = q and L(q) L(q)ᵀ = I), so the axes
            # are kept and only the moments move.
            a = iso
            b = (1.0 - a) / 3.0
            s = (a - b) * bingham_moments(self._Z)[1] + b
            self._Z = fit_bingham_concentrations(s, tol=_FIT_TOL)
            return
        op = self._operator(noise, frame)
        S = _scatter(self._M, self._Z).reshape(-1, 16) @ op
        self._M, self._Z = _fit(S.reshape(-1, 4, 4))

    def _operator(self, noise, frame):
        def build():
            S_w = _noise_scatter(noise)
            return _compose_right_operator(S_w) if frame == "body" else _compose_left_operator(S_w)

        return self._cached(("op", id(noise), frame), noise, build)

    def _cached(self, key, noise, build):
        """Per-noise cache (keyed by identity; the noise object is kept alive with its entry)."""
        hit = self._ops.get(key)
        if hit is not None and hit[0] is noise:
            return hit[1]
        value = build()
        if len(self._ops) > 32:
            self._ops.clear()
        self._ops[key] = (noise, value)
        return value

    # ---------------------------------------------------------------- update
    def update(self, measurement, outlier_weight=None) -> None:
        """Bayes update of every track.

        Parameters
        ----------
        measurement : None, Distribution, sequence, or array of shape (B, 4, 4)
            * ``None`` or ``Uniform``: a missing frame (nothing changes);
            * a :class:`Bingham`: exact product (with ``eps > 0``: exact two-component
              posterior collapsed by moment matching, see the module notes);
            * a :class:`Mixture` of Binghams: exact mixture posterior, collapsed (any
              distribution whose :meth:`~orienttrack.distributions.Distribution.bingham_terms`
              are not ``None`` is taken this way);
            * any other distribution: the unscented (sigma-point) update;
            * for a batched filter, a sequence of ``B`` Binghams or ``None`` (one per
              track), or an array ``(B, 4, 4)`` of likelihood exponent matrices ``A_b``
              (likelihood ``∝ exp(qᵀ A_b q)``; a zero matrix is a missing frame).
        outlier_weight : float, optional
            ``eps`` in ``[0, 1)``; defaults to the filter's ``outlier_weight``.
        """
        eps = self._eps(outlier_weight)
        if measurement is None:
            return
        if isinstance(measurement, Distribution):
            terms = measurement.bingham_terms()
            if terms is None:
                self._update_unscented(measurement, eps)
            elif np.any(terms[1]):
                logw, A = terms
                self._update_mixture(A[None], logw[None], eps)
            # else: a uniform likelihood (every exponent zero) leaves the belief unchanged
        elif isinstance(measurement, np.ndarray):
            if measurement.ndim <= 2 and measurement.shape[-1:] == (4,):
                raise TypeError(
                    f"measurement must be a distribution (a likelihood), not a quaternion array of shape "
                    f"{measurement.shape}: wrap a measured orientation q as IsotropicBingham.from_std(q, std) "
                    "or IsotropicBingham(q, kappa), a measured direction as Bingham.from_direction(body, world, std)")
            A = self._check_exponents(measurement)
            self._update_mixture(A[:, None], np.zeros((self.n_tracks, 1)), eps)
        elif isinstance(measurement, (list, tuple)):
            if measurement and all(isinstance(m, (int, float, np.number)) for m in measurement):
                raise TypeError(
                    "measurement must be a distribution (a likelihood), not a sequence of numbers: wrap a "
                    "measured orientation q as IsotropicBingham.from_std(q, std) or IsotropicBingham(q, kappa)")
            self._update_per_track(measurement, eps)
        else:
            raise TypeError(
                "measurement must be None, a Distribution, a sequence of B Binghams, or a (B, 4, 4) "
                f"array of exponent matrices, got {type(measurement).__name__}"
            )

    def _check_exponents(self, A):
        A = np.asarray(A, dtype=float)
        if A.shape != (self.n_tracks, 4, 4):
            raise ValueError(f"measurement exponent matrices must have shape ({self.n_tracks}, 4, 4), got {A.shape}")
        if not np.all(np.isfinite(A)):
            raise ValueError("measurement exponent matrices must be finite")
        if np.max(np.abs(A - np.swapaxes(A, 1, 2))) > 1e-8 * max(1.0, np.abs(A).max()):
            raise ValueError("measurement exponent matrices must be symmetric")
        return 0.5 * (A + np.swapaxes(A, 1, 2))

    def _update_per_track(self, measurements, eps):
        if len(measurements) != self.n_tracks:
            raise ValueError(f"measurement must have one entry per track ({self.n_tracks}), got {len(measurements)}")
        A = np.zeros((self.n_tracks, 4, 4))
        for b, z in enumerate(measurements):
            if z is None:
                continue
            terms = z.bingham_terms() if isinstance(z, Distribution) else None
            if terms is None or len(terms[0]) != 1:
                raise TypeError(f"measurement[{b}] must be a Bingham, Uniform or None, got {type(z).__name__}")
            A[b] = terms[1][0]
        self._update_mixture(A[:, None], np.zeros((self.n_tracks, 1)), eps)

    def _update_mixture(self, A_like, logw_like, eps):
        """Exact product with a Bingham-mixture likelihood, collapsed to one Bingham.

        ``A_like`` (1 or B, K, 4, 4) are the components' exponent matrices, ``logw_like``
        (1 or B, K) their log weights. With ``eps > 0`` the likelihood also has the uniform
        component of weight ``eps`` (the others scaled by ``1 - eps``), whose posterior is the
        prior itself with evidence ``1 / pi**2``.
        """
        B = self.n_tracks
        K = A_like.shape[1]
        A_prior = (self._M * self._Z[:, None, :]) @ np.swapaxes(self._M, 1, 2)
        A_post = A_prior[:, None] + A_like
        A_post = 0.5 * (A_post + np.swapaxes(A_post, -1, -2))
        Zp, Mp = np.linalg.eigh(A_post)  # ascending, (B, K, 4)
        if K == 1 and eps == 0.0:
            self._M, self._Z = Mp[:, 0], Zp[:, 0] - Zp[:, 0, -1:]
            return
        # evidence of each component: 2 F(A_prior + A_k) / (F_prior F_k), w.r.t. the pi^2 measure
        Zk = np.linalg.eigvalsh(A_like)
        logF_prior = bingham_log_normalizer(self._Z)
        log_ev = _LOG2 + bingham_log_normalizer(Zp) - logF_prior[:, None] - bingham_log_normalizer(Zk)
        logw = np.broadcast_to(logw_like, (B, K)) + log_ev
        Zp = Zp - Zp[..., -1:]
        S = _scatter(Mp, Zp)  # (B, K, 4, 4)
        if eps > 0.0:
            logw = np.concatenate([logw + math.log1p(-eps), np.full((B, 1), math.log(eps) - _LOG_PI2)], axis=1)
            S = np.concatenate([S, _scatter(self._M, self._Z)[:, None]], axis=1)
            Mp = np.concatenate([Mp, self._M[:, None]], axis=1)
            Zp = np.concatenate([Zp, self._Z[:, None]], axis=1)
        logw = logw - logw.max(axis=1, keepdims=True)
        w = np.exp(logw)
        w /= w.sum(axis=1, keepdims=True)
        M_new, Z_new = _fit(np.einsum("bk,bkij->bij", w, S))
        # a component holding (almost) all the weight is taken exactly
        top = np.argmax(w, axis=1)
        exact = w[np.arange(B), top] >= _EXACT_WEIGHT
        if np.any(exact):
            M_new[exact] = Mp[exact, top[exact]]
            Z_new[exact] = Zp[exact, top[exact]]
        self._M, self._Z = M_new, Z_new

    def _update_unscented(self, likelihood, eps):
        """Deterministic-sampling update (Unscented Bingham Filter) for any likelihood, progressive.

        Each step reweights the 7 sigma points of the current belief by ``l^g`` and refits;
        the exponents ``g`` add up to 1 and are chosen per track so that no sigma point's
        factor falls below ``_PROGRESSIVE_RATIO`` of the largest (Hanebeck's progressive
        update). With the centre weight 0.4 the Gaussian limit of a step adds exactly the
        likelihood's precision, so the steps compose to the exact product there.
        """
        B = self.n_tracks
        remaining = np.ones(B)
        log_ratio = math.log(_PROGRESSIVE_RATIO)
        for _ in range(self.max_progressive_steps):
            active = remaining > 1e-12
            if not np.any(active):
                break
            points, weights = sigma_points(self._M, self._Z, self.spread)  # (B,7,4), (B,7)
            loglik = np.asarray(likelihood.log_prob(points), dtype=float)
            if loglik.shape != weights.shape:
                raise ValueError(f"measurement.log_prob returned shape {loglik.shape}, expected {weights.shape}")
            if np.any(np.isnan(loglik)) or np.any(loglik == np.inf):
                raise ValueError("measurement log density must not be NaN or +inf at the sigma points")
            if eps > 0.0:
                loglik = np.logaddexp(loglik + math.log1p(-eps), math.log(eps) - _LOG_PI2)
            top = loglik.max(axis=1, keepdims=True)
            dead = ~np.isfinite(top[:, 0])  # zero likelihood at every sigma point: keep the belief
            rel = np.where(dead[:, None], 0.0, loglik - np.where(dead[:, None], 0.0, top))
            spread_ll = -rel.min(axis=1)  # >= 0, +inf if a point has zero likelihood
            with np.errstate(divide="ignore"):
                g = np.where(spread_ll > 0, np.minimum(remaining, -log_ratio / spread_ll), remaining)
            if self.max_progressive_steps == 1:
                g = remaining
            g = np.where(active & ~dead, g, 0.0)
            with np.errstate(invalid="ignore"):
                logw = np.log(weights) + np.where(g[:, None] > 0, g[:, None] * rel, 0.0)
            w = np.exp(logw - logw.max(axis=1, keepdims=True))
            w /= w.sum(axis=1, keepdims=True)
            S = np.einsum("bn,bni,bnj->bij", w, points, points)
            M_new, Z_new = _fit(S)
            moved = g > 0
            self._M = np.where(moved[:, None, None], M_new, self._M)
            self._Z = np.where(moved[:, None], Z_new, self._Z)
            remaining = np.where(dead, 0.0, remaining - g)

    def __repr__(self) -> str:
        return f"BinghamFilter(n_tracks={self.n_tracks})"

