"""A small PoseCNN-like base pose estimator (torch, CPU-sized).

:class:`PoseNet` maps an RGB image to

* ``quaternion`` -- one orientation estimate (unit, scalar-first ``(w, x, y, z)``),
* ``features`` -- the penultimate (last hidden) layer, the featurisation used by the
  learned distribution estimators,
* ``hypotheses`` and ``confidences`` -- ``K`` orientation hypotheses with softmax
  confidences (a DenseFusion-like head, for the mixture baseline).

A dropout layer sits between the features and the heads; :meth:`PoseNet.predict` with
``mc_dropout=n`` keeps it active for ``n`` stochastic passes (MC dropout).

Training minimises the symmetry-aware loss :func:`symmetry_loss` for the point estimate,
a relaxed winner-takes-all version of it for the hypotheses and a cross-entropy teaching
the confidences which hypothesis wins. Models are saved as a ``state_dict`` (``.pt``,
loadable with ``torch.load(weights_only=True)``) next to a JSON file of metadata.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .._files import load_torch, parse_json
from ..errors import FormatError
from ..learn.base import resolve_device

__all__ = ["PoseNet", "torch_threads", "symmetry_loss", "rotation_loss", "train_pose_net", "evaluate_pose_net", "load_pose_net",
           "images_to_tensor"]


# ----------------------------------------------------------------------------- helpers


@contextlib.contextmanager
def torch_threads(n: int | None, name: str = "num_threads"):
    """Temporarily use ``n`` torch intra-op threads (``None``: leave torch's setting alone).

    ``name`` is the argument name used in the error for an invalid ``n``.
    """
    if n is None:
        yield
        return
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"{name} must be a positive integer or None, got {n!r}")
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def images_to_tensor(images) -> torch.Tensor:
    """uint8 images (n, S, S, 3) -> float32 tensor (n, 3, S, S) scaled to ``[-0.5, 0.5]``."""
    if isinstance(images, torch.Tensor):
        x = images
    else:
        arr = np.asarray(images)
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise ValueError(f"images must have shape (n, S, S, 3), got {arr.shape}")
        if arr.dtype != np.uint8:
            raise TypeError(f"images must be uint8, got {arr.dtype}")
        x = torch.from_numpy(np.ascontiguousarray(arr))
    return x.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)


def _qmul(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    pw, px, py, pz = p.unbind(-1)
    qw, qx, qy, qz = q.unbind(-1)
    return torch.stack([pw * qw - px * qx - py * qy - pz * qz,
                        pw * qx + px * qw + py * qz - pz * qy,
                        pw * qy - px * qz + py * qw + pz * qx,
                        pw * qz + px * qy - py * qx + pz * qw], -1)


def _rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate 3-vectors ``v`` by unit quaternions ``q`` (broadcast)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(u, v.expand_as(u), dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def _quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).reshape(q.shape[:-1] + (3, 3))


def _six_d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """Gram-Schmidt map of the continuous 6-D representation (Zhou et al. 2019) to (..., 3, 3)."""
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def _matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4), scalar-first, of rotation matrices (..., 3, 3) (Shepperd's method)."""
    m = R
    t = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = torch.stack([
        torch.stack([1 + t, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - t, m[..., 0, 1] + m[..., 1, 0],
                     m[..., 0, 2] + m[..., 2, 0]], -1),
        torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - t,
                     m[..., 1, 2] + m[..., 2, 1]], -1),
        torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                     1 + 2 * m[..., 2, 2] - t], -1)], -2)  # (..., 4 candidates, 4)
    diag = torch.stack([t, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = diag.argmax(-1, keepdim=True)
    q = torch.gather(cands, -2, best.unsqueeze(-1).expand(best.shape + (4,))).squeeze(-2)
    return F.normalize(q, dim=-1)


def rotation_loss(R_pred: torch.Tensor, q_true: torch.Tensor, symmetry) -> torch.Tensor:
    """:func:`symmetry_loss` computed from predicted rotation matrices (..., 3, 3).

    Finite group: ``min_g (3 - tr(R_pred^T R(q_true ⊗ g))) / 4``, which equals
    ``min_g 1 - <q_pred, q_true ⊗ g>^2 = sin^2(θ/2)``; continuous symmetry: the axis loss
    of :func:`symmetry_loss` with ``x_pred = R_pred a``.
    """
    spec = _symmetry_spec(symmetry) if not isinstance(symmetry, dict) else symmetry
    if spec["kind"] == "continuous":
        a = torch.as_tensor(spec["axis"], dtype=R_pred.dtype)
        c = ((R_pred @ a) * _rotate(q_true, a)).sum(-1)
        if spec["flip"]:
            c = c.abs()
        return 0.5 * (1.0 - c)
    g = torch.as_tensor(np.asarray(spec["elements"]), dtype=R_pred.dtype)
    Rt = _quat_to_matrix(_qmul(q_true.unsqueeze(-2), g))  # (..., m, 3, 3)
    tr = (R_pred.unsqueeze(-3) * Rt).sum((-1, -2))
    return ((3.0 - tr) / 4.0).min(dim=-1).values


def _symmetry_spec(symmetry) -> dict:
    """JSON-friendly description of a symmetry group."""
    from .. import symmetry as sym

    if symmetry is None:
        return {"kind": "finite", "elements": [[1.0, 0.0, 0.0, 0.0]]}
    if isinstance(symmetry, sym.ContinuousSymmetry):
        return {"kind": "continuous", "axis": [float(a) for a in symmetry.axis], "flip": bool(symmetry.flip)}
    if isinstance(symmetry, sym.FiniteSymmetry):
        return {"kind": "finite", "elements": np.asarray(symmetry.elements).tolist()}
    raise TypeError(f"symmetry must be a FiniteSymmetry, ContinuousSymmetry or None, got {type(symmetry).__name__}")


def _symmetry_from_spec(spec: dict):
    from .. import symmetry as sym

    if spec["kind"] == "continuous":
        return sym.ContinuousSymmetry(spec["axis"], flip=spec["flip"])
    return sym.FiniteSymmetry(np.asarray(spec["elements"], dtype=np.float64))


def symmetry_loss(q_pred: torch.Tensor, q_true: torch.Tensor, symmetry) -> torch.Tensor:
    """Per-sample symmetry-aware orientation loss in ``[0, 1]``.

    Parameters
    ----------
    q_pred : Tensor, shape (..., 4)
        Unit quaternions (either sign), scalar-first.
    q_true : Tensor, shape (..., 4)
        Ground truth, broadcastable against ``q_pred``.
    symmetry : FiniteSymmetry, ContinuousSymmetry or None
        The object's symmetry (right action, object frame).

    Returns
    -------
    Tensor, shape (...)
        Finite group ``G``: ``min_g 1 - <q_pred, q_true ⊗ g>^2`` (``= sin^2(θ/2)`` of
        the symmetric rotation angle ``θ``). Continuous symmetry about ``a``:
        ``(1 - x_pred · x_true) / 2`` with ``x = R(q) a`` (``sin^2(φ/2)`` of the axis
        angle ``φ``), and ``(1 - |x_pred · x_true|) / 2`` with a flip.
    """
    spec = _symmetry_spec(symmetry) if not isinstance(symmetry, dict) else symmetry
    if spec["kind"] == "continuous":
        a = torch.as_tensor(spec["axis"], dtype=q_pred.dtype)
        c = (_rotate(q_pred, a) * _rotate(q_true, a)).sum(-1)
        if spec["flip"]:
            c = c.abs()
        return 0.5 * (1.0 - c)
    g = torch.as_tensor(np.asarray(spec["elements"]), dtype=q_pred.dtype)
    targets = _qmul(q_true.unsqueeze(-2), g)  # (..., m, 4)
    dots = (q_pred.unsqueeze(-2) * targets).sum(-1)
    return (1.0 - dots.pow(2)).min(dim=-1).values


# ----------------------------------------------------------------------------- model


class _ResidualBlock(nn.Module):
    """``x + BN(conv(ReLU(BN(conv(x)))))`` followed by a ReLU (3x3 convolutions, same width)."""

    def __init__(self, channels: int, batch_norm: bool):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1, bias=not batch_norm)
        self.bn1 = nn.BatchNorm2d(channels) if batch_norm else nn.Identity()
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1, bias=not batch_norm)
        self.bn2 = nn.BatchNorm2d(channels) if batch_norm else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x))))))


class PoseNet(nn.Module):
    """Convolutional orientation regressor with features, dropout and a hypotheses head.

    Parameters
    ----------
    width : int
        Channels of the first convolution; later ones use ``width`` or ``2 * width``.
    n_conv : int
        Number of stride-2 3x3 convolution + ReLU stages.
    feature_dim : int
        Size of the penultimate (feature) layer.
    n_hypotheses : int
        Number ``K`` of orientation hypotheses of the second head.
    dropout : float
        Dropout probability between the features and the heads.
    rotation : {"6d", "quaternion"}
        Output parameterisation of the heads: the continuous 6-D representation mapped
        to a rotation matrix by Gram-Schmidt (trains faster), or a normalised 4-vector.
        Either way the outputs are also returned as unit quaternions.
    batch_norm : bool
        Batch normalisation after each convolution.
    residual : bool
        Follow every stride-2 stage with a residual block of two 3x3 convolutions (a small
        ResNet; about twice the compute, markedly lower errors at the same image size).

    Notes
    -----
    Input: float tensor (n, 3, S, S) as made by :func:`images_to_tensor`; any ``S``
    divisible by ``2 ** n_conv`` works (the last feature map is average-pooled to 4x4).
    """

    def __init__(self, width: int = 32, n_conv: int = 4, feature_dim: int = 256, n_hypotheses: int = 8,
                 dropout: float = 0.2, rotation: str = "6d", batch_norm: bool = True, residual: bool = False):
        super().__init__()
        for name, val in (("width", width), ("n_conv", n_conv), ("feature_dim", feature_dim),
                          ("n_hypotheses", n_hypotheses)):
            if not isinstance(val, int) or val < 1:
                raise ValueError(f"{name} must be an int >= 1, got {val!r}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must lie in [0, 1), got {dropout}")
        if rotation not in ("6d", "quaternion"):
            raise ValueError(f"rotation must be '6d' or 'quaternion', got {rotation!r}")
        self.config = {"width": width, "n_conv": n_conv, "feature_dim": feature_dim,
                       "n_hypotheses": n_hypotheses, "dropout": dropout, "rotation": rotation,
                       "batch_norm": bool(batch_norm), "residual": bool(residual)}
        dim = 6 if rotation == "6d" else 4
        layers, c_in = [], 3
        for i in range(n_conv):
            c_out = width if i < n_conv // 2 else 2 * width
            layers.append(nn.Conv2d(c_in, c_out, 3, stride=2, padding=1, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(c_out))
            layers.append(nn.ReLU(inplace=True))
            if residual:
                layers.append(_ResidualBlock(c_out, batch_norm))
            c_in = c_out
        self.conv = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(4))
        self.fc = nn.Linear(c_in * 16, feature_dim)
        self.dropout = nn.Dropout(dropout)
        self.head_rotation = nn.Linear(feature_dim, dim)
        self.head_hypotheses = nn.Linear(feature_dim, dim * n_hypotheses)
        self.head_confidence = nn.Linear(feature_dim, n_hypotheses)
        self.metadata: dict = {}

    @property
    def n_hypotheses(self) -> int:
        """Number of hypotheses ``K``."""
        return int(self.config["n_hypotheses"])

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Penultimate features (n, feature_dim) of input images (n, 3, S, S)."""
        return F.relu(self.fc(self.conv(x).flatten(1)))

    def forward(self, x: torch.Tensor) -> dict:
        """Run the network.

        Returns
        -------
        dict
            ``quaternion`` (n, 4) unit and ``rotation`` (n, 3, 3) (the same estimate);
            ``features`` (n, D) (before dropout); ``hypotheses`` (n, K, 4) unit and
            ``hypothesis_rotations`` (n, K, 3, 3); ``confidences`` (n, K) summing to 1;
            ``confidence_logits`` (n, K).
        """
        return self._heads(self.features(x))

    @torch.no_grad()
    def predict(self, images, mc_dropout: int = 0, batch_size: int = 256, seed: int = 0,
                num_threads: int | None = None, device=None) -> dict:
        """Predict on uint8 images (n, S, S, 3).

        Parameters
        ----------
        images : ndarray, shape (n, S, S, 3), uint8
        mc_dropout : int
            Number of extra stochastic forward passes with dropout active (0: none).
        batch_size : int
        seed : int
            Seed of the MC-dropout masks.
        num_threads : int, optional
            Intra-op threads for this call (default: torch's setting).
        device : str or torch.device, optional
            Where to run (default: where the network's weights are; the CPU unless moved).
            The network is moved there for the call and back afterwards.

        Returns
        -------
        dict of ndarray
            ``quaternion`` (n, 4), canonical sign (``w >= 0``); ``features`` (n, D);
            ``hypotheses`` (n, K, 4) canonical sign; ``confidences`` (n, K); with
            ``mc_dropout > 0`` also ``mc_quaternions`` (n, mc_dropout, 4).
        """
        if not isinstance(mc_dropout, int) or mc_dropout < 0:
            raise ValueError(f"mc_dropout must be an int >= 0, got {mc_dropout!r}")
        was_training = self.training
        home = next(self.parameters()).device
        dev = home if device is None else resolve_device(device)
        self.to(dev)
        self.eval()
        outs = {k: [] for k in ("quaternion", "features", "hypotheses", "confidences")}
        mc = []
        arr = np.asarray(images)
        try:
            with torch.random.fork_rng(devices=[]), torch_threads(num_threads):
                torch.manual_seed(seed)
                for s in range(0, len(arr), batch_size):
                    x = images_to_tensor(arr[s:s + batch_size]).to(dev)
                    f = self.features(x)
                    self.dropout.eval()
                    o = self._heads(f)
                    for k in outs:
                        outs[k].append(o[k])
                    if mc_dropout:
                        self.dropout.train()
                        mc.append(torch.stack([self._heads(f)["quaternion"] for _ in range(mc_dropout)], 1))
                        self.dropout.eval()
        finally:
            self.train(was_training)
            self.to(home)
        res = {k: torch.cat(v).cpu().numpy().astype(np.float64) for k, v in outs.items()}
        res["quaternion"] = _canon(res["quaternion"])
        res["hypotheses"] = _canon(res["hypotheses"])
        if mc_dropout:
            res["mc_quaternions"] = _canon(torch.cat(mc).cpu().numpy().astype(np.float64))
        return res

    def _heads(self, f: torch.Tensor) -> dict:
        h = self.dropout(f)
        raw = self.head_rotation(h)
        raw_h = self.head_hypotheses(h).view(len(h), self.n_hypotheses, -1)
        if self.config["rotation"] == "6d":
            R, R_h = _six_d_to_matrix(raw), _six_d_to_matrix(raw_h)
            q, hyp = _matrix_to_quaternion(R), _matrix_to_quaternion(R_h)
        else:
            q, hyp = F.normalize(raw, dim=-1), F.normalize(raw_h, dim=-1)
            R, R_h = _quat_to_matrix(q), _quat_to_matrix(hyp)
        logits = self.head_confidence(h)
        return {"quaternion": q, "rotation": R, "features": f, "hypotheses": hyp, "hypothesis_rotations": R_h,
                "confidences": torch.softmax(logits, -1), "confidence_logits": logits}

    def save(self, path) -> tuple[Path, Path]:
        """Write ``<path>.pt`` (state dict) and ``<path>.json`` (config and metadata)."""
        base = Path(path)
        if base.suffix in (".pt", ".json"):
            base = base.with_suffix("")
        base.parent.mkdir(parents=True, exist_ok=True)
        pt, js = base.with_suffix(".pt"), base.with_suffix(".json")
        torch.save(self.state_dict(), pt)
        js.write_text(json.dumps({"config": self.config, "metadata": self.metadata}, indent=1))
        return pt, js


def _augment(x: torch.Tensor, gen: torch.Generator, shift: int = 2) -> torch.Tensor:
    """Photometric and small-shift augmentation of a batch (n, 3, S, S) in ``[-0.5, 0.5]``.

    Per image: contrast x U(0.75, 1.25), brightness + U(-0.1, 0.1), per-channel gain
    x U(0.9, 1.1), and a translation by up to ``shift`` pixels (edge pixels repeated). A
    translation of a pixel or two barely changes the orientation seen through the camera,
    so the labels are kept.
    """
    n = x.shape[0]
    dev = x.device

    def u(lo, hi, *shape):
        return (lo + (hi - lo) * torch.rand(shape, generator=gen)).to(dev)

    x = x * u(0.75, 1.25, n, 1, 1, 1) * u(0.9, 1.1, n, 3, 1, 1) + u(-0.1, 0.1, n, 1, 1, 1)
    if shift > 0:
        S = x.shape[-1]
        pad = F.pad(x, (shift, shift, shift, shift), mode="replicate")
        dx = torch.randint(0, 2 * shift + 1, (n,), generator=gen).tolist()
        dy = torch.randint(0, 2 * shift + 1, (n,), generator=gen).tolist()
        x = torch.stack([pad[i, :, dy[i]:dy[i] + S, dx[i]:dx[i] + S] for i in range(n)])
    return x.clamp_(-0.5, 0.5)


def _canon(q: np.ndarray) -> np.ndarray:
    from .. import quaternion as quat

    return quat.canonical(quat.normalize(q))


def load_pose_net(path) -> PoseNet:
    """Load a :class:`PoseNet` written by :meth:`PoseNet.save` (``weights_only=True``)."""
    base = Path(path)
    if base.suffix in (".pt", ".json"):
        base = base.with_suffix("")
    js, pt = base.with_suffix(".json"), base.with_suffix(".pt")
    if not js.exists() or not pt.exists():
        raise FileNotFoundError(f"need both {pt} and {js}")
    meta = parse_json(js.read_text(), js, "metadata")
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
        raise FormatError(js, "no 'config' dict")
    state = load_torch(pt)
    if not isinstance(state, dict):
        raise FormatError(pt, "not a state dict of tensors")
    try:
        net = PoseNet(**meta["config"])
        net.load_state_dict(state)
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise FormatError(pt, f"does not fit the configuration in {js.name}: {str(exc).strip().splitlines()[0]}") from None
    net.metadata = meta.get("metadata", {})
    net.eval()
    return net


# ----------------------------------------------------------------------------- training


def _hypothesis_loss(out: dict, q_true: torch.Tensor, spec: dict, relax: float = 0.1):
    k = out["hypotheses"].shape[1]
    per = rotation_loss(out["hypothesis_rotations"], q_true.unsqueeze(1).expand(-1, k, -1), spec)  # (n, K)
    best = per.argmin(dim=1)
    wta = (1 - relax) * per.min(dim=1).values + relax * per.mean(dim=1)
    return wta.mean(), F.cross_entropy(out["confidence_logits"], best)


def train_pose_net(dataset, epochs: int = 10, time_budget_s: float | None = None, seed: int = 0,
                   progress: bool = True, *, batch_size: int = 64, lr: float = 2e-3, weight_decay: float = 1e-4,
                   net: PoseNet | None = None, num_threads: int | None = None, patience: int | None = None,
                   val_fraction: float = 0.1, augment: bool = False, device=None, **net_kwargs) -> PoseNet:
    """Train a :class:`PoseNet` on a :class:`~orienttrack.data.PoseDataset`.

    Parameters
    ----------
    dataset : PoseDataset
        Images and ground-truth rotations of one object (its symmetry defines the loss).
    epochs : int
        Maximum number of passes over the data. The learning rate follows a cosine from
        ``lr`` to 0 over these epochs.
    time_budget_s : float, optional
        Explicit opt-in wall-clock budget in seconds (default none); training stops after
        the batch that exceeds it, and the cosine runs over ``max(step fraction, time
        fraction)``, so a budget-limited run still anneals.
    seed : int
        Seed of the initialisation, batch order, augmentation, validation split and
        dropout masks.
    progress : bool
        Show a progress bar.
    batch_size, lr, weight_decay
        Adam(W) settings.
    net : PoseNet, optional
        Continue training this network instead of a new one.
    num_threads : int, optional
        Intra-op threads while training (default: torch's setting, restored afterwards).
        On a machine whose cores are busy with other work, one thread can be many times
        faster than several (measured: 646 vs 57 images/s on 2 loaded cores).
    patience : int, optional
        Stop on convergence: a seeded ``val_fraction`` of the images is held out, the mean
        symmetric loss of the point estimate on it is measured after every epoch, training
        stops after ``patience`` epochs without a lower one, and the best epoch's weights
        are restored. ``None`` (default): train on every image for ``epochs`` epochs.
    val_fraction : float
        Held-out fraction with ``patience`` (at least one image).
    augment : bool
        Photometric and small-shift augmentation of the training batches (:func:`_augment`).
    device : str or torch.device, optional
        Where to train (default the CPU); the returned network is on the CPU.
    **net_kwargs
        Passed to :class:`PoseNet` for a new network.

    Returns
    -------
    PoseNet
        On the CPU, in eval mode; ``metadata`` holds the object, image size, symmetry, the
        loss per epoch (``history``; with ``patience`` also ``val_history``), the number of
        epochs and steps run, ``stopped_by`` (``"patience"``, ``"epochs"`` or ``"budget"``),
        ``best_epoch`` and ``train_time_s``.
    """
    from .objects import get_object

    if not isinstance(epochs, int) or epochs < 1:
        raise ValueError(f"epochs must be an int >= 1, got {epochs!r}")
    if time_budget_s is not None and not time_budget_s > 0:
        raise ValueError(f"time_budget_s must be > 0 seconds, got {time_budget_s!r}")
    if patience is not None and (isinstance(patience, bool) or not isinstance(patience, int) or patience < 1):
        raise ValueError(f"patience must be a positive int or None, got {patience!r}")
    if not 0.0 < float(val_fraction) < 1.0:
        raise ValueError(f"val_fraction must lie in (0, 1), got {val_fraction!r}")
    dev = resolve_device(device)
    obj = get_object(dataset.object_name)
    spec = _symmetry_spec(obj.symmetry)
    images = torch.from_numpy(np.ascontiguousarray(dataset.images))
    q_true = torch.from_numpy(np.asarray(dataset.quaternions, dtype=np.float32))
    val_images = val_q = None
    if patience is not None:
        n_all = len(images)
        if n_all < 2:
            raise ValueError("patience needs at least 2 training images to hold out a validation split")
        n_val = min(n_all - 1, max(1, int(round(float(val_fraction) * n_all))))
        order = np.random.default_rng(int(seed)).permutation(n_all)
        vi, ti = torch.from_numpy(np.sort(order[:n_val])), torch.from_numpy(np.sort(order[n_val:]))
        val_images, val_q = images[vi], q_true[vi].to(dev)
        images, q_true = images[ti], q_true[ti]
    n = len(images)
    steps_per_epoch = max(1, math.ceil(n / batch_size))
    total = epochs * steps_per_epoch
    history, val_history, step, ep = [], [], 0, 0
    stopped_by, best_epoch, best_val, best_state, stale = "epochs", -1, math.inf, None, 0
    t0 = time.perf_counter()
    with torch.random.fork_rng(devices=[]), torch_threads(num_threads):
        torch.manual_seed(seed)
        if net is None:
            net = PoseNet(**net_kwargs)
        net.to(dev)
        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
        net.train()
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=total, desc=f"train {obj.name}", unit="batch")
        stop = False
        for ep in range(epochs):
            net.train()
            perm = torch.randperm(n, generator=gen)
            run, cnt = 0.0, 0
            for s in range(0, n, batch_size):
                idx = perm[s:s + batch_size]
                x = images_to_tensor(images[idx]).to(dev)
                if augment:
                    x = _augment(x, gen)
                y = q_true[idx].to(dev)
                frac = step / total
                if time_budget_s is not None:
                    frac = max(frac, (time.perf_counter() - t0) / time_budget_s)
                for g in opt.param_groups:
                    g["lr"] = lr * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0)))
                out = net(x)
                l_q = rotation_loss(out["rotation"], y, spec).mean()
                l_h, l_c = _hypothesis_loss(out, y, spec)
                loss = l_q + l_h + 0.1 * l_c
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                run += float(l_q.detach()) * len(idx)
                cnt += len(idx)
                step += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(loss=f"{run / cnt:.4f}")
                if time_budget_s is not None and time.perf_counter() - t0 > time_budget_s:
                    stop = True
                    break
            history.append(run / max(cnt, 1))
            if val_images is not None:
                v = _validation_loss(net, val_images, val_q, spec, dev)
                val_history.append(v)
                if v < best_val:
                    best_val, best_epoch, stale = v, ep, 0
                    best_state = {k: t.detach().clone() for k, t in net.state_dict().items()}
                else:
                    stale += 1
            if stop:
                stopped_by = "budget"
                break
            if val_images is not None and stale >= patience:
                stopped_by = "patience"
                break
        if bar is not None:
            bar.close()
        if best_state is not None:
            net.load_state_dict(best_state)
    net.to("cpu")
    net.eval()
    net.metadata = {"object": obj.name, "image_size": int(dataset.images.shape[1]), "symmetry": spec,
                    "history": history, "epochs_run": len(history), "steps": step, "n_train": n,
                    "train_time_s": time.perf_counter() - t0, "seed": int(seed), "lr": lr,
                    "batch_size": batch_size, "num_threads": num_threads or torch.get_num_threads(),
                    "stopped_by": stopped_by, "best_epoch": best_epoch if val_images is not None else len(history) - 1,
                    "augment": bool(augment)}
    if val_images is not None:
        net.metadata.update({"val_history": val_history, "n_val": int(len(val_images))})
    return net


@torch.no_grad()
def _validation_loss(net: PoseNet, images: torch.Tensor, q_true: torch.Tensor, spec: dict, dev,
                     batch_size: int = 256) -> float:
    """Mean symmetric loss of the point estimate (eval mode) on held-out images."""
    net.eval()
    total = 0.0
    for s in range(0, len(images), batch_size):
        out = net(images_to_tensor(images[s:s + batch_size]).to(dev))
        total += float(rotation_loss(out["rotation"], q_true[s:s + batch_size], spec).sum())
    net.train()
    return total / len(images)


def evaluate_pose_net(net: PoseNet, dataset, batch_size: int = 256) -> dict:
    """Symmetry-aware rotation error of the point estimate on a dataset.

    Returns
    -------
    dict
        ``errors_deg`` (n,) (:func:`orienttrack.symmetry.symmetric_angle` in degrees),
        ``median_deg``, ``mean_deg`` and ``acc15`` / ``acc30`` (fraction under 15 / 30 degrees).
    """
    from .. import symmetry as sym
    from .objects import get_object

    pred = net.predict(dataset.images, batch_size=batch_size)["quaternion"]
    err = np.degrees(sym.symmetric_angle(pred, dataset.quaternions, get_object(dataset.object_name).symmetry))
    return {"errors_deg": err, "median_deg": float(np.median(err)), "mean_deg": float(np.mean(err)),
            "acc15": float(np.mean(err < 15)), "acc30": float(np.mean(err < 30))}
