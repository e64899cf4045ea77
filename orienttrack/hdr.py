"""Highest-density regions (HDR) of orientation distributions: thresholds and ranks.

The HDR of mass ``a`` of a density ``p`` is ``R_a = {q : p(q) >= t_a}`` with ``t_a`` the
largest level whose super-level set holds probability at least ``a``. The HDR rank of a
rotation ``x`` is the mass of the region denser than ``x``,

``r(x) = P_{X~p}(p(X) > p(x)) + U * P_{X~p}(p(X) = p(x))``,  ``U ~ Uniform(0, 1)``,

with ties (a level set of positive mass: the uniform distribution, a histogram's equal
cells) split at random so that ``r(X)`` of a draw ``X ~ p`` is exactly uniform on
``[0, 1]`` (a probability-integral transform). ``x`` lies in ``R_a`` when ``r(x) < a``;
coverage at any levels follows from the ranks (:func:`coverage`).

One mechanism serves every kind of distribution: a finite set of points carrying a
density value and a mass (:func:`threshold_from_masses`, :func:`ranks_from_masses`). The
threshold of level ``a`` is the value of the point at which the cumulative mass, densest
first, reaches ``a``; the rank of ``x`` is the mass of the points denser than ``x`` plus
``U`` times the mass of those exactly as dense. The points are

* the cells of a :class:`~orienttrack.distributions.histogram.GridHistogram` (exact): cell
  densities :attr:`~GridHistogram.values` with masses :attr:`~GridHistogram.probabilities`;
  a rotation has its cell's density (its nearest support point). This is the HDR of the
  piecewise-constant (``k = 1``) histogram; for ``k > 1`` the interpolant's HDR is
  approximated by its cells';
* for the :class:`~orienttrack.distributions.uniform.Uniform` (exact): one point of mass 1,
  the whole space; every threshold is ``log(1/pi^2)`` and every rank is ``U``;
* for an :class:`~orienttrack.distributions.bingham.IsotropicBingham` (exact, by
  quadrature): the density decreases with the rotation angle ``theta`` from the mean,
  whose law is ``p(theta) ∝ sin^2(theta/2) exp(kappa cos^2(theta/2))`` on ``[0, pi]``; the
  rank of ``x`` is that law's CDF at ``x``'s angle (composite 64-node Gauss-Legendre on the
  half angle) and ``t_a`` is the density at its ``a`` quantile (bisection);
* for any other distribution (Monte Carlo): ``n_samples`` draws of the distribution, each
  of mass ``1/n_samples``, carrying the distribution's log density. Particles are drawn
  from their kernel density estimate (the density that is evaluated), mixtures per
  component. The Monte Carlo error of a rank or a threshold's level is about
  ``sqrt(a (1 - a) / n_samples)``.

Randomness comes from one ``numpy.random.Generator`` (``rng``: None, a seed or a
Generator), used in a fixed order, so seeded results are reproducible. Densities are
w.r.t. the rotation measure of total volume ``pi**2``; quaternions are scalar-first
``(w, x, y, z)``, either sign.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from . import quaternion as Q
from ._validation import as_positive_int, as_rng
from .distributions.base import LOG_UNIFORM_DENSITY
from .distributions.bingham import IsotropicBingham
from .distributions.histogram import GridHistogram
from .distributions.mixture import Mixture
from .distributions.particles import Particles
from .distributions.uniform import Uniform

__all__ = [
    "METHODS",
    "cell_log_density",
    "check_levels",
    "coverage",
    "has_exact_hdr",
    "log_thresholds",
    "ranks",
    "ranks_from_masses",
    "threshold_from_masses",
]

#: Ways of computing an HDR: exact where the kind allows it, else Monte Carlo; exact or an
#: error; always Monte Carlo.
METHODS = ("auto", "exact", "monte_carlo")
#: Tolerance on cumulative masses when a level meets a cumulative sum (rounding of the sums).
_MASS_TOL = 1e-12
#: Gauss-Legendre nodes per sub-interval of the isotropic Bingham angle quadrature.
_GL_NODES = 64
#: The half-angle law of an isotropic Bingham is negligible beyond this many ``1/sqrt(kappa)``.
_ISO_TAIL = 10.0
#: Up to this many queries, ranks and cells are found by direct comparison (no sort, no tree).
_FEW = 32
#: Bisection steps for an isotropic Bingham quantile (resolves the half angle to 1e-18 rad).
_BISECTIONS = 60


# ------------------------------------------------------------------ validation


def check_levels(levels, name: str = "levels", allow_one: bool = False) -> np.ndarray:
    """Masses of HDRs as a float array of shape (L,).

    Parameters
    ----------
    levels : float or sequence of float
        In ``(0, 1)``, or ``(0, 1]`` with ``allow_one``.
    name : str
        Argument name used in the error message.
    allow_one : bool
        Admit the mass 1 (the support of the distribution).

    Returns
    -------
    numpy.ndarray of shape (L,)

    Raises
    ------
    ValueError
        If a level is outside the range, not finite, or none is given.
    """
    try:
        lv = np.atleast_1d(np.asarray(levels, dtype=np.float64))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be probabilities in (0, 1), got {levels!r}") from None
    top_ok = (lv <= 1) if allow_one else (lv < 1)
    if lv.ndim != 1 or lv.size == 0 or not np.all(np.isfinite(lv)) or np.any(lv <= 0) or not np.all(top_ok):
        interval = "(0, 1]" if allow_one else "(0, 1)"
        raise ValueError(f"{name} must be probabilities in {interval}, got {levels!r}")
    return lv


def _is_distribution(d) -> bool:
    return callable(getattr(d, "log_prob", None)) and callable(getattr(d, "sample", None))


def _check_distribution(d, name: str):
    if not _is_distribution(d):
        raise TypeError(f"{name} must be a Distribution, got {type(d).__name__}")
    return d


def _check_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return method


# ------------------------------------------------------------------ weighted points


def threshold_from_masses(values, masses, levels) -> np.ndarray:
    """Value at which the cumulative mass of points, largest values first, reaches each level.

    Parameters
    ----------
    values : array_like of shape (n,)
        Density (or log density, or any increasing function of it) at each point; ``-inf``
        is allowed for log densities of zero.
    masses : array_like of shape (n,)
        Non-negative masses of the points, not all zero (normalised here).
    levels : array_like of shape (L,)
        Masses in ``(0, 1]``.

    Returns
    -------
    numpy.ndarray of shape (L,)
        For each level ``a`` the value ``values[j]`` of the first point, in decreasing order
        of value (stable among ties), at which the normalised cumulative mass is at least
        ``a - 1e-12``: the points with ``values >= result`` form the HDR of mass ``a``.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    w = np.asarray(masses, dtype=np.float64).reshape(-1)
    lv = np.asarray(levels, dtype=np.float64).reshape(-1)
    order = np.argsort(-v, kind="stable")
    cum = np.cumsum(w[order])
    cum /= cum[-1]
    idx = np.minimum(np.searchsorted(cum, lv - _MASS_TOL), v.size - 1)
    return v[order][idx]


def ranks_from_masses(values, masses, at, u) -> np.ndarray:
    """Mass of the points denser than ``at``, plus ``u`` times the mass of those as dense.

    Parameters
    ----------
    values : array_like of shape (n,)
        Density (or an increasing function of it) at each point.
    masses : array_like of shape (n,)
        Non-negative masses of the points, not all zero (normalised here).
    at : array_like of shape (...)
        Values (same scale as ``values``) whose ranks are wanted.
    u : array_like broadcastable to ``at``
        Tie-splitting fractions in ``[0, 1]``.

    Returns
    -------
    numpy.ndarray of shape (...)
        Ranks in ``[0, 1]``.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    w = np.asarray(masses, dtype=np.float64).reshape(-1)
    a = np.asarray(at, dtype=np.float64)
    total = w.sum()
    if a.size <= _FEW:
        # a few queries: one pass over the points each, no sort
        flat = a.reshape(-1, 1)
        denser = ((v > flat) @ w).reshape(a.shape) / total
        equal = ((v == flat) @ w).reshape(a.shape) / total
    else:
        order = np.argsort(v, kind="stable")
        sv = v[order]
        # tail[k] = mass of the points from the k-th smallest on (tail[n] = 0 exactly)
        tail = np.concatenate([np.cumsum(w[order][::-1])[::-1], [0.0]]) / total
        hi = np.searchsorted(sv, a, side="right")
        lo = np.searchsorted(sv, a, side="left")
        denser = tail[hi]
        equal = tail[lo] - tail[hi]
    return np.clip(denser + np.asarray(u, dtype=np.float64) * equal, 0.0, 1.0)


# ------------------------------------------------------------------ exact kinds


@functools.singledispatch
def _exact_hdr(distribution):
    """``(log_thresholds(d, lv), ranks(d, q, gen))`` of the exact method for this kind, or
    ``None`` (Monte Carlo). Kinds register their pair below (one registry, keyed by type)."""
    return None


def has_exact_hdr(distribution) -> bool:
    """Whether :func:`log_thresholds` and :func:`ranks` are exact for ``distribution``.

    True for a :class:`GridHistogram` (its cells), the :class:`Uniform` and an
    :class:`IsotropicBingham`; other kinds use Monte Carlo.
    """
    return _exact_hdr(distribution) is not None


def _log_cell_densities(h: GridHistogram) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(h.values)


def cell_log_density(histogram: GridHistogram, q) -> np.ndarray:
    """Log density of the cell holding each rotation: the value of its nearest support point.

    Parameters
    ----------
    histogram : GridHistogram
    q : array_like of shape (..., 4)
        Rotations, either sign.

    Returns
    -------
    numpy.ndarray of shape (...)
        ``log histogram.values[cell]`` (``-inf`` for an empty cell), the cell found on the
        histogram's grid after undoing its recorded rotation.
    """
    if not isinstance(histogram, GridHistogram):
        raise TypeError(f"histogram must be a GridHistogram, got {type(histogram).__name__}")
    return _log_cell_densities(histogram)[_histogram_cells(histogram, Q.as_quaternion(q, "q"))]


def _histogram_cells(h: GridHistogram, q: np.ndarray) -> np.ndarray:
    """Index of the support point nearest to each rotation ``q`` (..., 4): shape (...)."""
    if q.size <= 4 * _FEW:
        # a few queries: the largest |<q, v>| over the support points, one pass each
        return np.argmax(np.abs(q @ h.vertices.T), axis=-1)
    on_grid = Q.multiply(Q.multiply(Q.conjugate(h.left), q), Q.conjugate(h.right))
    return h.grid.nearest(on_grid, k=1)[0][..., 0]


@functools.lru_cache(maxsize=1)
def _gauss_legendre() -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(_GL_NODES)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def _iso_half_angle_mass(phi, kappa: float) -> np.ndarray:
    """Unnormalised ``∫_0^phi sin^2 s exp(-kappa sin^2 s) ds`` for half angles ``phi`` (...).

    Composite Gauss-Legendre: ``[0, min(phi, c)]`` and ``[min(phi, c), phi]`` with
    ``c = 10 / sqrt(kappa)`` (the law's bulk for large ``kappa``), 64 nodes each.
    """
    phi = np.asarray(phi, dtype=np.float64)
    x, w = _gauss_legendre()
    c = min(math.pi / 2, _ISO_TAIL / math.sqrt(kappa)) if kappa > 0 else math.pi / 2
    split = np.minimum(phi, c)
    total = np.zeros(phi.shape)
    for a, b in ((np.zeros(phi.shape), split), (split, phi)):
        half = 0.5 * (b - a)
        s = a[..., None] + half[..., None] * (x + 1.0)
        s2 = np.sin(s) ** 2
        total += half * np.sum(w * s2 * np.exp(-kappa * s2), axis=-1)
    return total


def _iso_angle_cdf(phi, kappa: float) -> np.ndarray:
    """``P(theta/2 <= phi)`` for the half angle of an isotropic Bingham, shape of ``phi``."""
    return _iso_half_angle_mass(phi, kappa) / _iso_half_angle_mass(math.pi / 2, kappa)


def _iso_half_angle_quantile(levels: np.ndarray, kappa: float) -> np.ndarray:
    """Half angles ``phi`` with ``P(theta/2 <= phi) = level``, by bisection, shape (L,)."""
    lo = np.zeros(levels.shape)
    hi = np.full(levels.shape, math.pi / 2)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        below = _iso_angle_cdf(mid, kappa) < levels
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _iso_half_angle(d: IsotropicBingham, q: np.ndarray) -> np.ndarray:
    c = np.abs(np.sum(np.asarray(q, dtype=np.float64) * d.mean(), axis=-1))
    return np.arccos(np.clip(c, 0.0, 1.0))


def _uniform_log_thresholds(d, lv: np.ndarray) -> np.ndarray:
    return np.full(lv.shape, LOG_UNIFORM_DENSITY)


def _uniform_ranks(d, q: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    return gen.uniform(size=q.shape[:-1])


def _histogram_log_thresholds(d: GridHistogram, lv: np.ndarray) -> np.ndarray:
    return threshold_from_masses(_log_cell_densities(d), d.probabilities, lv)


def _histogram_ranks(d: GridHistogram, q: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    # cell densities are proportional to cell masses: rank the masses themselves
    p = d.probabilities
    return ranks_from_masses(p, p, p[_histogram_cells(d, q)], gen.uniform(size=q.shape[:-1]))


def _isotropic_log_thresholds(d: IsotropicBingham, lv: np.ndarray) -> np.ndarray:
    if d.kappa == 0:
        return _uniform_log_thresholds(d, lv)
    phi = _iso_half_angle_quantile(lv, d.kappa)
    edge = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi), np.zeros_like(phi)], axis=-1)
    return np.asarray(d.log_prob(Q.multiply(d.mean(), edge)), dtype=np.float64)


def _isotropic_ranks(d: IsotropicBingham, q: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    if d.kappa == 0:
        return _uniform_ranks(d, q, gen)
    return np.clip(_iso_angle_cdf(_iso_half_angle(d, q), d.kappa), 0.0, 1.0)


_exact_hdr.register(Uniform, lambda d: (_uniform_log_thresholds, _uniform_ranks))
_exact_hdr.register(GridHistogram, lambda d: (_histogram_log_thresholds, _histogram_ranks))
_exact_hdr.register(IsotropicBingham, lambda d: (_isotropic_log_thresholds, _isotropic_ranks))


def _exact_log_thresholds(d, lv: np.ndarray) -> np.ndarray:
    return _exact_hdr(d)[0](d, lv)


def _exact_ranks(d, q: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    return _exact_hdr(d)[1](d, q, gen)


# ------------------------------------------------------------------ Monte Carlo


@functools.singledispatch
def _density_draws(d, n: int, gen: np.random.Generator) -> np.ndarray:
    """``n`` draws that follow ``d``'s density: particles jittered by their kernel (they sit on
    the peaks of their kernel density estimate), mixtures drawn per component."""
    return d.sample(n, rng=gen)


@_density_draws.register(Particles)
def _particle_density_draws(d: Particles, n: int, gen: np.random.Generator) -> np.ndarray:
    return d.sample(n, rng=gen, smooth=True)


@_density_draws.register(Mixture)
def _mixture_density_draws(d: Mixture, n: int, gen: np.random.Generator) -> np.ndarray:
    counts = gen.multinomial(n, d.weights)
    parts = [_density_draws(c, int(k), gen) for c, k in zip(d.components, counts) if k > 0]
    return np.concatenate(parts, axis=0)


def _sample_log_densities(d, n: int, gen: np.random.Generator) -> np.ndarray:
    return np.asarray(d.log_prob(_density_draws(d, n, gen)), dtype=np.float64).reshape(-1)


def _use_exact(d, method: str) -> bool:
    if method == "monte_carlo":
        return False
    exact = has_exact_hdr(d)
    if method == "exact" and not exact:
        raise ValueError(f"no exact HDR for a {type(d).__name__}; use method='auto' or 'monte_carlo'")
    return exact


# ------------------------------------------------------------------ public


def log_thresholds(distribution, levels=(0.5, 0.9), *, n_samples: int = 2000, rng=None,
                   method: str = "auto") -> np.ndarray:
    """Log-density thresholds ``log t_a`` of a distribution's HDRs of masses ``levels``.

    Parameters
    ----------
    distribution : Distribution
    levels : float or sequence of float in (0, 1)
    n_samples : int
        Draws for the Monte Carlo estimate (unused where the HDR is exact, still checked).
    rng : None, int or numpy.random.Generator
    method : {"auto", "exact", "monte_carlo"}
        ``"auto"``: exact for the kinds of :func:`has_exact_hdr`, Monte Carlo otherwise;
        ``"exact"`` raises ValueError for other kinds.

    Returns
    -------
    numpy.ndarray of shape (L,)
        Log densities w.r.t. the volume-``pi**2`` measure; ``{q : log p(q) >= log t_a}``
        (cell densities for a histogram) is the HDR of mass ``a``.
    """
    _check_distribution(distribution, "distribution")
    lv = check_levels(levels)
    n_samples = as_positive_int(n_samples, "n_samples")
    if _use_exact(distribution, _check_method(method)):
        return _exact_log_thresholds(distribution, lv)
    lp = _sample_log_densities(distribution, n_samples, as_rng(rng))
    return threshold_from_masses(lp, np.ones(lp.size), lv)


def _rank_one(d, q: np.ndarray, n_samples: int, gen: np.random.Generator, method: str) -> np.ndarray:
    if _use_exact(d, method):
        return _exact_ranks(d, q, gen)
    lp = _sample_log_densities(d, n_samples, gen)
    at = np.asarray(d.log_prob(q), dtype=np.float64)
    return ranks_from_masses(lp, np.ones(lp.size), at, gen.uniform(size=at.shape))


def _distribution_items(distributions) -> list:
    if isinstance(distributions, (str, bytes)) or not isinstance(distributions, Sequence):
        try:
            distributions = list(distributions)
        except TypeError:
            raise TypeError(
                "distributions must be a Distribution or a sequence of Distributions, "
                f"got {type(distributions).__name__}"
            ) from None
    items = list(distributions)
    for i, d in enumerate(items):
        _check_distribution(d, f"distributions[{i}]")
    return items


def ranks(distributions, truth, *, n_samples: int = 1000, rng=None, method: str = "auto") -> np.ndarray:
    """HDR rank of each truth: the mass of its distribution's region denser than the truth.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
        One distribution for every truth, or one per truth row.
    truth : array_like of shape (..., 4) for one distribution, (n, 4) for a sequence
        Rotations, either sign.
    n_samples : int
        Draws per distribution for the Monte Carlo estimate (kinds without an exact HDR).
    rng : None, int or numpy.random.Generator
        Monte Carlo draws and tie-splitting fractions.
    method : {"auto", "exact", "monte_carlo"}
        As in :func:`log_thresholds`.

    Returns
    -------
    numpy.ndarray of shape (...) or (n,)
        In ``[0, 1]``; the truth lies in the HDR of mass ``a`` when its rank is ``< a``.
        For truths drawn from their own distributions the ranks are uniform on
        ``[0, 1]``.

    Raises
    ------
    ValueError
        If ``truth`` is not a quaternion array, or a sequence's length does not match
        ``truth``'s rows.
    TypeError
        If an entry is not a Distribution.
    """
    n_samples = as_positive_int(n_samples, "n_samples")
    method = _check_method(method)
    gen = as_rng(rng)
    t = Q.as_quaternion(truth, "truth")
    if _is_distribution(distributions):
        return _rank_one(distributions, t, n_samples, gen, method)
    items = _distribution_items(distributions)
    if t.ndim != 2 or t.shape[0] != len(items):
        raise ValueError(f"truth must have shape ({len(items)}, 4), one row per distribution, got {t.shape}")
    out = np.empty(len(items))
    for i, (d, ti) in enumerate(zip(items, t)):
        out[i] = _rank_one(d, ti, n_samples, gen, method)
    return out


def coverage(hdr_ranks, levels=(0.5, 0.9)) -> np.ndarray:
    """Fraction of ranks below each level: how often the truth lies in the HDR of that mass.

    Parameters
    ----------
    hdr_ranks : array_like of shape (n,)
        HDR ranks (:func:`ranks`).
    levels : float or sequence of float in (0, 1)

    Returns
    -------
    numpy.ndarray of shape (L,)
        Equal to ``levels`` (up to sampling error) for calibrated distributions; NaN when
        there are no ranks.
    """
    lv = check_levels(levels)
    r = np.asarray(hdr_ranks, dtype=np.float64).reshape(-1)
    if r.size == 0:
        return np.full(lv.shape, np.nan)
    return np.mean(r[:, None] < lv[None, :], axis=0)
