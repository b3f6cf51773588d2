"""The strength study's machinery (issue 10): sweeps of policy gains, suites that extend a
suite with a suite-wide sweep, and the capture rate plotted against the swept value."""

import csv

import numpy as np
import pytest
from PIL import Image

from evade import EvadeError, load_scenario, load_suite, tournament
from evade.core.numeric import wilson_interval
from evade.scenarios import apply_sweep
from evade.scenarios.options import with_policies
from evade.tournament import sweep_plot
from evade.viz import plot_sweep


def test_a_gain_sweep_sets_the_option_where_the_team_takes_it():
    ring = load_scenario("ring-of-eight")
    s = apply_sweep(ring, {"pursuers.params.closing_speed": 0.3})
    assert s.pursuers.params["closing_speed"] == 0.3
    assert s.pursuers.params["turn_rate"] == ring.pursuers.params["turn_rate"]  # kept
    # voronoi has no such gain: the team runs unchanged
    v = with_policies(ring, pursuers="voronoi")
    assert apply_sweep(v, {"pursuers.params.closing_speed": 0.3}).pursuers == v.pursuers
    with pytest.raises(EvadeError, match=r"^sweep\.pursuers\.params\.turn_rate: must be"):
        apply_sweep(ring, {"pursuers.params.turn_rate": -1.0})


def test_a_suite_extends_another_with_a_suite_wide_sweep(tmp_path):
    paper, strength = load_suite("paper"), load_suite("strength")
    assert [s.name for s in strength.scenarios] == [s.name for s in paper.scenarios]
    assert strength.evaders == ("poisson", *paper.evaders)  # the default beside the paper's
    assert strength.pursuers[: len(paper.pursuers)] == paper.pursuers  # its own list
    assert all(p.endswith("-geodesic") for p in strength.pursuers[len(paper.pursuers) :])
    assert strength.seeds == 10
    for a, b in zip(paper.scenarios, strength.scenarios, strict=True):
        sw = dict(b.sweep)
        assert sw["pursuers.speed"] == (0.6, 0.8, 1.0)
        assert {k: v for k, v in sw.items() if k != "pursuers.speed"} == dict(a.sweep)
        assert a.world == b.world and a.field == b.field
    f = tmp_path / "mine.toml"
    f.write_text('extends = "paper"\nseeds = 2\nevaders = ["flee"]\n')
    mine = load_suite(f)
    assert mine.evaders == ("flee",) and mine.seeds == 2 and len(mine.scenarios) == 4
    f.write_text('extends = "strength"\nseeds = 2\n')
    with pytest.raises(EvadeError, match=r"^extends: 'strength' extends another suite"):
        load_suite(f)
    f.write_text('extends = "paper"\nsweep = 3\n')
    with pytest.raises(EvadeError, match=r"^sweep: expected a table"):
        load_suite(f)


def test_the_sweep_plot_pools_episodes_with_wilson_intervals(tmp_path):
    sc = load_scenario("open-square").with_(
        field=dict(cells=64), sim=dict(steps=40),
        sweep=(("pursuers.speed", (0.4, 1.2)),),
    )  # fmt: skip
    out = tmp_path / "t"
    table = tournament([sc], ["flee", "random-walk"], ["pure-pursuit"], seeds=3, out=out,
                       workers=0)  # fmt: skip
    png = out / sweep_plot("pursuers.speed")
    assert png.is_file() and Image.open(png).size[0] > 200
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert {r["pursuers.speed"] for r in rows} == {"0.4", "1.2"}
    # the plotted points are the pooled capture rates and their intervals
    fig = plot_sweep(table.rows, "pursuers.speed")
    ax = fig.axes[0]
    for line in ax.get_lines():
        ev = line.get_label()
        x, y = line.get_data()
        for xv, yv in zip(x, y, strict=True):
            mine = [r for r in table.rows if r["evader"] == ev and r["pursuers.speed"] == xv]
            k = sum(r["captures"] for r in mine)
            n = sum(r["episodes"] for r in mine)
            assert yv == pytest.approx(k / n)
            lo, hi = wilson_interval(k, n)
            assert lo <= yv <= hi
    assert {ln.get_label() for ln in ax.get_lines()} == {"flee", "random-walk"}
    # faster pursuers catch at least as often (pooled over the evaders)
    rate = {v: np.mean([r["capture_rate"] for r in table.rows if r["pursuers.speed"] == v])
            for v in (0.4, 1.2)}  # fmt: skip
    assert rate[1.2] >= rate[0.4]


def test_a_map_in_a_suite_entry_is_read_from_the_suite_files_folder(tmp_path, monkeypatch):
    import shutil

    from evade.scenarios import builtin_dir

    maps = tmp_path / "suite" / "maps"
    maps.mkdir(parents=True)
    for name in ("depot.yaml", "depot.pgm"):
        shutil.copy(builtin_dir() / "maps" / name, maps / name)
    f = tmp_path / "suite" / "mine.toml"
    f.write_text(
        'evaders = ["flee"]\npursuers = ["pure-pursuit"]\nseeds = 1\n'
        "[[scenario]]\n"
        'name = "hall"\nworld = { map = "maps/depot.yaml" }\nfield = { cells = 160 }\n'
        'evader = { policy = "flee", start = [5.0, 5.0] }\n'
        'pursuers = { policy = "pure-pursuit", starts = [[20.0, 10.0]] }\n'
    )
    monkeypatch.chdir(tmp_path)  # not the suite's folder
    suite = load_suite(f)
    assert suite.scenarios[0].world.grid is not None
    assert suite.scenarios[0].world.bounds[2] > 30.0  # the depot's 30 m hall
