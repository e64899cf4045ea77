"""Bingham distribution regression (section IV-A): isotropic (the paper's method) and full (a baseline).

Both centre the Bingham on the base estimator's point estimate ``q̄`` and regress the
remaining parameters from the features ``phi`` with the paper's four fully connected layers
(hidden widths 640, 256, 128, ReLU), trained by maximising the exact Bingham log-likelihood
of the ground truth (:mod:`orienttrack.learn.bingham_loss`).
"""

from __future__ import annotations

import numpy as np
import torch

from ..distributions.bingham import Bingham, IsotropicBingham
from .base import TorchEstimator, register_estimator
from .bingham_loss import bingham_log_likelihood, isotropic_bingham_log_likelihood
from .heads import ConcentrationHead, FullBinghamHead

__all__ = ["FullBinghamRegression", "IsotropicBinghamRegression", "initial_concentration"]

_DEFAULT_HIDDEN = (640, 256, 128)


def initial_concentration(point, truth, lo: float = 1.0, hi: float = 1e4) -> float:
    """A rough isotropic concentration for point errors ``truth`` vs ``point`` (both (n, 4)).

    Uses the small-error approximation ``1 - E[(q̄·q)^2] ≈ 3 / (2 kappa)``, clipped to
    ``[lo, hi]``; it only sets the scale at which a network's output starts.
    """
    m = float(np.mean(np.sum(np.asarray(point) * np.asarray(truth), axis=-1) ** 2))
    return float(np.clip(1.5 / max(1.0 - m, 1e-12), lo, hi))


def _hidden_tuple(hidden):
    try:
        hidden = tuple(int(h) for h in hidden)
    except TypeError:
        raise TypeError(f"hidden must be a sequence of positive ints, got {hidden!r}") from None
    if not hidden or any(h <= 0 for h in hidden):
        raise ValueError(f"hidden must be a non-empty sequence of positive ints, got {hidden!r}")
    return hidden


class _PointCentredRegression(TorchEstimator):
    """Shared machinery: an MLP head over standardised features, centred on the point estimate.

    Subclasses set :meth:`_make` (the head, from ``self._n_features`` and ``self._scale``) and
    :meth:`_head_config` (their own constructor arguments).
    """

    def __init__(self, hidden, lr, weight_decay, batch_size, patience, device=None):
        super().__init__(lr=lr, weight_decay=weight_decay, batch_size=batch_size, patience=patience, device=device)
        self.hidden = _hidden_tuple(hidden)
        self._n_features = None
        self._scale = None

    def _head_config(self) -> dict:
        return {}

    def _config(self):
        return {"hidden": list(self.hidden), **self._head_config(), **self._train_config()}

    def _build(self, train):
        self._n_features = train.n_features
        self._scale = initial_concentration(train.point, train.truth)
        return self._make()

    def _build_meta(self):
        return {"n_features": self._n_features, "scale": self._scale}

    def _rebuild(self, meta):
        self._n_features, self._scale = meta["n_features"], meta["scale"]
        return self._make()

    def _tensors(self, batch, dtype=torch.float32):
        t = {"features": self._standardize(batch.features, torch.float32),
             "point": torch.tensor(np.array(batch.point), dtype=dtype)}
        if batch.truth is not None:
            t["truth"] = torch.tensor(np.array(batch.truth), dtype=dtype)
        return t


@register_estimator
class IsotropicBinghamRegression(_PointCentredRegression):
    """Isotropic Bingham regression: mean = point estimate, concentration from features.

    The prediction for a frame is ``IsotropicBingham(point, kappa(phi))`` with
    ``kappa = scale · link(mlp(phi))`` (softplus by default): positive, and ``scale`` (set at fit time from
    the training point errors by :func:`initial_concentration`) makes an untrained network
    start near the best fixed concentration.

    Parameters
    ----------
    hidden : sequence of int
        Hidden widths; the paper's ``(640, 256, 128)``.
    link : {"softplus", "exp"}
        Positive output map (:class:`~orienttrack.learn.heads.ConcentrationHead`). On
        synthetic data with concentrations spanning 5 to 200, ``"exp"`` recovered them
        within about 5 %, ``"softplus"`` within about 15 % (it learns the largest ones
        slowly).
    lr, weight_decay, batch_size, patience, device
        See :class:`~orienttrack.learn.base.TorchEstimator`.
    """

    def __init__(self, hidden=_DEFAULT_HIDDEN, link: str = "softplus", lr: float = 1e-3, weight_decay: float = 0.0,
                 batch_size: int = 64, patience: int = 10, device=None):
        if link not in ("softplus", "exp"):
            raise ValueError(f"link must be 'softplus' or 'exp', got {link!r}")
        super().__init__(hidden, lr, weight_decay, batch_size, patience, device)
        self.link = link

    def _head_config(self):
        return {"link": self.link}

    def _make(self):
        return ConcentrationHead(self._n_features, self.hidden, scale=self._scale, link=self.link)

    def _frame_log_likelihood(self, t):
        kappa = self.net(t["features"]).to(t["point"].dtype)
        return isotropic_bingham_log_likelihood(t["truth"], t["point"], kappa)

    # ------------------------------------------------------------- inference
    def concentration(self, batch) -> np.ndarray:
        """Predicted concentrations ``kappa`` (float64), shape (n,)."""
        self._check_fitted()
        batch = self._check_batch(batch)
        with torch.no_grad():
            return self.net(self._standardize(batch.features)).double().cpu().numpy()

    def predict(self, batch):
        kappa = self.concentration(batch)
        return [IsotropicBingham(p, k) for p, k in zip(batch.point, kappa)]

    def log_likelihood(self, batch):
        batch = self._check_batch(batch, need_truth=True)
        kappa = torch.as_tensor(self.concentration(batch))
        with torch.no_grad():
            ll = isotropic_bingham_log_likelihood(torch.tensor(np.array(batch.truth)), torch.tensor(np.array(batch.point)), kappa)
        return ll.numpy()


@register_estimator
class FullBinghamRegression(_PointCentredRegression):
    """Full Bingham regression (baseline): Cayley-parameterised axes and three concentrations.

    For a frame with point estimate ``q̄`` the network regresses a unit quaternion ``q_P`` and
    three concentrations ``z_i >= 0``; the prediction is ``Bingham(M, Z)`` with
    ``M = L(q̄) diag(1, R(q_P))`` (Cayley factors ``q_L = q̄ ⊗ q_P``, ``q_R = conj(q_P)``),
    ``Z = (0, -z1, -z2, -z3)``: centred on ``q̄``, with dispersion axes rotated about it.
    With ``centered=False`` the network regresses ``q_L`` and ``q_R`` freely (the mode is
    then ``q_L ⊗ q_R``, not the point estimate).

    Parameters
    ----------
    hidden : sequence of int
        Hidden widths; the paper's ``(640, 256, 128)``.
    centered : bool
        Keep the mode at the point estimate (the paper's baseline).
    lr, weight_decay, batch_size, patience, device
        See :class:`~orienttrack.learn.base.TorchEstimator`.
    """

    def __init__(self, hidden=_DEFAULT_HIDDEN, centered: bool = True, lr: float = 1e-3, weight_decay: float = 0.0,
                 batch_size: int = 64, patience: int = 10, device=None):
        super().__init__(hidden, lr, weight_decay, batch_size, patience, device)
        self.centered = bool(centered)

    def _head_config(self):
        return {"centered": self.centered}

    def _make(self):
        return FullBinghamHead(self._n_features, self.hidden, scale=self._scale, centered=self.centered)

    def _frame_log_likelihood(self, t):
        M, Z = self.net.parameters_from_raw(self.net(t["features"]), t["point"])
        return bingham_log_likelihood(t["truth"], M, Z)

    # ------------------------------------------------------------- inference
    def parameters(self, batch):
        """Predicted ``(M (n, 4, 4), Z (n, 4))`` in float64 (column ``i`` of ``M`` pairs with ``Z[i]``)."""
        self._check_fitted()
        batch = self._check_batch(batch)
        with torch.no_grad():
            raw = self.net(self._standardize(batch.features))
            point = torch.tensor(np.array(batch.point), dtype=torch.float64, device=self.device)
            M, Z = self.net.parameters_from_raw(raw, point)
        return M.cpu().numpy(), Z.cpu().numpy()

    def predict(self, batch):
        M, Z = self.parameters(batch)
        return [Bingham(m, z) for m, z in zip(M, Z)]

    def log_likelihood(self, batch):
        batch = self._check_batch(batch, need_truth=True)
        M, Z = self.parameters(batch)
        with torch.no_grad():
            ll = bingham_log_likelihood(torch.tensor(np.array(batch.truth)), torch.as_tensor(M), torch.as_tensor(Z))
        return ll.numpy()
