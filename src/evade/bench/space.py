"""The 3-D field benchmark, behind ``benchmarks/bench_field.py --dim 3``.

Workload: ``cage-3d``'s hall made a 10 × 10 × 10 cube (pillars floor to ceiling, the same
floating balls), the evader at its centre inside the shell of 12 surround-and-block
pursuers, the field at ``cells`` along each side (64³ and 128³). The *control update* is
the Poisson evader's own field solve at each step of that run: blocks around the balls
re-assembled, the hierarchy updated above them, the last solution extrapolated in time, the
accuracy rule. The headline compares the run's last update with PyAMG on equal terms (as
in 2-D, ``equal_terms``): the same system, the same warm start, PyAMG
Ruge–Stüben CG stopped at the fewest iterations within the accuracy rule's bounds of a solve
of that system to 1e-12 (a direct solve of a 3-D system this size is out of reach), the
update repeated from the previous step's state and interleaved with PyAMG's solve alone and
its set-up + solve. A second table has the peers to a relative residual of 1e-8 on that
system, which do more work than the update: PyAMG Ruge–Stüben set-up + solve, its solve
alone from the same warm start, evade's own solve at 1e-8 (a second run with the evader's
``tol = 1e-8``), next to the control update's median over the run's steps. Then whole steps
of ``cage-3d`` itself at 64 cells, split into their parts.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import sys
import time

import numpy as np

from .plane import field_peak_mb, pyamg_peer_ms, step_breakdown
from .report import (
    CYCLES_TARGET,
    MIN_REPEATS,
    TOL,
    EqualRow,
    StepRow,
    _git_rev,
    cycle_target,
    equal_preface,
    equal_table,
    load_average,
    machine,
    speed_target,
    step_table,
    threads,
)  # fmt: skip

#: the 3-D targets
SOLVE_TARGET = 10.0  # 64³ control update vs PyAMG solve alone
SETUP_SOLVE_TARGET = 30.0  # 64³ control update vs PyAMG set-up + solve
RATIO_TARGET = 10.0  # time(128³) / time(64³)
RATE_TARGET = 20.0  # cage-3d steps per second at 64 cells
MEMORY_TARGET_MB = 1024.0  # a 128³ field
SOLVE_TARGET_20 = 6.0  # the later target: 64³ control update vs PyAMG solve alone, on equal terms


def cube_cage(cells: int, steps: int = 20):
    """The benchmark's scenario: cage-3d in a 10³ cube at ``cells`` along each side."""
    from ..geometry import Box, Cylinder, World
    from ..scenarios import load_scenario

    sc = load_scenario("cage-3d")
    obstacles = [
        Cylinder(o.center, o.radius, (0.0, 10.0)) if isinstance(o, Cylinder) else o
        for o in sc.world.obstacles
    ]
    world = World(boundary=Box((0, 0, 0), (10, 10, 10)), obstacles=obstacles)
    return sc.with_(
        world=world, field=dict(cells=cells), evader=dict(start=[5.0, 5.0, 5.0]),
        sim=dict(steps=steps),
    )  # fmt: skip


@dataclasses.dataclass
class Row3:
    grid: tuple[int, int, int]  # cells (nx, ny, nz)
    steps: int
    control_ms: float  # median over the run's control updates
    control_iterations: float  # mean
    tight_ms: float  # the evader's solves at tol 1e-8 (a second run), median
    tight_iterations: float
    pyamg_setup_solve_ms: float
    pyamg_solve_ms: float
    angle_deg: float  # the last update's ∇V direction at the evader vs the 1e-12 solve
    equilibrium_cells: float  # its N vs the 1e-12 solve's, in cells
    peak_mb: float
    equal: EqualRow | None = None  # the run's last update against PyAMG on equal terms

    @property
    def unknowns(self) -> int:
        return math.prod(self.grid)

    @property
    def update_ms(self) -> float:
        """The last update's time: the equal-terms median (the run's median without it)."""
        return statistics.median(self.equal.control_ms) if self.equal else self.control_ms

    def speedup(self, peer: float) -> float:
        """``peer`` (on the last update's system) over the last update's time."""
        return peer / self.update_ms if self.update_ms > 0 else math.nan


def _run(sc, steps: int, warmup: int = 3):
    """Step ``sc`` and time the evader's field solves: ``(ms list, iterations list, engine,
    the last solve's (pursuers, radius, x0, solution) and the previous one's discs)``."""
    from ..sim import Engine

    eng = Engine(sc.with_(sim=dict(steps=warmup + steps)), stop_on_capture=False)
    eng.reset()
    field = eng.evader.field
    solve = field.solve
    times, its, last = [], [], {}

    def timed(pursuers=(), radius=None, **kw):
        t = time.perf_counter()
        out = solve(pursuers, radius, **kw)
        times.append(1e3 * (time.perf_counter() - t))
        its.append(out.iterations)
        if "P" in last:  # the discs the previous solution was solved for
            last.update(P_prev=last["P"], r_prev=last["r"])
        last.update(P=np.array(pursuers, dtype=float), r=radius, x0=kw.get("x0"), sol=out,
                    points=kw.get("points"))  # fmt: skip
        return out

    field.solve = timed
    for _ in range(warmup):
        eng.step()
    del times[:], its[:]
    for _ in range(steps):
        eng.step()
    field.solve = solve
    return times, its, eng, last


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


def measure_3d(
    cells: int, steps: int = 20, peers: bool = True, repeats: int = MIN_REPEATS,
    peer_repeats: int | None = None,
) -> Row3:  # fmt: skip
    """One row: the cube cage at ``cells`` along each side (with the equal-terms comparison
    of the run's last update in ``equal`` when ``peers`` and PyAMG is installed; the peers
    to 1e-8 run ``peer_repeats`` times, by default 3 up to 64³ and once above; 0: not at
    all)."""
    sc = cube_cage(cells)
    times, its, eng, last = _run(sc, steps)
    accuracy = eng.evader.accuracy
    xe = np.asarray(eng.state.evader, dtype=float)
    P, r = last["P"], last["r"]
    if peer_repeats is None:
        peer_repeats = 3 if cells <= 64 else 1
    equal, rs_ms, so_ms, angle, eq = _last_update(
        eng.evader.field, accuracy, last, peers, repeats, peer_repeats
    )
    del eng, last
    # the evader at the residual rule of evade 0.1 (1e-8), a run of its own
    tight, tight_its, *_ = _run(
        sc.with_(evader=dict(params={**sc.evader.params, "tol": TOL})), max(3, steps // 2)
    )
    # the memory of a field alone (walls, set-up, workspace, hierarchy, two solutions)
    peak, lone = field_peak_mb(sc, cells, P, r, xe, accuracy)
    grid = (lone.nx, lone.ny, lone.nz)
    return Row3(
        grid, len(times), statistics.median(times), float(np.mean(its)),
        statistics.median(tight), float(np.mean(tight_its)), rs_ms, so_ms, angle, eq, peak,
        equal,
    )  # fmt: skip


def _last_update(field, accuracy, last: dict, peers: bool, repeats: int, peer_repeats: int):
    """The run's last control update against PyAMG (on equal terms, and to 1e-8) and its
    error against the 1e-12 solve: ``(EqualRow or None, PyAMG set-up + solve ms, PyAMG
    solve ms, ∇V angle °, N error in cells)``."""
    from ..fields import FieldSolution
    from .plane import equal_terms

    P, r, prev, fast = last["P"], last["r"], last["x0"], last["sol"]
    x = np.asarray(last["points"], dtype=float)[0]  # where the update's rule looked

    def rewind():
        # the field back at the previous step: its system and hierarchy at the discs
        # ``prev`` was solved for (a cheap solve), ``prev`` its latest solution again
        prev.serial = field.solve(last["P_prev"], last["r_prev"], tol=0.5).serial

    def control(tol=None):
        if tol is not None:  # stopped at a residual instead of by the accuracy rule
            return field.solve(P, r, x0=prev, tol=tol)
        return field.solve(P, r, x0=prev, tol=TOL, accuracy=accuracy, points=x[None, :])

    ref = field.solve(P, r, tol=1e-12)
    rewind()
    A, b = field.system(P, r)  # the update's system (the workspace now at these balls)
    rhs = np.array(b, dtype=float).reshape(field.shape)
    x0 = field.warm_start(prev, fast.active).ravel()  # and its own start
    gr, nr = ref.gradient([x])[0], ref.equilibrium()

    def error(v):
        sol = FieldSolution.from_masks(
            field, np.reshape(v, field.shape), fast.active, fast.free, None, [], 0, ""
        )
        dn = float(np.linalg.norm(sol.equilibrium() - nr)) / field.h
        return _angle(sol.gradient([x])[0], gr), dn

    equal, rs_ms, so_ms = None, math.nan, math.nan
    if peers:
        grid = "×".join(str(n) for n in (field.nx, field.ny, field.nz))
        equal = equal_terms(
            grid, A, b, x0, error, (accuracy.angle, accuracy.equilibrium), rewind, control,
            repeats, reference="a solve of the same system to 1e-12",
            cycle=lambda: field.hierarchy.cycle(rhs),
        )  # fmt: skip
        if peer_repeats > 0:
            rs_ms, so_ms = pyamg_peer_ms(A, b, x0, peer_repeats, peer_repeats)
    where = fast.free & ref.free
    angle = _angle(fast.gradient([x])[0], gr) if where.any() else math.nan
    eq = float(np.linalg.norm(fast.equilibrium() - nr) / field.h)
    return equal, rs_ms, so_ms, angle, eq


def _fmt(v: float, spec: str) -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def table_3d(rows: list[Row3]) -> str:
    """The peers to 1e-8 on the last update's system, next to the control update."""
    head = (
        "| grid | unknowns | PyAMG set-up+solve to 1e-8 ms | PyAMG solve-only to 1e-8 ms "
        "| evade 1e-8 ms, run median (iters) | control update ms, run median (iters) "
        "| last update ms | PyAMG s+s to 1e-8 / last update | PyAMG solve to 1e-8 / last "
        "update | ∇V angle ° | N error (cells) | peak MB |"
    )
    out = [head, "|" + "---|" * 12]
    for r in rows:
        g = "×".join(str(n) for n in r.grid)
        out.append(
            f"| {g} | {r.unknowns:,} | {_fmt(r.pyamg_setup_solve_ms, '.0f')} | "
            f"{_fmt(r.pyamg_solve_ms, '.1f')} | {r.tight_ms:.1f} ({r.tight_iterations:.1f}) | "
            f"{r.control_ms:.1f} ({r.control_iterations:.2f}) | {r.update_ms:.1f} | "
            f"{_fmt(r.speedup(r.pyamg_setup_solve_ms), '.1f')}× | "
            f"{_fmt(r.speedup(r.pyamg_solve_ms), '.1f')}× | {_fmt(r.angle_deg, '.2e')} | "
            f"{r.equilibrium_cells:.3f} | {r.peak_mb:.0f} |"
        )
    return "\n".join(out)


def targets_3d(rows: list[Row3], step: StepRow | None) -> str:
    """The 3-D targets; the speed targets against PyAMG judged on equal terms."""
    out = ["| target | measured | met |", "|---|---|---|"]

    def line(name, value, ok):
        met = ok if isinstance(ok, str) else "yes" if ok else "no"
        out.append(f"| {name} | {value} | {met} |")

    by = {r.grid[0]: r for r in rows}
    small, big = by.get(64), by.get(128)
    if small is not None:
        for label, peer, old, want in (
            ("PyAMG solve only", "solve", small.pyamg_solve_ms, SOLVE_TARGET),
            ("PyAMG set-up + solve", "setup_solve", small.pyamg_setup_solve_ms,
             SETUP_SOLVE_TARGET),
        ):  # fmt: skip
            got = small.speedup(old)
            if math.isfinite(got):
                line(f"64³ control update vs {label} ≥ {want:g}×",
                     *speed_target(small.equal, peer, got, want))  # fmt: skip
    if small is not None:
        line(f"64³ control update vs PyAMG solve only ≥ {SOLVE_TARGET_20:g}× (later target)",
             *speed_target(small.equal, "solve", small.speedup(small.pyamg_solve_ms),
                           SOLVE_TARGET_20))  # fmt: skip
        cyc = cycle_target(small.equal)
        if cyc is not None:
            line(f"64³ control update ≤ {CYCLES_TARGET:g} V-cycles (later target)", *cyc)
    if small is not None and big is not None:
        q = big.control_ms / small.control_ms
        line(f"time(128³)/time(64³) ≤ {RATIO_TARGET:g} (run medians)", f"{q:.1f}",
             q <= RATIO_TARGET)  # fmt: skip
    if step is not None:
        line(f"cage-3d at {step.cells} cells ≥ {RATE_TARGET:g} steps/s", f"{step.steps_per_s:.1f}",
             step.steps_per_s >= RATE_TARGET)  # fmt: skip
    if big is not None:
        line("peak memory of a 128³ field < 1 GB", f"{big.peak_mb:.0f} MB",
             big.peak_mb < MEMORY_TARGET_MB)  # fmt: skip
    return "\n".join(out)


def run_3d(args) -> int:
    """Run the 3-D benchmark for parsed ``args``; print the tables (and write them)."""
    load = load_average()
    text = report_3d(args)
    print(text)
    if args.write:
        _write_report_3d(args.write, text, args, load)
    return 0


def _write_report_3d(path: str, text: str, args, load: str = "") -> None:
    from ..core.compiled import HAVE_NUMBA
    from ..core.files import write_text

    cmd = "python benchmarks/bench_field.py --dim 3" + (" --quick" if args.quick else "")
    intro = __doc__.split("\n\n", 1)[1].replace("\n", " ").strip()
    busy = f" (1-minute load average {load} at the start: a shared machine)" if load else ""
    write_text(
        path,
        f"""# Field solver performance in 3-D

Measured with `{cmd} --write {path}` at commit `{_git_rev()}` on {machine()};
{threads()}, Numba kernels:
{"yes" if HAVE_NUMBA else "no (NumPy fallback)"}{busy}. {intro} Timings move between runs
on a shared machine; read the ratios.

{text}
""",
    )


EQUAL_WHAT_3D = (
    "The last control update of the run (the Poisson evader in the cube cage) against PyAMG "
    "on the same update, repeated from the previous step's state."
)

OLD_WHAT_3D = (
    "Peers to a relative residual of 1e-8 on the last update's system: they do more work "
    "than the control update (its ratios are not the headline). PyAMG's solve alone starts "
    'from the same warm start, its set-up + solve from nothing; "evade 1e-8" is a second '
    "run with the evader's `tol = 1e-8`. The control update's run median is over the run's "
    "steps, the last update's time is the equal-terms table's median, and \"∇V angle\" and "
    '"N error" are the last update\'s differences from the 1e-12 solve.'
)


def report_3d(args) -> str:
    """The 3-D tables as markdown."""
    from ..scenarios import load_scenario

    cells = args.cells or ([32, 40] if args.quick else [64, 128])
    steps = 4 if args.quick else 20
    repeats = MIN_REPEATS if args.quick else max(args.repeats, MIN_REPEATS)
    rows = []
    for c in cells:
        rows.append(measure_3d(c, steps=steps, peers=True, repeats=repeats))
        print(f"  {c}³ done", file=sys.stderr, flush=True)
    rate_cells = 30 if args.quick else 64
    step = step_breakdown(
        rate_cells, steps=6 if args.quick else 100, scenario=load_scenario("cage-3d")
    )
    equal = [r.equal for r in rows if r.equal is not None]
    text = (
        "## The control update against PyAMG on equal terms\n\n"
        + equal_preface(equal, EQUAL_WHAT_3D) + "\n\n" + equal_table(equal)
        + "\n\n## Peers to a 1e-8 residual (more work than the control update)\n\n"
        + OLD_WHAT_3D + "\n\n" + table_3d(rows)
    )  # fmt: skip
    text += (
        f"\n\n## `cage-3d`, whole steps\n\nThe built-in scenario with {rate_cells} cells "
        f"along the longest side of its 10 × 10 × 6 hall ({step.grid} cells), stepped "
        "without stopping at capture.\n\n" + step_table([step])
    )
    text += (
        "\n\n## Targets\n\nThe speed targets against PyAMG were set and first "
        "met against PyAMG to a 1e-8 residual; they are judged here on equal terms, with the "
        "1e-8 ratio next to it.\n\n" + targets_3d(rows, step)
    )
    return text
