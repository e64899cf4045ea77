"""Training and evaluation of the base pose CNN (:class:`~.pose_cnn.PoseNet`).

:func:`train_pose_net` minimises the symmetry-aware loss
(:func:`~.pose_losses.rotation_loss`) of the point estimate, a relaxed winner-takes-all
version of it for the hypotheses and a cross-entropy teaching the confidences which
hypothesis wins, with a cosine learning-rate schedule over the maximum of epochs or a
schedule that lowers the rate whenever the held-out loss stalls (``schedule="plateau"``),
optional photometric augmentation (:func:`augment_images`) and early stopping on a
held-out fraction of the images.
:func:`evaluate_pose_net` reports the symmetric rotation error of the point estimate in
degrees.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
from torch.nn import functional as F

from .. import symmetry as sym
from ..learn.base import resolve_device
from .objects import get_object
from .pose_cnn import PoseNet, images_to_tensor, torch_threads
from .pose_losses import rotation_loss, symmetry_spec

__all__ = ["train_pose_net", "evaluate_pose_net", "augment_images", "PLATEAU_FACTOR"]

#: Factor by which ``schedule="plateau"`` divides the learning rate when the held-out loss stalls.
PLATEAU_FACTOR = 5.0


def augment_images(x: torch.Tensor, gen: torch.Generator, shift: int = 2) -> torch.Tensor:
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


def _hypothesis_loss(out: dict, q_true: torch.Tensor, spec: dict, relax: float = 0.1):
    """Relaxed winner-takes-all loss of the hypotheses and the cross-entropy of the confidences."""
    k = out["hypotheses"].shape[1]
    per = rotation_loss(out["hypothesis_rotations"], q_true.unsqueeze(1).expand(-1, k, -1), spec)  # (n, K)
    best = per.argmin(dim=1)
    wta = (1 - relax) * per.min(dim=1).values + relax * per.mean(dim=1)
    return wta.mean(), F.cross_entropy(out["confidence_logits"], best)


def train_pose_net(dataset, epochs: int = 10, time_budget_s: float | None = None, seed: int = 0,
                   progress: bool = True, *, batch_size: int = 64, lr: float = 2e-3, weight_decay: float = 1e-4,
                   net: PoseNet | None = None, num_threads: int | None = None, patience: int | None = None,
                   val_fraction: float = 0.1, augment: bool = False, schedule: str = "cosine", device=None,
                   **net_kwargs) -> PoseNet:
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
        Photometric and small-shift augmentation of the training batches (:func:`augment_images`).
    schedule : {"cosine", "plateau"}
        Learning rate: a cosine from ``lr`` to 0 over ``epochs`` (default), or ``lr`` divided
        by :data:`PLATEAU_FACTOR` after every ``max(1, patience // 2)`` epochs without a lower
        held-out loss (needs ``patience``). With ``"plateau"`` the rate does not depend on
        ``epochs``, so a generous maximum leaves the stop to convergence: training ends after
        ``patience`` epochs without improvement, the last of them at a lowered rate.
    device : str or torch.device, optional
        Where to train (default the CPU); the returned network is on the CPU.
    **net_kwargs
        Passed to :class:`PoseNet` for a new network.

    Returns
    -------
    PoseNet
        On the CPU, in eval mode; ``metadata`` holds the object, image size, symmetry, the
        loss per epoch (``history``; with ``patience`` also ``val_history``), the learning
        rate of each epoch's last step (``lr_history``), the number of
        epochs and steps run, ``stopped_by`` (``"patience"``, ``"epochs"`` or ``"budget"``),
        ``best_epoch``, ``schedule`` and ``train_time_s``.
    """
    if not isinstance(epochs, int) or epochs < 1:
        raise ValueError(f"epochs must be an int >= 1, got {epochs!r}")
    if time_budget_s is not None and not time_budget_s > 0:
        raise ValueError(f"time_budget_s must be > 0 seconds, got {time_budget_s!r}")
    if patience is not None and (isinstance(patience, bool) or not isinstance(patience, int) or patience < 1):
        raise ValueError(f"patience must be a positive int or None, got {patience!r}")
    if not 0.0 < float(val_fraction) < 1.0:
        raise ValueError(f"val_fraction must lie in (0, 1), got {val_fraction!r}")
    if schedule not in ("cosine", "plateau"):
        raise ValueError(f"schedule must be 'cosine' or 'plateau', got {schedule!r}")
    if schedule == "plateau" and patience is None:
        raise ValueError("schedule='plateau' needs a patience (it lowers the rate when the held-out loss stalls)")
    dev = resolve_device(device)
    obj = get_object(dataset.object_name)
    spec = symmetry_spec(obj.symmetry)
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
    history, val_history, lr_history, step, ep, rate = [], [], [], 0, 0, lr
    stopped_by, best_epoch, best_val, best_state, stale = "epochs", -1, math.inf, None, 0
    plateau_lr, plateau_every = lr, max(1, (patience or 1) // 2)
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
                    x = augment_images(x, gen)
                y = q_true[idx].to(dev)
                if schedule == "plateau":
                    rate = plateau_lr
                else:
                    frac = step / total
                    if time_budget_s is not None:
                        frac = max(frac, (time.perf_counter() - t0) / time_budget_s)
                    rate = lr * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0)))
                for g in opt.param_groups:
                    g["lr"] = rate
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
            lr_history.append(rate)
            if val_images is not None:
                v = _validation_loss(net, val_images, val_q, spec, dev)
                val_history.append(v)
                if v < best_val:
                    best_val, best_epoch, stale = v, ep, 0
                    best_state = {k: t.detach().clone() for k, t in net.state_dict().items()}
                else:
                    stale += 1
                    if schedule == "plateau" and stale % plateau_every == 0:
                        plateau_lr /= PLATEAU_FACTOR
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
                    "history": history, "lr_history": lr_history, "epochs_run": len(history), "steps": step, "n_train": n,
                    "train_time_s": time.perf_counter() - t0, "seed": int(seed), "lr": lr,
                    "batch_size": batch_size, "num_threads": num_threads or torch.get_num_threads(),
                    "stopped_by": stopped_by, "best_epoch": best_epoch if val_images is not None else len(history) - 1,
                    "augment": bool(augment), "schedule": schedule}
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
    pred = net.predict(dataset.images, batch_size=batch_size)["quaternion"]
    err = np.degrees(sym.symmetric_angle(pred, dataset.quaternions, get_object(dataset.object_name).symmetry))
    return {"errors_deg": err, "median_deg": float(np.median(err)), "mean_deg": float(np.mean(err)),
            "acc15": float(np.mean(err < 15)), "acc30": float(np.mean(err < 30))}
