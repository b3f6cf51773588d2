"""Tournaments: start sampling and sweeps, identical rows on every executor, resume after an
interrupt or a crash, a killed Dask worker, summaries, and refusal of a mismatched resume."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import evade
from evade import EvadeError, cli, load_scenario
from evade.scenarios import (
    apply_sweep,
    builtin_scenarios,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    sweep_points,
)
from evade.tournament import (
    EPISODES,
    MANIFEST,
    Episode,
    episode_scenario,
    load_suite,
    plan_tournament,
    sample_starts,
)
from evade.tournament.stats import kaplan_meier, wilson_interval

RING = """
name = "tiny-ring"
description = "four fast pure-pursuit pursuers on a ring of random phase"
[world]
boundary = { rectangle = [[0, 0], [10, 10]] }
obstacles = [ { circle = { center = [2, 2], radius = 1 } } ]
[field]
cells = 32
[evader]
policy = "flee"
start = [5, 5]
[pursuers]
policy = "pure-pursuit"
ring = { count = 4, radius = 1.5 }
speed = 1.5
radius = 0.5
[sim]
steps = 40
[starts]
mode = "ring"
"""

UNIFORM = """
name = "tiny-uniform"
description = "uniform random starts in a small room, one or two pursuers"
[world]
boundary = { rectangle = [[0, 0], [6, 6]] }
obstacles = [ { rectangle = [[2.5, 2.5], [3.5, 3.5]] } ]
[field]
cells = 32
[evader]
policy = "flee"
start = [1, 1]
[pursuers]
policy = "pure-pursuit"
starts = [[5, 5]]
speed = 1.5
radius = 0.3
[sim]
steps = 40
[starts]
mode = "uniform"
min_separation = 1.5
[sweep]
"pursuers.count" = [1, 2]
"""

EVADERS = "flee,random-walk,poisson"
PURSUERS = "pure-pursuit,surround-block"
SMALL_SEEDS = 2  # 36 episodes
LONG_SEEDS = 12  # 216 episodes


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("scenarios")
    (d / "tiny-ring.toml").write_text(RING)
    (d / "tiny-uniform.toml").write_text(UNIFORM)
    return [str(d / "tiny-ring.toml"), str(d / "tiny-uniform.toml")]


def settings(files, seeds):
    return dict(scenarios=files, evaders=EVADERS, pursuers=PURSUERS, seeds=seeds)


def cli_args(files, seeds, out, *extra):
    return [
        "tournament",
        "--scenarios",
        ",".join(files),
        "--evaders",
        EVADERS,
        "--pursuers",
        PURSUERS,
        "--seeds",
        str(seeds),
        "--out",
        str(out),
        *extra,
    ]


def read_rows(path):
    """(header, rows without the seconds column, sorted), and the episode keys."""
    lines = Path(path).read_text().splitlines()
    header = lines[0]
    body = [ln.rsplit(",", 1)[0] for ln in lines[1:]]
    nkey = header.split(",").index("captured")
    keys = [tuple(next(csv.reader([ln]))[:nkey]) for ln in lines[1:]]
    return header, sorted(body), keys


@pytest.fixture(scope="module")
def reference(files, tmp_path_factory):
    """Uninterrupted in-process runs of the small and the long tournament."""
    out = {}
    for seeds in (SMALL_SEEDS, LONG_SEEDS):
        d = tmp_path_factory.mktemp(f"ref{seeds}") / "t"
        table = evade.tournament(**settings(files, seeds), out=d, workers=0, plots=False)
        out[seeds] = (d / EPISODES, table)
    return out


# ---------------------------------------------------------------------------------------------
# the scenario format: [starts] and [sweep]


def test_starts_and_sweep_load_and_round_trip(files):
    s = load_scenario(files[1])
    assert s.starts == evade.Starts(mode="uniform", min_separation=1.5)
    assert s.sweep == (("pursuers.count", (1, 2)),)
    assert sweep_points(s) == [(("pursuers.count", 1),), (("pursuers.count", 2),)]
    assert apply_sweep(s, {"pursuers.count": 2}).starts.count == 2
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(s))) == s
    ring = load_scenario(files[0])
    assert ring.starts.mode == "ring" and ring.sweep == ()
    assert apply_sweep(ring, {"pursuers.count": 6}).pursuers.ring.count == 6
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(ring))) == ring
    # nested TOML tables spell the same sweep; a plain scenario has no extra sections
    doc = tomllib.loads(UNIFORM.replace('"pursuers.count"', "pursuers.count"))
    assert scenario_from_dict(doc).sweep == s.sweep
    plain = load_scenario("ring-of-eight")
    assert plain.starts is None and "starts" not in scenario_to_dict(plain)
    assert "[sweep]" not in scenario_to_toml(plain)


def test_sweep_points_are_the_product():
    doc = tomllib.loads(UNIFORM)
    doc["sweep"] = {"pursuers.count": [1, 2], "pursuers.speed": [0.8, 1]}
    s = scenario_from_dict(doc)
    pts = sweep_points(s)
    assert len(pts) == 4
    assert pts[1] == (("pursuers.count", 1), ("pursuers.speed", 1.0))
    assert isinstance(pts[1][1][1], float)  # values normalised at load time


BAD = {
    "unknown starts key": ({"starts": {"mode": "ring", "radius": 2}}, "starts.radius"),
    "no mode": ({"starts": {"min_separation": 2}}, "starts.mode: missing"),
    "bad mode": ({"starts": {"mode": "grid"}}, "starts.mode: unknown mode"),
    "ring mode without ring": ({"starts": {"mode": "ring"}}, "needs pursuers.ring"),
    "separation within capture": (
        {"starts": {"mode": "uniform", "min_separation": 0.1}},
        "starts.min_separation",
    ),
    "unknown sweep path": ({"sweep": {"pursuers.colour": [1, 2]}}, "sweep.pursuers.colour"),
    "empty sweep": ({"sweep": {"pursuers.speed": []}}, "at least one value"),
    "not a list": ({"sweep": {"pursuers.speed": 1.0}}, "sweep.pursuers.speed: expected a list"),
    "twice": ({"sweep": {"pursuers.speed": [1, 1.0]}}, "listed twice"),
    "negative speed": ({"sweep": {"pursuers.speed": [1, -1]}}, "sweep.pursuers.speed[1]"),
    "count of fixed starts": ({"sweep": {"pursuers.count": [1, 2]}}, "sweep.pursuers.count"),
    "invalid combination": ({"sweep": {"pursuers.radius": [0.3, 0.1]}}, "pursuers.radius"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_starts_and_sweeps_are_refused(case):
    change, match = BAD[case]
    doc = tomllib.loads(RING.replace('[starts]\nmode = "ring"\n', ""))
    doc.pop("starts", None)
    if case == "ring mode without ring":
        doc["pursuers"].pop("ring")
        doc["pursuers"]["starts"] = [[1, 8]]
    if case == "count of fixed starts":
        doc["pursuers"].pop("ring")
        doc["pursuers"]["starts"] = [[1, 8]]
    doc.update(change)
    with pytest.raises(EvadeError, match=match.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict(doc)


# ---------------------------------------------------------------------------------------------
# start sampling and seeds


def test_uniform_starts_keep_their_distances(files):
    s = apply_sweep(load_scenario(files[1]), {"pursuers.count": 2})
    seen = set()
    for k in range(20):
        t = sample_starts(s, np.random.default_rng(k))
        assert t.starts is None and t.pursuers.ring is None
        e = np.array(t.evader.start)
        P = np.array(t.pursuers.starts)
        assert P.shape == (2, 2)
        assert np.all(t.world.signed_distance(np.vstack([e, P])) < -0.3)  # clearance = δ
        assert np.all(np.linalg.norm(P - e, axis=1) >= 1.5)
        assert np.linalg.norm(P[0] - P[1]) >= 0.6
        seen.add(tuple(e))
        again = sample_starts(s, np.random.default_rng(k))
        assert again == t  # the stream decides everything
    assert len(seen) == 20


def test_impossible_starts_are_a_clear_error(files):
    s = load_scenario(files[1]).with_(starts={"min_separation": 8.4}, sweep=())
    with pytest.raises(EvadeError, match="could not place the evader and 1 pursuers"):
        sample_starts(s, np.random.default_rng(0))
    # and the tournament refuses before anything is written
    with pytest.raises(EvadeError, match="could not place"):
        plan_tournament([s], "flee", "pure-pursuit", 1)


def test_ring_starts_draw_the_phase(files):
    s = load_scenario(files[0])
    phases = {sample_starts(s, np.random.default_rng(k)).pursuers.ring.phase for k in range(5)}
    assert len(phases) == 5 and all(0 <= p < 360 for p in phases)
    t = sample_starts(s, np.random.default_rng(1))
    assert t.pursuers.ring.radius == 1.5 and t.pursuers.ring.count == 4


def test_episodes_share_starts_across_policies_and_differ_by_seed(files):
    plan = plan_tournament(files[:1], EVADERS, PURSUERS, 3)
    by_seed = {}
    for ep in plan.episodes:
        assert isinstance(ep, Episode)
        s = episode_scenario(ep)
        by_seed.setdefault(ep.seed, set()).add(s.pursuers.ring.phase)
    assert all(len(v) == 1 for v in by_seed.values())  # paired: same starts for all policies
    assert len({next(iter(v)) for v in by_seed.values()}) == 3
    other = plan_tournament(files[:1], EVADERS, PURSUERS, 3, base_seed=7)
    assert episode_scenario(other.episodes[0]) != episode_scenario(plan.episodes[0])


# ---------------------------------------------------------------------------------------------
# executors


def test_serial_pool_and_dask_give_identical_rows(files, reference, tmp_path):
    pytest.importorskip("distributed")
    ref_path, ref_table = reference[SMALL_SEEDS]
    header, want, keys = read_rows(ref_path)
    assert len(want) == 36 and len(set(keys)) == 36
    assert header.split(",") == [
        "scenario",
        "evader",
        "pursuers",
        "seed",
        "pursuers.count",
        "captured",
        "capture_time",
        "min_distance",
        "mean_distance",
        "steps",
        "mean_spread",
        "min_spread",
        "mean_gap",
        "gap_over_pi_fraction",
        "seconds",
    ]
    runs = {
        "pool1": dict(workers=1),
        "pool2": dict(workers=2),
        "dask": dict(dask="local", workers=2),
    }
    for name, how in runs.items():
        out = tmp_path / name
        table = evade.tournament(**settings(files, SMALL_SEEDS), out=out, plots=False, **how)
        got_header, got, _ = read_rows(out / EPISODES)
        assert got_header == header, name
        assert got == want, name  # byte-identical rows (but seconds)
        assert table.info["ran"] == 36 and table.info["executor"] == name.rstrip("12")
        assert list(table) == list(ref_table)  # the same summary


def test_summary_figures_follow_the_episodes(reference):
    _, table = reference[SMALL_SEEDS]
    assert len(table.episodes) == 36
    assert len(table) == 18  # (1 + 2 sweep values) x 3 evaders x 2 teams
    dt = 0.05
    for row in table:
        eps = [
            e
            for e in table.episodes
            if (e["scenario"], e["evader"], e["pursuers"], e["pursuers.count"])
            == (row["scenario"], row["evader"], row["pursuers"], row["pursuers.count"])
        ]
        k = sum(e["captured"] for e in eps)
        assert row["episodes"] == len(eps) == 2 and row["captures"] == k
        lo, hi = wilson_interval(k, len(eps))
        assert (row["capture_rate_lo"], row["capture_rate_hi"]) == (lo, hi)
        d = [e["capture_time"] if e["captured"] else e["steps"] * dt for e in eps]
        assert row["median_survival"] == kaplan_meier(d, [e["captured"] for e in eps]).median
        assert row["min_dm"] == min(e["min_distance"] for e in eps)
    assert any(r["captures"] for r in table) and any(not r["captures"] for r in table)


def test_cli_writes_the_files_and_prints_the_table(capsys, files, tmp_path, reference):
    out = tmp_path / "t"
    code = cli.main(cli_args(files, SMALL_SEEDS, out, "--workers", "0"))
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert {p.name for p in out.iterdir()} == {
        "episodes.csv",
        "summary.csv",
        "capture_rate.png",
        "survival.png",
        "sweep_pursuers.count.png",  # the capture rate against the swept team size
        "tournament.json",
    }
    assert "sweep_pursuers.count.png" in captured.out.splitlines()[-1]
    assert "capture rate [95% CI]" in captured.out and "tiny-uniform" in captured.out
    assert "36 episodes: 36 run now" in captured.out
    assert "tournament: 36/36 episodes (100%)" in captured.err
    assert read_rows(out / EPISODES)[1] == read_rows(reference[SMALL_SEEDS][0])[1]
    with open(out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == 18 and "capture_rate_lo" in summary[0]
    for png in ("capture_rate.png", "survival.png", "sweep_pursuers.count.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["evaders"] == EVADERS.split(",") and manifest["seeds"] == [0, 1]
    # a second run finds everything done and runs nothing
    assert cli.main(cli_args(files, SMALL_SEEDS, out, "--workers", "0")) == 0
    assert "0 run now" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------
# durability


def test_resume_cuts_a_torn_line_and_runs_only_the_rest(files, reference, tmp_path):
    ref_path, _ = reference[SMALL_SEEDS]
    out = tmp_path / "t"
    evade.tournament(**settings(files, SMALL_SEEDS), out=out, workers=0, plots=False)
    path = out / EPISODES
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:15]) + lines[15][:25])  # 14 rows and a torn one
    table = evade.tournament(**settings(files, SMALL_SEEDS), out=out, workers=0, plots=False)
    assert table.info["ran"] == 36 - 14 and table.info["resumed"] == 14
    _, rows, keys = read_rows(path)
    assert rows == read_rows(ref_path)[1] and len(set(keys)) == len(keys) == 36
    # a last line with a wrong field count (a torn row that happens to end in a newline)
    data = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(data[:-1]) + b"tiny-ring,flee\n")
    assert evade.tournament(**settings(files, SMALL_SEEDS), out=out, workers=0).info["ran"] == 1
    assert read_rows(path)[1] == read_rows(ref_path)[1]


def _start_cli(files, seeds, out):
    cmd = [sys.executable, "-m", "evade.cli", *cli_args(files, seeds, out, "--workers", "2")]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the signal reaches the workers too
        # a background shell starts us with SIGINT ignored, which children would inherit
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_rows(path, n, proc, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and path.read_bytes().count(b"\n") > n:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()}")
        time.sleep(0.02)
    pytest.fail("no rows appeared")


@pytest.mark.parametrize("how", ["ctrl-c", "kill -9"])
def test_interrupted_run_resumes_without_loss_or_duplicates(files, reference, tmp_path, how):
    ref_path, _ = reference[LONG_SEEDS]
    out = tmp_path / "t"
    path = out / EPISODES
    proc = _start_cli(files, LONG_SEEDS, out)
    try:
        _wait_for_rows(path, 20, proc)
        os.killpg(proc.pid, signal.SIGINT if how == "ctrl-c" else signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if how == "ctrl-c":
        assert proc.returncode == 130
        assert "interrupted; every finished episode is in" in err
        assert "Traceback" not in err
    else:
        assert proc.returncode == -signal.SIGKILL
    data = path.read_bytes()
    done = data.count(b"\n") - 1
    assert 20 <= done < 216
    assert data.endswith(b"\n")
    if how == "kill -9":
        path.write_bytes(data + b"tiny-uniform,poisson,pure-pursuit,3,2,tr")  # torn by hand
    assert not (out / "summary.csv").exists()
    table = evade.tournament(**settings(files, LONG_SEEDS), out=out, workers=0, plots=False)
    assert table.info["ran"] == 216 - done
    _, rows, keys = read_rows(path)
    assert len(keys) == len(set(keys)) == 216
    assert rows == read_rows(ref_path)[1]


@pytest.mark.slow  # the default suite kills a worker in tests/test_tournament_faults.py
def test_killed_dask_worker_has_its_episodes_rerun(files, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref_path, _ = reference[LONG_SEEDS]
    out = tmp_path / "t"
    path = out / EPISODES
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        # (no Client of our own here: the tournament's must be the only one in this process)
        def pids():
            return {w.process.process.pid for w in cluster.workers.values() if w.process}

        victim = min(pids())
        killed = threading.Event()
        rows_then = []

        def kill_one():
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60:
                n = path.read_bytes().count(b"\n") - 1 if path.exists() else 0
                if n >= 30:
                    os.kill(victim, signal.SIGKILL)
                    rows_then.append(n)
                    killed.set()
                    return
                time.sleep(0.01)

        thread = threading.Thread(target=kill_one, daemon=True)
        thread.start()
        table = evade.tournament(
            **settings(files, LONG_SEEDS), out=out, dask=cluster.scheduler_address, plots=False
        )
        thread.join()
        assert killed.is_set() and rows_then[0] < 200  # killed mid-run
        assert victim not in pids()  # the nanny started a new worker
    assert table.info["ran"] == 216
    _, rows, keys = read_rows(path)
    assert len(keys) == len(set(keys)) == 216
    assert rows == read_rows(ref_path)[1]


# ---------------------------------------------------------------------------------------------
# refusals


def test_mismatched_resume_is_refused(capsys, files, tmp_path):
    out = tmp_path / "t"
    evade.tournament(**settings(files, SMALL_SEEDS), out=out, workers=0, plots=False)
    before = (out / EPISODES).read_bytes()
    with pytest.raises(EvadeError, match=r"other settings \(seeds 0-1 vs 0-2"):
        evade.tournament(**settings(files, 3), out=out, workers=0)
    with pytest.raises(EvadeError, match="evaders flee,random-walk,poisson vs flee"):
        evade.tournament(files, "flee", PURSUERS, SMALL_SEEDS, out=out, workers=0)
    with pytest.raises(EvadeError, match="steps null vs 10"):
        evade.tournament(**settings(files, SMALL_SEEDS), steps=10, out=out, workers=0)
    # a scenario edited since: named by its content hash
    changed = tmp_path / "tiny-ring.toml"
    changed.write_text(RING.replace("speed = 1.5", "speed = 1.4"))
    with pytest.raises(EvadeError, match="scenario tiny-ring changed since the saved run"):
        evade.tournament(**settings([str(changed), files[1]], SMALL_SEEDS), out=out, workers=0)
    # the CLI says it in one line, exit 2; nothing was touched
    code = cli.main(cli_args(files, 5, out, "--workers", "0"))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("evade: error: --out:") and "seeds 0-1 vs 0-4" in err
    assert (out / EPISODES).read_bytes() == before


def test_a_folder_that_is_not_a_tournament_is_refused(files, tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(EvadeError, match="not a tournament folder"):
        evade.tournament(**settings(files, 1), out=tmp_path, workers=0)
    with pytest.raises(EvadeError, match="not a folder"):
        evade.tournament(**settings(files, 1), out=tmp_path / "keep.txt", workers=0)


def test_a_second_writer_is_refused(files, tmp_path):
    import fcntl

    out = tmp_path / "t"
    evade.tournament(**settings(files, 1), out=out, workers=0, plots=False)
    with open(out / EPISODES, "ab") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        with pytest.raises(EvadeError, match="another evade tournament is writing"):
            evade.tournament(**settings(files, 1), out=out, workers=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(evaders="flee,nope"), "--evaders: unknown evader policy 'nope'"),
        (dict(pursuers="pure-pursuit,pure-pursuit"), "listed twice"),
        (dict(seeds=0), "--seeds"),
        (dict(workers=-1), "--workers"),
        (dict(scenarios="no-such-scenario"), "no-such-scenario"),
    ],
)
def test_bad_settings_are_one_line_errors(files, kwargs, match, tmp_path):
    args = {**settings(files, 1), "workers": 0, **kwargs}
    with pytest.raises(EvadeError, match=match):
        evade.tournament(**args, out=tmp_path / "t")
    assert not (tmp_path / "t").exists()


# ---------------------------------------------------------------------------------------------
# the built-in suite


def test_paper_suite_plan():
    suite = load_suite("paper")
    names = [s.name for s in suite.scenarios]
    assert names[:2] == ["ring-of-eight", "two-in-clutter"]
    assert suite.evaders == ("poisson-paper", "flee", "random-walk")  # the paper's field
    assert suite.pursuers == ("surround-block", "voronoi", "pure-pursuit")
    assert "suite-paper" not in builtin_scenarios()
    plan = plan_tournament(
        list(suite.scenarios), list(suite.evaders), list(suite.pursuers), suite.seeds
    )
    variants = sum(len(sweep_points(s)) for s in suite.scenarios)
    assert len(plan.episodes) == variants * 9 * suite.seeds
    assert all(s.field.cells == 64 and s.sim.steps == 300 for s in suite.scenarios)
    assert all(s.starts is not None for s in suite.scenarios)
