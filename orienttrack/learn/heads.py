"""Torch network heads of the learned estimators, and the Cayley parameterisation of ``M``.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton products; a Bingham density here is
``exp(qᵀ M diag(Z) Mᵀ q)`` with column ``i`` of ``M`` paired with ``Z[i]``. Networks run in
float32; the matrix helpers work in the dtype they are given.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = [
    "ComparisonNet",
    "ConcentrationHead",
    "FullBinghamHead",
    "HistogramNet",
    "cayley_matrix",
    "centered_bingham_axes",
    "mlp",
    "quaternion_left_matrix",
    "quaternion_multiply",
    "quaternion_right_matrix",
    "quaternion_to_matrix",
]

_SOFTPLUS_INV_1 = math.log(math.e - 1.0)  # softplus(x) = 1 at this x


def mlp(in_features: int, hidden, out_features: int, dropout: float = 0.0, input_dropout: float = 0.0,
        dropout_layers: int | None = None) -> nn.Sequential:
    """A ReLU multilayer perceptron ``in -> hidden[0] -> ... -> out`` (no output activation).

    Parameters
    ----------
    in_features, out_features : int
    hidden : sequence of int
        Widths of the hidden layers.
    dropout : float
        Dropout probability after the ReLU of the first ``dropout_layers`` hidden layers.
    input_dropout : float
        Dropout probability on the input.
    dropout_layers : int, optional
        How many hidden layers get dropout (default all).
    """
    hidden = [int(h) for h in hidden]
    if any(h <= 0 for h in hidden):
        raise ValueError(f"hidden widths must be positive integers, got {hidden}")
    layers: list[nn.Module] = []
    if input_dropout > 0:
        layers.append(nn.Dropout(input_dropout))
    width = int(in_features)
    n_drop = len(hidden) if dropout_layers is None else dropout_layers
    for i, h in enumerate(hidden):
        layers += [nn.Linear(width, h), nn.ReLU()]
        if dropout > 0 and i < n_drop:
            layers.append(nn.Dropout(dropout))
        width = h
    layers.append(nn.Linear(width, int(out_features)))
    return nn.Sequential(*layers)


# ------------------------------------------------------------------ quaternion matrices


def quaternion_left_matrix(p: torch.Tensor) -> torch.Tensor:
    """``L(p)`` of shape (..., 4, 4) with ``p ⊗ q = L(p) q`` (the appendix's first Cayley factor)."""
    w, x, y, z = p.unbind(-1)
    rows = [
        torch.stack([w, -x, -y, -z], -1),
        torch.stack([x, w, -z, y], -1),
        torch.stack([y, z, w, -x], -1),
        torch.stack([z, -y, x, w], -1),
    ]
    return torch.stack(rows, -2)


def quaternion_right_matrix(q: torch.Tensor) -> torch.Tensor:
    """``R(q)`` of shape (..., 4, 4) with ``p ⊗ q = R(q) p`` (the appendix's second Cayley factor)."""
    w, x, y, z = q.unbind(-1)
    rows = [
        torch.stack([w, -x, -y, -z], -1),
        torch.stack([x, w, z, -y], -1),
        torch.stack([y, -z, w, x], -1),
        torch.stack([z, y, -x, w], -1),
    ]
    return torch.stack(rows, -2)


def quaternion_multiply(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``p ⊗ q`` of tensors of shape (..., 4)."""
    return (quaternion_left_matrix(p) @ q.unsqueeze(-1)).squeeze(-1)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrix (..., 3, 3) of unit quaternions (..., 4) (active rotation)."""
    w, x, y, z = q.unbind(-1)
    rows = [
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ]
    return torch.stack(rows, -2)


def cayley_matrix(q_left: torch.Tensor, q_right: torch.Tensor) -> torch.Tensor:
    """The 4-D rotation ``M = L(q_L) R(q_R)`` (Cayley's factorisation, appendix), shape (..., 4, 4).

    ``M x = q_L ⊗ x ⊗ q_R``; its first column, ``q_L ⊗ q_R``, is the mode when it is paired
    with the largest concentration. Both inputs must be unit quaternions (..., 4).
    """
    return quaternion_left_matrix(q_left) @ quaternion_right_matrix(q_right)


def centered_bingham_axes(mean: torch.Tensor, q_rot: torch.Tensor) -> torch.Tensor:
    """Axes ``M = L(mean) · diag(1, R(q_rot))`` of a Bingham centred on ``mean`` (appendix).

    The paper fixes ``q_L = mean``, ``q_R = 1`` and post-multiplies by
    ``diag(1, R_P)``, ``R_P`` the 3x3 rotation of ``q_rot``; this equals the Cayley matrix
    with ``q_L = mean ⊗ q_rot`` and ``q_R = conj(q_rot)``. Column 0 is ``mean``; columns 1-3
    are the dispersion axes ``mean ⊗ (0, R_P e_i)``.

    Parameters
    ----------
    mean, q_rot : torch.Tensor of shape (..., 4)
        Unit quaternions.

    Returns
    -------
    torch.Tensor of shape (..., 4, 4)
        Orthogonal.
    """
    conj = q_rot * q_rot.new_tensor([1.0, -1.0, -1.0, -1.0])
    return cayley_matrix(quaternion_multiply(mean, q_rot), conj)


# ------------------------------------------------------------------------------ heads


class ConcentrationHead(nn.Module):
    """Features -> isotropic concentration ``kappa = scale · link(mlp(phi)) + kappa_min``.

    Parameters
    ----------
    in_features : int
    hidden : sequence of int
        Hidden widths; the paper's ``(640, 256, 128)`` (four fully connected layers).
    scale : float
        Initial concentration scale: the output bias starts at ``softplus⁻¹(1)`` so an
        untrained head predicts about ``scale``.
    kappa_min : float
        Lower bound of the output (>= 0).
    link : {"softplus", "exp"}
        Positive output map. ``"exp"`` (``exp(x - softplus⁻¹(1))``, also 1 at the initial
        bias) learns concentrations spanning orders of magnitude faster, because the
        log-likelihood gradient in ``kappa`` shrinks like ``1/kappa``.
    """

    def __init__(self, in_features: int, hidden=(640, 256, 128), scale: float = 1.0, kappa_min: float = 0.0,
                 link: str = "softplus"):
        super().__init__()
        if link not in ("softplus", "exp"):
            raise ValueError(f"link must be 'softplus' or 'exp', got {link!r}")
        self.link = link
        self.net = mlp(in_features, hidden, 1)
        with torch.no_grad():
            self.net[-1].bias.fill_(_SOFTPLUS_INV_1)
            self.net[-1].weight.mul_(0.1)
        self.register_buffer("scale", torch.tensor(float(scale)))
        self.register_buffer("kappa_min", torch.tensor(float(kappa_min)))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Concentrations, shape (n,), from features (n, F)."""
        raw = self.net(features).squeeze(-1)
        if self.link == "exp":
            pos = torch.exp(raw - _SOFTPLUS_INV_1)
        else:
            pos = nn.functional.softplus(raw)
        return self.scale * pos + self.kappa_min


class FullBinghamHead(nn.Module):
    """Features -> full Bingham parameters (Cayley axes, three concentrations).

    Parameters
    ----------
    in_features : int
    hidden : sequence of int
    scale : float
        Initial concentration scale (as in :class:`ConcentrationHead`).
    centered : bool
        ``True`` (the paper's baseline): the mode is the given point estimate and the head
        regresses the rotation ``q_P`` of the dispersion axes about it. ``False``: the head
        regresses ``q_L`` and ``q_R`` freely and the mode is ``q_L ⊗ q_R``.

    Notes
    -----
    :meth:`forward` returns raw outputs; :meth:`parameters_from_raw` turns them into
    ``(M, Z)`` with ``Z = (0, -z1, -z2, -z3)``, ``z_i = scale · softplus(·) >= 0`` (the
    maximum fixed at 0 without loss of generality), in the dtype of ``point``.
    """

    def __init__(self, in_features: int, hidden=(640, 256, 128), scale: float = 1.0, centered: bool = True):
        super().__init__()
        self.centered = bool(centered)
        n_quat = 4 if self.centered else 8
        self.net = mlp(in_features, hidden, n_quat + 3)
        with torch.no_grad():
            self.net[-1].weight.mul_(0.1)
            bias = torch.zeros(n_quat + 3)
            bias[0] = 1.0
            if not self.centered:
                bias[4] = 1.0
            bias[n_quat:] = _SOFTPLUS_INV_1
            self.net[-1].bias.copy_(bias)
        self.register_buffer("scale", torch.tensor(float(scale)))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Raw outputs (n, 7) or (n, 11)."""
        return self.net(features)

    def parameters_from_raw(self, raw: torch.Tensor, point: torch.Tensor):
        """Bingham ``(M (n, 4, 4), Z (n, 4))`` from raw outputs and point estimates (n, 4)."""
        raw = raw.to(point.dtype)
        n_quat = 4 if self.centered else 8
        conc = self.scale.to(point.dtype) * nn.functional.softplus(raw[:, n_quat:])
        Z = torch.cat([torch.zeros_like(conc[:, :1]), -conc], dim=1)
        if self.centered:
            q_rot = _unit(raw[:, :4])
            M = centered_bingham_axes(point, q_rot)
        else:
            M = cayley_matrix(_unit(raw[:, :4]), _unit(raw[:, 4:8]))
        return M, Z


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-12)


class ComparisonNet(nn.Module):
    """The learned comparison function ``f(phi_j | phi)`` with its first layer split.

    Three linear layers ``[phi, phi_j] -> hidden -> hidden -> 1`` with ReLU, dropout on the
    input and on the first hidden layer, and a sigmoid output (returned as a logit). The first
    layer ``W [phi; phi_j] + b = W_a phi + (W_b phi_j + b)`` is split so the grid half
    ``W_b phi_j + b`` is computed once per grid (:meth:`grid_hidden`) and broadcast over
    frames.

    Parameters
    ----------
    frame_features, vertex_features : int
        Lengths of ``phi`` and ``phi_j``.
    hidden : int
        Hidden width (the paper uses 4096).
    dropout : float
        Dropout probability (input and first hidden layer). On the grid half the input
        dropout mask is drawn once per call, shared by the frames of a batch.
    """

    def __init__(self, frame_features: int, vertex_features: int, hidden: int = 256, dropout: float = 0.1):
        super().__init__()
        hidden = int(hidden)
        if hidden <= 0:
            raise ValueError(f"hidden must be a positive integer, got {hidden}")
        self.frame_layer = nn.Linear(frame_features, hidden, bias=False)
        self.vertex_layer = nn.Linear(vertex_features, hidden)
        self.layer2 = nn.Linear(hidden, hidden)
        self.out = nn.Linear(hidden, 1)
        self.dropout = nn.Dropout(dropout)

    def frame_hidden(self, frame: torch.Tensor) -> torch.Tensor:
        """Frame half of the first layer, (B, hidden), from ``phi`` (B, F)."""
        return self.frame_layer(self.dropout(frame))

    def grid_hidden(self, vertex: torch.Tensor) -> torch.Tensor:
        """Grid half of the first layer (with its bias), (N, hidden), from ``phi_j`` (N, F_v)."""
        return self.vertex_layer(self.dropout(vertex))

    def logits_from_hidden(self, frame_h: torch.Tensor, grid_h: torch.Tensor, chunk: int | None = None) -> torch.Tensor:
        """Logits (B, N) of ``f`` from the two halves; ``chunk`` vertices at a time to bound memory."""
        N = grid_h.shape[0]
        chunk = N if chunk is None else max(1, int(chunk))
        outs = []
        for start in range(0, N, chunk):
            h = torch.relu(frame_h[:, None, :] + grid_h[None, start:start + chunk, :])
            h = torch.relu(self.layer2(self.dropout(h)))
            outs.append(self.out(h).squeeze(-1))
        return torch.cat(outs, dim=1)

    def forward(self, frame: torch.Tensor, vertex: torch.Tensor, chunk: int | None = None) -> torch.Tensor:
        """Logits (B, N) for frame features (B, F) against vertex features (N, F_v)."""
        return self.logits_from_hidden(self.frame_hidden(frame), self.grid_hidden(vertex), chunk)


class HistogramNet(nn.Module):
    """Direct histogram regression: features (B, F) -> logits (B, N) of sigmoid values per vertex.

    Three linear layers ``F -> hidden -> hidden -> N`` with ReLU, dropout on the input and
    the first hidden layer (the same shape as :class:`ComparisonNet`).
    """

    def __init__(self, in_features: int, n_vertices: int, hidden: int = 256, dropout: float = 0.1):
        super().__init__()
        self.net = mlp(in_features, (hidden, hidden), n_vertices, dropout=dropout, input_dropout=dropout,
                       dropout_layers=1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Logits (B, N) from features (B, F)."""
        return self.net(features)
