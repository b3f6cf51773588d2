"""The learned-policy study: learned pursuers against the Poisson evader and the baselines,
the scripted teams against the learned evader (docs/learned.md).

    python benchmarks/learned_study.py --out out/learned --seeds 40
    python benchmarks/learned_study.py --out out/learned --seeds 40 --write docs/learned_study.md

Runs, on each training map (``ring-of-eight``, ``two-in-clutter``), two resumable
tournaments of the shipped presets (``evade tournament`` underneath, so ``--out`` resumes):

1. the learned pursuer teams (``ppo-MAP-vs-poisson``, ``ppo-MAP-vs-flee``) and every scripted
   team against ``poisson``, ``poisson-paper``, ``flee``, ``random-walk`` and the learned
   evader ``ppo-MAP``;
2. nothing more: the scripted teams against the learned evader are rows of the same table.

and prints (and with ``--write`` writes) the tables: capture rates with their Wilson
intervals, median survival, and the team shape (mean gap, mean spread), then the study's
answers, each with its intervals:

- does each learned team catch the Poisson evader less often than it catches ``flee`` and
  the learned evader?
- is the Poisson evader caught less often than the learned evader by every scripted team?
- does each learned team catch ``flee`` at least as often as the best scripted team?
- do learned pursuers clump against the Poisson evader (the mean gap above π) as the
  scripted ones do?

Each table row is one (evader, team) pair over the same seeds (the same starts for every
pair); the machine and the wall time are stated.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

MAPS = ("ring-of-eight", "two-in-clutter")
EVADERS = ("poisson", "poisson-paper", "flee", "random-walk")
SCRIPTED = (
    "pure-pursuit", "voronoi", "surround-block", "pure-pursuit-geodesic", "voronoi-geodesic",
    "surround-block-geodesic",
)  # fmt: skip


def _teams(m: str) -> list[str]:
    return [f"ppo-{m}-vs-poisson", f"ppo-{m}-vs-flee"]


#: maps none of the shipped policies was trained on, each with random starts of the
#: policy's own team size
UNSEEN_MAPS = ("depot", "round-room", "tb3-arena", "open-square")


def unseen(seeds: int = 5) -> list[dict]:
    """Every shipped learned policy on the maps of :data:`UNSEEN_MAPS` with its own team size
    (``[starts]`` uniform over the free space, ``count`` the team size, the pursuers at least
    2 from the evader, drawn from each seed): the teams against ``poisson`` and ``flee``, the
    evaders against ``pure-pursuit`` and ``voronoi``. One row per (policy, map, opponent):
    captures, the median capture time, the steps run, and the first error (None)."""
    import numpy as np

    from evade import Starts, load_scenario, simulate
    from evade.policies.checkpoint import load_checkpoint
    from evade.policies.learned import resolve_checkpoint, shipped_checkpoints
    from evade.scenarios.options import with_policies
    from evade.sim import sample_starts

    rows = []
    for name in shipped_checkpoints():
        spec = load_checkpoint(resolve_checkpoint(name)).spec
        team = spec.role == "pursuer"
        for m in UNSEEN_MAPS:
            base = load_scenario(m)
            base = load_scenario(
                base.with_(starts=Starts(min_separation=2.0, count=spec.team_size))
            )
            for opp in ("poisson", "flee") if team else ("pure-pursuit", "voronoi"):
                sc = with_policies(base, **({"evader": opp, "pursuers": name} if team
                                            else {"evader": name, "pursuers": opp}))  # fmt: skip
                times, steps, error = [], 0, None
                for seed in range(seeds):
                    try:
                        ep = sample_starts(sc, np.random.default_rng([seed, 2]))
                        r = simulate(ep.with_(sim=dict(seed=seed)))
                    except Exception as exc:  # reported, not raised: the table says which
                        error = f"{type(exc).__name__}: {exc}"
                        break
                    steps += r.steps
                    ct = r.metrics().get("capture_time")
                    if ct is not None:
                        times.append(float(ct))
                rows.append(dict(policy=name, map=m, opponent=opp, episodes=seeds,
                                 captures=len(times), steps=steps, error=error,
                                 median=float(np.median(times)) if times else None))  # fmt: skip
    return rows


def report_unseen(rows: list[dict]) -> str:
    out = ["| policy | map | against | caught | median capture (s) | steps run | error |",
           "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        out.append(f"| `{r['policy']}` | {r['map']} | `{r['opponent']}` | "
                   f"{r['captures']}/{r['episodes']} | {_cell(r['median'])} | {r['steps']} | "
                   f"{r['error'] or 'none'} |")  # fmt: skip
    return "\n".join(out)


def plot_curves(path: Path) -> Path:
    """The shipped runs' learning curves, from their records: the mean return and the
    fraction of episodes ended by a capture in each rollout (a running mean over 20
    rollouts), against the environment steps; one panel a run."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from evade.policies.learned import SHIPPED_DIR, shipped_checkpoints

    names = shipped_checkpoints()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        rec = json.loads((SHIPPED_DIR / f"{name}.json").read_text(encoding="utf-8"))
        c = rec["curve"]
        x = np.array([p["steps"] for p in c], dtype=float) / 1e6
        k = min(20, len(c)) or 1
        box = np.ones(k) / k
        ret = np.convolve([p["mean_return"] for p in c], box, mode="valid")
        cap = np.convolve([p["captured"] for p in c], box, mode="valid")
        xs = x[k - 1 :]
        ax.plot(xs, ret, color="tab:blue")
        ax.set_ylabel("mean return", color="tab:blue")
        ax2 = ax.twinx()
        ax2.plot(xs, cap, color="tab:red")
        ax2.set_ylim(-0.02, 1.02)
        ax2.set_ylabel("caught", color="tab:red")
        warm = rec.get("warm_start")
        extra = f", cloned from {warm['teacher']}" if warm else ""
        ax.set_title(f"{name}\n{rec['steps'] / 1e6:.1f}M steps, {rec['wall_s'] / 60:.0f} min"
                     f"{extra}", fontsize=9)  # fmt: skip
        ax.set_xlabel("environment steps (millions)")
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _fmt_rate(r: dict) -> str:
    return (f"{r['captures']}/{r['episodes']} = {r['capture_rate']:.2f} "
            f"[{r['capture_rate_lo']:.2f}, {r['capture_rate_hi']:.2f}]")  # fmt: skip


def _cell(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:.{digits}f}"


def run(
    out: Path, seeds: int, workers: int | None, steps: int | None = None, maps=MAPS
) -> tuple[dict, float]:
    """The tournaments, one per map: {map: {(evader, team): summary row}}, wall seconds."""
    import evade

    t0 = time.perf_counter()
    rows = {}
    for m in maps:
        table = evade.tournament(
            [m], [*EVADERS, f"ppo-{m}"], [*_teams(m), *SCRIPTED], seeds=seeds,
            out=out / m, workers=workers, plots=True, steps=steps,
        )  # fmt: skip
        rows[m] = {(r["evader"], r["pursuers"]): r for r in table.rows}
    return rows, time.perf_counter() - t0


#: the pairs of the study again, from starts drawn from each seed (``[starts]``: the ring's
#: phase on ring-of-eight; the evader and the team anywhere free, the team at least 3 from
#: the evader, in two-in-clutter), so that the 40 seeds are 40 different episodes
RANDOM_EVADERS = ("poisson", "flee")
RANDOM_TEAMS = ("pure-pursuit", "voronoi", "surround-block")


def random_starts(out: Path, seeds: int, workers: int | None, maps=MAPS) -> dict:
    """The learned teams and three scripted ones against ``poisson``, ``flee`` and the
    learned evader, from random starts (:data:`RANDOM_EVADERS`, :data:`RANDOM_TEAMS`):
    {map: {(evader, team): summary row}}."""
    import evade
    from evade import Starts, load_scenario

    rows = {}
    for m in maps:
        base = load_scenario(m)
        st = Starts(mode="ring") if base.pursuers.ring is not None else Starts(min_separation=3.0)
        sc = load_scenario(base.with_(starts=st))
        table = evade.tournament(
            [sc], [*RANDOM_EVADERS, f"ppo-{m}"], [*_teams(m), *RANDOM_TEAMS], seeds=seeds,
            out=out / f"{m}-random-starts", workers=workers, plots=True,
        )  # fmt: skip
        rows[m] = {(r["evader"], r["pursuers"]): r for r in table.rows}
    return rows


def report_random(rows: dict) -> str:
    out = []
    for m, R in rows.items():
        evaders = [*RANDOM_EVADERS, f"ppo-{m}"]
        out += [f"#### {m}, random starts", ""]
        out.append("| team | " + " | ".join(f"`{e}`" for e in evaders) + " |")
        out.append("|---" * (len(evaders) + 1) + "|")
        for t in [*_teams(m), *RANDOM_TEAMS]:
            out.append(f"| `{t}` | " + " | ".join(_fmt_rate(R[(e, t)]) for e in evaders) + " |")
        out.append("")
    return "\n".join(out)


def report(rows: dict, seeds: int, wall: float, folder: Path | None = None) -> str:
    from evade.bench.report import machine

    spent = sum(episode_seconds(folder, m) for m in rows) if folder is not None else 0.0
    out = [f"{seeds} seeds a pair; {machine()}. The episodes took {spent / 60:.1f} minutes of "
           f"compute (the sum of their own times, which a resumed run keeps); this run "
           f"{wall / 60:.1f} minutes.", ""]  # fmt: skip
    for m, R in rows.items():
        evaders = [*EVADERS, f"ppo-{m}"]
        teams = [*_teams(m), *SCRIPTED]
        out += [f"### {m}", ""]
        if folder is not None and (folder / m / "episodes.csv").is_file():
            one, pairs = distinct_outcomes(folder, m)
            out += [f"{m} starts every episode from the same positions, and only `random-walk` "
                    f"draws random numbers: {one} of its {pairs} pairs played one outcome in all "
                    f"{seeds} episodes (the interval of such a pair is that of {seeds} repeats "
                    f"of one episode, not of {seeds} different starts).", ""]  # fmt: skip
        out += ["Capture rate [Wilson 95 % interval] (captures / episodes):", ""]
        out.append("| team | " + " | ".join(f"`{e}`" for e in evaders) + " |")
        out.append("|---" * (len(evaders) + 1) + "|")
        for t in teams:
            out.append(f"| `{t}` | " + " | ".join(_fmt_rate(R[(e, t)]) for e in evaders) + " |")
        out += ["", "Mean gap of the team round the evader (rad; π: the evader outside the "
                "team's hull) / mean spread:", ""]  # fmt: skip
        out.append("| team | " + " | ".join(f"`{e}`" for e in evaders) + " |")
        out.append("|---" * (len(evaders) + 1) + "|")
        for t in teams:
            out.append(f"| `{t}` | " + " | ".join(
                f"{_cell(R[(e, t)].get('mean_gap'))} / {_cell(R[(e, t)].get('mean_spread'))}"
                for e in evaders) + " |")  # fmt: skip
        out.append("")
        out += _answers(m, R)
    return "\n".join(out)


def _compare(a: dict, b: dict) -> str:
    """How rate ``a`` stands to rate ``b``: lower, equal or higher (point estimates), and
    whether their Wilson intervals are apart."""
    apart = (
        a["capture_rate_hi"] < b["capture_rate_lo"] or b["capture_rate_hi"] < a["capture_rate_lo"]
    )
    if a["capture_rate"] == b["capture_rate"]:
        return "as often as"
    word = "less often than" if a["capture_rate"] < b["capture_rate"] else "more often than"
    return f"{word} ({'the intervals apart' if apart else 'the intervals overlap'})"


def _answers(m: str, R: dict) -> list[str]:
    out = ["Answers:", ""]
    learned_ev = f"ppo-{m}"
    for t in _teams(m):
        p, f, le = R[("poisson", t)], R[("flee", t)], R[(learned_ev, t)]
        yes = p["capture_rate"] < f["capture_rate"] and p["capture_rate"] < le["capture_rate"]
        out.append(
            f"- Does `{t}` catch `poisson` less often than `flee` and `{learned_ev}`? "
            f"**{'Yes' if yes else 'No'}**: `poisson` {_fmt_rate(p)}, `flee` {_fmt_rate(f)}, "
            f"`{learned_ev}` {_fmt_rate(le)}; `poisson` is caught {_compare(p, f)} "
            f"`flee` and {_compare(p, le)} `{learned_ev}`."
        )
    better = [(t, R[("poisson", t)], R[(learned_ev, t)]) for t in SCRIPTED]
    wins = [t for t, p, le in better if p["capture_rate"] < le["capture_rate"]]
    out.append(
        f"- Is `poisson` better than `{learned_ev}` against every scripted team (caught less "
        f"often)? **{'Yes' if len(wins) == len(SCRIPTED) else 'No'}**: against {len(wins)} of "
        f"{len(SCRIPTED)} ("
        + (", ".join(f"`{t}`" for t in wins) or "none")
        + "); "
        + "; ".join(
            f"`{t}` catches `poisson` {_fmt_rate(p)} and `{learned_ev}` {_fmt_rate(le)}"
            for t, p, le in better
            if t not in wins
        )
        + "."
    )
    best = max(SCRIPTED, key=lambda t: R[("flee", t)]["capture_rate"])
    for t in _teams(m):
        f, b = R[("flee", t)], R[("flee", best)]
        ok = f["capture_rate"] >= b["capture_rate"]
        out.append(
            f"- `{t}` catches `flee` {_fmt_rate(f)} against the best scripted team `{best}`'s "
            f"{_fmt_rate(b)}: " + ("at least as often" if ok else "less often")
        )
    for t in _teams(m):
        g = R[("poisson", t)].get("mean_gap")
        gs = [R[("poisson", s)].get("mean_gap") for s in SCRIPTED]
        gs = [v for v in gs if v is not None]
        out.append(
            f"- `{t}` against `poisson`: mean gap {_cell(g)} rad (the scripted teams "
            f"{_cell(min(gs))}–{_cell(max(gs))}); "
            + (
                "it trails in one bunch (above π)"
                if g is not None and g > math.pi
                else "it does not trail in one bunch (at most π)"
            )
        )
    out.append("")
    return out


def episode_seconds(out: Path, m: str) -> float:
    """The seconds the episodes of map ``m``'s tournament took, summed (0 without them)."""
    import csv

    path = out / m / "episodes.csv"
    if not path.is_file():
        return 0.0
    with open(path, newline="", encoding="utf-8") as f:
        return sum(float(r["seconds"]) for r in csv.DictReader(f))


def distinct_outcomes(out: Path, m: str) -> tuple[int, int]:
    """How many (evader, team) pairs of map ``m``'s tournament played one outcome in every
    episode (the same capture or survival, the capture time equal to 1e-9 s), and how many
    pairs there are: a map without a ``[starts]`` section starts every seed from the same
    positions, so a pair of deterministic policies plays one episode again and again."""
    import csv

    seen: dict[tuple[str, str], set] = {}
    with open(out / m / "episodes.csv", newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            t = row["capture_time"]
            key = (row["captured"], round(float(t), 9) if t not in ("", "nan") else None)
            seen.setdefault((row["evader"], row["pursuers"]), set()).add(key)
    return sum(len(v) == 1 for v in seen.values()), len(seen)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/learned"))
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--workers", type=int, help="processes (default: all cores)")
    ap.add_argument("--write", metavar="FILE", help="also write the report (markdown) here")
    ap.add_argument("--steps", type=int, help="override every scenario's sim.steps (a quick look)")
    ap.add_argument("--unseen", type=int, default=5, metavar="N",
                    help="episodes of each shipped policy on each map it was not trained on "
                    "(0: none)")  # fmt: skip
    ap.add_argument(
        "--random-starts",
        action="store_true",
        help="also run the main pairs from starts drawn from each seed",
    )
    ap.add_argument("--maps", default=",".join(MAPS),
                    help="the training maps to run (default: both); a run of one map resumes "
                    "into the same folder as the whole study")  # fmt: skip
    args = ap.parse_args(argv)
    maps = [m for m in args.maps.split(",") if m]
    unknown = [m for m in maps if m not in MAPS]
    if unknown:
        print(f"learned_study.py: --maps: unknown map {unknown[0]!r} (known: {', '.join(MAPS)})",
              file=sys.stderr)  # fmt: skip
        return 2
    rows, wall = run(args.out, args.seeds, args.workers, args.steps, maps)
    text = report(rows, args.seeds, wall, args.out)
    if args.random_starts:
        t0 = time.perf_counter()
        rnd = random_starts(args.out, args.seeds, args.workers, maps)
        text += (f"\n\n### From random starts\n\n{args.seeds} seeds a pair, each its own "
                 f"start ({(time.perf_counter() - t0) / 60:.1f} minutes):\n\n"
                 + report_random(rnd))  # fmt: skip
    if args.unseen:
        t0 = time.perf_counter()
        table = report_unseen(unseen(args.unseen))
        text += (f"\n\n### On maps they were not trained on\n\n{args.unseen} episodes a row, "
                 f"random starts of the policy's team size ({time.perf_counter() - t0:.0f} s):"
                 f"\n\n{table}")  # fmt: skip
    print(text)
    if args.write:
        import shutil

        docs = Path(args.write).parent
        plot_curves(docs / "learned_curves.png")
        for m in maps:
            for src, name in ((m, m), (f"{m}-random-starts", f"{m}_random_starts")):
                if (args.out / src / "survival.png").is_file():
                    shutil.copy(args.out / src / "survival.png",
                                docs / f"learned_{name}_survival.png")  # fmt: skip
        Path(args.write).write_text(
            "# The learned-policy study\n\n`python benchmarks/learned_study.py --out "
            f"out/learned --seeds {args.seeds}"
            + (" --random-starts" if args.random_starts else "")
            + f" --unseen {args.unseen} --write {args.write}`\n\n"
            + text
            + "\n",
            encoding="utf-8",
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
