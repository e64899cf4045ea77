"""Log-likelihood of the truth and angular errors of the modes."""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as quat
from .. import symmetry as sym
from .constants import CLIP_DENSITY
from .inputs import as_distribution_list, as_positive_float, as_symmetry, as_truth_rows


def log_density_at(distributions, q, *, name: str = "q") -> np.ndarray:
    """Unclipped log density of each distribution at the matching rotation.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    q : array_like of shape (..., 4) for one distribution, (n, 4) for a sequence
        Unit quaternions, either sign.
    name : str
        Name of ``q`` in error messages.

    Returns
    -------
    numpy.ndarray of shape (...) or (n,)
        Natural log of the density w.r.t. the volume-``pi**2`` measure.
    """
    single, items = as_distribution_list(distributions, None)
    if single is not None:
        return np.asarray(single.log_prob(quat.as_quaternion(q, name)), dtype=np.float64)
    q = as_truth_rows(q, name)
    if len(items) != q.shape[0]:
        raise ValueError(f"distributions has {len(items)} entries but {name} has {q.shape[0]} rows")
    if not items:
        return np.zeros(0)
    return np.array([float(np.asarray(d.log_prob(qi))) for d, qi in zip(items, q)])


def log_likelihood(distributions, truth, clip: float | None = CLIP_DENSITY) -> np.ndarray:
    """Log likelihood of the ground truth, clipped below as in the paper.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
        One distribution for all truths, or one per truth.
    truth : array_like of shape (..., 4), or (n, 4) for a sequence
        Ground-truth unit quaternions, either sign.
    clip : float or None
        Smallest density admitted; the result is ``log(max(p, clip))``. The paper uses
        ``1e-6`` (log ``-13.8155``). ``None`` disables clipping.

    Returns
    -------
    numpy.ndarray of shape (...) or (n,)
        Natural log density w.r.t. the volume-``pi**2`` measure (uniform: ``-2.2895``).

    Raises
    ------
    ValueError
        For a non-positive ``clip`` or mismatched lengths.
    """
    lp = log_density_at(distributions, truth, name="truth")
    if clip is None:
        return lp
    return np.maximum(lp, math.log(as_positive_float(clip, "clip")))


def modes(distributions) -> np.ndarray:
    """Modes of a distribution or of a sequence of them.

    Returns
    -------
    numpy.ndarray of shape (4,) or (n, 4)
        Canonical-sign unit quaternions.
    """
    single, items = as_distribution_list(distributions, None)
    if single is not None:
        return quat.canonical(quat.as_quaternion(single.mode(), "mode"))
    if not items:
        return np.zeros((0, 4))
    return quat.canonical(np.stack([quat.as_quaternion(d.mode(), "mode") for d in items]))


def angular_error(estimate, truth) -> np.ndarray:
    """Rotation angle ``2 arccos|<estimate, truth>|`` in radians, ``[0, pi]``, broadcast."""
    return quat.angle(quat.as_quaternion(estimate, "estimate"), quat.as_quaternion(truth, "truth"))


def symmetric_angular_error(estimate, truth, symmetry=None) -> np.ndarray:
    """Rotation angle to the nearest symmetric equivalent of the truth (paper's appendix).

    Parameters
    ----------
    estimate, truth : array_like of shape (..., 4)
        Unit quaternions, either sign; batch shapes broadcast.
    symmetry : FiniteSymmetry, ContinuousSymmetry, None, or an object with ``.symmetry``
        The object's symmetry (right action, object frame). ``None`` is no symmetry.

    Returns
    -------
    numpy.ndarray
        Radians, see :func:`orienttrack.symmetry.symmetric_angle` (finite groups: the
        rotation angle ``min_g angle(estimate, truth ⊗ g)``; continuous: the angle between
        the symmetry axis under the two rotations).
    """
    return sym.symmetric_angle(estimate, truth, as_symmetry(symmetry))


def mode_error(distributions, truth, symmetry=None) -> np.ndarray:
    """Symmetric rotation-angle error of each distribution's mode, radians.

    Parameters
    ----------
    distributions : Distribution or sequence of n Distributions
    truth : array_like of shape (n, 4) (or (..., 4) for one distribution)
    symmetry : see :func:`symmetric_angular_error`; ``None`` gives the plain rotation angle.

    Returns
    -------
    numpy.ndarray of shape (n,) (or (...))
    """
    m = modes(distributions)
    t = quat.as_quaternion(truth, "truth")
    if m.ndim == 2 and t.ndim == 2 and m.shape[0] != t.shape[0]:
        raise ValueError(f"distributions has {m.shape[0]} entries but truth has {t.shape[0]} rows")
    return symmetric_angular_error(m, t, symmetry)
