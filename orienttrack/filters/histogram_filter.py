"""Grid Bayes filter on SO(3) with a forward-backward smoother and the MAP (Viterbi) path.

The belief is a :class:`~orienttrack.distributions.GridHistogram`: cell masses ``m_i`` on
the vertices ``v_i`` of a grid (the paper's 600-cell grid, :func:`orienttrack.grids.so3_grid`,
or the HEALPix SO(3) grid), carried in a moving frame: the support points are
``L ⊗ v_i ⊗ R``.

* **predict** with a known rotation ``delta`` is exact and free: it only updates the frame
  (``R <- R ⊗ delta`` in the body frame, ``L <- delta ⊗ L`` in the world frame), so the
  belief is never re-interpolated. The process noise ``w`` then diffuses the masses: the
  predicted belief *is* ``belief.compose(w)`` (body frame) or ``w.compose(belief)`` (world
  frame), the sparse transition matrix of
  :meth:`GridHistogram.transition_matrix <orienttrack.distributions.GridHistogram.transition_matrix>`
  on the base grid (the grid-matched noise conjugated into the belief's frame, cached; no
  dense ``N x N`` matrix at any level), so filter and distribution cannot disagree.
* **update** multiplies the masses pointwise by the likelihood at the support points (in log
  space, renormalised).

Because the state index ``i`` keeps its meaning ``L_t ⊗ v_i ⊗ R_t`` at every frame, the
filter is a hidden Markov model on the cells with transition matrices ``K_t`` (the kernels):
:meth:`HistogramFilter.smooth` runs the forward-backward recursion and
:meth:`HistogramFilter.map_path` the Viterbi recursion over a whole sequence, both with the
sparse kernels only.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively;
densities are w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from ..distributions.base import Distribution
from ..distributions.diffusion_kernel import is_identity
from ..distributions.histogram import GridHistogram
from ..distributions.uniform import Uniform
from ..grids import Grid
from .base import Filter, as_delta, as_deltas

__all__ = ["HistogramFilter"]

_LOG_PI2 = math.log(math.pi**2)


def _log_likelihood_at(measurement, points, eps):
    ll = np.asarray(measurement.log_prob(points), dtype=float)
    if np.any(np.isnan(ll)) or np.any(ll == np.inf):
        raise ValueError("measurement log density must not be NaN or +inf")
    if eps > 0.0:
        ll = np.logaddexp(ll + math.log1p(-eps), math.log(eps) - _LOG_PI2)
    return ll


class HistogramFilter(Filter):
    """Histogram (grid) Bayes filter over one orientation.

    Parameters
    ----------
    prior : Distribution, optional
        Initial belief, tabulated at the grid vertices (``Uniform()``, the default, gives
        equal masses; a ``GridHistogram`` on ``grid`` is taken as is).
    grid : Grid
        The grid (e.g. ``so3_grid(2)``, 3,240 cells; ``so3_grid(3)``, 25,680 cells). May be
        omitted when ``prior`` is a ``GridHistogram`` (its grid is used).
    noise : Distribution, optional
        Default process noise ``w`` (typically an isotropic Bingham about the identity; any
        Bingham is evaluated sparsely, other kinds densely, which is fine to level 2).
    outlier_weight : float, optional
        Default outlier weight ``eps`` in ``[0, 1)`` of :meth:`update`.
    frame : {"body", "world"}
        Default frame of the motion model.
    k : int
        Neighbours interpolated by the belief's density (see ``GridHistogram``).
    tol : float
        Relative truncation of the diffusion kernels.
    match_noise : bool
        Diffuse with the grid-matched noise of :func:`~orienttrack.distributions.grid_noise.grid_matched_noise`
        (default): an isotropic Bingham noise about the identity that is narrow against the
        grid spacing is replaced by the one whose kernel on this grid has the noise's mean
        squared step angle. ``False`` samples the given noise's density at the vertices as is.

    Notes
    -----
    The grid must resolve the likelihoods (spacing well below their ``sqrt(2/kappa)``):
    level 2 has a mean nearest-vertex distance of 7.8 degrees, level 3 of 3.9 degrees. The
    point-sampled kernel of a noise narrower than the spacing is far too narrow (at level 2
    an isotropic noise of kappa 400, a mean squared step of 49 deg², moves almost no mass);
    with ``match_noise`` the kernel keeps the noise's spread, so the belief broadens over a
    sequence as the true random walk does. Other noise kinds are used as given.
    """

    def __init__(self, prior=None, grid=None, noise=None, outlier_weight=None, frame: str = "body",
                 k: int = 4, tol: float = 1e-6, match_noise: bool = True):
        super().__init__(noise=noise, outlier_weight=outlier_weight, frame=frame)
        if prior is None:
            prior = Uniform()
        if not isinstance(prior, Distribution):
            raise TypeError(f"prior must be a Distribution, got {type(prior).__name__}")
        if grid is None:
            if not isinstance(prior, GridHistogram):
                raise ValueError("grid is required unless prior is a GridHistogram")
            grid = prior.grid
        if not isinstance(grid, Grid):
            raise TypeError(f"grid must be an orienttrack.grids.Grid, got {type(grid).__name__}")
        if isinstance(prior, GridHistogram) and prior.grid != grid:
            raise ValueError(
                f"prior is a GridHistogram on grid {prior.grid.describe()}, but grid is "
                f"{grid.describe()}; pass prior.on_grid(grid) to re-tabulate it"
            )
        if not (isinstance(tol, float) and 0.0 < tol < 1.0):
            raise ValueError(f"tol must be a float in (0, 1), got {tol!r}")
        if not isinstance(match_noise, bool):
            raise TypeError(f"match_noise must be a bool, got {type(match_noise).__name__}")
        self.grid = grid
        self.k = k
        self.tol = tol
        self.match_noise = match_noise
        self._left = Q.identity()
        self._right = Q.identity()
        self._probs = self._tabulate(prior)
        GridHistogram(grid, self._probs, k=k)  # validates k

    # ----------------------------------------------------------------- state
    def _tabulate(self, prior) -> np.ndarray:
        n = len(self.grid)
        if isinstance(prior, Uniform):
            return np.full(n, 1.0 / n)
        if isinstance(prior, GridHistogram):  # on self.grid (checked in __init__)
            self._left, self._right = prior.left, prior.right
            return np.array(prior.probabilities)
        lp = np.asarray(prior.log_prob(self.grid.vertices), dtype=float)
        return _normalise_log(lp, "prior")

    @property
    def support(self) -> np.ndarray:
        """Current support points ``L ⊗ v_i ⊗ R``, shape (N, 4)."""
        return self._support(self._left, self._right)

    def _support(self, left, right):
        v = self.grid.vertices
        if left is not None and not is_identity(left):
            v = Q.hamilton_product(left, v)
        if right is not None and not is_identity(right):
            v = Q.hamilton_product(v, right)
        return v

    @property
    def probabilities(self) -> np.ndarray:
        """Cell masses (N,), summing to 1 (a copy)."""
        return self._probs.copy()

    @property
    def belief(self) -> GridHistogram:
        """The belief as a :class:`~orienttrack.distributions.GridHistogram` (lazily rotated)."""
        return self._histogram(self._probs, self._left, self._right)

    def _histogram(self, probs, left, right) -> GridHistogram:
        # the filter's own parts (masses summing to 1, canonical frame): assembled unchecked
        return GridHistogram.assemble(self.grid, probs, self.k, left, right)

    # --------------------------------------------------------------- predict
    def predict(self, delta=None, noise=None, frame=None) -> None:
        """Exact rotation by ``delta`` (a change of frame), then diffusion by the noise.

        See :meth:`Filter.predict`. ``Uniform`` noise resets the belief to uniform.
        """
        self._predict(delta, noise, frame)

    def _predict(self, delta, noise, frame, kernel=False):
        """The predict step; with ``kernel``, returns the transition matrix it applied (for
        the smoother and the Viterbi path), ``None`` without noise, ``"uniform"`` for
        uniform noise."""
        frame = self._frame(frame)
        noise = self._noise(noise)
        d = as_delta(delta, "delta")
        if d is not None:
            if frame == "body":
                self._right = Q.canonical(Q.hamilton_product(self._right, d))  # d validated
            else:
                self._left = Q.canonical(Q.hamilton_product(d, self._left))
        if noise is None:
            return None
        if isinstance(noise, Uniform):
            self._probs = np.full(len(self.grid), 1.0 / len(self.grid))
            return "uniform"
        # predict is the distribution operation: belief.compose(noise) in the body frame,
        # noise.compose(belief) in the world frame, both through the belief's (cached)
        # transition matrix, which the smoother then reuses
        belief = self.belief
        options = {"tol": self.tol, "match_noise": self.match_noise}
        if frame == "body":
            self._probs = belief.compose(noise, **options).probabilities
        else:
            self._probs = noise.compose(belief, **options).probabilities
        if not kernel:
            return None
        side = "right" if frame == "body" else "left"
        return belief.transition_matrix(noise, side=side, **options)

    # ---------------------------------------------------------------- update
    def update(self, measurement, outlier_weight=None) -> None:
        """Pointwise Bayes update at the support points (log space). See :meth:`Filter.update`."""
        ll = self._loglik(measurement, outlier_weight)
        if ll is not None:
            self._probs = _posterior(self._probs, ll)

    def _loglik(self, measurement, outlier_weight):
        eps = self._eps(outlier_weight)
        if measurement is None or isinstance(measurement, Uniform):
            return None
        if not isinstance(measurement, Distribution):
            raise TypeError(f"measurement must be a Distribution or None, got {type(measurement).__name__}")
        return _log_likelihood_at(measurement, self.support, eps)

    # ------------------------------------------------------------- sequences
    def _forward(self, measurements, deltas):
        """Forward pass storing what the backward passes need."""
        measurements = list(measurements)
        steps = as_deltas(deltas, len(measurements))
        frames, kernels, logliks, filtered, predicted = [], [], [], [], []
        for t, z in enumerate(measurements):
            K = None
            if t > 0:
                K = self._predict(steps[t - 1], None, None, kernel=True)
            predicted.append(self._probs.copy())
            ll = self._loglik(z, None)
            if ll is not None:
                self._probs = _posterior(self._probs, ll)
            kernels.append(K)
            logliks.append(ll)
            frames.append((self._left.copy(), self._right.copy()))
            filtered.append(self._probs.copy())
        return frames, kernels, logliks, filtered, predicted

    def smooth(self, measurements, deltas=None, return_filtered: bool = False):
        """Forward-backward (Rauch-Tung-Striebel form) smoothing of a whole sequence.

        Starts from the current belief (as :meth:`run` does) and leaves the filter at the
        last filtered belief.

        Parameters
        ----------
        measurements : sequence of Distribution or None
        deltas : None, array_like of shape (T - 1, 4), or sequence
        return_filtered : bool
            Also return the filtered beliefs.

        Returns
        -------
        list of GridHistogram
            ``p(q_t | z_0..z_{T-1})`` for every frame; with ``return_filtered``, the pair
            ``(smoothed, filtered)``.

        Notes
        -----
        With ``a_t`` the filtered masses and ``K_{t+1}`` the transition matrix (base-grid
        indices mean the same cell of the moving frame at every step),
        ``s_t = a_t ⊙ K_{t+1}ᵀ (s_{t+1} / (K_{t+1} a_t))``.
        """
        frames, kernels, _, filtered, predicted = self._forward(measurements, deltas)
        T = len(filtered)
        smoothed = [None] * T
        if T:
            smoothed[-1] = filtered[-1]
        for t in range(T - 2, -1, -1):
            K = kernels[t + 1]
            if K is None:
                ratio = smoothed[t + 1] / np.maximum(predicted[t + 1], 1e-300)
                back = ratio
            elif isinstance(K, str):  # uniform noise: the past is independent of the future
                back = np.ones_like(filtered[t])
            else:
                ratio = np.where(predicted[t + 1] > 0, smoothed[t + 1] / np.maximum(predicted[t + 1], 1e-300), 0.0)
                back = K.T @ ratio
            s = filtered[t] * back
            total = s.sum()
            smoothed[t] = s / total if total > 0 else filtered[t]
        out = [self._histogram(p, *f) for p, f in zip(smoothed, frames)]
        if return_filtered:
            return out, [self._histogram(p, *f) for p, f in zip(filtered, frames)]
        return out

    def map_path(self, measurements, deltas=None) -> np.ndarray:
        """Most probable sequence of cells (Viterbi), as rotations.

        Starts from the current belief and leaves the filter at the last filtered belief.

        Returns
        -------
        numpy.ndarray of shape (T, 4)
            The support point ``L_t ⊗ v_{i_t} ⊗ R_t`` of the MAP cell sequence at each frame,
            canonical sign.

        Notes
        -----
        Max-product over the sparse kernels in log space:
        ``d_t(i) = log l_t(i) + max_j [log K_t(i, j) + d_{t-1}(j)]``, one
        ``maximum.reduceat`` over the kernel's rows per step.
        """
        with np.errstate(divide="ignore"):
            start = np.log(self._probs)
        frames, kernels, logliks, _, _ = self._forward(measurements, deltas)
        T = len(frames)
        if T == 0:
            return np.zeros((0, 4))
        n = len(self.grid)
        with np.errstate(divide="ignore"):
            d = start + (logliks[0] if logliks[0] is not None else 0.0)
        back = []
        for t in range(1, T):
            K = kernels[t]
            if K is None:
                ptr = np.arange(n)
                nd = d
            elif isinstance(K, str):
                best = int(np.argmax(d))
                ptr = np.full(n, best)
                nd = np.full(n, d[best])
            else:
                nd, ptr = _max_product(K, d)
            if logliks[t] is not None:
                nd = nd + logliks[t]
            d = nd - np.max(nd)
            back.append(ptr)
        path = np.empty(T, dtype=np.int64)
        path[-1] = int(np.argmax(d))
        for t in range(T - 1, 0, -1):
            path[t - 1] = back[t - 1][path[t]]
        V = self.grid.vertices[path]
        left = np.stack([f[0] for f in frames])
        right = np.stack([f[1] for f in frames])
        return Q.canonical(Q.hamilton_product(Q.hamilton_product(left, V), right))

    def run(self, measurements, deltas=None) -> list:
        """Filter a whole sequence; returns the filtered ``GridHistogram`` of every frame."""
        return super().run(measurements, deltas)

    def __repr__(self) -> str:
        return f"HistogramFilter(grid={self.grid!r})"


def _normalise_log(lp, name):
    lp = np.asarray(lp, dtype=float)
    if np.any(np.isnan(lp)) or np.any(lp == np.inf):
        raise ValueError(f"{name} log density must not be NaN or +inf at the grid vertices")
    top = lp.max()
    if top == -np.inf:
        raise ValueError(f"{name} is zero at every grid vertex")
    p = np.exp(lp - top)
    return p / p.sum()


def _posterior(probs, ll):
    with np.errstate(divide="ignore"):
        lp = np.log(probs) + ll
    top = lp.max()
    if top == -np.inf:
        raise ValueError("the belief and the measurement have disjoint support on the grid")
    p = np.exp(lp - top)
    return p / p.sum()


def _max_product(K, d):
    """``max_j log K[i, j] + d[j]`` and its argmax ``j`` for every row ``i`` of CSR ``K``."""
    n = K.shape[0]
    indptr, indices = K.indptr, K.indices
    with np.errstate(divide="ignore"):
        vals = np.log(K.data) + d[indices]
    lengths = np.diff(indptr)
    out = np.full(n, -np.inf)
    ptr = np.arange(n)
    rows = np.flatnonzero(lengths > 0)
    if rows.size:
        starts = indptr[rows]
        row_max = np.maximum.reduceat(vals, starts)
        out[rows] = row_max
        row_of = np.repeat(np.arange(n), lengths)
        pos = np.arange(vals.size)
        is_max = vals >= out[row_of]
        cand = np.where(is_max, pos, vals.size)
        first = np.minimum.reduceat(cand, starts)
        ptr[rows] = indices[first]
    return out, ptr
