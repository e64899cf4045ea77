"""The base pose CNN: a small PoseCNN-like network (torch, CPU-sized), saved and loaded.

:class:`PoseNet` maps an RGB image to

* ``quaternion`` -- one orientation estimate (unit, scalar-first ``(w, x, y, z)``),
* ``features`` -- the penultimate (last hidden) layer, the featurisation used by the
  learned distribution estimators,
* ``hypotheses`` and ``confidences`` -- ``K`` orientation hypotheses with softmax
  confidences (a DenseFusion-like head, for the mixture baseline).

A dropout layer sits between the features and the heads; :meth:`PoseNet.predict` with
``mc_dropout=n`` keeps it active for ``n`` stochastic passes (MC dropout). Models are saved
as a ``state_dict`` (``.pt``, loadable with ``torch.load(weights_only=True)``) next to a JSON
file of metadata (:meth:`PoseNet.save`, :func:`load_pose_net`). Images are uint8 arrays
(n, S, S, 3) (:func:`images_to_tensor`). Training is :mod:`.pose_training`.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .. import quaternion as quat
from .._files import load_torch, parse_json
from ..errors import FormatError
from ..learn.base import resolve_device
from .pose_losses import matrix_to_quaternion, quaternion_to_matrix, six_d_to_matrix

__all__ = ["PoseNet", "load_pose_net", "images_to_tensor", "torch_threads"]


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
            R, R_h = six_d_to_matrix(raw), six_d_to_matrix(raw_h)
            q, hyp = matrix_to_quaternion(R), matrix_to_quaternion(R_h)
        else:
            q, hyp = F.normalize(raw, dim=-1), F.normalize(raw_h, dim=-1)
            R, R_h = quaternion_to_matrix(q), quaternion_to_matrix(hyp)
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


def _canon(q: np.ndarray) -> np.ndarray:
    """Unit quaternions in the canonical hemisphere (``w >= 0``)."""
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
