"""A per-frame orientation likelihood from rendered templates (shared by the examples).

Each frame is compared with clean renders of the object at every vertex of a rotation grid;
the likelihood of vertex ``i`` is ``exp(-d_i / tau)`` with ``d_i`` the mean squared pixel
difference between the frame and template ``i``. The result is a
:class:`~orienttrack.distributions.histogram.GridHistogram` per frame: multimodal where the
view is ambiguous (a mug whose handle is hidden, a symmetric block), flat where the object
is occluded. The temperature ``tau`` is chosen on held-out frames with known orientation,
by maximum log-likelihood of the truth.

This is a stand-in for a learned per-frame estimator (``orienttrack.learn``): it needs no
training and runs in seconds, which keeps the examples short.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from orienttrack.data import render_grid
from orienttrack.distributions.histogram import GridHistogram
from orienttrack.grids import so3_grid

FAST = os.environ.get("ORIENTTRACK_FAST") == "1"


def output_dir() -> Path:
    """Where the examples write their figures (``$ORIENTTRACK_OUTPUT`` or ``out/examples``)."""
    path = Path(os.environ.get("ORIENTTRACK_OUTPUT", "out/examples"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def _flatten(images) -> np.ndarray:
    x = np.asarray(images, dtype=np.float32) / 255.0
    return x.reshape(len(x), -1)


class TemplateMatcher:
    """Template-matching likelihood over the vertices of ``so3_grid(level)``.

    Parameters
    ----------
    obj : str
        Object name (see ``orienttrack.data.object_names()``).
    level : int
        Grid level of the templates (2: 3,240 rotations, about 8 degrees apart).
    size : int
        Image side in pixels; must match the frames.
    """

    def __init__(self, obj: str, level: int = 2, size: int = 32):
        self.grid = so3_grid(level)
        renders = render_grid(obj, level=level, size=size, progress=False)
        if not np.allclose(np.abs(np.sum(renders.quaternions * self.grid.vertices, axis=1)), 1.0):
            raise RuntimeError("templates are not in grid order")
        self._templates = _flatten(renders.images)
        self._sq = np.sum(self._templates**2, axis=1)
        self.temperature = 1e-3

    def distances(self, frames) -> np.ndarray:
        """Mean squared pixel differences, shape (T, N), frame t against template i."""
        f = _flatten(frames)
        d = np.sum(f**2, axis=1)[:, None] + self._sq[None] - 2.0 * f @ self._templates.T
        return np.maximum(d, 0.0) / f.shape[1]

    def likelihoods(self, frames, temperature: float | None = None) -> list:
        """One GridHistogram likelihood per frame (density over the object-to-camera rotation)."""
        tau = self.temperature if temperature is None else temperature
        d = self.distances(frames)
        return [GridHistogram(self.grid, np.exp(-(row - row.min()) / tau)) for row in d]

    def calibrate(self, frames, truth, candidates=(2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)) -> float:
        """Set :attr:`temperature` to the candidate maximising the mean log-likelihood of ``truth``."""
        scores = []
        for tau in candidates:
            ms = self.likelihoods(frames, tau)
            scores.append(np.mean([m.log_prob(q) for m, q in zip(ms, truth)]))
        self.temperature = float(candidates[int(np.argmax(scores))])
        return self.temperature
