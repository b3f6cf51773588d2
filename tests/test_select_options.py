"""benchmarks/select_options.py: the held-out suite loads, variants run, the table counts."""

import importlib.util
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


def test_a_tiny_selection_writes_its_table(tmp_path, capsys):
    out = tmp_path / "sel"
    variants = ["--variant", "plain=reach = 0", "--variant", "grown=reach = 1.0"]
    assert select_options.main(["--out", str(out), "--tiny", "--workers", "0", *variants]) == 0
    text = (out / "selection.md").read_text()
    assert text == capsys.readouterr().out.rstrip("\n") + "\n"
    rows = [r for r in text.splitlines() if r.startswith("| ")]
    # two scenes × one team, then the header and one row per variant and flee
    assert sum(r.split(" | ")[1] == "voronoi" for r in rows) == 2
    assert " 0/2 (" in text or " 1/2 (" in text or " 2/2 (" in text  # two seeds a cell
    plain = next(r for r in rows if r.startswith("| plain | `reach = 0`"))
    assert plain.split(" | ")[3] == "0"  # the reference is never worse than itself
    for name in ("flee", "plain", "grown"):
        assert (out / name / "episodes.csv").is_file()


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
