"""Compiled (numba) row kernels behind the numeric hot paths: the only place for speed tricks.

Each module holds the kernels of one concept and is imported by the modules that use it, never
by ``import orienttrack`` itself. Every kernel is ``numba.njit(cache=True)``: the first use in a
process compiles it (or loads it from the on-disk cache beside the source), and batches run the
same per-row code as single calls, so no result depends on batch size, call history or thread
count. The public, validated facades live in the package modules (for example
:mod:`orienttrack.distributions.normalizer`); the kernels assume validated, contiguous float64
input.
"""
