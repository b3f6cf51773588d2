"""Tables of rows with a fixed column order: the episodes and the summary of a tournament."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from ..core.tables import format_table, write_table

__all__ = ["Table", "TournamentTable"]


class Table(Sequence):
    """Rows (dicts) with a fixed column order; ``str(table)`` is a Markdown table.

    Examples
    --------
    >>> from evade import Table
    >>> t = Table(["name", "score"], [{"name": "a", "score": 1}, {"name": "b", "score": 2}])
    >>> len(t), t[1]["name"], t.column("score")
    (2, 'b', [1, 2])
    >>> print(t)
    | name | score |
    |------|-------|
    | a    | 1     |
    | b    | 2     |
    >>> t.to_csv("scores.csv").read_text().splitlines()
    ['name,score', 'a,1', 'b,2']
    """

    def __init__(self, columns: Sequence[str], rows: Iterable[dict]):
        self.columns = tuple(columns)
        self.rows = [dict(r) for r in rows]

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, i):
        return self.rows[i]

    def column(self, name: str) -> list:
        """The values of one column."""
        if name not in self.columns:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.columns)})")
        return [r.get(name) for r in self.rows]

    def to_markdown(self) -> str:
        return format_table(self.rows, self.columns)

    def to_csv(self, path) -> Path:
        """Write the table as CSV (atomically)."""
        return write_table(Path(path), self.rows, self.columns)

    def to_pandas(self):  # pragma: no cover - pandas is not a dependency
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(self.columns))

    def __str__(self) -> str:
        return self.to_markdown()

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {len(self.rows)} rows x {len(self.columns)} columns>"


class TournamentTable(Table):
    """The summary table of a tournament, one row per (scenario, evader, pursuers[, sweep]).

    Attributes
    ----------
    episodes : Table
        Every episode's row (values parsed: bools, floats, ints), in plan order.
    out : Path or None
        The output folder.
    info : dict
        ``ran`` (episodes run now), ``resumed`` (found done), ``executor``, ``workers``,
        ``wall_s`` (time spent running episodes) and ``episode_s`` (the sum of their own
        ``seconds``).

    Examples
    --------
    >>> from evade import load_scenario, tournament
    >>> s = load_scenario("open-square").with_(field=dict(cells=32), pursuers=dict(radius=0.5))
    >>> table = tournament([s], "flee", "pure-pursuit", seeds=2, steps=5, workers=0)
    >>> table.column("episodes"), len(table.episodes), table.episodes.column("seed")
    ([2], 2, [0, 1])
    >>> table.out is None, table.info["ran"]
    (True, 2)
    """

    def __init__(self, columns, rows, *, episodes: Table, out: Path | None, info: dict):
        super().__init__(columns, rows)
        self.episodes = episodes
        self.out = out
        self.info = dict(info)
