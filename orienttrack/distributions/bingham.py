"""Bingham distributions on rotations: full (``Bingham``) and isotropic (``IsotropicBingham``)."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array, as_real_array, as_real_number, as_shape
from .algebra import check_power, rule
from .base import Distribution, as_rotation_or_identity, register
from .bingham_sampling import sample_bingham
from .concentration_fit import (
    MAX_CONCENTRATION,
    fit_isotropic_concentration,
    isotropic_concentration_from_small_moment,
)
from .normalizer import MAX_SPREAD, bingham_log_normalizer, bingham_moments

__all__ = ["AmbiguousModeWarning", "Bingham", "IsotropicBingham", "compose_scatter", "scatter_matrix"]


class AmbiguousModeWarning(UserWarning):
    """A distribution's mode is not unique (flat along a circle of rotations); one
    representative was returned."""

_LOG2 = math.log(2.0)
_ORTHO_TOL = 1e-8

# L(a) = sum_i a_i _BASIS[i]: the left-multiplication matrix is linear in a.
_BASIS = Q.left_matrix(np.eye(4))
# _COMPOSE_TENSOR[(i, j), (b, c) * 16 + (a, d)] = (E_i)[a, b] (E_j)[d, c]
_COMPOSE_TENSOR = np.einsum("iab,jdc->ijbcad", _BASIS, _BASIS).reshape(16, 256)
_COMPOSE_TENSOR.flags.writeable = False
_COMPOSE_PATH = np.einsum_path("...ij,iab,...bc,jdc->...ad", np.eye(4)[None], _BASIS, np.eye(4)[None], _BASIS,
                               optimize="optimal")[0]


def compose_scatter(scatter_a, scatter_b) -> np.ndarray:
    """Scatter matrix ``E[(a⊗b)(a⊗b)ᵀ]`` of the product of independent ``a`` and ``b``.

    Exact: with ``L(a) = Σ_i a_i E_i`` linear in ``a``,
    ``E[L(a) S_b L(a)ᵀ] = Σ_ij (S_a)_ij E_i S_b E_jᵀ``.

    Parameters
    ----------
    scatter_a, scatter_b : array_like of shape (..., 4, 4)
        Second-moment matrices ``E[q qᵀ]`` (symmetric, trace 1).

    Returns
    -------
    numpy.ndarray of shape (..., 4, 4)
    """
    Sa = as_real_array(scatter_a, "scatter_a")
    Sb = as_real_array(scatter_b, "scatter_b")
    if Sa.shape == Sb.shape == (4, 4):
        # the bilinear map as one (16, 16 * 16) tensor: two matrix-vector products
        return (Sb.reshape(16) @ (Sa.reshape(16) @ _COMPOSE_TENSOR).reshape(16, 16)).reshape(4, 4)
    return np.einsum("...ij,iab,...bc,jdc->...ad", Sa, _BASIS, Sb, _BASIS, optimize=_COMPOSE_PATH)


def scatter_matrix(q, weights=None) -> np.ndarray:
    """Weighted second-moment matrix ``Σ w_i q_i q_iᵀ / Σ w_i`` of quaternions ``(n, 4)``."""
    q = Q.as_quaternion(q, "samples")
    if q.ndim != 2:
        raise ValueError(f"samples must have shape (n, 4), got {q.shape}")
    if len(q) == 0:
        raise ValueError("samples must hold at least one quaternion, got shape (0, 4)")
    if weights is None:
        w = np.full(len(q), 1.0 / len(q))
    else:
        w = as_finite_array(weights, "weights")
        if w.shape != (len(q),):
            raise ValueError(f"weights must have shape ({len(q)},), got {w.shape}")
        if np.any(w < 0) or w.sum() <= 0:
            raise ValueError("weights must be non-negative with a positive sum")
        w = w / w.sum()
    return np.einsum("n,ni,nj->ij", w, q, q)


_EYE4 = np.eye(4)
_EYE4.flags.writeable = False


def _check_orthogonal(M) -> np.ndarray:
    M = as_real_array(M, "M")
    if M.shape != (4, 4):
        raise ValueError(f"M must have shape (4, 4), got {M.shape}")
    if not math.isfinite(float(M.sum())):  # any NaN or inf makes the sum non-finite
        raise ValueError("M must be finite (found NaN or inf)")
    E = M.T @ M
    E -= _EYE4
    if float(np.abs(E, out=E).max()) > _ORTHO_TOL:
        raise ValueError("M must be orthogonal (M.T @ M = I within 1e-8)")
    return M


@register
class Bingham(Distribution):
    """Bingham distribution ``p(q) ∝ exp(qᵀ M diag(Z) Mᵀ q)`` on unit quaternions.

    Parameters
    ----------
    M : array_like of shape (4, 4)
        Orthogonal matrix whose columns are the principal axes.
    Z : array_like of shape (4,)
        Concentrations, any real values in any order. They are stored sorted ascending and
        shifted so that ``max(Z) == 0`` (the density is invariant under ``Z + c``), with the
        columns of ``M`` permuted to match; the last column of ``M`` is then the mode.

    Notes
    -----
    The density w.r.t. the volume-``pi**2`` rotation measure is
    ``2 exp(qᵀ M Z Mᵀ q) / F(Z)`` with ``F`` the normaliser over the whole of S^3
    (:func:`~orienttrack.distributions.bingham_log_normalizer`, ``F(0) = 2 pi**2``).
    Concentrations equal in ``Z`` give a distribution symmetric in those axes, for which
    ``M`` is not unique.
    """

    kind = "bingham"

    def __init__(self, M, Z):
        M = _check_orthogonal(M)
        Z = as_finite_array(Z, "Z")
        if Z.shape != (4,):
            raise ValueError(f"Z must have shape (4,), got {Z.shape}")
        z0, z1, z2, z3 = Z.tolist()
        if z0 <= z1 <= z2 <= z3:  # already sorted: no reordering (stable either way)
            self._set(M, Z - z3)
        else:
            order = np.argsort(Z, kind="stable")
            self._set(M[:, order], Z[order] - Z[order][-1])

    @classmethod
    def _from_sorted(cls, M, Z) -> "Bingham":
        """A Bingham from trusted parameters: ``M`` orthogonal (e.g. from ``eigh``), ``Z``
        ascending with ``Z[-1] == 0``. No checks; for internal constructions only."""
        obj = cls.__new__(cls)
        obj._set(M, Z, copy=False)
        return obj

    def _set(self, M, Z, log_norm=None, A=None, copy=True):
        """Store validated, sorted parameters (``Z`` ascending with ``Z[-1] == 0``); with
        ``copy=False`` the given float arrays are kept (and made read-only)."""
        self._M = np.array(M, dtype=float, copy=copy or None)
        self._Z = np.array(Z, dtype=float, copy=copy or None)
        self._M.flags.writeable = False
        self._Z.flags.writeable = False
        self._log_norm = None if log_norm is None else float(log_norm)  # computed on first use
        self._moments = None  # likewise
        self._scatter = None  # likewise
        self._A = A  # exponent matrix, computed on first use when not given
        if A is not None:
            A.flags.writeable = False

    # -------------------------------------------------------------- parameters
    @property
    def M(self) -> np.ndarray:
        """Principal axes as columns, shape (4, 4); the last column is the mode."""
        return self._M

    @property
    def Z(self) -> np.ndarray:
        """Concentrations, sorted ascending, ``Z[-1] == 0``, shape (4,)."""
        return self._Z

    @property
    def log_normalizer(self) -> float:
        """``log F(Z)``, the normaliser over the full S^3 (computed on first use)."""
        if self._log_norm is None:
            self._log_norm = float(bingham_log_normalizer(self._Z))
        return self._log_norm

    @property
    def exponent_matrix(self) -> np.ndarray:
        """``A = M diag(Z) Mᵀ`` (4, 4): the density is ``∝ exp(qᵀ A q)``."""
        if self._A is None:
            A = (self._M * self._Z) @ self._M.T
            A.flags.writeable = False
            self._A = A
        return self._A

    def moments(self) -> np.ndarray:
        """``E[(M_iᵀ q)^2]`` along each principal axis, shape (4,), summing to 1 (read-only,
        computed on first use)."""
        if self._moments is None:
            m = bingham_moments(self._Z)[1]
            m.flags.writeable = False
            self._moments = m
        return self._moments

    def scatter(self) -> np.ndarray:
        """Second-moment matrix ``E[q qᵀ] = M diag(moments) Mᵀ``, shape (4, 4) (read-only,
        computed on first use)."""
        if self._scatter is None:
            S = (self._M * self.moments()) @ self._M.T
            S.flags.writeable = False
            self._scatter = S
        return self._scatter

    def entropy(self) -> float:
        """Differential entropy w.r.t. the volume-``pi**2`` measure (nats); ``log(pi^2)`` for uniform."""
        return float(-_LOG2 + self.log_normalizer - np.dot(self._Z, self.moments()))

    # ---------------------------------------------------------------- density
    def log_prob(self, q) -> np.ndarray:
        q = Q.as_float_quaternion_array(q)
        # Σ z_i (M_iᵀq)^2 / |q|^2 per row in one compiled pass (no BLAS): with z <= 0 it has
        # no cancellation, unlike qᵀAq, and the squared projections also give |q|^2 for the
        # unit check and the exact rescaling.
        from .._kernels import density  # numba loads on first use

        flat = np.ascontiguousarray(q.reshape(-1, 4))
        out = np.empty(flat.shape[0])
        bad = density.bingham_log_density(flat, self._M, self._Z, _LOG2 - self.log_normalizer,
                                           2.0 * Q.UNIT_TOLERANCE, out)
        if bad:
            Q.check_unit_norm2(flat, np.einsum("ij,ij->i", flat, flat))
        return out.reshape(q.shape[:-1]) if q.ndim > 1 else out[0]

    def prob(self, q) -> np.ndarray:
        out = self.log_prob(q)
        return np.exp(out, out=out) if isinstance(out, np.ndarray) and out.ndim else np.exp(out)

    def sample(self, n, rng=None) -> np.ndarray:
        if n is None:
            raise TypeError("n must be an integer >= 0 (or a tuple of them), got None")
        return sample_bingham(self._M, self._Z, as_shape(n, "n"), rng=rng)

    def mode(self) -> np.ndarray:
        """The last principal axis (canonical sign).

        When the two largest concentrations tie (``Z[-2] == Z[-1]`` to 1e-9 relative), the
        density is flat along a circle of rotations (a girdle, e.g. a gravity-only belief
        whose heading is unobserved) and every rotation on it is a mode: the last column of
        ``M`` is returned as one representative and an :class:`AmbiguousModeWarning` is
        issued.
        """
        z = self._Z
        if z[-2] >= -1e-9 * max(1.0, -float(z[0])):
            warnings.warn(
                "the Bingham's mode is not unique (its two largest concentrations tie: a girdle, "
                "e.g. an unobserved heading); returning one representative of the circle of modes",
                AmbiguousModeWarning, stacklevel=2)
        return Q.canonical(self._M[:, -1])

    def mean(self) -> np.ndarray:
        """The mean rotation, which for a Bingham is its mode (last column of ``M``), (4,)."""
        return self.mode()

    # -------------------------------------------------------------- transforms
    def rotate(self, left=None, right=None) -> "Bingham":
        left = as_rotation_or_identity(left, "left")
        right = as_rotation_or_identity(right, "right")
        T = Q.left_matrix(left) @ Q.right_matrix(right)
        return self._with_axes(T @ self._M)

    def _with_axes(self, M) -> "Bingham":
        return Bingham(M, self._Z)

    def bingham_terms(self):
        """``(zeros(1), exponent_matrix[None])``: one term (see :meth:`Distribution.bingham_terms`)."""
        return np.zeros(1), self.exponent_matrix[None]

    def tempered(self, power) -> "Bingham":
        """Exact: ``p^power`` is the Bingham with the same axes and concentrations ``power * Z``."""
        power = check_power(power)
        return self if power == 1.0 else Bingham._from_sorted(self._M, power * self._Z)

    # ---------------------------------------------------------------- fitting
    @classmethod
    def from_scatter(cls, scatter) -> "Bingham":
        """The Bingham whose second moments equal ``scatter`` (the MLE for that scatter).

        Parameters
        ----------
        scatter : array_like of shape (4, 4)
            Symmetric positive semi-definite with trace 1 (within 1e-6).
        """
        from .._kernels import bingham_fit as kernels  # numba loads on first use

        S = _check_scatter(scatter, psd=False)
        status, M, Z = kernels.scatter_fit(S, -MAX_CONCENTRATION, 1e-12, 100)  # eigh and fit, compiled
        if status != kernels.OK:
            raise ValueError("scatter must be positive semi-definite")
        return Bingham._from_sorted(M, Z)

    @classmethod
    def fit(cls, samples, weights=None) -> "Bingham":
        """Maximum-likelihood Bingham for (weighted) samples ``(n, 4)`` (either sign)."""
        return cls.from_scatter(scatter_matrix(samples, weights))

    # ---------------------------------------------------------- measurements
    @classmethod
    def from_direction(cls, body, world, std) -> "Bingham":
        """Exact girdle of a direction measurement: body vector ``body`` observing the world
        vector ``world`` (both unit, shape (3,)) with tangent std ``std`` radians.

        The likelihood ``exp(kappa world · R(q) body)``, ``kappa = 1/std²``, as the Bingham
        ``Z = (-2 kappa, -2 kappa, 0, 0)``; see :mod:`orienttrack.distributions.measurements`.
        """
        from .measurements import direction_bingham

        return direction_bingham(body, world, std)

    @classmethod
    def from_directions(cls, body, world, std) -> "Bingham":
        """Exact product of several direction girdles (Wahba / TRIAD): ``body``, ``world``
        of shape (n, 3) (unit), ``std`` a scalar or (n,) radians; the exponents add."""
        from .measurements import directions_bingham

        return directions_bingham(body, world, std)

    @classmethod
    def from_information(cls, mode, information, frame: str = "world") -> "Bingham":
        """Bingham whose log density near ``mode`` is ``-½ δθᵀ Λ δθ`` for the rotation-vector
        error ``δθ`` (``q = exp(δθ) ⊗ mode`` in the world frame, ``mode ⊗ exp(δθ)`` in the
        body frame); ``information`` ``Λ`` (3, 3) PSD, radians⁻², zero eigenvalues flat."""
        from .measurements import tangent_bingham

        return tangent_bingham(mode, information, frame)

    @classmethod
    def from_covariance(cls, mode, covariance, frame: str = "world") -> "Bingham":
        """As :meth:`from_information` with ``Λ = covariance⁻¹`` (positive definite, radians²)."""
        from .._validation import as_finite_array

        C = as_finite_array(covariance, "covariance")
        if C.shape != (3, 3):
            raise ValueError(f"covariance must have shape (3, 3), got {C.shape}")
        if np.max(np.abs(C - C.T)) > 1e-8 * max(1.0, float(np.abs(C).max())):
            raise ValueError("covariance must be symmetric")
        try:
            np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            raise ValueError("covariance must be positive definite") from None
        return cls.from_information(mode, np.linalg.inv(0.5 * (C + C.T)), frame)

    # ---------------------------------------------------------- serialisation
    def _state(self) -> dict:
        return {"M": self._M, "Z": self._Z}

    @classmethod
    def _from_state(cls, state: dict) -> "Bingham":
        return cls(state["M"], state["Z"])

    def __repr__(self) -> str:
        return f"Bingham(mode={np.round(Q.canonical(self._M[:, -1]), 4).tolist()}, Z={np.round(self._Z, 4).tolist()})"


def _check_scatter(scatter, psd: bool = True) -> np.ndarray:
    """Validated symmetric scatter (4, 4); ``psd=False`` leaves the eigenvalue check to the caller."""
    S = as_real_array(scatter, "scatter")
    if S.shape != (4, 4):
        raise ValueError(f"scatter must have shape (4, 4), got {S.shape}")
    rows = S.tolist()
    if not math.isfinite(sum(map(sum, rows))):  # any NaN or inf makes the sum non-finite
        raise ValueError("scatter must be finite (found NaN or inf)")
    (_, s01, s02, s03), (s10, _, s12, s13), (s20, s21, _, s23), (s30, s31, s32, _) = rows
    if not (abs(s01 - s10) <= 1e-8 and abs(s02 - s20) <= 1e-8 and abs(s03 - s30) <= 1e-8
            and abs(s12 - s21) <= 1e-8 and abs(s13 - s31) <= 1e-8 and abs(s23 - s32) <= 1e-8):
        raise ValueError("scatter must be symmetric")
    trace = rows[0][0] + rows[1][1] + rows[2][2] + rows[3][3]
    if abs(trace - 1.0) > 1e-6:
        raise ValueError(f"scatter must have trace 1 (E[q qᵀ] of unit quaternions), got {trace:.6g}")
    if psd and np.linalg.eigvalsh(S)[0] < -1e-8:
        raise ValueError("scatter must be positive semi-definite")
    sym = S + S.T
    sym *= 0.5
    return sym


@register
class IsotropicBingham(Bingham):
    """Isotropic Bingham ``p(q) ∝ exp(kappa (mean · q)^2)``.

    Parameters
    ----------
    mean : array_like of shape (4,), Rotation or None
        The mode (either sign; stored canonical); ``None`` is the identity.
    kappa : float
        Concentration in ``[0, 1e300]`` (the range where the normaliser is exact); ``0`` is
        uniform. Near the mode the rotation-vector error is approximately Gaussian with
        variance ``2 / kappa`` per axis (radians^2).

    Notes
    -----
    As a :class:`Bingham` this is ``Z = (-kappa, -kappa, -kappa, 0)`` with the mode as the
    last column of ``M``.
    """

    kind = "isotropic_bingham"

    def __init__(self, mean, kappa):
        mean = Q.canonical(as_rotation_or_identity(mean, "mean"))
        kappa = as_real_number(kappa, "kappa", minimum=0.0, maximum=MAX_SPREAD)
        self._mean = mean
        self._kappa = kappa
        # columns of L(mean) are mean ⊗ e_i: an orthonormal frame whose first column is mean;
        # built directly (orthogonal by construction), the mode column last
        w, x, y, z = mean
        frame = np.array([[-x, -y, -z, w], [w, -z, y, x], [z, w, -x, y], [-y, x, w, z]])
        A = kappa * (np.outer(mean, mean) - np.eye(4))
        self._set(frame, np.array([-kappa, -kappa, -kappa, 0.0]), A=A)

    @property
    def kappa(self) -> float:
        """The concentration ``kappa >= 0``."""
        return self._kappa

    def mode(self) -> np.ndarray:
        return self._mean.copy()

    def mean(self) -> np.ndarray:
        """The mean rotation (the mode), shape (4,), canonical sign."""
        return self._mean.copy()

    def _small_moment(self) -> float:
        """``E[(e·q)²]`` for any unit ``e`` orthogonal to the mean (relative to itself however
        concentrated)."""
        return float(self.moments()[0])

    def tangent_std(self) -> float:
        """Approximate per-axis standard deviation (radians) of the rotation-vector error, ``sqrt(2/kappa)``."""
        return math.sqrt(2.0 / self._kappa) if self._kappa > 0 else math.inf

    def _with_axes(self, M) -> "Bingham":
        return IsotropicBingham(M[:, -1], self._kappa)

    def tempered(self, power) -> "IsotropicBingham":
        """Exact: ``p^power`` is the isotropic Bingham of the same mean with ``power * kappa``."""
        power = check_power(power)
        return self if power == 1.0 else IsotropicBingham(self._mean, power * self._kappa)

    @classmethod
    def _from_exponent_if_isotropic(cls, Zs, Ms, rtol: float = 1e-9):
        Zs = Zs - Zs[-1]
        low = Zs[:3]
        if np.ptp(low) <= rtol * max(1.0, abs(low).max()):
            return cls(Ms[:, -1], -float(np.mean(low)))
        return None

    @classmethod
    def from_scatter(cls, scatter, mode=None) -> "IsotropicBingham":
        """Isotropic Bingham matching ``E[(mean·q)^2]`` of ``scatter`` (4, 4).

        ``mode`` defaults to the principal eigenvector of ``scatter``.
        """
        S = _check_scatter(scatter)
        if mode is None:
            mode = np.linalg.eigh(S)[1][:, -1]
        mode = Q.as_quaternion(mode, "mode")
        m = float(mode @ S @ mode)
        return cls(mode, float(fit_isotropic_concentration(m)))

    @classmethod
    def fit(cls, samples, weights=None, mode=None) -> "IsotropicBingham":
        """Maximum-likelihood isotropic Bingham for samples ``(n, 4)``.

        Parameters
        ----------
        samples : array_like of shape (n, 4)
        weights : array_like of shape (n,), optional
        mode : array_like of shape (4,), optional
            Fix the mean (then only ``kappa`` is fitted); by default the mean is the
            principal eigenvector of the weighted scatter matrix (its MLE).
        """
        return cls.from_scatter(scatter_matrix(samples, weights), mode=mode)

    @classmethod
    def from_std(cls, mean, std) -> "IsotropicBingham":
        """Isotropic Bingham whose rotation-vector error has std ``std`` radians per axis.

        ``kappa = 2 / std²`` (near the mode the error is Gaussian with variance ``2/kappa``
        per axis: ``(mean·q)² = cos²(θ/2) ≈ 1 - θ²/4``); the approximation is exact in the
        concentrated limit and within 2% in the standard deviation for ``std <= 0.1``.
        """
        from .measurements import isotropic_concentration_from_std

        return cls(mean, isotropic_concentration_from_std(std))

    def _state(self) -> dict:
        return {"mean": self._mean, "kappa": self._kappa}

    @classmethod
    def _from_state(cls, state: dict) -> "IsotropicBingham":
        # the stored mean is unit to rounding, so the constructor keeps it bit for bit
        return cls(state["mean"], state["kappa"])

    def __repr__(self) -> str:
        return f"IsotropicBingham(mean={np.round(self._mean, 4).tolist()}, kappa={self._kappa:.6g})"


# ------------------------------------------------------------------ algebra rules
@rule("compose", Bingham, Bingham)
def _compose_binghams(a: Bingham, b: Bingham, options) -> Bingham:
    """The exact scatter matrix of ``q_a ⊗ q_b`` refitted as a Bingham by maximum likelihood
    (second-moment matching; the product of two Binghams is not a Bingham in general), its
    concentrations capped at
    :data:`~orienttrack.distributions.concentration_fit.MAX_CONCENTRATION` (1e6)."""
    return Bingham.from_scatter(compose_scatter(a.scatter(), b.scatter()))


@rule("compose", IsotropicBingham, IsotropicBingham)
def _compose_isotropic(a: IsotropicBingham, b: IsotropicBingham, options) -> IsotropicBingham:
    """Two isotropic Binghams compose to an isotropic one about ``mean_a ⊗ mean_b`` whose
    moment orthogonal to the mean is exactly ``t = t_a + t_b - 4 t_a t_b``, fitted exactly for
    concentrations up to ``MAX_SPREAD`` (1e300; no cap at ``MAX_CONCENTRATION``)."""
    ta, tb = a._small_moment(), b._small_moment()
    kappa = isotropic_concentration_from_small_moment(ta + tb - 4.0 * ta * tb, MAX_SPREAD)
    return IsotropicBingham(Q.multiply(a.mean(), b.mean()), float(kappa))


def _exponent_eigh(a: Bingham, b: Bingham):
    A = a.exponent_matrix + b.exponent_matrix
    return np.linalg.eigh(0.5 * (A + A.T))


@rule("multiply", Bingham, Bingham)
def _multiply_binghams(a: Bingham, b: Bingham) -> Bingham:
    """Exact: the exponent matrices add."""
    Zs, Ms = _exponent_eigh(a, b)
    return Bingham(Ms, Zs)


@rule("multiply", IsotropicBingham, IsotropicBingham)
def _multiply_isotropic(a: IsotropicBingham, b: IsotropicBingham) -> Bingham:
    """Exact; isotropic again when the summed exponent is (same or opposite means)."""
    Zs, Ms = _exponent_eigh(a, b)
    iso = IsotropicBingham._from_exponent_if_isotropic(Zs, Ms)
    return iso if iso is not None else Bingham(Ms, Zs)


@rule("log_evidence", Bingham, Bingham)
def _evidence_binghams(a: Bingham, b: Bingham) -> float:
    """``log ∫ p_a p_b = log 2 + log F(A_a + A_b) - log F_a - log F_b`` (volume-``pi**2`` measure)."""
    Zs = _exponent_eigh(a, b)[0]
    return _LOG2 + float(bingham_log_normalizer(Zs - Zs[-1])) + float(Zs[-1]) - a.log_normalizer - b.log_normalizer
