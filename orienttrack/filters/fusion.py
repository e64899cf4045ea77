"""Multi-view fusion: one object's orientation seen by several calibrated cameras.

Camera ``c`` reports a distribution over the object's orientation **in its own frame**, the
rotation ``q_c`` taking object coordinates to camera-``c`` coordinates. With the known
camera-to-world rotation ``r_c`` the world-frame orientation is ``q = r_c ⊗ q_c``, so the
camera's distribution becomes ``p_c.rotate(left=r_c)`` (an exact pushforward), and
independent views combine by Bayes' rule into the normalised product
``p(q) ∝ prior(q) Π_c p_c(r_c⁻¹ ⊗ q)``.

The product is exact where the kinds allow: Binghams add their exponent matrices, mixtures
of Binghams multiply componentwise with exact evidences. Histograms multiply on the first
histogram's vertices and particles are reweighted (see
:meth:`orienttrack.distributions.Distribution.multiply`). Exact factors are multiplied
first, so that a histogram or particle view enters only once, at the end.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions acting actively;
densities are w.r.t. the rotation measure of total volume ``pi**2``.
"""

from __future__ import annotations

from .. import quaternion as Q
from ..distributions.base import Distribution
from ..distributions.uniform import Uniform

__all__ = ["fuse_views", "to_world"]


def _is_exact_kind(d) -> bool:
    """Whether products with ``d`` stay closed-form (Binghams, their mixtures, the uniform)."""
    return d.bingham_terms() is not None


def to_world(measurements, camera_to_world) -> list:
    """Each camera's distribution pushed to the world frame, ``q = r_c ⊗ q_c``.

    Parameters
    ----------
    measurements : sequence of Distribution or None
        One per camera, over the object-to-camera rotation; ``None`` for a camera that
        did not see the object.
    camera_to_world : array_like of shape (C, 4), or scipy Rotation of length C
        Camera-to-world rotations ``r_c`` (scalar-first quaternions).

    Returns
    -------
    list of Distribution or None
        ``measurements[c].rotate(left=r_c)`` (``None`` kept).
    """
    ms = list(measurements)
    R = Q.as_quaternion(camera_to_world, "camera_to_world")
    if R.ndim == 1:
        R = R[None]
    if R.ndim != 2 or R.shape[0] != len(ms):
        raise ValueError(
            f"camera_to_world must have shape ({len(ms)}, 4), one rotation per measurement, got {R.shape}"
        )
    out = []
    for c, (m, r) in enumerate(zip(ms, R)):
        if m is None:
            out.append(None)
            continue
        if not isinstance(m, Distribution):
            raise TypeError(f"measurements[{c}] must be a Distribution or None, got {type(m).__name__}")
        out.append(m.rotate(left=r))
    return out


def fuse_views(measurements, camera_to_world, prior=None) -> Distribution:
    """Fuse per-camera orientation distributions into one world-frame distribution.

    Parameters
    ----------
    measurements : sequence of Distribution or None
        Camera ``c``'s distribution over the object-to-camera rotation ``q_c``
        (``None``: not seen).
    camera_to_world : array_like of shape (C, 4), or scipy Rotation of length C
        Rotations ``r_c`` taking camera-``c`` coordinates to world coordinates.
    prior : Distribution, optional
        World-frame prior (``Uniform()`` by default).

    Returns
    -------
    Distribution
        The normalised product ``prior × Π_c p_c(r_c⁻¹ ⊗ ·)`` over the world-frame
        object-to-world rotation. A Bingham (or Bingham mixture) when every input is one,
        exactly; otherwise the kind of the first non-exact input (histogram or particles).
        ``prior`` itself (or ``Uniform()``) when no camera saw the object.

    Notes
    -----
    Views are assumed conditionally independent given the orientation.
    """
    if prior is not None and not isinstance(prior, Distribution):
        raise TypeError(f"prior must be a Distribution or None, got {type(prior).__name__}")
    world = [d for d in to_world(measurements, camera_to_world) if d is not None]
    factors = ([prior] if prior is not None else []) + world
    exact = [d for d in factors if _is_exact_kind(d)]
    other = [d for d in factors if not _is_exact_kind(d)]
    result = None
    for d in exact:
        result = d if result is None else result.multiply(d)
    if other:
        head = other[0]
        for d in other[1:]:
            head = head.multiply(d)
        result = head if result is None else head.multiply(result)
    return Uniform() if result is None else result

