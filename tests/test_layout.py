"""The package's layout rule: no module over 600 lines outside ``policies/evaders/``."""

from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "evade"
MOST_LINES = 600
EXEMPT = SRC / "policies" / "evaders"


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_the_package_is_found():
    modules = list(SRC.rglob("*.py"))
    assert (SRC / "__init__.py").is_file()
    assert len(modules) > 10, f"only {len(modules)} modules under {SRC}"


def test_modules_are_at_most_600_lines():
    offenders = {
        str(p.relative_to(SRC)): n
        for p in sorted(SRC.rglob("*.py"))
        if EXEMPT not in p.parents and (n := _lines(p)) > MOST_LINES
    }
    listed = ", ".join(f"{name} ({n} lines)" for name, n in offenders.items())
    assert not offenders, (
        f"modules over {MOST_LINES} lines outside policies/evaders/ (split them): {listed}"
    )


def test_the_count_sees_a_long_file(tmp_path):
    long = tmp_path / "long.py"
    long.write_text("x = 1\n" * (MOST_LINES + 1), encoding="utf-8")
    assert _lines(long) == MOST_LINES + 1
