"""Tables of rows (dicts): Markdown for people, CSV at full precision."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .files import write_text

__all__ = ["format_table", "write_table"]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        x = float(value)
        return "" if x != x else format(x, ".4g")
    return str(value)


def _columns(rows: Sequence[Mapping[str, Any]], columns) -> list[str]:
    if columns is not None:
        return list(columns)
    out: dict[str, None] = {}
    for r in rows:
        out.update(dict.fromkeys(r))
    return list(out)


def format_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    """A Markdown (GitHub pipe) table of ``rows``; numbers to 4 significant digits."""
    cols = _columns(rows, columns)
    cells = [[_cell(r.get(c)) for c in cols] for r in rows]
    widths = [max([len(c), *(len(row[j]) for row in cells)]) for j, c in enumerate(cols)]

    def line(items):
        return "| " + " | ".join(s.ljust(w) for s, w in zip(items, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(cols), sep, *(line(r) for r in cells)]) + "\n"


def write_table(path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None):
    """Write ``rows`` (dicts) as ``.csv`` (full precision) or ``.md`` (by the suffix)."""
    path = Path(path)
    cols = _columns(rows, columns)
    if path.suffix == ".csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            out = []
            for c in cols:
                v = r.get(c)
                if isinstance(v, float | np.floating):
                    out.append("" if v != v else format(float(v), ".10g"))
                elif isinstance(v, bool | np.bool_):
                    out.append("true" if v else "false")
                else:
                    out.append("" if v is None else str(v))
            w.writerow(out)
        return write_text(path, buf.getvalue())
    if path.suffix == ".md":
        return write_text(path, format_table(rows, cols))
    raise ValueError(f"write_table: unknown table format {path.suffix!r} (use .csv or .md)")
