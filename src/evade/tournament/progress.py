"""The progress line of a tournament on stderr, drawn by tqdm."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

__all__ = ["Progress"]

_DESC = "tournament"
_UNIT = " episodes"
_HEAD = "{desc}: {n_fmt}/{total_fmt} episodes ({percentage:.0f}%){postfix}"
# on a terminal: tqdm's bar, redrawn in place
_BAR = (
    "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} episodes{postfix}, {rate_noinv_fmt}, "
    "ETA {remaining}"
)


def _clock() -> float:
    return time.perf_counter()


class Progress:
    """``tournament: 120/1080 episodes (11%), 2.31 episodes/s, ETA 06:55`` on stderr.

    On a terminal a tqdm bar, redrawn in place (at most 5 times a second); elsewhere (a log
    file, a pipe) a plain line per 10 % and a final one with the whole run's rate and time.
    Episodes resumed from an earlier run count as done, not in the rate or the ETA.

    Parameters
    ----------
    total : int
        Every episode of the tournament.
    resumed : int
        Those already done before this run.
    enabled : bool
        False: nothing is written.
    stream : file, optional
        Where to write (default: stderr).
    """

    def __init__(self, total: int, resumed: int, enabled: bool, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.resumed = resumed
        self.done = 0
        self.t0 = _clock()
        self.last_decile = -1
        self.closed = False
        self.bar = None
        if self.tty:
            self.bar = tqdm(
                total=total,
                initial=resumed,
                desc=_DESC,
                unit=_UNIT,
                file=self.stream,
                mininterval=0.2,
                smoothing=0,  # the average rate since the start, as in the plain lines
                dynamic_ncols=True,
                bar_format=_BAR,
                postfix=self._postfix(),
            )

    def _postfix(self) -> str | None:
        return f"{self.resumed} resumed" if self.resumed else None

    def line(self) -> str:
        """The plain progress line now: done/total, rate, and the ETA (or, when every episode
        is done, the time this run took)."""
        n = self.resumed + self.done
        left = self.total - n
        form = _HEAD
        if self.done:
            form += ", {rate_noinv_fmt}"
            form += ", ETA {remaining}" if left > 0 else ", {elapsed} in all"
        text = tqdm.format_meter(
            n,
            max(self.total, 1),
            _clock() - self.t0,
            prefix=_DESC,
            unit=_UNIT,
            initial=self.resumed,
            bar_format=form,
            postfix=self._postfix(),
        )
        return " ".join(text.split())

    def update(self) -> None:
        """One more episode done."""
        self.done += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update()
            return
        decile = 10 * (self.resumed + self.done) // max(self.total, 1)
        if decile != self.last_decile and decile < 10:
            self.last_decile = decile
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        """The final line (once)."""
        if not self.enabled or self.closed:
            return
        self.closed = True
        if self.bar is not None:
            self.bar.close()
        else:
            print(self.line(), file=self.stream, flush=True)

    def abort(self) -> None:
        """End the bar's line where a run stops early (an interrupt, an error), so what is
        printed next starts on a line of its own; no final line. Nothing once closed."""
        if not self.enabled or self.closed:
            return
        self.closed = True
        if self.bar is not None:
            self.bar.close()
