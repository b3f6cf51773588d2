"""benchmarks/compare_runs.py tells identical runs from different ones (timing ignored)."""

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_runs.py"
spec = importlib.util.spec_from_file_location("compare_runs", SCRIPT)
compare_runs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_runs)


def _run_folder(root: Path, x: str, wall: str) -> Path:
    for ev in ("poisson", "flee"):
        d = root / ev
        d.mkdir(parents=True)
        (d / "trajectory.csv").write_text(f"step,t,evader_x\n0,0,{x}\n")
        (d / "scenario.toml").write_text('name = "s"\n')
        (d / "metrics.json").write_text(json.dumps({"captured": False, "steps": 1}))
    (root / "summary.csv").write_text(f"evader,captured,wall_s\npoisson,no,{wall}\n")
    return root


def test_identical_runs_pass_whatever_their_timing(tmp_path, capsys):
    a = _run_folder(tmp_path / "a", "1.5", "4.2")
    b = _run_folder(tmp_path / "b", "1.5", "9.9")
    assert compare_runs.main(["compare", str(a), str(b)]) == 0
    assert "DIFFERENT" not in capsys.readouterr().out


def test_a_changed_trajectory_is_reported(tmp_path, capsys):
    a = _run_folder(tmp_path / "a", "1.5", "4.2")
    b = _run_folder(tmp_path / "b", "1.50001", "4.2")
    assert compare_runs.main(["compare", str(a), str(b)]) == 1
    assert "poisson/trajectory.csv: DIFFERENT" in capsys.readouterr().out


def test_tournament_rows_compare_as_a_set_without_seconds(tmp_path):
    head = "scenario,evader,seed,captured,seconds\n"
    for name, rows in (("a", ["s,flee,0,true,1.0", "s,flee,1,false,2.0"]),
                       ("b", ["s,flee,1,false,7.0", "s,flee,0,true,3.0"])):  # fmt: skip
        d = tmp_path / name
        d.mkdir()
        (d / "episodes.csv").write_text(head + "\n".join(rows) + "\n")
        (d / "summary.csv").write_text("scenario,captures\ns,1\n")
    assert compare_runs.main(["tournament", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    (tmp_path / "b" / "episodes.csv").write_text(head + "s,flee,0,false,1.0\ns,flee,1,false,2.0\n")
    assert compare_runs.main(["tournament", str(tmp_path / "a"), str(tmp_path / "b")]) == 1
