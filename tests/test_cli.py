"""The ``evade`` command line, called in-process (fast) and once as the real console script."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from evade import builtin_scenarios, cli

TINY = """
name = "tiny"
description = "a cheap scenario for the CLI tests"
[world]
boundary = { rectangle = [[0, 0], [10, 10]] }
obstacles = [ { circle = { center = [3, 3], radius = 1 } } ]
[field]
cells = 32
[evader]
policy = "flee"
start = [5, 5]
[pursuers]
policy = "pure-pursuit"
starts = [[1, 8], [8, 1]]
radius = 0.5
[sim]
steps = 20
"""

RUN_FILES = {
    "metrics.json",
    "trajectory.csv",
    "trajectory.png",
    "dm.png",
    "field.png",
    "animation.gif",
    "scenario.toml",
}
METRIC_KEYS = {
    "captured",
    "capture_time",
    "min_distance",
    "mean_distance",
    "final_distance",
    "steps",
    "dt",
    "evader",
    "pursuers",
    "seed",
    "scenario",
    "mean_spread",
    "min_spread",
    "final_spread",
    "mean_gap",
    "final_gap",
    "gap_over_pi_fraction",
}


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def run_cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def check_run_folder(folder: Path, steps: int, n_pursuers: int, frames: int):
    assert {p.name for p in folder.iterdir()} == RUN_FILES
    metrics = json.loads((folder / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    with open(folder / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    pcols = [f"p{i}_{c}" for i in range(n_pursuers) for c in "xy"]
    assert rows[0] == [
        "step", "t", "evader_x", "evader_y", *pcols, "dm", "eq_x", "eq_y", "spread", "gap",
    ]  # fmt: skip
    assert len(rows) - 1 == metrics["steps"] + 1
    assert metrics["steps"] <= steps
    for name in ("trajectory.png", "dm.png", "field.png"):
        with Image.open(folder / name) as im:
            assert im.format == "PNG" and im.width > 200 and im.height > 200
    with Image.open(folder / "animation.gif") as im:
        assert im.format == "GIF"
        assert im.n_frames == min(frames, metrics["steps"] + 1)
        assert im.size == (540, 570)  # the planar animation at 100 dpi
    return metrics, rows


def no_leftovers(parent: Path):
    """No hidden staging folders or temporary files were left next to the output."""
    return [p.name for p in parent.iterdir() if p.name.startswith(".")] == []


# ---------------------------------------------------------------------------------------------


def test_scenarios_lists_the_builtins(capsys):
    code, out, err = run_cli(capsys, "scenarios")
    assert code == 0 and err == ""
    for name, desc in builtin_scenarios().items():
        line = next(ln for ln in out.splitlines() if f" {name} " in ln)
        assert desc in line
    assert "* ring-of-eight" in out  # the default is marked


def test_run_tiny_writes_all_files(capsys, tiny, tmp_path):
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", tiny, "--out", out_dir, "--frames", 8)
    assert code == 0, err
    metrics, _ = check_run_folder(out_dir, steps=20, n_pursuers=2, frames=8)
    assert metrics["evader"] == "flee" and metrics["pursuers"] == "pure-pursuit"
    assert metrics["scenario"] == "tiny"
    assert "tiny: flee evader vs 2 pure-pursuit pursuers" in out
    assert "DM min" in out and "wall time" in out
    assert ("CAPTURED" in out) == metrics["captured"]
    assert no_leftovers(tmp_path)
    # the copied scenario reproduces the run
    again = tmp_path / "again"
    assert (
        cli.main(["run", str(out_dir / "scenario.toml"), "--out", str(again), "--frames", "2"])
        == 0
    )
    capsys.readouterr()
    assert (again / "trajectory.csv").read_text() == (out_dir / "trajectory.csv").read_text()


def test_run_overrides(capsys, tiny, tmp_path):
    out_dir = tmp_path / "o"
    code, _, err = run_cli(
        capsys,
        "run", tiny, "--evader", "random-walk", "--pursuers", "voronoi",
        "--seed", 3, "--steps", 5, "--out", out_dir, "--frames", 3,
    )  # fmt: skip
    assert code == 0, err
    m = json.loads((out_dir / "metrics.json").read_text())
    assert (m["evader"], m["pursuers"], m["seed"]) == ("random-walk", "voronoi", 3)
    assert m["steps"] <= 5


def test_run_poisson_has_the_equilibrium(capsys, tiny, tmp_path):
    out_dir = tmp_path / "p"
    code, _, err = run_cli(
        capsys, "run", tiny, "--evader", "poisson", "--steps", 10, "--out", out_dir, "--frames", 4
    )
    assert code == 0, err
    _, rows = check_run_folder(out_dir, steps=10, n_pursuers=2, frames=4)
    eq = [(float(r[-2]), float(r[-1])) for r in rows[1:]]
    assert all(0 < x < 10 and 0 < y < 10 for x, y in eq)


def test_run_default_scenario_is_ring_of_eight(capsys, tmp_path):
    out_dir = tmp_path / "d"
    code, out, err = run_cli(capsys, "run", "--steps", 2, "--out", out_dir, "--frames", 2)
    assert code == 0, err
    assert out.startswith("ring-of-eight: poisson evader vs 8 surround-block pursuers")
    m = json.loads((out_dir / "metrics.json").read_text())
    assert m["scenario"] == "ring-of-eight" and m["steps"] == 2


def test_bad_scenario_exits_2_and_writes_nothing(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("radius = 0.5", "radius = -0.3"))
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", bad, "--out", out_dir)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("evade: error: pursuers.radius: must be positive, got -0.3")
    assert "Traceback" not in err
    assert not out_dir.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize(
    ("argv", "phrase"),
    [
        (["run", "no-such-scenario"], "built-ins: "),
        (["run", "TINY", "--evader", "teleport"], "--evader: unknown evader policy 'teleport'"),
        (["run", "TINY", "--pursuers", "psychic"], "--pursuers: unknown pursuer policy"),
        (["compare", "TINY", "--evaders", "flee,teleport"], "--evaders: unknown evader policy"),
        (["compare", "TINY", "--evaders", "flee,flee"], "--evaders: 'flee' is listed twice"),
        (["compare", "TINY", "--evaders", "flee,"], "--evaders: empty name"),
        # a policy that refuses its options fails before any run starts
        (["compare", "TINY", "--evaders", "flee,harmonic"], "evader.target"),
    ],
)
def test_bad_names_exit_2_before_writing(capsys, tiny, tmp_path, argv, phrase):
    out_dir = tmp_path / "out"
    argv = [str(tiny) if a == "TINY" else a for a in argv]
    code, _, err = run_cli(capsys, *argv, "--out", out_dir)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("evade: error: ") and phrase in err
    assert not out_dir.exists()


@pytest.mark.parametrize("flag", [["--steps", "0"], ["--seed", "-1"], ["--steps", "x"]])
def test_bad_flag_values_are_usage_errors(capsys, tiny, tmp_path, flag):
    code, _, err = run_cli(capsys, "run", tiny, *flag, "--out", tmp_path / "o")
    assert code == 2 and "error:" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_existing_out_needs_force(capsys, tiny, tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    keep = out_dir / "keep.txt"
    keep.write_text("precious")
    code, _, err = run_cli(capsys, "run", tiny, "--out", out_dir, "--frames", 2)
    assert code == 2 and "--force" in err and err.count("\n") == 1
    assert [p.name for p in out_dir.iterdir()] == ["keep.txt"]
    assert keep.read_text() == "precious"
    code, _, err = run_cli(capsys, "run", tiny, "--out", out_dir, "--frames", 2, "--force")
    assert code == 0, err
    assert {p.name for p in out_dir.iterdir()} == RUN_FILES  # replaced as a whole
    assert no_leftovers(tmp_path)


def test_out_that_is_a_file(capsys, tiny, tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    code, _, err = run_cli(capsys, "run", tiny, "--out", target, "--force")
    assert code == 2 and "not a folder" in err
    assert target.read_text() == "x"


def test_failure_while_writing_leaves_nothing(capsys, tiny, tmp_path, monkeypatch):
    from evade import plotting

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(plotting, "animate", boom)
    out_dir = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", tiny, "--out", out_dir)
    assert code == 130 and "interrupted" in err
    assert not out_dir.exists()
    assert no_leftovers(tmp_path)


def test_compare_writes_table_plots_and_subfolders(capsys, tiny, tmp_path):
    out_dir = tmp_path / "cmp"
    code, out, err = run_cli(
        capsys, "compare", tiny, "--evaders", "straight, flee", "--out", out_dir, "--frames", 3
    )
    assert code == 0, err
    names = {p.name for p in out_dir.iterdir()}
    assert names == {
        "dm.png", "trajectories.png", "team_shape.png", "summary.csv", "summary.md",
        "straight", "flee",
    }  # fmt: skip
    for ev in ("straight", "flee"):
        m, _ = check_run_folder(out_dir / ev, steps=20, n_pursuers=2, frames=3)
        assert m["evader"] == ev
    with open(out_dir / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["evader"] for r in rows] == ["straight", "flee"]
    assert {"captured", "capture_time", "min_distance", "mean_distance"} <= set(rows[0])
    assert {"mean_spread", "mean_gap", "gap_over_pi_fraction"} <= set(rows[0])
    assert float(rows[0]["mean_gap"]) == pytest.approx(
        json.loads((out_dir / "straight" / "metrics.json").read_text())["mean_gap"]
    )
    with Image.open(out_dir / "team_shape.png") as im:
        assert im.format == "PNG" and im.width > 200 and im.height > 200
    md = (out_dir / "summary.md").read_text()
    assert md.startswith("| evader") and "| straight" in md and "| flee" in md
    assert md in out  # the table is printed too
    with Image.open(out_dir / "dm.png") as im:
        assert im.format == "PNG" and im.width > im.height  # side by side
    assert no_leftovers(tmp_path)


def test_console_script_exit_code(tmp_path):
    """The installed ``evade`` script, for real: a bad scenario gives status 2, one line."""
    script = Path(sys.executable).with_name("evade")
    assert script.exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("[sim]\nsteps = 0\n")
    proc = subprocess.run(
        [str(script), "run", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.startswith("evade: error: sim.steps: must be positive")
    assert proc.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


def check_3d_animation(folder: Path, frames: int):
    """A 3-D run folder has every run file, the animation among them, and z in the CSV."""
    assert {p.name for p in folder.iterdir()} == RUN_FILES
    metrics = json.loads((folder / "metrics.json").read_text())
    header = (folder / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[2:5] == ["evader_x", "evader_y", "evader_z"]
    with Image.open(folder / "animation.gif") as im:
        assert im.format == "GIF" and im.width > 200 and im.height > 200
        assert im.n_frames == min(frames, metrics["steps"] + 1)
    return metrics


def test_run_3d_writes_the_animation(capsys, tmp_path):
    out_dir = tmp_path / "cube"
    code, out, err = run_cli(
        capsys, "run", "open-cube-3d", "--evader", "flee", "--steps", 6,
        "--out", out_dir, "--frames", 4,
    )  # fmt: skip
    assert code == 0, err
    metrics = check_3d_animation(out_dir, frames=4)
    assert metrics["scenario"] == "open-cube-3d" and metrics["steps"] == 6
    assert "animation.gif" in out.splitlines()[-1]  # listed among the files written
    assert no_leftovers(tmp_path)


def test_compare_3d_writes_an_animation_per_evader(capsys, tmp_path):
    out_dir = tmp_path / "cmp3"
    code, _, err = run_cli(
        capsys, "compare", "open-cube-3d", "--evaders", "flee,straight", "--steps", 3,
        "--out", out_dir, "--frames", 2,
    )  # fmt: skip
    assert code == 0, err
    for ev in ("flee", "straight"):
        assert check_3d_animation(out_dir / ev, frames=2)["evader"] == ev
    assert no_leftovers(tmp_path)
