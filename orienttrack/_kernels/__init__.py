"""Compiled (numba) row kernels behind the numeric hot paths: the only place for speed tricks.

Each module holds the kernels of one concept. **Loading is lazy, by one rule:** a module that
calls a kernel imports its kernel module inside the calling function
(``from .._kernels import bingham_normaliser as kernels``), never at its top. The first call in a process
loads numba and that module (and compiles the kernel or loads it from the on-disk cache);
later calls pay a dictionary look-up (well under a microsecond). So ``import orienttrack``
loads neither numba nor any module of this package (tested in ``tests/test_package.py``),
and code that never needs a kernel never pays for numba. Every kernel is
``numba.njit(cache=True)``, and batches run the same per-row code as single calls, so no
result depends on batch size, call history or thread count. The public, validated facades live in the package modules (for example
:mod:`orienttrack.distributions.normalizer`); the kernels assume validated, contiguous float64
input.

numba's on-disk cache of a kernel is keyed on the file that defines it alone: a kernel that
calls one of another module (the moment fit calls the normaliser's row kernel) keeps its cached
machine code when only that other file changes. After editing a kernel module, delete the
``__pycache__/*.nbi`` and ``*.nbc`` files of this package (or set ``NUMBA_CACHE_DIR`` afresh).
"""
