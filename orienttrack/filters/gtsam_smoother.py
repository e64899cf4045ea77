"""Batch smoother on gtsam: a factor graph over ``Rot3`` solved by Levenberg-Marquardt.

One variable ``x_t`` (a ``gtsam.Rot3``) per frame;

* a ``PriorFactorRot3`` per frame with a measurement, from the frame's Bingham through its
  tangent-space Gaussian (below), optionally behind a robust noise model
  (``gtsam.noiseModel.Robust`` with a Huber or Cauchy M-estimator);
* a ``BetweenFactorRot3`` per step from the known relative rotation ``delta_t`` and the
  motion noise: ``x_{t+1} = x_t ⊗ delta_t ⊗ w_t`` (body frame);
* ``gtsam.LevenbergMarquardtOptimizer`` for the MAP trajectory and ``gtsam.Marginals`` for
  the marginal covariances, converted back to Bingham beliefs.

Tangent-space Gaussian of a Bingham
-----------------------------------
gtsam's ``Rot3`` local coordinates are body-frame rotation vectors: ``x = x0 ⊗ Exp(v)``,
with ``PriorFactorRot3`` error ``Log(x0⁻¹ x)`` and ``BetweenFactorRot3`` error
``Log(delta⁻¹ x_t⁻¹ x_{t+1})``; ``Exp(v)`` is the quaternion ``(cos(|v|/2), sin(|v|/2) v/|v|)``.
Writing ``q = mu ⊗ d`` with ``d ≈ (1, v/2)`` near the Bingham's mode ``mu``, the exponent
``qᵀ A q = dᵀ B d`` with ``B = L(mu)ᵀ A L(mu)`` is, to second order,
``B_00 - vᵀ (B_00 I - B_vv) v / 4``: a Gaussian in ``v`` with covariance
``Sigma = 2 (B_00 I - B_vv)⁻¹`` (radians²). For the isotropic Bingham
``exp(kappa (mu·q)^2)`` this is ``Sigma = (2 / kappa) I``, the ``sigma^2 = 2 / kappa`` per
axis of DESIGN.md. Back from a marginal covariance ``Sigma`` the isotropic belief has
``kappa = 2 / (trace(Sigma) / 3)`` (2 over the mean per-axis variance); with ``full=True``
the Bingham with ``B = diag(0, -2 Sigma⁻¹)`` in the frame of the mode is returned instead.

gtsam is imported when a smoother is built, never by ``import orienttrack``; without it,
building one raises :class:`~orienttrack.errors.MissingDependencyError`.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as Q
from ..errors import missing_dependency
from .._validation import as_positive_int, as_real_array, as_real_number
from ..distributions.base import Distribution
from ..distributions.bingham import Bingham, IsotropicBingham
from ..distributions.uniform import Uniform
from .base import as_deltas, check_noise

__all__ = ["GtsamSmoother", "bingham_tangent_covariance", "covariance_to_bingham"]

_ROBUST = ("huber", "cauchy")


def bingham_tangent_covariance(distribution) -> tuple[np.ndarray, np.ndarray]:
    """Mode and tangent-space covariance of a Bingham (see the module notes).

    Parameters
    ----------
    distribution : Bingham or IsotropicBingham

    Returns
    -------
    mode : numpy.ndarray of shape (4,)
    covariance : numpy.ndarray of shape (3, 3)
        Of the body-frame rotation vector ``v`` in ``q = mode ⊗ Exp(v)``, radians².
        ``(2 / kappa) I`` for an isotropic Bingham. Directions of zero concentration get
        a variance of ``1e12``.
    """
    if not isinstance(distribution, Bingham):
        raise TypeError(f"distribution must be a Bingham, got {type(distribution).__name__}")
    mu = distribution.mode()
    if isinstance(distribution, IsotropicBingham):
        k = distribution.kappa
        return mu, np.eye(3) * (2.0 / k if k > 0 else 1e12)
    L = Q.left_matrix(mu)
    B = L.T @ distribution.exponent_matrix @ L
    P = B[0, 0] * np.eye(3) - B[1:, 1:]
    P = 0.5 * (P + P.T)
    evals, evecs = np.linalg.eigh(P)
    inv = np.where(evals > 1e-12, 1.0 / np.maximum(evals, 1e-12), 1e12 / 2.0)
    return mu, 2.0 * (evecs * inv) @ evecs.T


def covariance_to_bingham(mode, covariance, full: bool = False) -> Bingham:
    """Bingham belief from a mode and a body-frame tangent covariance (3, 3), radians².

    ``full=False``: ``IsotropicBingham(mode, 2 / (trace / 3))``; ``full=True``: the Bingham
    with exponent ``dᵀ diag(0, -2 Sigma⁻¹) d`` in the mode's frame (``q = mode ⊗ d``).
    """
    C = as_real_array(covariance, "covariance")
    if C.shape != (3, 3) or not np.all(np.isfinite(C)):
        raise ValueError(f"covariance must be a finite (3, 3) matrix, got shape {C.shape}")
    mode = Q.as_quaternion(mode, "mode")
    if not full:
        return IsotropicBingham(mode, 2.0 / (np.trace(C) / 3.0))
    P = np.linalg.inv(0.5 * (C + C.T))
    B = np.zeros((4, 4))
    B[1:, 1:] = -2.0 * P
    L = Q.left_matrix(mode)
    A = L @ B @ L.T
    Z, M = np.linalg.eigh(0.5 * (A + A.T))
    return Bingham(M, Z)


def _rot(q):
    """``gtsam.Rot3`` from a scalar-first unit quaternion (4,)."""
    import gtsam

    w, x, y, z = (float(v) for v in q)
    return gtsam.Rot3.Quaternion(w, x, y, z)


class GtsamSmoother:
    """Fixed-interval smoother: all frames jointly, by nonlinear least squares on ``Rot3``.

    Parameters
    ----------
    noise : Bingham, optional
        Motion noise ``w`` of ``x_{t+1} = x_t ⊗ delta_t ⊗ w`` (body frame), via its tangent
        covariance; its mode, if not the identity, is folded into ``delta_t``. ``None``
        means a nearly rigid link (variance 1e-12), which gtsam usually cannot solve to
        marginals: then :meth:`solve` raises a ``ValueError`` asking for a motion noise.
    robust : {None, "huber", "cauchy"}
        M-estimator wrapped around each frame's prior factor.
    robust_scale : float
        The M-estimator's threshold ``k`` in units of the whitened error (standard
        deviations); defaults 1.345 (Huber) and 2.0 (Cauchy).
    full : bool
        Return full Bingham beliefs from the marginal covariances instead of isotropic ones.
    max_iterations : int
        Levenberg-Marquardt iterations at most.
    """

    def __init__(self, noise=None, robust=None, robust_scale=None, full: bool = False,
                 max_iterations: int = 100):
        with missing_dependency("orienttrack.filters.GtsamSmoother"):  # fail early if missing
            import gtsam  # noqa: F401

        check_noise(noise)
        if noise is not None and not isinstance(noise, Bingham):
            raise TypeError(f"noise must be a Bingham (or None), got {type(noise).__name__}")
        if robust is not None and robust not in _ROBUST:
            raise ValueError(f"robust must be None, 'huber' or 'cauchy', got {robust!r}")
        if robust_scale is None:
            robust_scale = 1.345 if robust == "huber" else 2.0
        robust_scale = as_real_number(robust_scale, "robust_scale", minimum=0.0, strict=True)
        max_iterations = as_positive_int(max_iterations, "max_iterations")
        if not isinstance(full, (bool, np.bool_)):
            raise TypeError(f"full must be a bool, got {full!r}")
        self.noise = noise
        self.robust = robust
        self.robust_scale = robust_scale
        self.full = bool(full)
        self.max_iterations = max_iterations
        self.estimates: np.ndarray | None = None
        self.covariances: np.ndarray | None = None
        self.kappas: np.ndarray | None = None
        self.error: float | None = None

    def _noise_model(self, cov, robust: bool):
        import gtsam

        if isinstance(cov, float):
            base = gtsam.noiseModel.Isotropic.Sigma(3, math.sqrt(cov))
        else:
            base = gtsam.noiseModel.Gaussian.Covariance(cov)
        if not robust or self.robust is None:
            return base
        est = gtsam.noiseModel.mEstimator
        m = est.Huber.Create(self.robust_scale) if self.robust == "huber" else est.Cauchy.Create(self.robust_scale)
        return gtsam.noiseModel.Robust.Create(m, base)

    def smooth(self, measurements, deltas=None, initial=None) -> list:
        """Smooth a whole sequence and return per-frame Bingham beliefs.

        Parameters
        ----------
        measurements : sequence of Distribution or None
            Per-frame likelihoods: Binghams, or any distribution with ``to_bingham()``
            (histograms, particles), or ``None`` (missing frame: no prior factor).
        deltas : None, array_like of shape (T - 1, 4), or sequence
            Relative rotations ``delta_t`` (``None``: identity).
        initial : None, "measurements", "filter", or array_like of shape (T, 4)
            Initial trajectory. ``"measurements"``: each frame's measurement mode, dead
            reckoning across missing frames. ``"filter"``: the modes of a forward
            :class:`~orienttrack.filters.BinghamFilter` (with outlier weight 0.05),
            which a robust loss needs (it is not convex, and a raw outlier would start it in
            the wrong basin). ``None`` (default): ``"filter"`` with a robust loss,
            ``"measurements"`` otherwise.

        Returns
        -------
        list of Bingham
            Per-frame beliefs from the marginals (isotropic unless ``full``). See
            :meth:`solve` for the arrays behind them.

        Raises
        ------
        ValueError
            For an empty sequence, or when no frame has a measurement (the graph has no
            absolute information).
        """
        self.solve(measurements, deltas=deltas, initial=initial)
        est, covs = self.estimates, self.covariances
        return [covariance_to_bingham(est[t], covs[t], full=self.full) for t in range(len(est))]

    def solve(self, measurements, deltas=None, initial=None) -> "GtsamSmoother":
        """Optimise the graph and compute the marginals, without building belief objects.

        Parameters are those of :meth:`smooth`. Sets :attr:`estimates` (T, 4), the MAP
        rotations; :attr:`covariances` (T, 3, 3), the marginal covariances of the body-frame
        tangent vectors (radians²); :attr:`kappas` (T,), ``2 / (trace / 3)``; and
        :attr:`error`, the final graph error. Returns ``self``.
        """
        import gtsam

        ms = list(measurements)
        T = len(ms)
        if T == 0:
            raise ValueError("measurements must not be empty")
        steps = as_deltas(deltas, T)
        priors = [self._prior_of(m, t) for t, m in enumerate(ms)]
        if all(p is None for p in priors):
            raise ValueError("at least one frame needs a measurement (the graph has no absolute information)")
        if initial is not None and not isinstance(initial, str):
            initial = Q.as_quaternion(initial, "initial")
            if initial.shape != (T, 4):
                raise ValueError(f"initial must have shape ({T}, 4), got {initial.shape}")
        elif initial not in (None, "measurements", "filter"):
            raise ValueError(f"initial must be None, 'measurements', 'filter' or a (T, 4) array, got {initial!r}")
        if initial is None:
            initial = "filter" if self.robust is not None else "measurements"
        w_mode, w_cov = Q.identity(), 1e-12
        if self.noise is not None:
            w_mode, w_cov = self._tangent(self.noise)
        between_model = self._noise_model(w_cov, robust=False)
        rel = [_rot(Q.multiply(Q.identity() if d is None else d, w_mode)) for d in steps]
        prior_rots = [None if p is None else _rot(p[0]) for p in priors]

        def build(robust):
            graph = gtsam.NonlinearFactorGraph()
            for t, p in enumerate(priors):
                if p is not None:
                    graph.add(gtsam.PriorFactorRot3(t, prior_rots[t], self._noise_model(p[1], robust=robust)))
            for t, r in enumerate(rel):
                graph.add(gtsam.BetweenFactorRot3(t, t + 1, r, between_model))
            return graph

        values = gtsam.Values()
        if isinstance(initial, np.ndarray):
            for t in range(T):
                values.insert(t, _rot(initial[t]))
        elif initial == "filter":
            from .bingham_filter import BinghamFilter

            bf = BinghamFilter(noise=self.noise, outlier_weight=0.05)
            for t, b in enumerate(bf.run(ms, steps)):
                values.insert(t, _rot(b.mode()))
        else:
            first = next(t for t, p in enumerate(priors) if p is not None)
            init = [None] * T
            init[first] = prior_rots[first]
            for t in range(first - 1, -1, -1):
                init[t] = init[t + 1].compose(rel[t].inverse())
            for t in range(first + 1, T):
                init[t] = prior_rots[t] if prior_rots[t] is not None else init[t - 1].compose(rel[t - 1])
            for t in range(T):
                values.insert(t, init[t])
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.max_iterations)
        graph = build(robust=self.robust is not None)
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
            marginals = gtsam.Marginals(graph, result)
        except RuntimeError as exc:
            if "Indeterminate" not in str(exc):
                raise
            hint = ("noise=None ties the frames rigidly (variance 1e-12); give a motion noise, e.g. "
                    "noise=IsotropicBingham(identity, kappa)" if self.noise is None else
                    "the measurements and motion noise leave the system too poorly conditioned")
            raise ValueError(f"the smoothing problem is numerically indeterminate: {hint}") from None
        self.error = float(graph.error(result))
        xyzw = np.array([result.atRot3(t).toQuaternion().coeffs() for t in range(T)])
        self.estimates = Q.canonical(xyzw[:, [3, 0, 1, 2]] / np.linalg.norm(xyzw, axis=1, keepdims=True))
        self.covariances = np.array([marginals.marginalCovariance(t) for t in range(T)])
        self.kappas = 2.0 / (np.trace(self.covariances, axis1=1, axis2=2) / 3.0)
        return self

    @staticmethod
    def _tangent(b):
        """(mode, covariance) with an isotropic covariance as a float variance."""
        if isinstance(b, IsotropicBingham):
            return b.mean(), (2.0 / b.kappa if b.kappa > 0 else 1e12)
        return bingham_tangent_covariance(b)

    @staticmethod
    def _prior_of(m, t):
        if m is None or isinstance(m, Uniform):
            return None
        if not isinstance(m, Distribution):
            raise TypeError(f"measurements[{t}] must be a Distribution or None, got {type(m).__name__}")
        if not isinstance(m, Bingham):
            to_b = getattr(m, "to_bingham", None)
            if to_b is None:
                raise TypeError(
                    f"measurements[{t}] ({type(m).__name__}) is neither a Bingham nor has to_bingham()"
                )
            m = to_b()
        return GtsamSmoother._tangent(m)

    def __repr__(self) -> str:
        return f"GtsamSmoother(robust={self.robust!r}, full={self.full})"
