"""Do two runs give the same results? Compares output folders, timing columns ignored.

    python benchmarks/compare_runs.py compare OLD NEW      # two `evade compare` (or run) folders
    python benchmarks/compare_runs.py tournament OLD NEW   # two `evade tournament` folders

For ``compare``: every evader's ``trajectory.csv`` and ``scenario.toml`` byte for byte, its
``metrics.json`` value for value, and ``summary.csv`` without ``wall_s``. For ``tournament``:
``episodes.csv`` as a set of rows without ``seconds`` (episodes finish in any order) and
``summary.csv`` byte for byte. Prints one line per file and exits 1 on any difference.
Used to show that a pure restructuring changes nothing (see docs/architecture.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

TIMING = ("wall_s", "seconds")


def _rows(path: Path) -> list[tuple]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [tuple((k, v) for k, v in r.items() if k not in TIMING) for r in rows]


def _same(a: Path, b: Path, how: str) -> bool:
    if how == "bytes":
        return a.read_bytes() == b.read_bytes()
    if how == "json":
        return json.loads(a.read_text()) == json.loads(b.read_text())
    if how == "rows":
        return _rows(a) == _rows(b)
    return sorted(_rows(a)) == sorted(_rows(b))  # "row set"


def _checks(kind: str, old: Path) -> list[tuple[str, str]]:
    if kind == "tournament":
        return [("episodes.csv", "row set"), ("summary.csv", "bytes")]
    out = []
    runs = sorted(p.name for p in old.iterdir() if (p / "metrics.json").is_file())
    if (old / "metrics.json").is_file():  # an `evade run` folder
        runs = ["."]
    for r in runs:
        out += [
            (f"{r}/trajectory.csv", "bytes"),
            (f"{r}/scenario.toml", "bytes"),
            (f"{r}/metrics.json", "json"),
        ]
    if (old / "summary.csv").is_file():
        out.append(("summary.csv", "rows"))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("kind", choices=("compare", "tournament"))
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    args = p.parse_args(argv)
    bad = 0
    checks = _checks(args.kind, args.old)
    if not checks:
        print(f"{args.old}: no run outputs found", file=sys.stderr)
        return 2
    for name, how in checks:
        a, b = args.old / name, args.new / name
        if not b.is_file():
            print(f"{name}: missing in {args.new}")
            bad += 1
            continue
        same = _same(a, b, how)
        bad += not same
        print(f"{name}: {'identical' if same else 'DIFFERENT'} ({how})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
