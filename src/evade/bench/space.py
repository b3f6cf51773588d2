"""The 3-D field benchmark (issue 9), behind ``benchmarks/bench_field.py --dim 3``.

Workload: ``cage-3d``'s hall made a 10 × 10 × 10 cube (pillars floor to ceiling, the same
floating balls), the evader at its centre inside the shell of 12 surround-and-block
pursuers, the field at ``cells`` along each side (64³ and 128³). The *control update* is
the Poisson evader's own field solve at each step of that run: blocks around the balls
re-assembled, the hierarchy updated above them, the last solution extrapolated in time, the
accuracy rule. Its time is the median over the run's steps. Peers, on the system of the
run's last control update, stopping at a relative residual of 1e-8: PyAMG Ruge–Stüben
set-up + solve, and its solve alone with the hierarchy built and the previous step's
solution as the start; evade's own solve at 1e-8 (a second run with the evader's
``tol = 1e-8``). The last update's ∇V direction at the evader and N are compared with a
solve of the same system to 1e-12 (a direct solve of a 3-D system this size is out of
reach). Then whole steps of ``cage-3d`` itself at 64 cells, split into their parts.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import sys
import time

import numpy as np

from .plane import (
    TOL,
    StepRow,
    _git_rev,
    field_peak_mb,
    machine,
    pyamg_peer_ms,
    step_breakdown,
    step_table,
)  # fmt: skip

#: issue 9's targets
SOLVE_TARGET = 10.0  # 64³ control update vs PyAMG solve alone
SETUP_SOLVE_TARGET = 30.0  # 64³ control update vs PyAMG set-up + solve
RATIO_TARGET = 10.0  # time(128³) / time(64³)
RATE_TARGET = 20.0  # cage-3d steps per second at 64 cells
MEMORY_TARGET_MB = 1024.0  # a 128³ field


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

    @property
    def unknowns(self) -> int:
        return math.prod(self.grid)

    def speedup(self, peer: float) -> float:
        return peer / self.control_ms if self.control_ms > 0 else math.nan


def _run(sc, steps: int, warmup: int = 3):
    """Step ``sc`` and time the evader's field solves: ``(ms list, iterations list, engine,
    the last solve's (pursuers, radius, x0, solution))``."""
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
        last.update(P=np.array(pursuers, dtype=float), r=radius, x0=kw.get("x0"), sol=out)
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


def measure_3d(cells: int, steps: int = 20, peers: bool = True) -> Row3:
    """One row: the cube cage at ``cells`` along each side."""
    sc = cube_cage(cells)
    times, its, eng, last = _run(sc, steps)
    field = eng.evader.field
    accuracy = eng.evader.accuracy
    x = np.asarray(eng.state.evader, dtype=float)
    P, r, prev, fast = last["P"], last["r"], last["x0"], last["sol"]
    A, b = field.system(P, r)  # the last update's system (the workspace is at these balls)
    rs_ms = so_ms = math.nan
    if peers:
        x0 = np.nan_to_num(prev.V).ravel() if prev is not None else None
        reps = 3 if cells <= 64 else 1
        rs_ms, so_ms = pyamg_peer_ms(A, b, x0, reps, reps)
    ref = field.solve(P, r, tol=1e-12)
    where = fast.free & ref.free
    angle = _angle(fast.gradient([x])[0], ref.gradient([x])[0]) if where.any() else math.nan
    eq = float(np.linalg.norm(fast.equilibrium() - ref.equilibrium()) / field.h)
    # the evader at the residual rule of evade 0.1 (1e-8), a run of its own
    tight, tight_its, *_ = _run(
        sc.with_(evader=dict(params={**sc.evader.params, "tol": TOL})), max(3, steps // 2)
    )
    del eng, field, last, fast, ref, prev
    # the memory of a field alone (walls, set-up, workspace, hierarchy, two solutions)
    peak, lone = field_peak_mb(sc, cells, P, r, x, accuracy)
    grid = (lone.nx, lone.ny, lone.nz)
    return Row3(
        grid, len(times), statistics.median(times), float(np.mean(its)),
        statistics.median(tight), float(np.mean(tight_its)), rs_ms, so_ms, angle, eq, peak,
    )  # fmt: skip


def _fmt(v: float, spec: str) -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def table_3d(rows: list[Row3]) -> str:
    head = (
        "| grid | unknowns | PyAMG set-up+solve ms | PyAMG solve-only ms | evade 1e-8 ms "
        "(iters) | **control update ms** (iters) | vs PyAMG s+s | vs PyAMG solve | "
        "∇V angle ° | N error (cells) | peak MB |"
    )
    out = [head, "|" + "---|" * 11]
    for r in rows:
        g = "×".join(str(n) for n in r.grid)
        out.append(
            f"| {g} | {r.unknowns:,} | {_fmt(r.pyamg_setup_solve_ms, '.0f')} | "
            f"{_fmt(r.pyamg_solve_ms, '.1f')} | {r.tight_ms:.1f} ({r.tight_iterations:.1f}) | "
            f"**{r.control_ms:.1f}** ({r.control_iterations:.2f}) | "
            f"{_fmt(r.speedup(r.pyamg_setup_solve_ms), '.1f')}× | "
            f"{_fmt(r.speedup(r.pyamg_solve_ms), '.1f')}× | {_fmt(r.angle_deg, '.2e')} | "
            f"{r.equilibrium_cells:.3f} | {r.peak_mb:.0f} |"
        )
    return "\n".join(out)


def targets_3d(rows: list[Row3], step: StepRow | None) -> str:
    out = ["| target | measured | met |", "|---|---|---|"]

    def line(name, value, ok):
        out.append(f"| {name} | {value} | {'yes' if ok else 'no'} |")

    by = {r.grid[0]: r for r in rows}
    small, big = by.get(64), by.get(128)
    if small is not None:
        for label, peer, want in (
            ("PyAMG solve only", small.pyamg_solve_ms, SOLVE_TARGET),
            ("PyAMG set-up + solve", small.pyamg_setup_solve_ms, SETUP_SOLVE_TARGET),
        ):
            got = small.speedup(peer)
            if math.isfinite(got):
                line(f"64³ control update vs {label} ≥ {want:g}×", f"{got:.1f}×", got >= want)
    if small is not None and big is not None:
        q = big.control_ms / small.control_ms
        line(f"time(128³)/time(64³) ≤ {RATIO_TARGET:g}", f"{q:.1f}", q <= RATIO_TARGET)
    if step is not None:
        line(f"cage-3d at {step.cells} cells ≥ {RATE_TARGET:g} steps/s", f"{step.steps_per_s:.1f}",
             step.steps_per_s >= RATE_TARGET)  # fmt: skip
    if big is not None:
        line("peak memory of a 128³ field < 1 GB", f"{big.peak_mb:.0f} MB",
             big.peak_mb < MEMORY_TARGET_MB)  # fmt: skip
    return "\n".join(out)


def run_3d(args) -> int:
    """Run the 3-D benchmark for parsed ``args``; print the tables (and write them)."""
    text = report_3d(args)
    print(text)
    if args.write:
        _write_report_3d(args.write, text, args)
    return 0


def _write_report_3d(path: str, text: str, args) -> None:
    from ..core.compiled import HAVE_NUMBA
    from ..core.files import write_text

    cmd = "python benchmarks/bench_field.py --dim 3" + (" --quick" if args.quick else "")
    intro = __doc__.split("\n\n", 1)[1].replace("\n", " ").strip()
    write_text(
        path,
        f"""# Field solver performance in 3-D

Measured with `{cmd} --write {path}` at commit `{_git_rev()}` on {machine()}; one core
(`OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1`), Numba kernels:
{"yes" if HAVE_NUMBA else "no (NumPy fallback)"}. {intro}

{text}
""",
    )


def report_3d(args) -> str:
    """The 3-D tables as markdown."""
    from ..scenarios import load_scenario

    cells = args.cells or ([32, 40] if args.quick else [64, 128])
    steps = 4 if args.quick else 20
    rows = []
    for c in cells:
        rows.append(measure_3d(c, steps=steps, peers=True))
        print(f"  {c}³ done", file=sys.stderr, flush=True)
    rate_cells = 30 if args.quick else 64
    step = step_breakdown(
        rate_cells, steps=6 if args.quick else 100, scenario=load_scenario("cage-3d")
    )
    text = table_3d(rows)
    text += (
        f"\n\n## `cage-3d`, whole steps\n\nThe built-in scenario with {rate_cells} cells "
        f"along the longest side of its 10 × 10 × 6 hall ({step.grid} cells), stepped "
        "without stopping at capture.\n\n" + step_table([step])
    )
    text += "\n\n## Targets (issue 9)\n\n" + targets_3d(rows, step)
    return text
