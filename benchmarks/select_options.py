"""Choose the Poisson evader's options on scenes the strength study does not report.

    python benchmarks/select_options.py --out DIR                    # the variants below
    python benchmarks/select_options.py --out DIR --variant plain='reach = 0' \\
        --variant grown='reach = 0.25, reach_speed = "current"'   # your own variants

Runs ``flee`` once and the Poisson evader once per variant on the held-out suite
(``benchmarks/heldout.toml``: eleven planar scenes, four teams, pursuers at 0.8 of the
evader's speed, 10 seeds unless ``--seeds``), each variant's options written into every
scenario's evader table; each run is an ``evade tournament`` folder ``DIR/NAME``
(re-running resumes). Prints a table and writes it to ``DIR/selection.md``: per (scene,
team) the captures and the Kaplan–Meier median survival, ✗ where the variant is caught more
often or sooner than ``flee`` (the strength test), ↓ where it does worse than the first
variant; then per variant the number of ✗ and ↓ cells and the pooled captures. The first
variant is the reference. ``--seeds N`` runs seeds 0..N-1 instead of the suite's 10 (seeds
0..9 are the same episodes in either run). ``--tiny`` runs two scenes, one team, two seeds
and 40 steps (a smoke test).
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

from evade import load_suite, tournament

HERE = Path(__file__).resolve().parent
SUITE = HERE / "heldout.toml"

# the reference (the plain field of the paper, the default) first; the strongest setting
# on this suite (STRONG_OPTIONS, docs/model.md §7) second
VARIANTS = {
    "plain": "reach = 0",
    "strongest": 'reach = 0.25, reach_speed = "current", trapped = "flee"',
    "strong": 'reach = 0.25, reach_speed = "current"',
    "reach-limit": 'reach = 0.25, reach_speed = "max"',
    "seen": 'reach = 0.25, reach_speed = "seen"',
    "seen+flee": 'reach = 0.25, reach_speed = "seen", trapped = "flee"',
    "race": 'reach = 0, race = 0.5, race_speed = "current"',
    "strong+race": 'reach = 0.25, reach_speed = "current", race = 0.5, race_speed = "current"',
}


def _options(text: str, name: str) -> dict:
    try:
        return tomllib.loads(f"x = {{ {text} }}")["x"] if text.strip() else {}
    except tomllib.TOMLDecodeError as exc:
        raise SystemExit(f"--variant {name}: not TOML key = value pairs ({exc})") from None


def _survival(row) -> float:
    m = row["median_survival"]
    return math.inf if m in ("", None) or (isinstance(m, float) and math.isnan(m)) else float(m)


def _cell(row, length: float) -> str:
    s = _survival(row)
    median = f"> {length:g}" if s == math.inf else f"{s:.1f}"
    return f"{row['captures']}/{row['episodes']} ({median})"


#: survival times this close (relative) are a tie: they differ by round-off, not by play
_TIE = 1e-9


def _worse(a, b) -> bool:
    sa, sb = _survival(a), _survival(b)
    sooner = sa < sb and not math.isclose(sa, sb, rel_tol=_TIE)
    return int(a["captures"]) > int(b["captures"]) or sooner


def _key(row) -> tuple[str, str]:
    return (row["scenario"], row["pursuers"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path, help="folder of the runs")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=OPTIONS")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (the suite's 10)")
    ap.add_argument("--tiny", action="store_true")
    args = ap.parse_args(argv)
    variants = dict(VARIANTS)
    if args.variant:
        variants = {}
        for v in args.variant:
            name, sep, text = v.partition("=")
            if not sep or not name.strip():
                raise SystemExit(f"--variant: expected NAME=OPTIONS, got {v!r}")
            variants[name.strip()] = text
    options = {name: _options(text, name) for name, text in variants.items()}  # all first
    suite = load_suite(SUITE)
    scenarios, teams, seeds, steps = list(suite.scenarios), list(suite.pursuers), suite.seeds, None
    if args.tiny:
        scenarios, teams, seeds, steps = scenarios[:2], teams[:1], 2, 40
    if args.seeds is not None:
        if args.seeds < 1:
            raise SystemExit(f"--seeds: expected at least 1, got {args.seeds}")
        seeds = args.seeds
    # an episode's length in seconds: a median survival beyond it is "> length"
    length = {s.name: (steps or s.sim.steps) * s.sim.dt for s in scenarios}
    common = dict(pursuers=teams, seeds=seeds, steps=steps, workers=args.workers, plots=False)
    flee = tournament(scenarios, evaders=["flee"], out=args.out / "flee", **common)
    ref = {_key(r): r for r in flee}
    runs = {}
    for name, opts in options.items():
        mine = [s.with_(evader=dict(params={**s.evader.params, **opts})) for s in scenarios]
        # each variant's options on top of the class's own defaults, the paper's plain field
        table = tournament(mine, evaders=["poisson-paper"], out=args.out / name, **common)
        runs[name] = {_key(r): r for r in table}
    names = list(runs)
    first = runs[names[0]]
    lines = [
        "| scene | team | flee | " + " | ".join(names) + " |",
        "|---" * (3 + len(names)) + "|",
    ]
    for k in sorted(ref):
        cells = []
        for n in names:
            r = runs[n][k]
            mark = (" ✗" if _worse(r, ref[k]) else "") + (" ↓" if _worse(r, first[k]) else "")
            cells.append(_cell(r, length[k[0]]) + mark)
        flee_cell = _cell(ref[k], length[k[0]])
        lines.append(f"| {k[0]} | {k[1]} | {flee_cell} | " + " | ".join(cells) + " |")
    lines += ["", "| variant | options | cells worse than flee | worse than " + names[0]
              + " | captures | " + " | ".join(teams) + " |",
              "|---" * (5 + len(teams)) + "|"]  # fmt: skip
    for n in names:
        rows = runs[n]
        bad = sum(_worse(rows[k], ref[k]) for k in ref)
        down = sum(_worse(rows[k], first[k]) for k in ref)
        per = [sum(int(rows[k]["captures"]) for k in ref if k[1] == t) for t in teams]
        lines.append(
            f"| {n} | `{variants[n] or '(the defaults)'}` | {bad} | {down} | {sum(per)} | "
            + " | ".join(str(p) for p in per) + " |"
        )  # fmt: skip
    flee_per = [sum(int(ref[k]["captures"]) for k in ref if k[1] == t) for t in teams]
    lines.append(f"| flee | | | | {sum(flee_per)} | " + " | ".join(map(str, flee_per)) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    (args.out / "selection.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
