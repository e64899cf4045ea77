"""Writing experiment reports: markdown tables laid out like the paper's, and a JSON of every number.

A :class:`Report` collects sections (headings, paragraphs, tables, figures) and writes
``report.md`` and ``results.json`` into its folder. Tables are built by
:func:`markdown_table` (plain cells) or :func:`score_table` (a matrix of scores with the best
entry of each row in bold and the second best in italics, as in the paper's tables).

Numbers in ``results.json`` are plain JSON: numpy scalars and arrays become floats and
lists, NaN and infinities become ``null``.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["markdown_table", "score_table", "to_jsonable", "write_json", "Report"]


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, bool):
        v = float(value)
        if math.isnan(v):
            return "-"
        if isinstance(value, (numbers.Integral, np.integer)):
            return str(int(value))
        return fmt.format(v)
    return str(value)


def markdown_table(headers, rows, fmt: str = "{:.2f}") -> str:
    """A GitHub-flavoured markdown table.

    Parameters
    ----------
    headers : sequence of str
        Column headers.
    rows : sequence of sequences
        Cells: strings as they are, integers as integers, other reals with ``fmt``,
        ``None`` and NaN as ``-``.
    fmt : str
        Format of real numbers.

    Returns
    -------
    str
        The table, one line per row, ending with a newline.

    Raises
    ------
    ValueError
        If a row has a different number of cells than ``headers``.
    """
    headers = [str(h) for h in headers]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != len(headers):
            raise ValueError(f"rows[{i}] has {len(row)} cells, expected {len(headers)}")
        lines.append("| " + " | ".join(_cell(c, fmt) for c in row) + " |")
    return "\n".join(lines) + "\n"


def score_table(row_labels, col_labels, values, *, fmt: str = "{:.2f}", best: str | None = "max",
                corner: str = "", errors=None) -> str:
    """A matrix of scores as markdown, best per row in **bold**, second best in *italics*.

    Parameters
    ----------
    row_labels : sequence of str, length R
    col_labels : sequence of str, length C
    values : array_like of shape (R, C)
        Scores; NaN marks a missing entry (printed ``-``, never ranked).
    fmt : str
        Number format.
    best : {"max", "min", None}
        Which end of a row is best; ``None`` marks nothing.
    corner : str
        Header of the label column.
    errors : array_like of shape (R, C), optional
        Standard errors printed after each score as ``± e`` (NaN: none); ranking uses the
        scores only.

    Returns
    -------
    str
    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (len(row_labels), len(col_labels)):
        raise ValueError(f"values must have shape ({len(row_labels)}, {len(col_labels)}), got {v.shape}")
    err = None if errors is None else np.asarray(errors, dtype=np.float64)
    if err is not None and err.shape != v.shape:
        raise ValueError(f"errors must have shape {v.shape}, got {err.shape}")
    if best not in ("max", "min", None):
        raise ValueError(f"best must be 'max', 'min' or None, got {best!r}")
    rows = []
    for i, (label, r) in enumerate(zip(row_labels, v)):
        cells = [_cell(x, fmt) for x in r]
        if err is not None:
            cells = [c if not (np.isfinite(e) and np.isfinite(x)) else f"{c} ± {_cell(e, fmt)}"
                     for c, x, e in zip(cells, r, err[i])]
        finite = np.nonzero(np.isfinite(r))[0]
        if best is not None and finite.size:
            key = -r[finite] if best == "max" else r[finite]
            order = finite[np.argsort(key, kind="stable")]
            top = r[order[0]]
            for j in finite:
                if r[j] == top:
                    cells[j] = f"**{cells[j]}**"
            rest = [j for j in order if r[j] != top]
            if rest:
                second = r[rest[0]]
                for j in rest:
                    if r[j] == second:
                        cells[j] = f"*{cells[j]}*"
        rows.append([str(label)] + cells)
    return markdown_table([corner] + [str(c) for c in col_labels], rows, fmt=fmt)


def to_jsonable(obj):
    """``obj`` with numpy types, tuples, paths and dataclass-like ``as_dict`` objects made JSON-safe.

    NaN and infinities become ``None``; dict keys become strings.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (numbers.Integral, np.integer)) and not isinstance(obj, bool):
        return int(obj)
    if isinstance(obj, (numbers.Real, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if hasattr(obj, "as_dict"):
        return to_jsonable(obj.as_dict())
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def write_json(path, obj) -> Path:
    """Write ``to_jsonable(obj)`` to ``path`` (indented, UTF-8) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


@dataclass
class Report:
    """A markdown report with a JSON of its numbers, written to one folder.

    Parameters
    ----------
    folder : path
        Output folder (created on :meth:`write`). Figures are saved by the caller into
        ``folder / "figures"`` (:attr:`figure_dir`) and referenced by :meth:`figure`.
    title : str

    Attributes
    ----------
    results : dict
        Every number of the report, written to ``results.json``.
    """

    folder: Path
    title: str
    results: dict = field(default_factory=dict)
    _parts: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        self.folder = Path(self.folder)

    @property
    def figure_dir(self) -> Path:
        """``folder / "figures"``, created on access."""
        d = self.folder / "figures"
        d.mkdir(parents=True, exist_ok=True)
        return d

    def heading(self, text: str, level: int = 2) -> None:
        """Add a ``#``-heading of ``level`` (2 = section)."""
        if not isinstance(level, int) or not 1 <= level <= 6:
            raise ValueError(f"level must be an integer in 1..6, got {level!r}")
        self._parts.append("#" * level + " " + text + "\n")

    def text(self, text: str) -> None:
        """Add a paragraph of markdown."""
        self._parts.append(text.rstrip() + "\n")

    def table(self, table: str, caption: str | None = None) -> None:
        """Add a markdown table (from :func:`markdown_table` / :func:`score_table`)."""
        self._parts.append(table if caption is None else f"{table}\n*{caption}*\n")

    def figure(self, path, caption: str) -> None:
        """Reference a figure file (inside :attr:`folder`) with a caption."""
        rel = Path(path)
        try:
            rel = rel.resolve().relative_to(self.folder.resolve())
        except ValueError:
            pass
        self._parts.append(f"![{caption}]({rel.as_posix()})\n\n*{caption}*\n")

    def markdown(self) -> str:
        """The whole report as markdown."""
        return "# " + self.title + "\n\n" + "\n".join(self._parts)

    def write(self) -> Path:
        """Write ``report.md`` and ``results.json``; return the path of ``report.md``."""
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json(self.folder / "results.json", self.results)
        path = self.folder / "report.md"
        path.write_text(self.markdown(), encoding="utf-8")
        return path
