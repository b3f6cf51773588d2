"""The progress line of a tournament on stderr."""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress"]


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """``tournament: 120/1080 episodes (11%), 2.31/s, ETA 6m55s`` on stderr.

    Redrawn in place (at most 5 times a second) when stderr is a terminal; otherwise one line
    per 10 % and a final one.
    """

    def __init__(self, total: int, resumed: int, enabled: bool, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.resumed = resumed
        self.done = 0
        self.t0 = time.perf_counter()
        self.last_draw = 0.0
        self.last_decile = -1

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = self.total - self.resumed - self.done
        eta = left / rate if rate > 0 else float("inf")
        n = self.resumed + self.done
        pct = 100 * n // max(self.total, 1)
        extra = f", {self.resumed} resumed" if self.resumed else ""
        return (
            f"tournament: {n}/{self.total} episodes ({pct}%){extra}, {rate:.2f}/s, "
            f"ETA {_duration(eta) if left else '0s'}"
        )

    def update(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty:
            if now - self.last_draw >= 0.2 or self.resumed + self.done == self.total:
                self.last_draw = now
                print(f"\r\033[K{self.line()}", end="", file=self.stream, flush=True)
        else:
            decile = 10 * (self.resumed + self.done) // max(self.total, 1)
            if decile != self.last_decile and decile < 10:
                self.last_decile = decile
                print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            print(f"\r\033[K{self.line()}", file=self.stream, flush=True)
        else:
            print(self.line(), file=self.stream, flush=True)
