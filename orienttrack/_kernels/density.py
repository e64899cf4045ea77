"""Log density of a Bingham distribution at a batch of quaternions.

One pass over the rows, no BLAS: the tall-skinny products ``(n, 4) @ (4, 4)`` this replaces
ran on BLAS worker threads whose spinning cost far more CPU time than the arithmetic on a
machine with busy cores, and their rounding could depend on the BLAS build and thread count.
Each row is computed on its own, so the result depends on that row alone.

Quaternions are scalar-first ``(w, x, y, z)`` in C-contiguous float64 ``(n, 4)`` arrays.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, error_model="numpy")
def bingham_log_density(q, M, Z, shift, tol, out):
    """``Σ_j Z_j (M_jᵀ q_i)² / |q_i|² + shift`` into ``out`` (n,); returns the number of bad rows.

    The sum over the principal axes with ``Z_j <= 0`` has no cancellation (unlike
    ``qᵀ A q`` at high concentration); since ``M`` is orthogonal, ``Σ_j (M_jᵀ q)²`` is
    ``|q|²``, used for the exact rescaling and the unit check. A row is bad when
    ``| |q|² - 1 | <= tol`` fails (NaN and inf fail it too, and a zero row, whose division
    gives NaN under numpy's error model instead of raising); the caller raises.

    Parameters
    ----------
    q : float64 (n, 4)
    M : float64 (4, 4), orthogonal, principal axes as columns
    Z : float64 (4,), concentrations
    shift : float, added to every row (``log 2 - log F``)
    tol : float, tolerance on ``|q|²``
    out : float64 (n,), written
    """
    bad = 0
    flat = q.reshape(-1)  # a flat view: the loop becomes SIMD code
    for i in range(q.shape[0]):
        q0, q1, q2, q3 = flat[4 * i], flat[4 * i + 1], flat[4 * i + 2], flat[4 * i + 3]
        s = 0.0
        n2 = 0.0
        for j in range(4):
            p = q0 * M[0, j] + q1 * M[1, j] + q2 * M[2, j] + q3 * M[3, j]
            p2 = p * p
            s += Z[j] * p2
            n2 += p2
        bad += not abs(n2 - 1.0) <= tol
        out[i] = s / n2 + shift
    return bad
