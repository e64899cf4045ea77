"""Exact i.i.d. sampling of the Bingham distribution on unit quaternions.

Kent, Ganeiber and Mardia (2013), "A new method to simulate the Bingham and related
distributions in directional data analysis with applications", rejection from an angular
central Gaussian (ACG) envelope. Write the density on S^3 as ``exp(-xᵀ A x)`` with
``A = -M diag(Z - max Z) Mᵀ`` positive semi-definite (eigenvalues ``λ_i = max Z - z_i >= 0``),
propose ``x = y / |y|`` with ``y ~ N(0, Ω⁻¹)``, ``Ω = I + 2A/b``, where ``b`` solves
``Σ_i 1/(b + 2λ_i) = 1`` (``b`` in ``[1, 4]``, ``b = 4`` when ``A = 0``), and accept with
probability ``exp(-xᵀAx) (xᵀΩx)² e^{(4-b)/2} (b/4)²`` (at most 1 for any ``b`` in
``(0, 4]``, so the sampler is exact whatever the precision of ``b``). The acceptance rate is
above 44% for all concentrations (:func:`kgm_acceptance_rate`).

When one concentration is the largest and the other three are equal (``κ = max Z - z_i``,
the isotropic case), ``r = 1 - (u·q)²`` has the one-dimensional density
``∝ r^{1/2} (1-r)^{-1/2} e^{-κ r}`` and the rest of ``q`` is ``sqrt(r)`` times a uniform
direction on S²; a two-piece envelope (a Gamma(3/2, κ) piece proposed from three normals,
whose direction is reused, and an inverse-CDF tail piece, :func:`_iso_envelope`) samples it
exactly with acceptance above 93% for ``κ >= 100`` and 99% for ``κ >= 1000``. It is used
whenever it is cheaper per draw than the ACG envelope (``κ`` above about 4).

Draws are built coordinate-major (4, n), so every step is a contiguous row operation, and
the proposal count of each round follows the known acceptance rate with a 4-sigma margin.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from .._validation import as_rng
from .normalizer import bingham_log_normalizer

__all__ = ["sample_bingham", "kgm_envelope_parameter", "kgm_acceptance_rate"]

_ORTHO_TOL = 1e-8
_LOG_2PI2 = math.log(2.0 * math.pi**2)


def _check_Z(Z) -> np.ndarray:
    try:
        Z = np.asarray(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError("Z must be a numeric array of shape (4,)") from exc
    if Z.shape != (4,):
        raise ValueError(f"Z must have shape (4,), got shape {Z.shape}")
    if not np.all(np.isfinite(Z)):
        raise ValueError("Z must be finite (found NaN or inf)")
    return Z


def _check_M(M) -> np.ndarray:
    try:
        M = np.asarray(M, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError("M must be a numeric (4, 4) array") from exc
    if M.shape != (4, 4):
        raise ValueError(f"M must have shape (4, 4), got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("M must be finite (found NaN or inf)")
    if np.max(np.abs(M.T @ M - np.eye(4))) > _ORTHO_TOL:
        raise ValueError("M must be orthogonal (M.T @ M = I within 1e-8)")
    return M


def _sample_count(n):
    if isinstance(n, (bool, np.bool_)):
        raise TypeError("n must be an int or a tuple of ints, not a bool")
    shape = (n,) if np.ndim(n) == 0 else tuple(n)
    out = []
    for k in shape:
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"n must be an int or a tuple of ints, got {n!r}")
        if k < 0:
            raise ValueError(f"n must be non-negative, got {n!r}")
        out.append(int(k))
    return tuple(out)


def kgm_envelope_parameter(Z) -> float:
    """The ACG envelope parameter ``b`` solving ``Σ_i 1/(b + 2λ_i) = 1``, ``λ_i = max Z - z_i``.

    Parameters
    ----------
    Z : array_like of shape (4,)
        Concentrations (any finite values; only differences matter).

    Returns
    -------
    float
        ``b`` in ``[1, 4]``; exactly 4 when all ``z_i`` are equal.
    """
    lam = _check_Z(Z)
    lam = lam.max() - lam

    def f(b):
        return float(np.sum(1.0 / (b + 2.0 * lam)) - 1.0)

    if f(4.0) >= 0.0:
        return 4.0
    return brentq(f, 1.0, 4.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)


def kgm_acceptance_rate(Z) -> float:
    """Exact acceptance probability of the Kent–Ganeiber–Mardia sampler for ``Z``.

    ``P(accept) = F(Z - max Z) sqrt(det Ω) e^{(4-b)/2} (b/4)² / (2 pi²)``: the ratio of the
    Bingham and envelope normalisers (the ACG normaliser on S^3 is ``2 pi² / sqrt(det Ω)``).

    Parameters
    ----------
    Z : array_like of shape (4,)

    Returns
    -------
    float in ``(0, 1]``
    """
    Z = _check_Z(Z)
    return _acceptance_rate(Z, kgm_envelope_parameter(Z))


def _acceptance_rate(Z: np.ndarray, b: float) -> float:
    lam = Z.max() - Z
    log_rate = (
        float(bingham_log_normalizer(-lam))
        + 0.5 * float(np.sum(np.log1p(2.0 * lam / b)))
        + 0.5 * (4.0 - b)
        + 2.0 * math.log(b / 4.0)
        - _LOG_2PI2
    )
    return min(math.exp(log_rate), 1.0)


class _AcgEnvelope(NamedTuple):
    """Fixed parameters of the ACG proposal for one ``Z`` (shapes (4,) unless stated)."""

    inv_sd: np.ndarray  # 1 / sqrt(diag Ω): proposal y = N(0, I) * inv_sd
    weights: np.ndarray  # (2, 4): rows (1, 1, 1, 1) and λ, giving |y|² and yᵀΛy
    two_over_b: float
    inv_const: float  # 1 / (e^{(4-b)/2} (b/4)²)
    rate: float


class _IsoEnvelope(NamedTuple):
    """Fixed parameters of the isotropic-case sampler for one ``Z``.

    ``Z`` has one largest entry (index ``lead``) and three equal ones (indices ``rest``),
    ``κ = max Z - the others > 0``. With ``r = 1 - q_lead²`` the density of ``r`` is
    ``∝ r^{1/2} (1-r)^{-1/2} e^{-κ r}`` on ``[0, 1]`` and the other three coordinates are
    ``sqrt(r)`` times a uniform direction on S².
    """

    kappa: float
    lead: int
    rest: np.ndarray  # (3,) int
    r_cut: float  # the split point r* in (0, 1)
    p_tail: float  # probability that a trial proposes from the tail piece
    rate: float


def _acg_envelope(Z: np.ndarray) -> _AcgEnvelope:
    lam = Z.max() - Z
    b = kgm_envelope_parameter(Z)
    return _AcgEnvelope(
        inv_sd=1.0 / np.sqrt(1.0 + 2.0 * lam / b),
        weights=np.vstack([np.ones(4), lam]),
        two_over_b=2.0 / b,
        inv_const=math.exp(-0.5 * (4.0 - b) - 2.0 * math.log(b / 4.0)),
        rate=_acceptance_rate(Z, b),
    )


def _isotropic_split(Z: np.ndarray):
    """``(lead, rest, κ)`` when ``Z`` has one largest entry and three equal others, else None."""
    lead = int(np.argmax(Z))
    rest = np.delete(np.arange(4), lead)
    others = Z[rest]
    if not (others[0] == others[1] == others[2]) or not Z[lead] > others[0]:
        return None
    return lead, rest, float(Z[lead] - others[0])


def _log_tail_ratio(r_cut, kappa: float):
    """``log(π_tail / π_gamma) = log(2 (1-r*) κ^{3/2} e^{-κ r*} / Γ(3/2))``, vectorised in r*."""
    return (
        math.log(2.0)
        + np.log1p(-r_cut)
        + 1.5 * math.log(kappa)
        - kappa * r_cut
        - math.lgamma(1.5)
    )


def _iso_envelope(Z: np.ndarray, split, r_cut=None) -> _IsoEnvelope:
    """Envelope ``E(r)`` of ``h(r) = r^{1/2} (1-r)^{-1/2} e^{-κ r}``, split at ``r*``.

    On ``[0, r*]``: ``E = (1-r*)^{-1/2} r^{1/2} e^{-κ r}``, a Gamma(3/2, κ) shape, proposed as
    ``r = |g|² / (2κ)`` with ``g ~ N(0, I_3)`` (so ``g / |g|`` is the direction for free),
    rejected if ``r > r*``, else accepted with ``sqrt((1-r*) / (1-r))``. On ``[r*, 1]``:
    ``E = e^{-κ r*} (1-r)^{-1/2}``, proposed by inversion ``1 - r = (1-r*) U²`` and accepted
    with ``sqrt(r) e^{-κ (r - r*)}``. Choosing the tail with probability
    ``π_t / (π_g + π_t)`` (:func:`_log_tail_ratio`) gives both pieces the same constant, so
    accepted draws follow ``h`` exactly for any ``r*``; unless given, ``r*`` maximises the
    acceptance rate ``sqrt(1-r*) / (1 + π_t/π_g)`` times a constant.
    """
    lead, rest, kappa = split
    if r_cut is None:
        grid = np.concatenate([np.geomspace(1e-9, 0.5, 240), np.linspace(0.5, 0.999, 60)[1:]])
    else:
        grid = np.array([float(r_cut)])
    log_ratio = _log_tail_ratio(grid, kappa)
    score = 0.5 * np.log1p(-grid) - np.logaddexp(0.0, log_ratio)
    best = int(np.argmax(score))
    r_cut, log_rho = float(grid[best]), float(log_ratio[best])
    # exact acceptance: P = κ^{3/2} sqrt(1-r*) / (Γ(3/2) (1 + ρ)) ∫h, with ∫h = F(Z - max Z) / (4π)
    log_rate = (
        float(score[best])
        + 1.5 * math.log(kappa)
        - math.lgamma(1.5)
        + float(bingham_log_normalizer(Z - Z.max()))
        - math.log(4.0 * math.pi)
    )
    return _IsoEnvelope(
        kappa=kappa,
        lead=lead,
        rest=rest,
        r_cut=r_cut,
        p_tail=float(np.exp(log_rho - np.logaddexp(0.0, log_rho))),
        rate=min(math.exp(log_rate), 1.0),
    )


def _batch_size(need: int, rate: float) -> int:
    """Proposals giving ``need`` acceptances but for a 4-sigma binomial shortfall."""
    rate = max(rate, 0.05)
    return max(int((need + 4.0 * math.sqrt(need * (1.0 - rate)) + 8.0) / rate) + 1, 64)


def _acg_round(env: _AcgEnvelope, need: int, rng):
    """One batch of ACG proposals; returns (draws (4, <= need), accepted, proposed)."""
    batch = _batch_size(need, env.rate)
    y = rng.standard_normal((4, batch))
    y *= env.inv_sd[:, None]
    norm2, quad = np.einsum("ij,jn->in", env.weights, np.square(y))  # no threaded BLAS call
    t = np.divide(quad, norm2, out=quad)  # xᵀΛx for x = y / |y|
    ratio = t * env.two_over_b
    ratio += 1.0
    ratio *= ratio  # (xᵀΩx)²
    np.negative(t, out=t)
    np.exp(t, out=t)
    t *= ratio  # acceptance probability / const
    u = rng.random(batch)
    u *= env.inv_const
    accept = np.flatnonzero(u < t)
    idx = accept[:need]
    x = np.take(y, idx, axis=1)  # C-ordered (4, k), unlike y[:, idx]
    x /= np.sqrt(norm2[idx])
    return x, len(accept), batch


def _iso_tail(env: _IsoEnvelope, g, one_minus_r, accept, pos, rng):
    """Replace the trials at ``pos`` by proposals from the tail piece ``[r*, 1]`` (in place)."""
    m = len(pos)
    u = rng.random(m)
    w2 = (1.0 - env.r_cut) * u * u
    r = 1.0 - w2
    direction = rng.standard_normal((3, m))
    direction *= np.sqrt(2.0 * env.kappa * r) / np.linalg.norm(direction, axis=0)
    g[:, pos] = direction
    one_minus_r[pos] = w2
    accept[pos] = rng.random(m) < np.sqrt(r) * np.exp(-env.kappa * (r - env.r_cut))


def _iso_round(env: _IsoEnvelope, need: int, rng):
    """One batch of isotropic-case trials; returns (draws (4, <= need), accepted, proposed)."""
    batch = _batch_size(need, env.rate)
    g = rng.standard_normal((3, batch))
    u = rng.random(batch)
    r = np.einsum("ij,ij->j", g, g)
    r *= 0.5 / env.kappa
    one_minus_r = 1.0 - r
    u *= u
    u *= one_minus_r
    accept = (r <= env.r_cut) & (u < 1.0 - env.r_cut)
    m = rng.binomial(batch, env.p_tail)
    if m:
        _iso_tail(env, g, one_minus_r, accept, rng.choice(batch, m, replace=False), rng)
    accepted = np.flatnonzero(accept)
    idx = accepted[:need]
    x = np.empty((4, len(idx)))
    x[env.lead] = np.sqrt(one_minus_r[idx])
    x[env.rest] = np.take(g, idx, axis=1) * math.sqrt(0.5 / env.kappa)
    return x, len(accepted), batch


_MAX_ROUND = 1 << 17  # draws per round: bounds the temporaries at a few tens of MB


def _principal_draws(Z, total, rng, method=None):
    """``total`` exact draws in the principal frame; returns (draws (4, total), accepted, proposed).

    ``method`` is ``"acg"`` (Kent–Ganeiber–Mardia), ``"isotropic"`` (requires one largest and
    three equal concentrations) or None to pick the cheaper per draw. ``accepted`` counts
    every accepted proposal, including those beyond ``total`` in the last batch, so
    ``accepted / proposed`` estimates the acceptance rate without bias.
    """
    split = _isotropic_split(Z)
    if method == "isotropic" and split is None:
        raise ValueError("method='isotropic' needs one largest and three equal concentrations")
    env = _acg_envelope(Z) if method != "isotropic" else None
    if split is not None and method != "acg":
        iso = _iso_envelope(Z, split)
        # per trial the isotropic sampler draws 3 normals against the envelope's 4
        if method == "isotropic" or 4.0 * iso.rate > 3.0 * env.rate:
            env = iso
    sample_round = _iso_round if isinstance(env, _IsoEnvelope) else _acg_round
    pieces, filled, accepted, proposed = [], 0, 0, 0
    while filled < total:
        x, acc, prop = sample_round(env, min(total - filled, _MAX_ROUND), rng)
        pieces.append(x)
        filled += x.shape[1]
        accepted += acc
        proposed += prop
    draws = pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=1)
    return draws, accepted, proposed


def _canonical(q: np.ndarray) -> np.ndarray:
    """Rows ``(n, 4)`` of the columns of ``q`` (4, n), each with its first non-zero entry > 0."""
    lead = q[0].copy()
    zero = np.flatnonzero(lead == 0.0)
    if len(zero):
        sub = q[:, zero]
        lead[zero] = sub[np.argmax(sub != 0.0, axis=0), np.arange(len(zero))]
    q *= np.copysign(1.0, lead)
    return np.ascontiguousarray(q.T)


def _kgm(M, Z, total, rng, method=None):
    """Draw ``total`` samples; returns (samples (total, 4), accepted, proposed).

    ``method`` as in :func:`_principal_draws`; the samples have the canonical sign.
    """
    x, accepted, proposed = _principal_draws(Z, total, rng, method)
    # einsum is single-threaded: a threaded BLAS product of this thin shape stalls when
    # the cores are busy
    q = x if np.array_equal(M, np.eye(4)) else np.einsum("ij,jn->in", M, x)
    return _canonical(q), accepted, proposed


def sample_bingham(M, Z, n, rng=None) -> np.ndarray:
    """Exact i.i.d. samples of the Bingham distribution ``∝ exp(qᵀ M diag(Z) Mᵀ q)``.

    Parameters
    ----------
    M : array_like of shape (4, 4)
        Orthogonal matrix; column ``i`` is the principal axis of concentration ``Z[i]``.
    Z : array_like of shape (4,)
        Concentrations, any finite real values in any order (``Z + c`` is the same
        distribution).
    n : int or tuple of int
        Number of samples, or the batch shape of the output.
    rng : None, int or numpy.random.Generator
        Source of randomness; the same seed gives the same samples.

    Returns
    -------
    numpy.ndarray of shape (n, 4) or n + (4,)
        Scalar-first unit quaternions ``(w, x, y, z)`` with canonical sign (``w >= 0``; when
        ``w == 0`` the first non-zero component is positive).

    Raises
    ------
    ValueError
        If ``M`` is not a (4, 4) orthogonal matrix, ``Z`` is not a finite (4,) array, or ``n``
        is negative.
    TypeError
        If ``n`` is not an int or tuple of ints, or ``rng`` is not a valid generator/seed.
    """
    M = _check_M(M)
    Z = _check_Z(Z)
    shape = _sample_count(n)
    rng = as_rng(rng)
    total = int(np.prod(shape, dtype=np.int64))
    if total == 0:
        return np.empty(shape + (4,))
    q, _, _ = _kgm(M, Z, total, rng)
    return q.reshape(shape + (4,))
