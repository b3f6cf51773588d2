"""benchmarks/select_options.py: the held-out suite loads, variants run, the table counts."""

import csv
import importlib.util
import math
from pathlib import Path

import pytest

from evade import load_suite

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "select_options.py"
spec = importlib.util.spec_from_file_location("select_options", SCRIPT)
select_options = importlib.util.module_from_spec(spec)
spec.loader.exec_module(select_options)


def test_the_held_out_suite_is_not_the_strength_suite():
    held = load_suite(ROOT / "benchmarks" / "heldout.toml")
    strength = load_suite("strength")
    assert len(held.scenarios) == 11
    assert not {s.name for s in held.scenarios} & {s.name for s in strength.scenarios}
    assert all(s.world.dim == 2 for s in held.scenarios)
    assert held.evaders == ("poisson", "flee") and "voronoi" in held.pursuers


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_a_tiny_selection_writes_its_table(tmp_path, capsys):
    out = tmp_path / "sel"
    variants = ["--variant", "plain=reach = 0", "--variant", "grown=reach = 1.0"]
    assert select_options.main(["--out", str(out), "--tiny", "--workers", "0", *variants]) == 0
    text = (out / "selection.md").read_text()
    assert text == capsys.readouterr().out.rstrip("\n") + "\n"
    rows = [r for r in text.splitlines() if r.startswith("| ")]
    # two scenes × one team, then the header and one row per variant and flee
    assert sum(r.split(" | ")[1] == "voronoi" for r in rows) == 2
    plain = next(r for r in rows if r.startswith("| plain | `reach = 0`"))
    assert plain.split(" | ")[3] == "0"  # the reference is never worse than itself
    # each cell counts the captures its run wrote, of two seeds
    header = _cells(rows[0])
    for name in ("flee", "plain", "grown"):
        with open(out / name / "episodes.csv", newline="") as f:
            episodes = list(csv.DictReader(f))
        assert len(episodes) == 4  # two scenes, one team, two seeds
        col = header.index(name)
        for row in rows[1:3]:
            cells = _cells(row)
            mine = [e for e in episodes if e["scenario"] == cells[0]]
            caught = sum(e["captured"] == "true" for e in mine)
            assert cells[col].startswith(f"{caught}/2 ("), (name, row)


SUITE = """
name = "derivable"
description = "scenes whose outcome follows from the starts"
evaders = ["poisson", "flee"]
pursuers = ["pure-pursuit", "voronoi"]
seeds = 10
base_seed = 0
sweep = { "pursuers.speed" = [0.8] }

[[scenario]]
name = "pinned"
world.boundary = { rectangle = [[0, 0], [10, 10]] }
field = { cells = 64 }
evader = { policy = "poisson", start = [5.0, 5.0], speed = 1e-6 }
pursuers = { policy = "pure-pursuit", starts = [[5.5, 5.0]] }
sim = { steps = 300 }

[[scenario]]
name = "far"
world.boundary = { rectangle = [[0, 0], [40, 40]] }
field = { cells = 64 }
evader = { policy = "poisson", start = [5.0, 5.0] }
pursuers = { policy = "pure-pursuit", starts = [[35.0, 35.0]], radius = 1.0 }
sim = { steps = 300 }

[[scenario]]
name = "left-out"
world.boundary = { rectangle = [[0, 0], [10, 10]] }
field = { cells = 64 }
evader = { policy = "poisson", start = [5.0, 5.0] }
pursuers = { policy = "pure-pursuit", starts = [[1.0, 1.0]] }
sim = { steps = 300 }
"""


def test_a_tiny_selection_gives_the_outcomes_its_scenes_force(tmp_path, capsys, monkeypatch):
    # --tiny runs the suite's first two scenes, its first team, two seeds of 40 steps (2 s).
    # "pinned": the evader's speed (1e-6, the slowest a scenario allows is a step of 1e-9 of
    # the room) moves it by at most 5e-7 before it is caught, whatever it does; pure pursuit
    # at 0.8 from 0.5 away closes at 0.8 ± 1e-6 and catches it when the distance reaches
    # 0.15 (the capture radius): at t = 0.35 / (0.8 ± 1e-6) = 0.4375 ± 6e-7 in every run.
    # "far": 42.4 apart, the distance falls by at most (1 + 0.8)·2 = 3.6: never caught.
    # Every variant ties with flee then: no cell is marked.
    suite = tmp_path / "suite.toml"
    suite.write_text(SUITE)
    monkeypatch.setattr(select_options, "SUITE", suite)
    out = tmp_path / "sel"
    variants = ["--variant", "plain=reach = 0", "--variant", "grown=reach = 1.0"]
    assert select_options.main(["--out", str(out), "--tiny", "--workers", "0", *variants]) == 0
    text = (out / "selection.md").read_text()
    assert text == capsys.readouterr().out.rstrip("\n") + "\n"
    lines = text.splitlines()
    assert lines[:4] == [
        "| scene | team | flee | plain | grown |",
        "|---|---|---|---|---|",
        "| far | pure-pursuit | 0/2 (> 2) | 0/2 (> 2) | 0/2 (> 2) |",
        "| pinned | pure-pursuit | 2/2 (0.4) | 2/2 (0.4) | 2/2 (0.4) |",
    ]
    assert lines[-3:] == [
        "| plain | `reach = 0` | 0 | 0 | 2 | 2 |",
        "| grown | `reach = 1.0` | 0 | 0 | 2 | 2 |",
        "| flee | | | | 2 | 2 |",
    ]
    assert "left-out" not in text and "voronoi" not in text
    for name in ("flee", "plain", "grown"):
        with open(out / name / "episodes.csv", newline="") as f:
            for e in csv.DictReader(f):
                if e["scenario"] == "pinned":
                    assert e["captured"] == "true"
                    assert float(e["capture_time"]) == pytest.approx(0.4375, abs=1e-6)
                else:
                    assert e["captured"] == "false" and int(e["steps"]) == 40
                    # (the Poisson evader runs for the room's middle, at the pursuers: 3.6)
                    assert float(e["min_distance"]) >= math.hypot(30.0, 30.0) - 3.6 - 1e-9


def test_a_bad_variant_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="--variant"):
        select_options.main(["--out", str(tmp_path), "--tiny", "--variant", "nameless"])
    with pytest.raises(SystemExit, match="--variant x"):
        select_options.main(["--out", str(tmp_path), "--tiny", "--variant", "x=reach 0.5"])
    with pytest.raises(SystemExit, match="--seeds"):
        select_options.main(["--out", str(tmp_path), "--tiny", "--seeds", "0"])
    assert not any(tmp_path.iterdir())  # nothing written


def test_the_strongest_variant_is_the_strongest_setting():
    from evade.policies.evaders.poisson import STRONG_OPTIONS

    text = select_options.VARIANTS["strongest"]
    assert select_options._options(text, "strongest") == dict(STRONG_OPTIONS)
    assert list(select_options.VARIANTS)[:2] == ["plain", "strongest"]
