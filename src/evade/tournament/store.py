"""The output folder on disk: the manifest (tournament.json) that a resume must match, the
episode log (episodes.csv, appended and fsynced as episodes finish) and its lock."""

from __future__ import annotations

import csv
import io
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path

from ..core.errors import EvadeError
from ..core.files import write_text
from .layout import EPISODES, FORMAT, KEY_COLUMNS, MANIFEST
from .plan import Plan

__all__ = ["EpisodeLog", "check_folder", "csv_line"]

# settings that must match for a resume (the manifest's other keys are informational)
_COMPARED = ("evaders", "pursuers", "scenarios", "seeds", "base_seed", "steps", "columns")


def csv_line(cells: Sequence[str]) -> str:
    """One CSV line (with its newline) of the cells."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def _describe_seeds(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ",".join(map(str, seeds[:8])) + (",..." if len(seeds) > 8 else "")


def _manifest_diff(saved: dict, now: dict) -> list[str]:
    diffs = []
    for key in _COMPARED:
        a, b = saved.get(key), now.get(key)
        if a == b:
            continue
        if key == "scenarios" and isinstance(a, list):
            names_a = [d.get("name") for d in a if isinstance(d, dict)]
            names_b = [d["name"] for d in b]
            if names_a == names_b:
                changed = [
                    d["name"]
                    for d, e in zip(b, a, strict=True)
                    if d.get("sha256") != e.get("sha256")
                ]
                diffs.append(f"scenario {', '.join(changed)} changed since the saved run")
            else:
                diffs.append(f"scenarios {','.join(map(str, names_a))} vs {','.join(names_b)}")
        elif key == "seeds" and isinstance(a, list):
            diffs.append(f"seeds {_describe_seeds(a)} vs {_describe_seeds(b)}")
        elif isinstance(a, list) and isinstance(b, list):
            diffs.append(f"{key} {','.join(map(str, a))} vs {','.join(map(str, b))}")
        else:
            diffs.append(f"{key} {json.dumps(a)} vs {json.dumps(b)}")
    return diffs


def check_folder(out: Path, manifest: dict) -> bool:
    """Refuse a folder that is not this tournament's; True if it holds a saved manifest."""
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise EvadeError(f"--out: {out} exists and is not a folder")
        mpath = out / MANIFEST
        if mpath.is_file():
            try:
                saved = json.loads(mpath.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise EvadeError(f"--out: cannot read {mpath}: {exc}") from None
            if not isinstance(saved, dict) or saved.get("format") != FORMAT:
                raise EvadeError(f"--out: {mpath} is not an evade tournament manifest")
            diffs = _manifest_diff(saved, manifest)
            if diffs:
                raise EvadeError(
                    f"--out: {out} holds a tournament with other settings "
                    f"({'; '.join(diffs)} — saved vs now); resume with the same settings or "
                    "choose another --out"
                )
            return True
        if any(out.iterdir()):
            raise EvadeError(
                f"--out: {out} exists and is not a tournament folder (no {MANIFEST}); "
                "choose another --out"
            )
    return False


class EpisodeLog:
    """Rows of the episodes done, by key; appends new ones to episodes.csv when there is one.

    The parent process is the only writer. Each row goes out in one write, then flush and
    fsync, so a crash leaves at most a torn last line, which opening the log cuts off.
    """

    def __init__(self, plan: Plan, out: Path | None):
        self.columns = plan.columns
        self.nkey = len(KEY_COLUMNS) + len(plan.params)
        self.wanted = {ep.key for ep in plan.episodes}
        self.done: dict[tuple[str, ...], list[str]] = {}
        self.file = None
        self.path = None
        if out is None:
            return
        manifest = plan.manifest()
        had = check_folder(out, manifest)
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / EPISODES
        f = open(self.path, "a+b")  # noqa: SIM115 - held open for the whole run
        self.file = f
        try:
            _lock(f, out)
            if not had:
                manifest["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
                write_text(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
            self._load(f)
        except BaseException:
            self.close()
            raise

    def _load(self, f) -> None:
        f.seek(0)
        data = f.read()
        header = csv_line(self.columns).encode("utf-8")
        if not data or not data.startswith(header):
            if data and b"\n" in data:
                first = data.split(b"\n", 1)[0].decode("utf-8", "replace")
                raise EvadeError(
                    f"{self.path}: header {first!r} does not match this tournament's columns "
                    f"{','.join(self.columns)}"
                )
            # empty, or a header torn by a crash: start over
            f.truncate(0)
            self._append(header)
            return
        good = len(header)
        lines = data[good:].split(b"\n")
        tail = lines.pop()  # after the last newline: empty, or a torn row
        torn = bool(tail)
        for n, raw in enumerate(lines):
            try:
                cells = next(csv.reader([raw.decode("utf-8")]))
            except (UnicodeDecodeError, StopIteration, csv.Error):
                cells = []
            last = n == len(lines) - 1
            if len(cells) != len(self.columns):
                if last and not torn:
                    torn = True  # a last line with a wrong field count: torn too
                    break
                raise EvadeError(
                    f"{self.path}: line {n + 2} has {len(cells)} fields, expected "
                    f"{len(self.columns)}; the file was changed by hand?"
                )
            key = tuple(cells[: self.nkey])
            if key not in self.wanted:
                raise EvadeError(
                    f"{self.path}: line {n + 2} ({', '.join(key)}) is not an episode of this "
                    "tournament"
                )
            self.done.setdefault(key, cells)
            good += len(raw) + 1
        if torn or good != len(data):
            f.truncate(good)
            os.fsync(f.fileno())

    def add(self, row: list[str]) -> bool:
        """Record a finished episode; False (and nothing written) if its key is done."""
        key = tuple(row[: self.nkey])
        if key in self.done:
            return False
        if len(row) != len(self.columns):
            raise EvadeError(f"internal: a row of {len(row)} cells, expected {len(self.columns)}")
        self.done[key] = row
        if self.file is not None:
            self._append(csv_line(row).encode("utf-8"))
        return True

    def _append(self, data: bytes) -> None:
        self.file.write(data)
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


def _lock(f, out: Path) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise EvadeError(f"--out: another evade tournament is writing to {out}") from None
