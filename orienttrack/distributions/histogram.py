"""Histogram distributions on a grid of rotations (``GridHistogram``).

A :class:`GridHistogram` holds non-negative values at the vertices of a
:class:`~orienttrack.grids.Grid` and interpolates them with inverse-distance weighting over
the ``k`` nearest vertices, normalised as in the paper's appendix "Normalizing Histogram
Distribution". Its composition with a noise distribution (a prediction step of a grid Bayes
filter) is the sparse transition matrix of :mod:`~orienttrack.distributions.diffusion_kernel`;
its rules in the algebra registry (products and compositions with any distribution) are
:mod:`~orienttrack.distributions.histogram_rules`, its samples are drawn within the grid's
cells by :mod:`~orienttrack.distributions.cell_sampling`, and its mode is refined off the grid
by :mod:`~orienttrack.distributions.peak_refinement`.

Conventions: scalar-first ``(w, x, y, z)`` Hamilton quaternions, active rotations, densities
w.r.t. the rotation measure of total volume ``pi**2`` (uniform density ``1/pi**2``), distances
are rotation angles ``2 arccos|<p, q>|`` in radians.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from .._validation import as_finite_array, as_nonnegative_int, as_normalized_weights, as_rng
from ..grids import Grid, healpix_so3_grid, so3_grid
from . import histogram_rules
from .algebra import POINTWISE, check_power, rule, tabulator
from .base import (
    Distribution,
    as_rotation_or_identity,
    register,
    restored_probabilities,
)
from .diffusion_kernel import (
    cached_kernel,
    check_grid,
    check_tol,
    clear_diffusion_kernel_cache,
    diffusion_kernel,
    is_conjugation_invariant,
    is_identity,
)
from .cell_sampling import cell_radius, sample_in_cells
from .peak_refinement import refined_peak

__all__ = ["GridHistogram", "diffusion_kernel", "clear_diffusion_kernel_cache"]  # the kernel's names re-exported

_PI2 = math.pi**2
#: Distance (radians) below which a query counts as an exact vertex hit.
_HIT_TOL = 1e-12
_LIBRARY_GRIDS = {"so3": so3_grid, "healpix": healpix_so3_grid}
#: Vertex count of each library grid by level (checked against a file's arrays before a
#: stored grid is built, so a tiny file cannot make :func:`load` build a huge grid).
_LIBRARY_GRID_SIZES = {
    "so3": (60, 420, 3_240, 25_680, 204_960, 1_638_720),
    "healpix": tuple(72 * 8**level for level in range(7)),
}


# ----------------------------------------------------------------------- helpers
def _check_k(k, n: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise TypeError(f"k must be an integer, got {k!r}")
    if not 1 <= k <= n:
        raise ValueError(f"k must be between 1 and the number of grid vertices ({n}), got {k}")
    return int(k)


# ------------------------------------------------------------------ GridHistogram
#: Nearest vertices used by :meth:`GridHistogram.mode` to refine the best vertex.
REFINE_NEIGHBOURS = 30


@register
class GridHistogram(Distribution):
    """Histogram density on a grid of rotations with K-nearest inverse-distance interpolation.

    Parameters
    ----------
    grid : Grid
        Grid whose ``N`` vertices carry the values (e.g. :func:`orienttrack.grids.so3_grid`).
    values : array_like of shape (N,)
        Unnormalised values ``f_i >= 0`` at the vertices, finite, not all zero; they are
        **normalised here** (see :attr:`values`).
    k : int, default 4
        Number of nearest vertices interpolated; ``k=1`` is the nearest-neighbour
        (piecewise-constant) histogram.

    Notes
    -----
    The density (paper, appendix "Normalizing Histogram Distribution") is

    ``p(q) = N / (pi^2 Σ_i f_i) · Σ_k w_k f_k / Σ_k w_k``

    over the ``k`` vertices nearest to ``q``, with **inverse-distance** weights
    ``w_k = 1 / d_k``, ``d_k`` the rotation angle (radians) from ``q`` to vertex ``k``. The
    appendix writes the weights as ``d`` where the main text writes ``1/d``; inverse
    distance is the intent and is what is implemented. A query at distance below 1e-12 rad
    from a vertex returns that vertex's value. The interpolant is a convex combination of
    vertex values, so its maximum is at the largest vertex (see :meth:`mode`).

    The density integrates to 1 exactly only for ``k = 1`` on an equal-area grid (each
    Voronoi cell of volume ``pi^2/N``); then :attr:`probabilities` are the cell masses. The
    library grids are only near equal-area: on the level-2 600-cell grid (3,240 cells) the
    Voronoi volumes have a relative standard deviation of 3.6 % (range 0.84 to 1.10 times
    ``pi^2/N``), and ``∫ p = Σ_i vol_i p_i`` for ``k = 1``. Measured by scrambled Sobol
    quasi-Monte-Carlo (2^18 points) for isotropic Bingham tabulations on that grid, the
    integral minus 1 is 3e-7 / 2e-5 for ``k = 1`` and 6e-6 / -5e-4 for ``k = 4`` at
    ``kappa = 2 / 10``, and about -6e-3 for both at ``kappa = 30``, which the 13-degree grid
    no longer resolves.

    **Rotation is exact and lazy.** :meth:`rotate` does not re-interpolate: it records a
    pair ``(left, right)`` and the support points become
    ``vertices = left ⊗ grid.vertices ⊗ right`` with unchanged values; :meth:`log_prob`
    pulls queries back with ``left⁻¹ ⊗ q ⊗ right⁻¹`` onto :attr:`grid`. Because rotation
    angles are invariant under left and right multiplication, this is exactly the
    pushforward of the interpolated density. :meth:`on_grid` re-tabulates onto a grid
    (interpolation, exact at the vertices only when the rotation maps the grid to
    itself).
    """

    kind = "grid_histogram"

    def __init__(self, grid, values, k: int = 4):
        grid = check_grid(grid)
        n = len(grid)
        p = as_normalized_weights(values, "values", n)
        self._init(grid, p, _check_k(k, n), Q.identity(), Q.identity())

    def _init(self, grid, probabilities, k, left, right):
        # left and right: canonical unit quaternions (every caller passes validated ones)
        self._grid = grid
        self._probs = np.asarray(probabilities, dtype=float)
        self._probs.flags.writeable = False
        self._values = self._probs * (len(grid) / _PI2)
        self._values.flags.writeable = False
        self._k = k
        self._left = left
        self._right = right
        self._transformed = not (is_identity(left) and is_identity(right))
        self._vertices = None

    @classmethod
    def assemble(cls, grid: Grid, probabilities: np.ndarray, k: int, left: np.ndarray,
                 right: np.ndarray) -> "GridHistogram":
        """A histogram from parts the library produced, without validating them (internal API).

        For filters and smoothers that keep a belief's parts between steps and rebuild it
        every step (:class:`~orienttrack.filters.HistogramFilter`): nothing is checked, copied
        or renormalised, so the caller guarantees what the public constructor and
        :meth:`rotate` would establish.

        Parameters
        ----------
        grid : Grid
        probabilities : numpy.ndarray of shape (N,)
            Float64 cell masses, non-negative, summing to 1; kept as given and made read-only.
        k : int
            In ``[1, N]``.
        left, right : numpy.ndarray of shape (4,)
            The recorded rotation, unit quaternions with the canonical sign
            (:func:`orienttrack.quaternion.canonical`).
        """
        obj = cls.__new__(cls)
        obj._init(grid, probabilities, k, left, right)
        return obj

    @classmethod
    def from_masses(cls, grid: Grid, masses: np.ndarray, k: int, left: np.ndarray,
                    right: np.ndarray) -> "GridHistogram":
        """A histogram from unnormalised cell masses on parts the library produced (internal API).

        As :meth:`assemble`, but ``masses`` (float, shape (N,)) may be unnormalised and
        slightly negative from round-off: they are clipped at 0 and normalised to sum 1.

        Raises
        ------
        ValueError
            If the masses are zero everywhere (or their sum is not finite).
        """
        obj = cls.__new__(cls)
        p = np.asarray(masses, dtype=float)
        total = float(p.sum())
        if not (np.isfinite(total) and total > 0):
            raise ValueError("the resulting histogram is zero at every grid vertex")
        obj._init(grid, np.clip(p, 0.0, None) / total, k, left, right)
        return obj

    @classmethod
    def from_log_values(cls, grid: Grid, log_values: np.ndarray, k: int, left: np.ndarray,
                        right: np.ndarray) -> "GridHistogram":
        """:meth:`from_masses` of ``exp(log_values - max)`` (internal API).

        Raises
        ------
        ValueError
            If a log value is NaN or ``+inf``, or all are ``-inf``.
        """
        lv = np.asarray(log_values, dtype=float)
        if np.any(np.isnan(lv)) or np.any(lv == np.inf):
            raise ValueError("log values must not be NaN or +inf")
        top = lv.max()
        if top == -np.inf:
            raise ValueError("the resulting histogram is zero at every grid vertex")
        return cls.from_masses(grid, np.exp(lv - top), k, left, right)

    # --------------------------------------------------------------- attributes
    @property
    def grid(self) -> Grid:
        """The grid the values live on (before any :meth:`rotate`)."""
        return self._grid

    @property
    def k(self) -> int:
        """Number of nearest vertices interpolated."""
        return self._k

    @property
    def values(self) -> np.ndarray:
        """Cell densities ``p_i = N f_i / (pi^2 Σ f)``, shape (N,), read-only (``mean * pi^2 = 1``)."""
        return self._values

    @property
    def probabilities(self) -> np.ndarray:
        """Cell masses ``f_i / Σ f``, shape (N,), summing to 1, read-only."""
        return self._probs

    @property
    def left(self) -> np.ndarray:
        """Left factor of the recorded rotation, shape (4,) (identity unless rotated)."""
        return self._left.copy()

    @property
    def right(self) -> np.ndarray:
        """Right factor of the recorded rotation, shape (4,) (identity unless rotated)."""
        return self._right.copy()

    @property
    def vertices(self) -> np.ndarray:
        """Support points ``left ⊗ grid.vertices ⊗ right``, shape (N, 4), canonical sign, read-only."""
        if self._vertices is None:
            if self._transformed:
                v = Q.canonical(self._push(self._grid.vertices))
            else:
                v = self._grid.vertices
            v.flags.writeable = False
            self._vertices = v
        return self._vertices

    def __len__(self) -> int:
        return len(self._grid)

    def same_support(self, other: "GridHistogram") -> bool:
        """Whether both histograms have the same support points in the same order (grids
        compared by content, the same recorded rotation)."""
        same_grid = other._grid == self._grid  # by content
        return (
            same_grid
            and np.array_equal(other._left, self._left)
            and np.array_equal(other._right, self._right)
        )

    def _push(self, x: np.ndarray) -> np.ndarray:
        return Q.hamilton_product(Q.hamilton_product(self._left, x), self._right)

    def _pull(self, q: np.ndarray) -> np.ndarray:
        if not self._transformed:
            return q
        sign = np.array([1.0, -1.0, -1.0, -1.0])
        return Q.hamilton_product(Q.hamilton_product(self._left * sign, q), self._right * sign)

    # ------------------------------------------------------------------ density
    def prob(self, q) -> np.ndarray:
        """Interpolated density at ``q`` (..., 4), either sign (a :class:`Grid` too); shape (...).

        The ``k`` nearest vertices of :attr:`grid` (:meth:`Grid.nearest
        <orienttrack.grids.Grid.nearest>`: exact, ties to the lowest index) and their
        inverse-distance weights ``1 / angle`` (:func:`orienttrack._kernels.nearest.interpolate`,
        one compiled pass with the search); a function of each query alone.
        """
        return self._density(q, log=False)

    def log_prob(self, q) -> np.ndarray:
        """Log of :meth:`prob`; ``-inf`` where the interpolated density is zero."""
        return self._density(q, log=True)

    def log_prob_unit(self, q: np.ndarray) -> np.ndarray:
        """:meth:`log_prob` without validating ``q`` (internal API, see
        :meth:`Distribution.log_prob_unit <orienttrack.distributions.Distribution.log_prob_unit>`)."""
        return self._evaluate(q, log=True)

    def _density(self, q, log: bool) -> np.ndarray:
        x = Q.as_quaternion(q, "q")
        return self._evaluate(x.reshape(-1, 4), log).reshape(x.shape[:-1])

    def _evaluate(self, flat: np.ndarray, log: bool) -> np.ndarray:
        """The interpolant (or its log) at unit quaternions ``flat`` (n, 4)."""
        flat = np.ascontiguousarray(self._pull(flat))
        return self._grid.interpolate_unit(flat, self._k, self._values, _HIT_TOL, log)

    # ----------------------------------------------------------------- sampling
    def sample(self, n, rng=None) -> np.ndarray:
        """Draw ``n`` rotations: a cell by its mass, then a point uniform in its Voronoi cell.

        The cell ``i`` is chosen with probability :attr:`probabilities` ``[i]``; the point is
        uniform (Haar) within the Voronoi cell of the vertex, by rejection from the ball of
        radius 1.3 times the grid's estimated covering radius (accepted when that vertex is
        the nearest). This samples the nearest-neighbour (``k=1``) histogram with exact cell
        masses; for ``k > 1`` the cell masses are the same but the within-cell profile of
        the interpolant is not followed.

        Returns
        -------
        numpy.ndarray of shape (n, 4), canonical sign.
        """
        n = as_nonnegative_int(n, "n")
        gen = as_rng(rng)
        cells = gen.choice(len(self._grid), size=n, p=self._probs)
        out = sample_in_cells(self._grid, cells, gen)
        if self._transformed:
            out = self._push(out)
        return Q.canonical(out)

    def mode(self, refine: bool = True) -> np.ndarray:
        """The most probable rotation, shape (4,), canonical sign.

        Parameters
        ----------
        refine : bool
            ``False``: the vertex of largest value. The inverse-distance interpolant is a
            convex combination of vertex values, so this vertex is an exact maximiser of the
            interpolated density (ties: the first index), but it is locked to the grid: its
            error is up to the covering radius (13 degrees at level 2) even when the values
            sample a smooth peak. ``True`` (default): that vertex refined off the grid by a
            local quadratic fit of the log values (:func:`refined_peak`), the maximum of
            the smooth density the neighbouring vertex values sample (a local Bingham or
            Gaussian fit, exact to second order).

        Notes
        -----
        The refinement falls back to the vertex when fewer than 10 of its
        :data:`REFINE_NEIGHBOURS` nearest vertices carry at least ``1e-6`` of its value (a
        peak narrower than the grid), when the fitted curvature is not negative definite (a
        flat or saddle-shaped neighbourhood) or when the fitted maximum lies farther than
        the grid's covering radius from the vertex. It is computed on :attr:`grid` and
        pushed through the recorded rotation, so it commutes with :meth:`rotate`.
        """
        best = int(np.argmax(self._values))
        if not refine:
            return self.vertices[best].copy()
        v0 = self._grid.vertices[best]
        k = min(REFINE_NEIGHBOURS, len(self._grid))
        idx, _ = self._grid.nearest(v0, k=k)
        peak = refined_peak(v0, self._grid.vertices[idx], self._values[idx],
                            max_step=cell_radius(self._grid))
        if self._transformed:
            peak = self._push(peak)
        return Q.canonical(peak)

    # --------------------------------------------------------------- transforms
    def rotate(self, left=None, right=None) -> "GridHistogram":
        """Exact pushforward under ``q -> left ⊗ q ⊗ right`` (recorded lazily, no interpolation).

        The new density at ``q`` is the old density at ``left⁻¹ ⊗ q ⊗ right⁻¹``; the values
        are unchanged and :attr:`vertices` become ``left ⊗ vertices ⊗ right``.
        """
        new_left, new_right = self._left, self._right
        if left is not None:
            new_left = Q.canonical(Q.hamilton_product(as_rotation_or_identity(left, "left"), self._left))
        if right is not None:
            new_right = Q.canonical(Q.hamilton_product(self._right, as_rotation_or_identity(right, "right")))
        return GridHistogram.assemble(self._grid, self._probs, self._k, new_left, new_right)

    def on_grid(self, grid=None, k=None) -> "GridHistogram":
        """Re-tabulate this density on ``grid`` (default: :attr:`grid`) with no recorded rotation.

        Values are the interpolated density at the new vertices; exact at the vertices when
        the grid and the recorded rotation map vertices onto vertices, an interpolation
        otherwise.
        """
        grid = self._grid if grid is None else grid
        return GridHistogram.from_distribution(self, grid, k=self._k if k is None else k)

    def tempered(self, power) -> "GridHistogram":
        """Vertex values raised to ``power`` and renormalised (grid, ``k`` and rotation kept).

        Tempers the vertex values, not the interpolant between them (the interpolant of
        ``p_i^power`` is not the power of the interpolant); computed in log space.
        """
        power = check_power(power)
        if power == 1.0:
            return self
        with np.errstate(divide="ignore"):
            lv = power * np.log(self._probs)
        return GridHistogram.from_log_values(self._grid, lv, self._k, self._left, self._right)

    def transition_matrix(self, noise: Distribution, side: str = "right", tol: float = 1e-8,
                          match_noise: bool = True):
        """The transition matrix of :meth:`compose` (``side="right"``, ``q ⊗ w``) or of
        ``noise.compose(self)`` (``side="left"``, ``w ⊗ q``) on :attr:`grid`.

        The noise is first replaced by its grid-matched noise (with ``match_noise``), then
        conjugated into the base grid's frame: with the recorded rotation ``(L, R)``,
        ``L v R ⊗ w = L (v ⊗ R w R⁻¹) R`` and ``w ⊗ L v R = L (L⁻¹ w L ⊗ v) R``. The kernel
        is :func:`diffusion_kernel` of that noise (cached): the composed cell masses are
        ``transition_matrix(...) @ probabilities``. Filters and smoothers use this matrix,
        so they and :meth:`compose` can never disagree.

        Returns
        -------
        scipy.sparse.csr_matrix of shape (N, N), columns summing to 1 (shared: read-only).
        """
        if not isinstance(noise, Distribution):
            raise TypeError(f"noise must be a Distribution, got {type(noise).__name__}")
        if side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {side!r}")
        tol = check_tol(tol)
        noise = self._matched(noise, match_noise)
        g = self._right if side == "right" else Q.conjugate(self._left)
        if not (is_identity(g) or is_conjugation_invariant(noise)):
            noise = noise.rotate(left=g, right=Q.conjugate(g))
        return cached_kernel(self._grid, noise, side, tol)

    def _matched(self, noise: Distribution, match_noise) -> Distribution:
        """``noise``, or its grid-matched replacement on this histogram's grid."""
        if not isinstance(match_noise, bool):
            raise TypeError(f"match_noise must be a bool, got {type(match_noise).__name__}")
        if not match_noise:
            return noise
        from .grid_noise import grid_matched_noise

        return grid_matched_noise(self._grid, noise)

    # -------------------------------------------------------------- conversion
    @classmethod
    def from_distribution(cls, dist: Distribution, grid, k: int = 4) -> "GridHistogram":
        """Tabulate ``dist`` on ``grid``: values proportional to ``dist.prob(vertices)``.

        Computed in log space (shifted by the largest value), so a concentrated density whose
        vertex values all underflow still gives a valid histogram. The grid must resolve the
        distribution (spacing well below its width, e.g. below ``sqrt(2/kappa)`` for an
        isotropic Bingham); otherwise the histogram is dominated by the few vertices nearest
        the mode and its mass and shape are wrong.

        Raises
        ------
        ValueError
            If the density is zero at every vertex.
        """
        if not isinstance(dist, Distribution):
            raise TypeError(f"dist must be a Distribution, got {type(dist).__name__}")
        grid = check_grid(grid)
        k = _check_k(k, len(grid))
        lv = np.asarray(dist.log_prob(grid.vertices), dtype=float)
        try:
            return cls.from_log_values(grid, lv, k, Q.identity(), Q.identity())
        except ValueError:
            raise ValueError(f"{type(dist).__name__} has zero density at every grid vertex") from None

    def scatter(self) -> np.ndarray:
        """Second-moment matrix ``Σ_i mass_i v_i v_iᵀ`` of the cell masses at the vertices, (4, 4)."""
        V = self.vertices
        return np.einsum("n,ni,nj->ij", self._probs, V, V)

    def to_bingham(self):
        """Moment-matched (maximum-likelihood) Bingham: ``Bingham.from_scatter(scatter())``."""
        from .bingham import Bingham

        S = self.scatter()
        S = 0.5 * (S + S.T)
        return Bingham.from_scatter(S / np.trace(S))

    def mean(self) -> np.ndarray:
        """Principal eigenvector of :meth:`scatter`, shape (4,), canonical sign."""
        return Q.average(self.vertices, self._probs)

    # ---------------------------------------------------------- serialisation
    def _state(self) -> dict:
        g = self._grid
        builder = _LIBRARY_GRIDS.get(g.name)
        grid_state: dict = {"name": g.name, "level": g.level}
        if builder is None or not _is_library_grid(g, builder):
            grid_state["vertices"] = np.array(g.vertices)
        return {
            "grid": grid_state,
            "probabilities": np.array(self._probs),
            "k": self._k,
            "left": self._left,
            "right": self._right,
        }

    @classmethod
    def _from_state(cls, state: dict) -> "GridHistogram":
        gs = state["grid"]
        if not isinstance(gs, dict):
            raise TypeError("grid must be a dict with 'name' and 'level'")
        probs = as_finite_array(state["probabilities"], "probabilities")
        if probs.ndim != 1:
            raise ValueError(f"probabilities must have shape (N,), got {probs.shape}")
        n = probs.shape[0]
        if "vertices" in gs:
            vertices = as_finite_array(gs["vertices"], "grid vertices")
            if vertices.shape != (n, 4):
                raise ValueError(f"grid vertices must have shape ({n}, 4) to match probabilities, got {vertices.shape}")
            grid = Grid(vertices, name=gs["name"], level=int(gs["level"]))
        else:
            sizes = _LIBRARY_GRID_SIZES.get(gs["name"])
            if sizes is None:
                raise ValueError(f"unknown grid family {gs['name']!r} and no vertices stored")
            level = gs["level"]
            if isinstance(level, bool) or not isinstance(level, int) or not 0 <= level < len(sizes):
                raise ValueError(f"grid level must be an integer from 0 to {len(sizes) - 1}, got {level!r}")
            # check the size against the arrays present before building anything
            if sizes[level] != n:
                raise ValueError(
                    f"{gs['name']!r} grid of level {level} has {sizes[level]} vertices but "
                    f"{n} probabilities are stored"
                )
            grid = _LIBRARY_GRIDS[gs["name"]](level)
        probs = restored_probabilities(probs, "probabilities", len(grid))
        k = _check_k(state["k"], len(grid))
        left = Q.canonical(as_rotation_or_identity(state.get("left"), "left"))
        right = Q.canonical(as_rotation_or_identity(state.get("right"), "right"))
        hist = cls.__new__(cls)
        hist._init(grid, probs, k, left, right)  # stored arrays kept bit for bit
        return hist

    def __repr__(self) -> str:
        rot = ", rotated" if self._transformed else ""
        return f"GridHistogram(grid={self._grid!r}, k={self._k}{rot})"


def _is_library_grid(grid: Grid, builder) -> bool:
    try:
        ref = builder(grid.level)
    except (TypeError, ValueError):
        return False
    return ref.vertices is grid.vertices or (
        ref.vertices.shape == grid.vertices.shape and np.array_equal(ref.vertices, grid.vertices)
    )


# ------------------------------------------------------------------ algebra rules
@tabulator
def _tabulate(dist: Distribution, grid, k: int) -> GridHistogram:
    return GridHistogram.from_distribution(dist, grid, k=k)


rule("multiply", GridHistogram, Distribution, level=POINTWISE)(histogram_rules.multiply_pointwise)
rule("multiply", GridHistogram, GridHistogram, level=POINTWISE)(histogram_rules.multiply_histograms)
rule("multiply", Distribution, GridHistogram, level=POINTWISE)(histogram_rules.multiply_into_histogram)
rule("compose", GridHistogram, Distribution, level=POINTWISE)(histogram_rules.compose_with_right)
rule("compose", Distribution, GridHistogram, level=POINTWISE)(histogram_rules.compose_with_left)
