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

The network is in :mod:`.pose_cnn`, its rotation maps and losses in :mod:`.pose_losses`, the
training in :mod:`.pose_training`; this module gathers their public names.
"""

from .pose_cnn import PoseNet, images_to_tensor, load_pose_net, torch_threads
from .pose_losses import rotation_loss, symmetry_loss
from .pose_training import evaluate_pose_net, train_pose_net

__all__ = ["PoseNet", "torch_threads", "symmetry_loss", "rotation_loss", "train_pose_net", "evaluate_pose_net", "load_pose_net",
           "images_to_tensor"]
