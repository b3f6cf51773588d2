"""The benchmarks' reports: their rows, tables, targets and the machine they ran on.

The planar measurements (:mod:`evade.bench.plane`) and the spatial ones
(:mod:`evade.bench.space`) fill the rows defined here; the tables, the verdicts on the
targets, the description of the machine and threads, and the written report come from here.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import statistics
import subprocess

TOL = 1e-8
#: steps of the default simulation run before the measured control update
WARM_STEPS = 10
#: the fewest interleaved repeats of the equal-terms comparison
MIN_REPEATS = 5
#: the most PyAMG CG iterations tried for the accuracy rule's bounds
MOST_ITERATIONS = 50


@dataclasses.dataclass
class EqualRow:
    """The control update against PyAMG on equal terms (:func:`equal_terms`).

    Times are lists, one per interleaved repeat (evade, PyAMG solve, PyAMG set-up + solve,
    then again); errors are ``(degrees, cells)``: ∇V's direction at the evader and N against
    the reference solve of the same system.
    """

    grid: str  # e.g. "256×256"
    unknowns: int
    bounds: tuple[float, float]  # the accuracy rule's (degrees, cells)
    control_ms: list[float]  # evade's control update (accuracy rule)
    control_iterations: list[int]  # its iterations, per repeat
    pyamg_iterations: int  # k: the fewest CG iterations within the bounds (0: none)
    pyamg_solve_ms: list[float]  # k iterations, the hierarchy built beforehand
    pyamg_setup_solve_ms: list[float]  # the hierarchy's set-up, then k iterations
    control_error: tuple[float, float]
    pyamg_error: tuple[float, float]  # PyAMG's k-iteration iterate
    pyamg_error_before: tuple[float, float] | None  # its (k − 1)-iteration one (None: k = 1)
    start_error: tuple[float, float]  # the warm start itself, before any iteration
    reference: str = "the direct solve"
    # where the update is outside the bounds: evade stopped at the largest residual
    # tolerance (1e-1, 1e-2, …) whose solution is within them (None: the update is)
    held_tol: float | None = None
    held_ms: list[float] = dataclasses.field(default_factory=list)
    held_iterations: list[int] = dataclasses.field(default_factory=list)
    held_error: tuple[float, float] | None = None
    # one V-cycle of the update's own hierarchy on its system, per repeat (after the
    # update; empty: not measured): the work around the cycle is the update's time less
    # its cycles
    vcycle_ms: list[float] = dataclasses.field(default_factory=list)

    def within(self, error: tuple[float, float]) -> bool:
        """Whether ``error`` (degrees, cells) is within the bounds."""
        return error[0] <= self.bounds[0] and error[1] <= self.bounds[1]

    def ratios(self, peer: list[float], held: bool = False) -> list[float]:
        """``peer`` over the control update's time (``held``: the held solve's), repeat by
        repeat."""
        own = self.held_ms if held else self.control_ms
        return [p / c for p, c in zip(peer, own, strict=True)]

    def equal_ratios(self, peer: list[float]) -> list[float]:
        """``peer`` over the time of evade's solve within the bounds: the update's, or the
        held solve's where the update is outside them."""
        return self.ratios(peer, held=self.held_tol is not None)


@dataclasses.dataclass
class Row:
    cells: int
    unknowns: int
    spsolve_ms: float
    pyamg_setup_solve_ms: float
    pyamg_solve_ms: float
    cold_ms: float  # evade, cold start, 1e-8
    warm_ms: float  # evade, warm start, 1e-8
    warm_iterations: int
    angle_deg: float  # the control update's ∇V direction at the evader vs the direct solve
    equilibrium_cells: float  # its N vs the direct solve's, in cells
    value_rel: float  # its V vs the direct solve's (max relative)
    peak_mb: float
    control_ms: float = math.nan  # the control update (accuracy rule, extrapolated start)
    control_iterations: int = 0
    copy_ms: float = math.nan  # a plain copy of five arrays of the grid (memory bandwidth)
    equal: EqualRow | None = None  # the equal-terms comparison on the same update

    def speedup(self, peer: float) -> float:
        """``peer`` over the control update's time."""
        return peer / self.control_ms if self.control_ms > 0 else math.nan


@dataclasses.dataclass
class StepRow:
    """Where the time of one whole simulation step goes (milliseconds per step)."""

    cells: int
    steps: int
    setup_ms: float  # once per run: the policies, the field's grid and walls
    solve_ms: float  # the Poisson evader's field solves
    evader_ms: float  # the evader's other work (basins, passes, paths)
    pursuers_ms: float
    simulator_ms: float  # the engine's own work: caps, moves along walls, capture
    step_ms: float
    pyamg_solve_ms: float  # PyAMG Ruge–Stüben solve alone (set up, warm) on the same grid
    iterations: float = math.nan  # multigrid-CG iterations per field solve (mean)
    grid: str = ""  # the field's cells, e.g. "64×64" (default: cells × cells)
    evader: str = ""  # the evader policy of the run
    cycle_ms: float = math.nan  # one V-cycle of the evader's field, timed after the run

    @property
    def steps_per_s(self) -> float:
        return 1e3 / self.step_ms


@dataclasses.dataclass
class AccuracyRow:
    """The control updates of a whole run against direct solves of the same systems."""

    cells: int
    steps: int
    checked: int  # steps compared with the direct solve
    worst_angle_deg: float  # ∇V direction at the evader
    worst_equilibrium_cells: float  # N
    mean_iterations: float


def accuracy_table(rows: list[AccuracyRow]) -> str:
    head = (
        "| grid | steps | compared with the direct solve | worst ∇V angle at the evader ° "
        "| worst N error (cells) | iterations per solve |"
    )
    lines = [head, "|" + "---|" * 6]
    for r in rows:
        lines.append(
            f"| {r.cells}×{r.cells} | {r.steps} | {r.checked} | {r.worst_angle_deg:.3f} "
            f"| {r.worst_equilibrium_cells:.3f} | {r.mean_iterations:.2f} |"
        )
    return "\n".join(lines)


@dataclasses.dataclass
class BatchRow:
    """Many fields of one world (:class:`~evade.FieldBatch`) against one at a time."""

    cells: int
    size: int
    setup_lone_ms: float  # set-up of ``size`` separate fields
    setup_batch_ms: float  # set-up of one batch of ``size``
    lone_ms: float  # control update per field, separate fields one after the other
    batch_ms: dict  # threads → control update per field in the batch


def batch_table(rows: list[BatchRow]) -> str:
    """The batch table: set-up once for all, and the control update per field."""
    head = (
        "| grid | fields | set-up ms: separate fields / one batch | control update ms per "
        "field: one at a time | batch, per thread count | batch vs one at a time |"
    )
    lines = [head, "|" + "---|" * 6]
    for r in rows:
        best = min(r.batch_ms.values())
        per = ", ".join(
            f"{t} thread{'s' if t > 1 else ''}: {ms:.2f}" for t, ms in r.batch_ms.items()
        )
        lines.append(
            f"| {r.cells}×{r.cells} | {r.size} | {r.setup_lone_ms:.0f} / {r.setup_batch_ms:.0f} "
            f"| {r.lone_ms:.2f} | {per} | {r.lone_ms / best:.2f}× |"
        )
    return "\n".join(lines)


def step_table(rows: list[StepRow]) -> str:
    """The whole-step table: set-up once, then per step the solve, policy and simulator."""
    head = (
        "| grid | steps | set-up ms (once) | field solve ms (iters) | evader's other work ms "
        "| pursuers ms | simulator ms | whole step ms | steps/s | PyAMG solve-only to 1e-8 ms "
        "| step / PyAMG solve to 1e-8 | one V-cycle ms | step / V-cycle |"
    )
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        who = f" `{r.evader}`" if r.evader else ""
        lines.append(
            f"| {r.grid or f'{r.cells}×{r.cells}'}{who} | {r.steps} | {r.setup_ms:.1f} "
            f"| {r.solve_ms:.2f} "
            f"({r.iterations:.2f}) "
            f"| {r.evader_ms:.2f} | {r.pursuers_ms:.3f} | {r.simulator_ms:.2f} "
            f"| {r.step_ms:.2f} | {r.steps_per_s:.0f} | {r.pyamg_solve_ms:.2f} "
            f"| {r.step_ms / r.pyamg_solve_ms:.2f} | {r.cycle_ms:.3f} "
            f"| {r.step_ms / r.cycle_ms:.1f} |"
        )
    return "\n".join(lines)


def machine() -> str:
    """The CPU, its cores, Python and the versions of the numerical packages."""
    from importlib import metadata

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = []
    for name, dist in (("NumPy", "numpy"), ("SciPy", "scipy"), ("PyAMG", "pyamg"),
                       ("Numba", "numba")):  # fmt: skip
        try:
            versions.append(f"{name} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name} not installed")
    python = f"Python {platform.python_version()}"
    return f"{cpu}; {os.cpu_count()} cores; {python}; " + ", ".join(versions)


def threads() -> str:
    """The thread settings this process runs under, as the report states them: one core when
    the benchmark script pinned them (``benchmarks/bench_field.py`` does, before NumPy is
    imported), what the environment says otherwise (``evade bench`` does not pin them)."""
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")
    values = {v: os.environ.get(v) for v in names}
    if all(x == "1" for x in values.values()):
        return "one core (`OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1`)"
    shown = " ".join(f"{k}={v if v is not None else 'unset'}" for k, v in values.items())
    return f"threads not pinned (`{shown}`)"


def load_average() -> str:
    """The 1-minute load average now (others' work on a shared machine), or ''."""
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except (AttributeError, OSError):
        return ""


def _spread(values: list[float], spec: str, unit: str = "") -> str:
    """``median (min–max)`` of ``values``."""
    med, lo, hi = statistics.median(values), min(values), max(values)
    return f"{med:{spec}}{unit} ({lo:{spec}}–{hi:{spec}}{unit})"


def _errors(e: tuple[float, float] | None) -> str:
    return "-" if e is None else f"{e[0]:.2e}° / {e[1]:.3f}"


def equal_table(rows: list[EqualRow]) -> str:
    """The headline: the control update against PyAMG on equal terms (median and range of
    the interleaved repeats; the ratios repeat by repeat). Where the update is outside the
    bounds its row says so, and a second row has evade's solve held to them."""
    if not rows:
        return "(PyAMG is not installed: no equal-terms comparison)"
    deg, cells = rows[0].bounds
    bound = f"{deg:g}° / {cells:g} cells"
    head = (
        "| grid | unknowns | **evade** ms (iters) | one V-cycle ms | evade / V-cycle "
        f"| PyAMG solve only: k CG iterations to "
        f"{bound} ms (k) | PyAMG set-up + k iterations ms | PyAMG solve only / evade "
        "| PyAMG set-up + solve / evade | error of evade's solve (∇V angle / N cells) "
        f"| error of PyAMG at k | at k − 1 | warm start alone within {bound} |"
    )
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        k = str(r.pyamg_iterations) if r.pyamg_iterations else f"> {MOST_ITERATIONS}"
        start = f"{'yes' if r.within(r.start_error) else 'no'} ({_errors(r.start_error)})"
        peers = (
            f"| {_spread(r.pyamg_solve_ms, '.1f')} ({k}) "
            f"| {_spread(r.pyamg_setup_solve_ms, '.0f')} "
        )
        tail = f"| {_errors(r.pyamg_error)} | {_errors(r.pyamg_error_before)} | {start} |"
        held = r.held_tol is not None
        name = r.grid
        if not r.within(r.control_error):
            name += ": the accuracy rule's update, **outside the bounds** (less work, not on "
            name += "equal terms)"
        for label, ms, its, err, on in (
            (name, r.control_ms, r.control_iterations, r.control_error, False),
            (f"{r.grid}: evade stopped at residual {r.held_tol or 0:g} (the largest power "
             "of ten within the bounds)", r.held_ms, r.held_iterations, r.held_error, True),
        ):  # fmt: skip
            if on and not held:
                continue
            it = "/".join(str(i) for i in sorted(set(its)))
            bold = "**" if r.within(err) else ""
            lines.append(
                f"| {label} | {r.unknowns:,} | {bold}{_spread(ms, '.2f')}{bold} ({it}) "
                + _cycle_cells(r, ms)
                + peers
                + f"| {bold}{_spread(r.ratios(r.pyamg_solve_ms, on), '.1f', '×')}{bold} "
                f"| {_spread(r.ratios(r.pyamg_setup_solve_ms, on), '.0f', '×')} "
                f"| {_errors(err)} " + tail
            )
    return "\n".join(lines)


def _cycle_cells(r: EqualRow, ms: list[float]) -> str:
    """The V-cycle's columns of a row: its time and the update's in V-cycles (medians)."""
    if not r.vcycle_ms:
        return "| - | - "
    cyc = statistics.median(r.vcycle_ms)
    return f"| {_spread(r.vcycle_ms, '.2f')} | {statistics.median(ms) / cyc:.1f} "


def equal_preface(rows: list[EqualRow], what: str) -> str:
    """The paragraph above the equal-terms table: what is compared, how, on which machine."""
    if not rows:
        return ""
    deg, cells = rows[0].bounds
    n = min(len(r.control_ms) for r in rows)
    return (
        f"{what} Both start from the field's own warm start of the previous solution "
        "(`warm_start`: extrapolated in time) and solve the same system (`system()`'s "
        "matrix). evade stops by its accuracy rule: the estimated error of ∇V's direction at "
        f"the evader below {deg:g}° and of N below {cells:g} cells. PyAMG (Ruge–Stüben, CG "
        "acceleration) stops after the fewest CG iterations k ≥ 1 whose iterate is within "
        f"{deg:g}° and {cells:g} cells of {rows[0].reference} (k found beforehand and "
        "untimed: an oracle PyAMG does not have; iterate k − 1 is outside). evade's update "
        "is checked against the same bounds; where it is outside them (the rule's estimate "
        "missed), its row says so, as it does less work than PyAMG's iterate, and a second "
        "row has evade's solve from the same start stopped at the largest residual "
        "tolerance 1e-1, 1e-2, … whose solution is within them (found the same way, "
        "untimed): that row is the equal-terms one. "
        '"PyAMG solve only" has the hierarchy built beforehand; "set-up + k iterations" builds it '
        "too (what a loop pays when the matrix changes). The last column says whether the "
        "warm start alone, with no iteration, is already within the bounds (neither solver "
        'can know that without iterating; both do at least one iteration). "One V-cycle" '
        "is the update's own multigrid cycle on its system, timed after each update; "
        '"evade / V-cycle" is the update in cycles: the update does one cycle per CG '
        "iteration, the rest is the work around it (system and hierarchy updates, warm "
        "start, the accuracy rule's looks, CG's vector work, the solution). Times: median "
        f"(min–max) of {n} interleaved repeats (evade, PyAMG solve, PyAMG set-up + solve, "
        "again; evade's held solve after its update), the ratios taken repeat by repeat. "
        "Machine: "
        f"{machine()}; {threads()}."
    )


def table(rows: list[Row], rate: float | None, rate_cells: int = 256) -> str:
    head = (
        "| grid | spsolve ms | PyAMG set-up+solve to 1e-8 ms | PyAMG solve-only to 1e-8 ms "
        "| evade 1e-8 cold ms | evade 1e-8 warm ms (iters) | control update ms (iters) "
        "| spsolve / update | PyAMG s+s to 1e-8 / update | PyAMG solve to 1e-8 / update "
        "| ∇V angle ° | N error (cells) | V rel. error | peak MB |"
    )
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        lines.append(
            f"| {r.cells}×{r.cells} | {r.spsolve_ms:.1f} | {r.pyamg_setup_solve_ms:.1f} "
            f"| {r.pyamg_solve_ms:.1f} | {r.cold_ms:.1f} | {r.warm_ms:.2f} ({r.warm_iterations}) "
            f"| {r.control_ms:.2f} ({r.control_iterations}) "
            f"| {r.speedup(r.spsolve_ms):.0f}× | {r.speedup(r.pyamg_setup_solve_ms):.1f}× "
            f"| {r.speedup(r.pyamg_solve_ms):.1f}× | {r.angle_deg:.2e} "
            f"| {r.equilibrium_cells:.3f} | {r.value_rel:.1e} | {r.peak_mb:.0f} |"
        )
    if len(rows) >= 2:
        a, b = rows[0], rows[-1]
        ratio = b.control_ms / a.control_ms
        cells_ratio = (b.cells / a.cells) ** 2
        copy = b.copy_ms / a.copy_ms
        lines.append("")
        lines.append(
            f"Control-update time ratio {b.cells}²/{a.cells}²: {ratio:.1f} for "
            f"{cells_ratio:.0f}× the cells. For scale, a plain copy of five arrays of the "
            f"grid's size (the arrays a smoothing sweep streams) takes {copy:.1f}× as long at "
            f"{b.cells}² as at {a.cells}²: the small grid's arrays stay in the caches, the large "
            "one's come from main memory."
        )
    if rate is not None:
        lines.append("")
        lines.append(
            f"Default simulation at {rate_cells}×{rate_cells}: {rate:.0f} steps per second."
        )
    return "\n".join(lines)


# the control update's first targets: (grid, × PyAMG solve only, × PyAMG set-up + solve)
TARGETS = {256: (15.0, 30.0), 1024: (15.0, 50.0)}
RATIO_TARGET = 18.0  # time(1024²) / time(256²)
STEP_TARGET = 0.1  # whole step at 256² over PyAMG's solve alone
RATE_TARGET = 2000.0  # whole steps per second at 64²

#: the verdict of a speed target met only against the peers that do more work
ONLY_1E8 = "met on the 1e-8 comparison, not on equal terms"

# the later targets: the control update ≥ this × PyAMG's solve alone on equal terms, and
# the update in V-cycles (the work round the cycle no more than the cycle itself: ≤ 2)
TARGETS_20 = {256: 10.0, 1024: 10.0}
CYCLES_TARGET = 2.0


def cycle_target(equal: EqualRow | None):
    """``(measured, met)`` of "the control update costs at most :data:`CYCLES_TARGET` V-cycles"
    (median update over median cycle), or None without cycle timings."""
    if equal is None or not equal.vcycle_ms:
        return None
    cyc = statistics.median(equal.vcycle_ms)
    q = statistics.median(equal.control_ms) / cyc
    return f"{q:.1f} V-cycles (one V-cycle {cyc:.2f} ms)", q <= CYCLES_TARGET


def speed_target(equal: EqualRow | None, peer: str, old: float, want: float):
    """``(measured, met)`` of a "control update ≥ ``want``× PyAMG" target: the equal-terms
    ratio (median and range; ``peer``: ``"solve"`` or ``"setup_solve"``) first, then the
    one against PyAMG to 1e-8 (``old``)."""
    text = f"to 1e-8: {old:.1f}×"
    if equal is None:
        return text, "yes" if old >= want else "no"
    ratios = equal.equal_ratios(getattr(equal, f"pyamg_{peer}_ms"))
    got = statistics.median(ratios)
    how = "" if equal.held_tol is None else f" (evade at residual {equal.held_tol:g})"
    text = f"equal terms{how}: {_spread(ratios, '.1f', '×')}; " + text
    return text, "yes" if got >= want else ONLY_1E8 if old >= want else "no"


def targets(rows: list[Row], rate: float | None, rate_cells: int, steps=(), runs=()) -> str:
    """The planar benchmark's targets next to what was measured (``steps``: whole-step rows;
    ``runs``: accuracy along runs). The speed targets against PyAMG are judged on equal terms."""
    out = ["| target | measured | met |", "|---|---|---|"]

    def line(name, value, ok):
        met = ok if isinstance(ok, str) else "yes" if ok else "no"
        out.append(f"| {name} | {value} | {met} |")

    by = {r.cells: r for r in rows}
    for c, (xso, xrs) in TARGETS.items():
        r = by.get(c)
        if r is None:
            continue
        for label, peer, old, want in (
            ("PyAMG solve only", "solve", r.pyamg_solve_ms, xso),
            ("PyAMG set-up + solve", "setup_solve", r.pyamg_setup_solve_ms, xrs),
        ):
            line(f"{c}² control update vs {label} ≥ {want:g}×",
                 *speed_target(r.equal, peer, r.speedup(old), want))  # fmt: skip
    for c, want in TARGETS_20.items():
        r = by.get(c)
        if r is None:
            continue
        line(f"{c}² control update vs PyAMG solve only ≥ {want:g}× (later target)",
             *speed_target(r.equal, "solve", r.speedup(r.pyamg_solve_ms), want))  # fmt: skip
        cyc = cycle_target(r.equal)
        if cyc is not None:
            line(f"{c}² control update ≤ {CYCLES_TARGET:g} V-cycles (later target)", *cyc)
    if 256 in by and 1024 in by:
        ratio = by[1024].control_ms / by[256].control_ms
        copy = by[1024].copy_ms / by[256].copy_ms
        got = f"{ratio:.1f} (a plain copy of the arrays: {copy:.1f})"
        line(f"time(1024²)/time(256²) ≤ {RATIO_TARGET:g}", got, ratio <= RATIO_TARGET)
    # the paper's plain field (the comparison the field's targets were set on), and the
    # registered default's rows where the table has them
    sb = {r.cells: r for r in steps if r.evader in ("", "poisson-paper")}
    sd = {r.cells: r for r in steps if r.evader == "poisson"}
    if 256 in sb and math.isfinite(sb[256].pyamg_solve_ms):
        q = sb[256].step_ms / sb[256].pyamg_solve_ms
        got, ok = f"to 1e-8: {q:.2f}", q <= STEP_TARGET
        eq = by[256].equal if 256 in by else None
        if eq is not None:
            q2 = sb[256].step_ms / statistics.median(eq.pyamg_solve_ms)
            got = (
                f"against PyAMG's {eq.pyamg_iterations} iteration(s) of the equal-terms table: "
                f"{q2:.2f}; {got}"
            )
            ok = "yes" if q2 <= STEP_TARGET else ONLY_1E8 if ok else "no"
        line(f"whole step at 256² / PyAMG solve alone ≤ {STEP_TARGET:g}", got, ok)
    for who, table in (("the paper's plain field", sb), ("the default `poisson`", sd)):
        if 64 in table:
            r = table[64]
            got = f"{r.steps_per_s:,.0f} (a step is {r.step_ms / r.cycle_ms:.1f} V-cycles)"
            line(f"whole steps per second at 64², {who}, ≥ {RATE_TARGET:,.0f}", got,
                 r.steps_per_s >= RATE_TARGET)  # fmt: skip
    if 1024 in by:
        line("peak memory of a 1024² field < 400 MB", f"{by[1024].peak_mb:.0f} MB",
             by[1024].peak_mb < 400)  # fmt: skip
    worst_angle = max([r.angle_deg for r in rows] + [r.worst_angle_deg for r in runs])
    worst_eq = max([r.equilibrium_cells for r in rows] + [r.worst_equilibrium_cells for r in runs])
    line("control updates: ∇V direction at the evader within 0.5° of the direct solve",
         f"{worst_angle:.2e}°", worst_angle <= 0.5)  # fmt: skip
    line("control updates: N within one cell of the direct solve", f"{worst_eq:.3f} cells",
         worst_eq <= 1.0)  # fmt: skip
    return "\n".join(out)


EQUAL_WHAT = (
    "The Poisson evader's control update in the default run (`ring-of-eight`, after "
    f"{WARM_STEPS} steps) against PyAMG on the same update."
)

OLD_WHAT = (
    "Peers to a relative residual of 1e-8: they do more work than the control update (its "
    "ratios are not the headline). The same system; PyAMG's solve alone starts from the same "
    'warm start, its set-up + solve and SciPy\'s `spsolve` from nothing; "evade 1e-8" is '
    "evade's own solve to 1e-8 (cold, and warm from the previous solution). Medians of "
    "repeated runs; the control update's column is the equal-terms table's median, and "
    '"∇V angle", "N error" and "V rel. error" are its differences from the direct '
    "solve of that system."
)


TARGETS_NOTE = (
    "The speed targets against PyAMG were set and first met against PyAMG to a 1e-8 "
    "residual; they are judged here on equal terms (the headline table), with the 1e-8 "
    "ratio next to it."
)


def _git_rev() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _write_report(path: str, text: str, args, load: str = "") -> None:
    from ..core.compiled import HAVE_NUMBA
    from ..core.files import write_text

    cmd = "python benchmarks/bench_field.py" + (" --quick" if args.quick else "")
    busy = f" (1-minute load average {load} at the start: a shared machine)" if load else ""
    body = f"""# Field solver performance

Measured with `{cmd} --write {path}` at commit `{_git_rev()}` on {machine()};
{threads()}, Numba kernels:
{"yes" if HAVE_NUMBA else "no (NumPy fallback)"}{busy}. Every peer runs in the same process
and on the same discrete system as the control update, which stops by the accuracy rule
(∇V's direction at the evader and N converged; docs/model.md §4). Timings move between runs
on a shared machine; read the ratios.

{text}
"""
    write_text(path, body)
