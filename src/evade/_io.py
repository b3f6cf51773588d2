"""Writing results: metrics.json, trajectory.csv and comparison tables.

Every file is written to a temporary name in the same folder and renamed into place, so an
interrupted run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "atomic_path",
    "current_umask",
    "format_table",
    "jsonable",
    "write_metrics",
    "write_table",
    "write_text",
    "write_trajectory_csv",
]


def current_umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    The temporary name keeps the suffix, so writers that pick a format from it (matplotlib,
    Pillow) still work. On error the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent
    )
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with contextlib.suppress(OSError):
            os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp makes 0600; honour the umask
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")
    return path


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: arrays to lists, non-finite floats to ``None``."""
    from ._config import Scenario

    if isinstance(value, Scenario):
        from ._scenario import scenario_to_dict

        return jsonable(scenario_to_dict(value))
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [jsonable(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    return str(value)


def write_metrics(path, metrics: Mapping[str, Any]) -> Path:
    """Write a metrics dict as indented JSON (NaN and infinities become ``null``)."""
    text = json.dumps(jsonable(dict(metrics)), indent=2, allow_nan=False)
    return write_text(path, text + "\n")


def _fmt(x: float) -> str:
    x = float(x)
    return "nan" if x != x else format(x, ".10g")


def trajectory_columns(n_pursuers: int) -> list[str]:
    """Column names of ``trajectory.csv`` for ``n_pursuers`` pursuers."""
    cols = ["step", "t", "evader_x", "evader_y"]
    for i in range(n_pursuers):
        cols += [f"p{i}_x", f"p{i}_y"]
    return [*cols, "dm", "eq_x", "eq_y"]


def write_trajectory_csv(path, result) -> Path:
    """One row per recorded step: step, t, evader_x, evader_y, p0_x, p0_y, ..., dm, eq_x, eq_y.

    ``eq_x``/``eq_y`` (the field's equilibrium) are ``nan`` when the evader uses no field.
    """
    times = np.asarray(result.times, dtype=float)
    E = np.asarray(result.evader, dtype=float).reshape(len(times), 2)
    P = np.asarray(result.pursuers, dtype=float).reshape(len(times), -1, 2)
    dm = np.asarray(result.dm, dtype=float)
    eq = result.equilibrium
    Q = np.full((len(times), 2), np.nan) if eq is None else np.asarray(eq, dtype=float)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(trajectory_columns(P.shape[1]))
    for k in range(len(times)):
        row = [str(k), _fmt(times[k]), _fmt(E[k, 0]), _fmt(E[k, 1])]
        row += [_fmt(v) for v in P[k].ravel()]
        row += [_fmt(dm[k]), _fmt(Q[k, 0]), _fmt(Q[k, 1])]
        w.writerow(row)
    return write_text(path, buf.getvalue())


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
