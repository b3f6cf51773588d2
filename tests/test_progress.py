"""The tournament's progress line: plain lines in a log, a tqdm bar on a terminal; the rate and
ETA count only the episodes run now."""

import io
import re

import pytest

from evade.tournament import progress as progress_module
from evade.tournament.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    """A clock the test moves by hand."""
    now = [100.0]
    monkeypatch.setattr(progress_module, "_clock", lambda: now[0])
    return now


def test_a_log_gets_a_line_per_tenth_and_a_final_one(clock):
    # the first episode, then the first to reach each tenth, then the end
    out = io.StringIO()
    bar = Progress(20, 0, True, out)
    for _ in range(20):
        clock[0] += 0.5  # two episodes a second
        bar.update()
    bar.close()
    bar.close()  # once only
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()
    assert [int(ln.split()[1].split("/")[0]) for ln in lines] == [1, 2, *range(4, 21, 2)]
    assert lines[0] == "tournament: 1/20 episodes (5%), 2.00 episodes/s, ETA 00:09"
    assert lines[5] == "tournament: 10/20 episodes (50%), 2.00 episodes/s, ETA 00:05"
    assert lines[-1] == "tournament: 20/20 episodes (100%), 2.00 episodes/s, 00:10 in all"


def test_resumed_episodes_count_as_done_but_not_in_the_rate(clock):
    out = io.StringIO()
    bar = Progress(10, 6, True, out)
    for _ in range(2):
        clock[0] += 4.0  # one episode every 4 s: 2 left, 8 s to go
        bar.update()
    assert bar.line() == "tournament: 8/10 episodes (80%), 6 resumed, 0.25 episodes/s, ETA 00:08"
    assert out.getvalue().splitlines() == [
        "tournament: 7/10 episodes (70%), 6 resumed, 0.25 episodes/s, ETA 00:12",
        "tournament: 8/10 episodes (80%), 6 resumed, 0.25 episodes/s, ETA 00:08",
    ]
    # all resumed, nothing run: no rate to show
    out = io.StringIO()
    Progress(5, 5, True, out).close()
    assert out.getvalue() == "tournament: 5/5 episodes (100%), 5 resumed\n"


def test_a_terminal_gets_a_bar_redrawn_in_place():
    out = Terminal()
    bar = Progress(8, 2, True, out)
    for _ in range(6):
        bar.update()
    bar.close()
    text = out.getvalue()
    frames = [f for f in text.split("\r") if f.strip()]
    assert len(frames) >= 2 and text.endswith("\n") and text.count("\n") == 1
    assert frames[0].startswith("tournament:  25%|") and "2/8 episodes, 2 resumed" in frames[0]
    last = frames[-1].strip()
    assert re.fullmatch(
        r"tournament: 100%\|\S+\| 8/8 episodes, 2 resumed, [\d.]+ episodes/s, ETA 00:00", last
    ), last


def test_disabled_writes_nothing():
    for out in (io.StringIO(), Terminal()):
        bar = Progress(4, 1, False, out)
        for _ in range(3):
            bar.update()
        bar.close()
        assert out.getvalue() == "" and bar.done == 3


def test_an_aborted_bar_ends_its_line_and_a_log_gets_no_final_line(clock):
    out = Terminal()
    bar = Progress(8, 0, True, out)
    bar.update()
    bar.abort()  # an interrupt: what is printed next starts on a line of its own
    assert out.getvalue().endswith("\n") and "1/8 episodes" in out.getvalue()
    bar.abort()
    bar.close()  # nothing more once ended
    assert out.getvalue().count("\n") == 1
    log = io.StringIO()
    plain = Progress(8, 0, True, log)
    plain.update()
    before = log.getvalue()
    plain.abort()
    assert log.getvalue() == before  # no "in all" line for a run that stopped early
