"""Faults in a cluster: a Dask worker process killed (SIGKILL) in the middle of a tournament.

The tournament still finishes, and its rows are those of a serial run (the seeds decide
every row). The kill comes from the progress callback as the third row arrives, so it lands
while most episodes are still to run however fast they are.
"""

import os
import signal
from pathlib import Path

import pytest

import evade
from evade.tournament import EPISODES
from evade.tournament import progress as progress_module
from evade.tournament import run as run_module

distributed = pytest.importorskip("distributed")

SCENE = """
name = "fault-ring"
description = "three pure-pursuit pursuers on a ring of random phase, short episodes"
[world]
boundary = { rectangle = [[0, 0], [8, 8]] }
obstacles = [ { circle = { center = [1.5, 1.5], radius = 0.6 } } ]
[field]
cells = 24
[evader]
policy = "flee"
start = [4, 4]
[pursuers]
policy = "pure-pursuit"
ring = { count = 3, radius = 1.5 }
speed = 1.5
radius = 0.6
[sim]
steps = 25
[starts]
mode = "ring"
"""
EVADERS = "flee,random-walk"
SEEDS = 12  # 2 evaders x 12 seeds: 24 episodes
TOTAL = 24
KILL_AT = 3  # rows done when the worker is killed


def _rows(folder: Path) -> list[str]:
    """episodes.csv's rows without the timing column, sorted (the executors finish them in
    different orders)."""
    lines = (folder / EPISODES).read_text().splitlines()
    assert lines[0].endswith(",seconds")
    return sorted(line.rsplit(",", 1)[0] for line in lines[1:])


def _worker_pids(address: str) -> dict[int, str]:
    """The process id of each of the cluster's workers, and its address (a short-lived client
    of our own, closed before the tournament opens its own)."""
    with distributed.Client(address, timeout="20s") as client:
        return {pid: worker for worker, pid in client.run(os.getpid).items()}


@pytest.mark.timeout(180)  # a cluster that hangs fails here, not the whole suite
def test_a_worker_killed_mid_run_leaves_the_rows_of_a_serial_run(tmp_path, monkeypatch):
    scene = tmp_path / "fault-ring.toml"
    scene.write_text(SCENE)
    run = dict(scenarios=[str(scene)], evaders=EVADERS, pursuers="pure-pursuit", seeds=SEEDS)
    serial = evade.tournament(**run, out=tmp_path / "serial", workers=0, plots=False)
    want = _rows(tmp_path / "serial")
    assert len(want) == len(set(want)) == TOTAL and serial.info["ran"] == TOTAL

    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        before = _worker_pids(address)
        assert len(before) == 2 and os.getpid() not in before
        victim = min(before)
        killed_at, held = [], []

        class KillingProgress(progress_module.Progress):
            """The progress callback of the tournament, killing a worker at row KILL_AT."""

            def update(self):
                super().update()
                if self.done == KILL_AT:
                    # what the victim holds: episodes running, or finished and not yet
                    # gathered (while episodes remain, the scheduler keeps it busy)
                    ws = cluster.scheduler.workers[before[victim]]
                    held.append(len(ws.processing) + len(ws.has_what))
                    os.kill(victim, signal.SIGKILL)
                    killed_at.append(self.done)

        monkeypatch.setattr(run_module, "Progress", KillingProgress)
        table = evade.tournament(**run, out=tmp_path / "dask", dask=address, plots=False)
        after = _worker_pids(address)

    # the kill happened with rows still to come, and took episodes with it
    assert killed_at == [KILL_AT] and KILL_AT < TOTAL
    assert held[0] >= 1
    assert victim not in after  # killed (its nanny starts a new worker in its place)
    assert table.info["executor"] == "dask" and table.info["ran"] == TOTAL
    got = _rows(tmp_path / "dask")
    assert len(got) == len(set(got)) == TOTAL  # every episode once: none lost, none twice
    assert got == want  # the same rows as the serial run
    assert list(table) == list(serial)  # and the same summary
