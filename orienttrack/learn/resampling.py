"""Training data resampled to a uniform coverage of the rotations (the paper's section V-C).

The paper resamples its training data "to ensure a uniform coverage over SO(3)" on a grid
coarser than the distribution grid (about 26 degrees to the nearest bin centre). The coarse
grid only chooses which frames are trained on; the losses still sum over the full grid.
"""

from __future__ import annotations

import numpy as np

from ..grids import Grid
from .record import EstimatorInputs

__all__ = ["resample_uniform_coverage"]


def resample_uniform_coverage(record: EstimatorInputs, grid, n: int | None = None, seed: int = 0) -> EstimatorInputs:
    """Frames of ``record`` drawn so that every occupied cell of ``grid`` holds about as many.

    Each frame belongs to the cell of the grid vertex nearest its ground truth. Every
    occupied cell gets ``round(n / C)`` frames (``C`` occupied cells, at least one each): a
    seeded random order of its own frames, repeated as often as needed, so a cell with
    fewer frames than its share repeats them and a fuller cell keeps a random subset. Cells
    no frame falls in stay empty (nothing can be made up for them). For training data that
    are already uniform this changes little beyond the duplicates of the sparse cells.

    Parameters
    ----------
    record : EstimatorInputs
        Frames with ``truth``.
    grid : orienttrack.grids.Grid
        The coarse grid (the paper's is about 26 degrees: ``so3_grid(1)``).
    n : int, optional
        Target number of frames (default ``len(record)``); the result has
        ``C * round(n / C)`` frames (at least ``C``).
    seed : int
        Seed of the random orders.

    Returns
    -------
    EstimatorInputs
        The resampled frames, cell by cell in vertex order.
    """
    if not isinstance(record, EstimatorInputs):
        raise TypeError(f"record must be an EstimatorInputs, got {type(record).__name__}")
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be an orienttrack.grids.Grid, got {type(grid).__name__}")
    record.require("truth", who="resample_uniform_coverage")
    if len(record) == 0:
        raise ValueError("record must hold at least one frame")
    n = len(record) if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    cells = grid.nearest(record.truth, 1)[0][:, 0]
    occupied = np.unique(cells)
    share = max(1, int(round(int(n) / len(occupied))))
    rng = np.random.default_rng(int(seed))
    picks = []
    for c in occupied:
        members = np.flatnonzero(cells == c)
        order = rng.permutation(members)
        picks.append(np.resize(order, share))
    return record[np.concatenate(picks)]
