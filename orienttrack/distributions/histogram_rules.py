"""The algebra rules of grid histograms: pointwise products and compositions with noise.

:mod:`~orienttrack.distributions.histogram` registers these functions in the registry of
:mod:`~orienttrack.distributions.algebra` (level ``POINTWISE``) for a
:class:`~orienttrack.distributions.GridHistogram` with any distribution, on either side. A
product is evaluated at the histogram's vertices; a composition pushes the cell masses
through :meth:`GridHistogram.transition_matrix
<orienttrack.distributions.GridHistogram.transition_matrix>`, the matrix the filters and
smoothers use too. The grid, ``k`` and any recorded rotation of the histogram are kept.

Conventions: scalar-first ``(w, x, y, z)`` Hamilton quaternions, densities w.r.t. the rotation
measure of total volume ``pi**2``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "multiply_pointwise",
    "multiply_histograms",
    "multiply_into_histogram",
    "compose_with_right",
    "compose_with_left",
]


def multiply_pointwise(h, other):
    """Pointwise product on ``h``'s vertices, renormalised.

    The new values are ``values_i · other.prob(vertices_i)`` (``other`` any distribution;
    a histogram on another grid is evaluated through its interpolant), computed in log
    space.

    Raises
    ------
    ValueError
        If the product is zero at every vertex.
    """
    with np.errstate(divide="ignore"):
        lv = np.log(h.probabilities) + np.asarray(other.log_prob(h.vertices), dtype=float)
    try:
        return type(h).from_log_values(h.grid, lv, h.k, h.left, h.right)
    except ValueError:
        raise ValueError(
            f"the product of this histogram and {type(other).__name__} is zero at every grid vertex"
        ) from None


def multiply_histograms(h, other):
    """As :func:`multiply_pointwise`; on the same support points the other's interpolant at
    the shared vertices is exactly its vertex values, so the cell masses multiply."""
    if not h.same_support(other):
        return multiply_pointwise(h, other)
    prod = h.probabilities * other.probabilities
    if not prod.any():
        raise ValueError("the product of these histograms is zero at every grid vertex")
    return type(h).from_masses(h.grid, prod, h.k, h.left, h.right)


def multiply_into_histogram(other, h):
    """``other · h``: the product on ``h``'s vertices (:func:`multiply_pointwise`)."""
    return multiply_pointwise(h, other)


def compose_with_right(h, other, options):
    """``q_a ⊗ q_b``, ``q_a ~ h``, on ``h``'s vertices: ``p(v_i) ≈ Σ_j mass_j p_b(v_j⁻¹ ⊗ v_i)``.

    The cell masses are pushed through the (cached, sparse for Bingham noise) transition
    matrix of :func:`~orienttrack.distributions.diffusion_kernel.diffusion_kernel` with
    ``side="right"``. A recorded rotation ``(L, R)`` is handled exactly by conjugating the
    noise, ``p_b(R⁻¹ y R)``, on the base grid. ``options.match_noise``: an isotropic Bingham
    about the identity that the grid does not resolve is replaced by its grid-matched noise,
    whose kernel keeps the noise's mean squared step (the point-sampled kernel of such a
    noise is far too narrow).
    """
    kernel = h.transition_matrix(other, side="right", tol=options.tol, match_noise=options.match_noise)
    return type(h).from_masses(h.grid, kernel @ h.probabilities, h.k, h.left, h.right)


def compose_with_left(left, h, options):
    """``q_l ⊗ q`` for ``q_l ~ left``, ``q ~ h`` (world-frame noise):
    ``p(v_i) ≈ Σ_j mass_j p_l(v_i ⊗ v_j⁻¹)`` with ``side="left"``; ``match_noise`` as for
    :func:`compose_with_right`."""
    kernel = h.transition_matrix(left, side="left", tol=options.tol, match_noise=options.match_noise)
    return type(h).from_masses(h.grid, kernel @ h.probabilities, h.k, h.left, h.right)
