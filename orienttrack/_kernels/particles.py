"""Particle-filter loops: predict with isotropic noise, reweight, resample and roughen.

The random numbers are passed in as uniforms, made by the caller up front: by
:func:`philox_uniforms` (a counter-based generator, each particle's numbers a function of its
index and a key drawn from the caller's ``numpy.random.Generator``) or by the Generator
itself. Every per-particle loop (``prange``) writes only its own particles, and every sum
over particles runs sequentially in particle order. So results depend on the inputs alone,
never on the number of threads.

Quaternions are scalar-first ``(w, x, y, z)`` Hamilton quaternions in C-contiguous float64
``(n, 4)`` arrays. The per-particle loops that make rotations read and write them through flat
views (``4 i + t``) and call no library function, so that the compiler turns them into SIMD
code; the table lookups, which cannot be, run in a pass of their own before.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic


#: Whether the ``prange`` loops run on numba's thread pool. Off: on a machine whose other
#: cores are busy, every parallel region waits for its worker threads to be scheduled
#: (measured on a loaded 2-core machine: 32 ms for a 10^4-particle predict that takes
#: 0.7 ms on one thread), so the kernels run on the calling thread. The loops are written so
#: that switching it on changes no result.
PARALLEL = False

@numba.njit(cache=True, inline="always", error_model="numpy")
def _product(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product ``a ⊗ b`` of two quaternions given by components."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@numba.njit(cache=True, inline="always", error_model="numpy")
def _moved(q0, q1, q2, q3, d0, d1, d2, d3, w0, w1, w2, w3, body):
    """``q ⊗ d ⊗ w`` (``body``) or ``w ⊗ d ⊗ q``, by selects rather than a branch (SIMD code)."""
    a0, a1, a2, a3 = (d0, d1, d2, d3) if body else (w0, w1, w2, w3)
    b0, b1, b2, b3 = (w0, w1, w2, w3) if body else (d0, d1, d2, d3)
    m0, m1, m2, m3 = _product(a0, a1, a2, a3, b0, b1, b2, b3)
    x0, x1, x2, x3 = (q0, q1, q2, q3) if body else (m0, m1, m2, m3)
    y0, y1, y2, y3 = (m0, m1, m2, m3) if body else (q0, q1, q2, q3)
    return _product(x0, x1, x2, x3, y0, y1, y2, y3)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _store_unit(flat, i, p0, p1, p2, p3):
    """``p / |p|`` into row ``i`` of the flat view ``flat`` (4 n,) of an (n, 4) array."""
    inv = 1.0 / math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
    flat[4 * i] = p0 * inv
    flat[4 * i + 1] = p1 * inv
    flat[4 * i + 2] = p2 * inv
    flat[4 * i + 3] = p3 * inv


@numba.njit(cache=True, inline="always", error_model="numpy")
def _sin_small(x):
    """``sin x`` for ``0 <= x <= pi/4``, as a polynomial (no library call, so loops vectorise).

    The Taylor series to ``x^19`` in Horner form: its truncation error is below
    ``(pi/4)^21 / 21! < 1e-21``, so the result is within an ulp or two of ``math.sin``.
    """
    x2 = x * x
    p = -1.0 / 121645100408832000.0
    p = 1.0 / 355687428096000.0 + x2 * p
    p = -1.0 / 1307674368000.0 + x2 * p
    p = 1.0 / 6227020800.0 + x2 * p
    p = -1.0 / 39916800.0 + x2 * p
    p = 1.0 / 362880.0 + x2 * p
    p = -1.0 / 5040.0 + x2 * p
    p = 1.0 / 120.0 + x2 * p
    p = -1.0 / 6.0 + x2 * p
    return x + x * x2 * p


_PHILOX_M0 = np.uint64(0xD2511F53)
_PHILOX_M1 = np.uint64(0xCD9E8D57)
_PHILOX_W0 = np.uint64(0x9E3779B9)
_PHILOX_W1 = np.uint64(0xBB67AE85)
_LOW32 = np.uint64(0xFFFFFFFF)
_LOW16 = np.uint64(0xFFFF)


@numba.njit(cache=True, inline="always")
def _philox(c0, c1, c2, c3, k0, k1):
    """Philox4x32-10 (Salmon, Moraes, Dror and Shaw, 2011) of the counter ``(c0, c1, c2, c3)``
    under the key ``(k0, k1)``: four 32-bit words, each held in a uint64 below ``2^32``."""
    for _ in range(10):
        p0 = _PHILOX_M0 * c0  # 32 x 32 -> 64-bit products
        p1 = _PHILOX_M1 * c2
        c0, c1, c2, c3 = (p1 >> np.uint64(32)) ^ c1 ^ k0, p1 & _LOW32, (p0 >> np.uint64(32)) ^ c3 ^ k1, p0 & _LOW32
        k0 = (k0 + _PHILOX_W0) & _LOW32
        k1 = (k1 + _PHILOX_W1) & _LOW32
    return c0, c1, c2, c3


@numba.njit(cache=True)
def philox4x32(counter, key):
    """Philox4x32-10 of ``counter`` (4,) under ``key`` (2,) (32-bit words in uint64): (4,) uint64."""
    w = _philox(counter[0] & _LOW32, counter[1] & _LOW32, counter[2] & _LOW32, counter[3] & _LOW32,
                key[0] & _LOW32, key[1] & _LOW32)
    return np.array([w[0], w[1], w[2], w[3]], dtype=np.uint64)


@numba.njit(cache=True, inline="always")
def _float(x):
    """A uint64 below ``2^31`` as a float, through int32 (AVX2 converts int32 vectors only)."""
    return np.float64(np.int32(x))


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def philox_uniforms(key0, key1, out):
    """Three independent uniforms per row of ``out`` (n, 3) from a counter-based generator.

    Row ``i`` is made from the four words ``w`` of Philox4x32-10 (:func:`philox4x32`) of the
    counter ``(i mod 2^32, i div 2^32, 0, 0)`` under the key ``(key0, key1)`` (two integers
    below ``2^32``): ``out[i, 0] = (2^21 w_0 + (w_3 >> 11)) / 2^53`` in ``[0, 1)`` with the
    53 bits of a double (it feeds the inverse-CDF lookups), ``out[i, 1:] = (w_{1,2} + 1/2) / 2^32``
    in ``(0, 1)``. Each row depends on ``i`` and the key alone, and the loop compiles to
    SIMD code (about twice as fast as ``Generator.random`` on an AVX2 machine).
    """
    k0 = np.uint64(key0) & _LOW32
    k1 = np.uint64(key1) & _LOW32
    zero = np.uint64(0)
    of = out.reshape(-1)
    for i in numba.prange(out.shape[0]):
        c = np.uint64(i)
        w0, w1, w2, w3 = _philox(c & _LOW32, c >> np.uint64(32), zero, zero, k0, k1)
        high = _float(w0 >> np.uint64(16)) * 65536.0 + _float(w0 & _LOW16)  # exact, below 2^32
        of[3 * i] = (high * 2097152.0 + _float(w3 >> np.uint64(11))) * 2.0**-53
        of[3 * i + 1] = (_float(w1 >> np.uint64(16)) * 65536.0 + _float(w1 & _LOW16) + 0.5) * 2.0**-32
        of[3 * i + 2] = (_float(w2 >> np.uint64(16)) * 65536.0 + _float(w2 & _LOW16) + 0.5) * 2.0**-32


@intrinsic
def _as_float(typingctx, bits):
    """The float64 whose bit pattern is the int64 ``bits`` (an LLVM bitcast)."""
    if not isinstance(bits, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 in two parts (Cody and Waite): k * _LN2_HI is exact for |k| < 2^11
_LN2_LO = 1.9082149292705877e-10


@numba.njit(cache=True, inline="always", error_model="numpy")
def _exp_nonpositive(x):
    """``exp(x)`` for ``x <= 0`` (``-inf`` included) within an ulp, with no library call, so
    that loops over it compile to SIMD code (numba's ``math.exp`` is a call per element).

    ``x = k ln 2 + r`` with ``|r| <= ln 2 / 2``, ``exp(r)`` by its Taylor series to ``r^13``
    (truncation below ``4e-18``), and ``2^k`` made from its exponent bits, in two factors below
    ``2^-1000`` so that subnormal results come out right; ``0`` below ``-745.2``.
    """
    y = max(x, -746.0)
    k = np.floor(y * _LOG2E + 0.5)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0
    p = 1.0 / 479001600.0 + r * p
    p = 1.0 / 39916800.0 + r * p
    p = 1.0 / 3628800.0 + r * p
    p = 1.0 / 362880.0 + r * p
    p = 1.0 / 40320.0 + r * p
    p = 1.0 / 5040.0 + r * p
    p = 1.0 / 720.0 + r * p
    p = 1.0 / 120.0 + r * p
    p = 1.0 / 24.0 + r * p
    p = 1.0 / 6.0 + r * p
    p = 0.5 + r * p
    p = 1.0 + r * p
    p = 1.0 + r * p
    low = k < -1000.0
    k = k + 64.0 if low else k
    scale = _as_float(np.int64(np.int32(k) + 1023) << 52)  # 2^k, through int32 (AVX2 converts those)
    v = p * scale * (2.0**-64 if low else 1.0)
    return 0.0 if x < -745.2 else v


@numba.njit(cache=True, error_model="numpy")
def exp_nonpositive(x, out):
    """:func:`_exp_nonpositive` at every ``x`` (m,), all ``<= 0``, into ``out`` (m,)."""
    for i in range(x.shape[0]):
        out[i] = _exp_nonpositive(x[i])


def inverse_cdf_table(cdf: np.ndarray, values: np.ndarray, buckets: int = 1 << 14):
    """The inverse-CDF table the kernels read: ``(nodes, lookup)``.

    ``nodes`` (N, 3) holds per node its ``cdf``, ``value`` and the slope to the next node
    (``0`` across a zero-width step and at the last node), so that an interpolation reads
    one row; ``lookup[b]`` (``buckets + 1``, int32) is the last node with
    ``cdf <= b / buckets``, the bracket the kernels bisect from. ``cdf`` (N,) is
    non-decreasing from 0 to 1, ``values`` (N,).
    """
    width = np.diff(cdf)
    slope = np.zeros(cdf.size)
    slope[:-1] = np.where(width > 0.0, np.diff(values) / np.where(width > 0.0, width, 1.0), 0.0)
    lookup = np.searchsorted(cdf, np.arange(buckets + 1) / buckets, side="right") - 1
    return (np.ascontiguousarray(np.stack([cdf, values, slope], axis=1), dtype=np.float64),
            np.minimum(lookup, cdf.size - 2).astype(np.int32))


@numba.njit(cache=True, inline="always", error_model="numpy")
def _inverse_cdf(u, nodes, lookup):
    """Linear interpolation of the table's values at ``u`` in its ``cdf`` (as ``numpy.interp``).

    ``(nodes, lookup)`` as made by :func:`inverse_cdf_table`. The node sought, the last with
    ``cdf <= u``, lies between ``lookup[b]`` and ``lookup[b + 1]`` (``b`` the bucket of
    ``u``); a bucket holds at most one node boundary nearly always, so after a bisection that
    rarely runs the node is chosen by a select, not a branch that would be mispredicted for
    about every other draw.
    """
    size = lookup.shape[0] - 1
    b = min(int(u * size), size - 1)
    lo = lookup[b]
    hi = lookup[b + 1]
    while hi - lo > 1:  # invariant: cdf[lo] <= u, and the node sought is at most hi
        mid = (lo + hi) // 2
        if nodes[mid, 0] <= u:
            lo = mid
        else:
            hi = mid
    lo = hi if nodes[hi, 0] <= u else lo
    return nodes[lo, 1] + nodes[lo, 2] * (u - nodes[lo, 0])


@numba.njit(cache=True, error_model="numpy")
def inverse_cdf(u, nodes, lookup, out):
    """:func:`_inverse_cdf`, the kernels' table lookup, at every ``u`` (m,) into ``out`` (m,)."""
    for i in range(u.shape[0]):
        out[i] = _inverse_cdf(u[i], nodes, lookup)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _uniform_axis(u, v):
    """Unit vector uniform on the sphere from two uniforms in ``[0, 1)``, with one sine.

    ``z = 2 u - 1`` and the azimuth ``2 pi v``. The azimuth's cosine and sine come from
    one sine (:func:`_sin_small`) of an angle in ``[0, pi/4]`` (the smaller of the two in
    magnitude) and the other as ``sqrt((1 - s)(1 + s))``, which has no cancellation there,
    placed by quadrant: both are within a few ulp of ``cos`` and ``sin`` of ``2 pi v``.
    """
    r = 2.0 * math.sqrt(u * (1.0 - u))  # sqrt(1 - z^2) without cancellation
    z = 2.0 * u - 1.0
    b = 4.0 * v
    quadrant = np.floor(b)  # a float: AVX2 has no vector conversion to 64-bit integers
    f = b - quadrant  # exact: position in the quadrant, [0, 1)
    g = min(f, 1.0 - f)  # exact for f >= 1/2 (Sterbenz)
    small = _sin_small(0.5 * math.pi * g)
    big = math.sqrt((1.0 - small) * (1.0 + small))
    # (cos, sin) is (big, small) rotated by the quadrant, with small and big swapped in the
    # second half of a quadrant; selects rather than branches
    swap = ((quadrant == 1.0) | (quadrant == 3.0)) != (f >= 0.5)
    c = small if swap else big
    s = big if swap else small
    c = -c if (quadrant == 1.0) | (quadrant == 2.0) else c
    s = -s if quadrant >= 2.0 else s
    return r * c, r * s, z


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def predict_isotropic(q, uniforms, nodes, lookup, delta, body, out):
    """``q_i ⊗ delta ⊗ w_i`` (``body``) or ``w_i ⊗ delta ⊗ q_i``, normalised, into ``out``.

    ``w_i = (sqrt(1 - t), sqrt(t) a)`` is an isotropic rotation: ``t = sin^2(theta/2)``
    interpolated in the inverse-CDF table ``(nodes, lookup)`` at ``uniforms[i, 0]``,
    the axis ``a`` uniform on the sphere from ``uniforms[i, 1:3]`` (:func:`_uniform_axis`).
    ``uniforms`` is (n, 3) in ``[0, 1)``, ``delta`` (4,); ``out`` (n, 4) must not be ``q``
    (the lookups park ``t_i`` in its first column, so that nothing is allocated).
    """
    n = q.shape[0]
    d0, d1, d2, d3 = delta[0], delta[1], delta[2], delta[3]
    qf, uf, of = q.reshape(-1), uniforms.reshape(-1), out.reshape(-1)
    for i in numba.prange(n):  # the table lookups
        of[4 * i] = min(max(_inverse_cdf(uf[3 * i], nodes, lookup), 0.0), 1.0)
    for i in numba.prange(n):  # SIMD code
        a1, a2, a3 = _uniform_axis(uf[3 * i + 1], uf[3 * i + 2])
        t = of[4 * i]
        s = math.sqrt(t)
        p = _moved(qf[4 * i], qf[4 * i + 1], qf[4 * i + 2], qf[4 * i + 3], d0, d1, d2, d3,
                   math.sqrt(1.0 - t), s * a1, s * a2, s * a3, body)
        _store_unit(of, i, p[0], p[1], p[2], p[3])


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def predict_draws(q, w, delta, body, out):
    """As :func:`predict_isotropic` with the noise draws ``w`` (n, 4) given."""
    n = q.shape[0]
    d0, d1, d2, d3 = delta[0], delta[1], delta[2], delta[3]
    qf, wf, of = q.reshape(-1), w.reshape(-1), out.reshape(-1)
    for i in numba.prange(n):
        p = _moved(qf[4 * i], qf[4 * i + 1], qf[4 * i + 2], qf[4 * i + 3], d0, d1, d2, d3,
                   wf[4 * i], wf[4 * i + 1], wf[4 * i + 2], wf[4 * i + 3], body)
        _store_unit(of, i, p[0], p[1], p[2], p[3])


@numba.njit(cache=True, error_model="numpy")
def reweight(weights, loglik, log_keep, log_floor, out):
    """Normalised ``w_i l_i`` into ``out``; returns ``(status, ess)``.

    ``l_i = exp(loglik_i)``, mixed with an outlier floor when ``log_floor > -inf``:
    ``l = exp(loglik + log_keep) + exp(log_floor)``. ``status`` is 1 when a log
    likelihood is NaN or +inf, 2 when every new weight is zero, else 0 (``out`` is then
    normalised and ``ess = 1 / Σ out_i²``). Sums run in particle order.

    With ``m`` the largest ``log l_i`` over particles of positive weight, the new weights are
    ``w_i (exp(loglik_i + log_keep - m) + exp(log_floor - m))``: one ``exp`` per particle
    (:func:`_exp_nonpositive`, in a SIMD loop) and no ``log``, and the particle at ``m`` keeps
    at least its own weight, so nothing overflows. Only when their sum is below ``1e-100``
    (every heavy particle has a likelihood ``1e-100`` times below that of a tiny one), where
    the products could underflow, are they formed in log space (:func:`_reweight_logs`).
    """
    n = weights.shape[0]
    top = -np.inf
    bad = False
    for i in range(n):
        v = loglik[i]
        bad |= (v != v) | (v == np.inf)
        top = max(top, v if weights[i] > 0.0 else -np.inf)
    if bad:
        return 1, 0.0
    m = max(top + log_keep, log_floor)
    if m == -np.inf:
        return 2, 0.0
    floor = math.exp(log_floor - m)  # 0 without a floor
    shift = log_keep - m
    for i in range(n):  # SIMD code
        # (at most 0 at a positive weight; clipped so that a zero weight never meets an overflow)
        out[i] = weights[i] * (_exp_nonpositive(min(loglik[i] + shift, 0.0)) + floor)
    total = 0.0
    squares = 0.0
    for i in range(n):
        total += out[i]
        squares += out[i] * out[i]
    if not total >= 1e-100:
        return _reweight_logs(weights, loglik, log_keep, log_floor, out)
    inv = 1.0 / total
    for i in range(n):
        out[i] *= inv
    return 0, total * total / squares


@numba.njit(cache=True, error_model="numpy")
def _reweight_logs(weights, loglik, log_keep, log_floor, out):
    """:func:`reweight` in log space: ``exp(log w_i + log l_i - max)``, normalised."""
    n = weights.shape[0]
    top = -np.inf
    for i in range(n):
        ll = loglik[i]
        if log_floor > -np.inf:
            a = ll + log_keep
            hi = max(a, log_floor)
            ll = hi + math.log(math.exp(a - hi) + math.exp(log_floor - hi)) if hi > -np.inf else -np.inf
        out[i] = (math.log(weights[i]) if weights[i] > 0.0 else -np.inf) + ll
        top = max(top, out[i])
    if top == -np.inf:
        return 2, 0.0
    total = 0.0
    for i in range(n):
        out[i] = math.exp(out[i] - top)
        total += out[i]
    squares = 0.0
    for i in range(n):
        out[i] /= total
        squares += out[i] * out[i]
    return 0, 1.0 / squares


@numba.njit(cache=True)
def search_sorted(cumulative, positions, out):
    """``out[j]`` = the first ``i`` with ``cumulative[i] > positions[j]`` (clipped to ``n - 1``),
    for ascending ``positions``: one merge pass, as ``searchsorted(side="right")``."""
    n = cumulative.shape[0]
    i = 0
    for j in range(positions.shape[0]):
        while i < n - 1 and cumulative[i] <= positions[j]:
            i += 1
        out[j] = i


@numba.njit(cache=True, error_model="numpy")
def systematic(weights, u, out):
    """Systematic resampling: ``out[j]`` = the first ``i`` with ``c_i > (u + j) / n`` (clipped
    to ``n - 1``), as :func:`search_sorted` on those positions.

    ``c`` is the running sum of ``weights`` in particle order with ``c_{n-1} = 1``, ``u`` the
    offset in ``[0, 1)``. Counted from the particles' side, without a merge's unpredictable
    branches: with ``top_i = max(c_0, ..., c_i)`` (rounding can put a sum above the final 1),
    the number ``k_i`` of positions below ``top_i`` is about ``n top_i - u``, made exact
    against the positions as computed, and ``out[j]`` is the number of particles with
    ``k_i <= j`` (counted in ``out`` itself: nothing is allocated).
    """
    n = weights.shape[0]
    count = out  # the counts of k < n, summed in place below (k = n counts for no index)
    count[:] = 0
    c = 0.0
    top = 0.0  # the running maximum of c: the first c_i above a position is the first top_i above it
    for i in range(n):
        c = 1.0 if i == n - 1 else c + weights[i]
        top = max(top, c)
        k = int(min(max(math.ceil(top * n - u), 0.0), float(n)))
        while k > 0 and (u + (k - 1)) / n >= top:
            k -= 1
        while k < n and (u + k) / n < top:
            k += 1
        if k < n:
            count[k] += 1
    total = 0
    for j in range(n):
        total += count[j]
        out[j] = min(total, n - 1)


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def gather(q, index, out):
    """``out[i] = q[index[i]]`` (the resampled particles), through flat views."""
    qf, of = q.reshape(-1), out.reshape(-1)
    for i in numba.prange(index.shape[0]):
        j = index[i]
        of[4 * i] = qf[4 * j]
        of[4 * i + 1] = qf[4 * j + 1]
        of[4 * i + 2] = qf[4 * j + 2]
        of[4 * i + 3] = qf[4 * j + 3]


@numba.njit(cache=True, parallel=PARALLEL, error_model="numpy")
def roughen(q, index, uniforms, nodes, lookup, scale, out, work):
    """``q[index[i]] ⊗ exp(scale · e_i)``, normalised, into ``out``, ``e_i ~ N(0, I_3)``.

    A standard normal 3-vector is a chi-3 radius times an independent uniform direction:
    the radius is interpolated in the inverse-CDF table ``(nodes, lookup)`` at
    ``uniforms[i, 0]``, the direction from ``uniforms[i, 1:3]`` (:func:`_uniform_axis`).
    The step's half angle ``h`` has ``sin h`` from :func:`_sin_small` and
    ``cos h = sqrt((1 - sin h)(1 + sin h))`` up to a quarter turn; the rare larger ones
    (a roughening scale of order one) take ``math.sin`` and ``math.cos`` in a last pass.
    ``work`` (n,) is scratch for the half angles, ``out`` (n, 4) must not be ``q``.
    """
    n = index.shape[0]
    h = work
    uf, of = uniforms.reshape(-1), out.reshape(-1)
    quarter = 0.25 * math.pi
    gather(q, index, out)  # a flat pass of its own: inside the lookups' loop it cost several times more
    large = 0
    for i in numba.prange(n):  # the table lookups
        h[i] = 0.5 * scale * _inverse_cdf(uf[3 * i], nodes, lookup)
        large += h[i] > quarter
    for i in numba.prange(n):  # SIMD code
        a1, a2, a3 = _uniform_axis(uf[3 * i + 1], uf[3 * i + 2])
        s = _sin_small(min(h[i], quarter))
        c = math.sqrt((1.0 - s) * (1.0 + s))
        p = _product(of[4 * i], of[4 * i + 1], of[4 * i + 2], of[4 * i + 3], c, s * a1, s * a2, s * a3)
        _store_unit(of, i, p[0], p[1], p[2], p[3])
    for i in range(n if large else 0):
        if h[i] > quarter:
            j = index[i]
            a1, a2, a3 = _uniform_axis(uf[3 * i + 1], uf[3 * i + 2])
            s = math.sin(h[i])
            p = _product(q[j, 0], q[j, 1], q[j, 2], q[j, 3], math.cos(h[i]), s * a1, s * a2, s * a3)
            _store_unit(of, i, p[0], p[1], p[2], p[3])


@numba.njit(cache=True, error_model="numpy")
def scatter(q, weights):
    """Weighted scatter matrix ``Σ_i w_i q_i q_iᵀ`` (4, 4), summed in particle order."""
    s00 = s01 = s02 = s03 = s11 = s12 = s13 = s22 = s23 = s33 = 0.0
    qf = q.reshape(-1)
    for i in range(q.shape[0]):
        a0, a1, a2, a3 = qf[4 * i], qf[4 * i + 1], qf[4 * i + 2], qf[4 * i + 3]
        w = weights[i]
        b0, b1, b2, b3 = w * a0, w * a1, w * a2, w * a3
        s00 += b0 * a0
        s01 += b0 * a1
        s02 += b0 * a2
        s03 += b0 * a3
        s11 += b1 * a1
        s12 += b1 * a2
        s13 += b1 * a3
        s22 += b2 * a2
        s23 += b2 * a3
        s33 += b3 * a3
    return np.array([[s00, s01, s02, s03], [s01, s11, s12, s13],
                     [s02, s12, s22, s23], [s03, s13, s23, s33]])
