"""Tests of orienttrack.experiments.figures: the report figures are written as PNG files."""

import numpy as np

from orienttrack.experiments import figures as F
from orienttrack.metrics import confidence_filtering

PNG = b"\x89PNG"


def test_grouped_bar_and_filtering_figures(tmp_path):
    p = F.grouped_bar_figure(["A", "B"], ["m1", "m2", "m3"], [[1.0, np.nan, -2.0], [0.5, 0.2, 0.1]],
                             tmp_path / "bars.png", "score", "title", reference=-2.29)
    assert p.read_bytes()[:4] == PNG
    rows = confidence_filtering(np.log([0.05, 0.5, 5.0]), {"angle_deg": [30.0, 20.0, 10.0]}, (None, 1.0, 10.0))
    q = F.filtering_figure({"method": rows}, tmp_path / "sub" / "filt.png", "filtering")
    assert q.read_bytes()[:4] == PNG
