"""The planar field-solver benchmark (``benchmarks/bench_field.py``, ``evade bench``).

Workload (issues 3 and 8): the default scenario (``ring-of-eight``) run at the benchmark's
grid for a few steps; then the evader's next field solve, the *control update*: warm-started
from the previous step's solution (extrapolated in time), stopped by the accuracy rule
(:class:`~evade.Accuracy`: ∇V's direction at the evader and N converged). Its accuracy is
measured against a direct solve of the very same system.

The headline (:func:`equal_terms`) compares it with PyAMG on equal terms: the same system
(:meth:`~evade.PoissonField.system`), the same start (the field's own
:meth:`~evade.PoissonField.warm_start` of the previous solution), PyAMG Ruge–Stüben with CG
stopped at the fewest iterations whose iterate is within the accuracy rule's bounds of the
direct solve (found beforehand, untimed), its solve alone (hierarchy built) and its set-up +
solve; the median and range of interleaved repeats. A second table has the peers stopping at
a relative residual of 1e-8, which do more work than the control update: SciPy ``spsolve``;
PyAMG Ruge–Stüben set-up + solve (what a PyAMG loop pays when the matrix changes); PyAMG
solve only with the hierarchy built and the same warm start; evade's own solve at 1e-8 (cold
and warm). Times are on one core under the benchmark script (the report states the
threads). :func:`step_breakdown` times whole simulation steps of the default scenario,
split into the set-up, the field solve, the evader's other work, the pursuers and the
simulator, next to PyAMG's solve to 1e-8 on the same grid.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc

import numpy as np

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


def _median_ms(fn, repeats: int, setup=None) -> float:
    ts = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)


def copy_ms(cells: int, arrays: int = 5, repeats: int = 30) -> float:
    """Milliseconds to copy ``arrays`` float64 arrays of ``cells``² (memory bandwidth)."""
    src = [np.random.default_rng(k).random((cells, cells)) for k in range(arrays)]
    out = np.empty((cells, cells))

    def run():
        for a in src:
            np.copyto(out, a)

    run()
    return _median_ms(run, repeats)


def workload(scenario=None):
    """(scenario, pursuers before, pursuers after one step, the evader's position)."""
    from ..scenarios import load_scenario
    from ..sim import simulate

    sc = load_scenario("ring-of-eight") if scenario is None else scenario
    res = simulate(sc.with_(sim=dict(steps=1)), stop_on_capture=False)
    return sc, res.pursuers[0], res.pursuers[1], res.evader[1]


def control_workload(cells: int, scenario=None, steps: int = WARM_STEPS, *, discs: bool = False):
    """The default simulation at ``cells`` after ``steps`` steps: ``(scenario, evader policy,
    its last solution, the pursuers and the evader now)``; the next control update solves
    for these pursuers from that solution. With ``discs=True`` a sixth item, ``(centres,
    radius)``: the discs the evader's next solve is for (its ``reach`` grows them,
    :meth:`~evade.policies.evaders.poisson.PoissonEvader.discs_for`)."""
    from ..scenarios import load_scenario
    from ..sim import Engine

    sc = load_scenario("ring-of-eight") if scenario is None else scenario
    sc = sc.with_(field=dict(cells=cells), sim=dict(steps=steps + 1))
    eng = Engine(sc, stop_on_capture=False)
    eng.reset()
    for _ in range(steps):
        eng.step()
    ev = eng.evader
    out = (sc, ev, ev.solution, eng.state.pursuers.copy(), eng.state.evader.copy())
    if discs:
        found = ev.discs_for(eng.state) if hasattr(ev, "discs_for") else None
        out += (found if found is not None else (out[3], sc.pursuers.radius),)
    return out


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    # atan2 of cross and dot products resolves tiny angles that acos rounds to zero
    return math.degrees(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(np.dot(a, b))))


def field_peak_mb(sc, cells: int, P, radius: float, x, accuracy):
    """``(MB, field)``: the peak memory (tracemalloc) of a field of ``sc`` alone at ``cells``,
    its grid, set-up, workspace and hierarchy and two solutions (a cold one, then a control
    update from it for the evader at ``x``)."""
    from ..fields import PoissonField

    tracemalloc.start()
    try:
        lone = PoissonField.from_config(sc.world, dataclasses.replace(sc.field, cells=cells))
        first = lone.solve(P, radius)
        lone.solve(P, radius, x0=first, accuracy=accuracy, points=np.asarray(x)[None, :])
        return tracemalloc.get_traced_memory()[1] / 2**20, lone
    finally:
        tracemalloc.stop()


def _ms(fn):
    """``(milliseconds, result)`` of ``fn()``, with the cyclic garbage collector off (no
    collection of another's garbage inside a timing; reference counting still frees)."""
    on = gc.isenabled()
    gc.disable()
    try:
        t = time.perf_counter()
        out = fn()
        return 1e3 * (time.perf_counter() - t), out
    finally:
        if on:
            gc.enable()


def fewest_iterations(iterate, error, bounds, most: int = MOST_ITERATIONS):
    """The fewest iterations ``k ≥ 1`` whose iterate is within ``bounds``.

    ``iterate(k)`` is the iterate after ``k`` iterations, ``error(v)`` its ``(degrees,
    cells)`` against the reference. Returns ``(k, its error, the (k − 1)-iteration one's or
    None for k = 1)``; ``k = 0`` (and the last error) when none of the first ``most`` is.
    """
    before = None
    for k in range(1, most + 1):
        e = error(iterate(k))
        if e[0] <= bounds[0] and e[1] <= bounds[1]:
            return k, e, before
        before = e
    return 0, before, None


def equal_terms(
    grid: str, A, b, x0, error, bounds, rewind, control, repeats: int = MIN_REPEATS,
    reference: str = "the direct solve",
) -> EqualRow | None:  # fmt: skip
    """The control update against PyAMG on equal terms; None without PyAMG.

    ``A x = b`` is the update's system, ``x0`` the field's own warm start for it (what the
    update starts from), ``error(v)`` a cell vector's ``(degrees, cells)`` against
    ``reference``, ``bounds`` the accuracy rule's. PyAMG Ruge–Stüben with CG from ``x0``
    stops at the fewest iterations ``k`` whose iterate is within ``bounds`` (found first,
    untimed: PyAMG itself has no such rule). ``control()`` is the update (the accuracy
    rule), ``control(tol)`` the same solve stopped at the relative residual ``tol`` instead.
    Where the update itself is outside ``bounds`` (the rule's estimate missed), it does less
    work than PyAMG's iterate: evade is then also timed at the largest ``tol`` of 1e-1,
    1e-2, … whose solution is within them (found the same way, untimed; ``held_*``). Then
    ``max(repeats, MIN_REPEATS)`` interleaved repeats: ``rewind()`` (untimed: the field back
    at the previous step, so that every update is the same), the control update (and the
    held one), PyAMG's ``k`` iterations with the hierarchy built beforehand, PyAMG's set-up
    + ``k`` iterations.
    """
    try:
        import pyamg
    except ImportError:
        return None
    A = A.tocsr()
    x0 = np.asarray(x0, dtype=float).ravel()

    def solve(ml, k):
        # tol 0: exactly k iterations
        return ml.solve(b, x0=x0, tol=0.0, maxiter=k, accel="cg")

    def within(e):
        return e[0] <= bounds[0] and e[1] <= bounds[1]

    ml = pyamg.ruge_stuben_solver(A)
    k, err, before = fewest_iterations(lambda k: solve(ml, k), error, bounds)
    steps = k or MOST_ITERATIONS
    rewind()
    own = error(np.nan_to_num(control().V).ravel())
    held = held_error = None
    if not within(own):
        for m in range(1, 13):
            rewind()
            e = error(np.nan_to_num(control(10.0**-m).V).ravel())
            if within(e):
                held, held_error = 10.0**-m, e
                break
    ctl, its, hms, hits, so, ss = [], [], [], [], [], []
    for _ in range(max(repeats, MIN_REPEATS)):
        rewind()
        ms, out = _ms(control)
        ctl.append(ms)
        its.append(out.iterations)
        if held is not None:
            rewind()
            ms, out = _ms(lambda: control(held))
            hms.append(ms)
            hits.append(out.iterations)
        so.append(_ms(lambda: solve(ml, steps))[0])
        ss.append(_ms(lambda: solve(pyamg.ruge_stuben_solver(A), steps))[0])
    return EqualRow(
        grid, A.shape[0], (float(bounds[0]), float(bounds[1])), ctl, its, k, so, ss, own,
        err, before, error(x0), reference, held, hms, hits, held_error,
    )  # fmt: skip


def measure(cells: int, repeats: int = 5, scenario=None, peers: bool = True) -> Row:
    """One row of the tables for a grid of ``cells`` along the longer side (with the
    equal-terms comparison in ``equal`` when ``peers`` and PyAMG is installed)."""
    import scipy.sparse.linalg as spla

    from ..fields import FieldSolution

    # the evader's next solve: for the discs it solves for (grown by ``reach``), from its
    # last solution (for the discs of the step before, ``ev.discs``)
    sc, ev, prev, _, x, (P, delta) = control_workload(cells, scenario, discs=True)
    field = ev.field
    accuracy = ev.accuracy
    before = ev.discs

    def rewind():
        # the system and the hierarchy back at the previous step's discs (a cheap solve),
        # so that the update re-assembles and updates what a step does
        field.solve(*before, tol=0.5)

    def control(tol=None):
        if tol is not None:  # stopped at a residual instead of by the accuracy rule
            return field.solve(P, delta, x0=prev, tol=tol)
        return field.solve(P, delta, x0=prev, tol=TOL, accuracy=accuracy, points=x[None, :])

    peak_mb = field_peak_mb(sc, cells, P, delta, x, accuracy)[0]

    ref = field.solve(P, delta, method="direct")
    A, b = field.system(P, delta)
    A, b = A.tocsr(), b.copy()
    # the update's own start: the field's warm start of the previous solution
    rewind()
    st, _, area, phi_c = field.assemble(P, delta)
    x0 = field.warm_start(prev, st).ravel()
    area, phi_c = area.copy(), phi_c.copy()
    gr, nr = ref.gradient([x])[0], ref.equilibrium()

    def error(v):
        sol = FieldSolution(field, np.reshape(v, field.shape), area, phi_c, [], [], 0, "")
        dn = float(np.linalg.norm(sol.equilibrium() - nr)) / field.h
        return _angle(sol.gradient([x])[0], gr), dn

    grid = f"{cells}×{cells}"
    bounds = (accuracy.angle, accuracy.equilibrium)
    equal = None
    if peers:
        equal = equal_terms(grid, A, b, x0, error, bounds, rewind, control, repeats)
    if equal is not None:
        control_ms = statistics.median(equal.control_ms)
    else:
        control_ms = _median_ms(control, max(repeats, MIN_REPEATS), setup=rewind)
    warm_ms = _median_ms(lambda: field.solve(P, delta, x0=prev, tol=TOL), repeats)
    cold_ms = _median_ms(lambda: field.solve(P, delta, tol=TOL), repeats)
    warm = field.solve(P, delta, x0=prev, tol=TOL)
    rewind()
    fast = control()

    sp_reps = max(1, min(repeats, 2 if cells >= 512 else repeats))
    A_csc = A.tocsc()
    sp_ms = _median_ms(lambda: spla.spsolve(A_csc, b), sp_reps)

    rs_ms = solve_ms = math.nan
    if peers:
        rs_ms, solve_ms = pyamg_peer_ms(A, b, x0, sp_reps, repeats)

    gx = fast.gradient([x])[0]
    m = ref.active
    vrel = float(np.max(np.abs(fast.V[m] - ref.V[m])) / np.max(np.abs(ref.V[m])))
    eq = float(np.linalg.norm(fast.equilibrium() - nr) / field.h)
    return Row(
        cells, int(np.prod(field.shape)), sp_ms, rs_ms, solve_ms, cold_ms, warm_ms,
        warm.iterations, _angle(gx, gr), eq, vrel, peak_mb, control_ms, fast.iterations,
        copy_ms(cells), equal,
    )  # fmt: skip


def pyamg_peer_ms(A, b, x0, setup_repeats: int, solve_repeats: int) -> tuple[float, float]:
    """PyAMG's Ruge–Stüben CG on ``A x = b`` to :data:`TOL`: the median ms of set-up + solve
    (``setup_repeats`` runs; NaN for 0) and of the solve alone from ``x0`` (``solve_repeats``
    runs, the hierarchy set up once). NaN for both without PyAMG (the ``bench`` extra)."""
    try:
        import pyamg
    except ImportError:
        return math.nan, math.nan
    A = A.tocsr()

    def setup_solve():
        pyamg.ruge_stuben_solver(A).solve(b, tol=TOL, accel="cg")

    rs_ms = _median_ms(setup_solve, setup_repeats) if setup_repeats else math.nan
    ml = pyamg.ruge_stuben_solver(A)
    return rs_ms, _median_ms(lambda: ml.solve(b, x0=x0, tol=TOL, accel="cg"), solve_repeats)


def simulation_rate(cells: int = 256, steps: int = 100) -> float:
    """Steps per second of the default simulation with the field at ``cells``."""
    from ..scenarios import load_scenario
    from ..sim import simulate

    sc = load_scenario("ring-of-eight")
    sc = sc.with_(field=dict(cells=cells), sim=dict(steps=steps))
    simulate(sc.with_(sim=dict(steps=2)))  # compile and warm caches
    t = time.perf_counter()
    res = simulate(sc, stop_on_capture=False)
    return res.steps / (time.perf_counter() - t)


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

    @property
    def steps_per_s(self) -> float:
        return 1e3 / self.step_ms


def step_breakdown(cells: int, steps: int = 100, scenario=None, peers: bool = True) -> StepRow:
    """Time a run of the default simulation at ``cells``, split into its parts.

    The run is the default scenario (``ring-of-eight``) stepped by :class:`~evade.Engine`
    without stopping at capture, after one warm-up run (compiled kernels loaded). The field
    solve is timed inside the evader's step, so "evader" is what the policy does besides.
    """
    from ..scenarios import load_scenario
    from ..sim import Engine

    sc = load_scenario("ring-of-eight") if scenario is None else scenario
    sc = sc.with_(field=dict(cells=cells), sim=dict(steps=steps))
    eng = Engine(sc, stop_on_capture=False)
    eng.reset()
    for _ in range(3):
        eng.step()  # compile and warm caches
    t = time.perf_counter()
    eng.reset()
    setup = time.perf_counter() - t
    spent = {"solve": 0.0, "evader": 0.0, "pursuers": 0.0}

    def timed(fn, key):
        def run(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0

        return run

    ev, pu = eng.evader, eng.pursuers
    field = getattr(ev, "field", None)  # the Poisson evader's PoissonField
    its = []
    if field is not None:
        solve = timed(field.solve, "solve")

        def counted(*a, **k):
            out = solve(*a, **k)
            its.append(out.iterations)
            return out

        field.solve = counted
    ev.act = timed(ev.act, "evader")
    pu.act = timed(pu.act, "pursuers")
    t = time.perf_counter()
    while not eng.done:
        eng.step()
    total = time.perf_counter() - t
    n = eng.step_count
    solve = spent["solve"]
    pyamg_ms = math.nan
    if peers and field is not None and getattr(ev, "solution", None) is not None:
        A, b = field.system(eng.state.pursuers, sc.pursuers.radius)
        _, pyamg_ms = pyamg_peer_ms(A, b, np.nan_to_num(ev.solution.V).ravel(), 0, 5)
    ms = 1e3 / n
    shape = getattr(field, "shape", None)
    grid = "×".join(str(v) for v in reversed(shape)) if shape is not None else ""
    return StepRow(
        cells, n, 1e3 * setup, solve * ms, (spent["evader"] - solve) * ms,
        spent["pursuers"] * ms, (total - spent["evader"] - spent["pursuers"]) * ms,
        total * ms, pyamg_ms, float(np.mean(its)) if its else math.nan, grid,
    )  # fmt: skip


@dataclasses.dataclass
class AccuracyRow:
    """The control updates of a whole run against direct solves of the same systems."""

    cells: int
    steps: int
    checked: int  # steps compared with the direct solve
    worst_angle_deg: float  # ∇V direction at the evader
    worst_equilibrium_cells: float  # N
    mean_iterations: float


def accuracy_along_run(cells: int, steps: int = 300, every: int = 5, scenario=None):
    """Run the default simulation at ``cells`` and compare the evader's field, every
    ``every`` steps, with a direct solve for the same pursuers (where the evader is free)."""
    from ..scenarios import load_scenario
    from ..sim import Engine

    sc = load_scenario("ring-of-eight") if scenario is None else scenario
    sc = sc.with_(field=dict(cells=cells), sim=dict(steps=steps))
    eng = Engine(sc, stop_on_capture=False)
    eng.reset()
    angle = eq = 0.0
    checked = 0
    its = []
    while not eng.done:
        x = eng.state.evader.copy()
        eng.step()
        sol = eng.evader.solution
        its.append(sol.iterations)
        if eng.step_count % every or not bool(sol.inside(x)[0]):
            continue
        ref = eng.evader.field.solve(*eng.evader.discs, method="direct")
        angle = max(angle, _angle(sol.gradient(x)[0], ref.gradient(x)[0]))
        eq = max(eq, float(np.linalg.norm(sol.equilibrium() - ref.equilibrium())) / sol.field.h)
        checked += 1
    return AccuracyRow(cells, eng.step_count, checked, angle, eq, float(np.mean(its)))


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


def batch_breakdown(cells: int, size: int = 8, steps: int = 10, scenario=None) -> BatchRow:
    """Control updates of ``size`` fields of the default scenario's world, each with its own
    pursuers (the default run's, jittered), solved one field at a time and as a batch."""
    from ..fields import FieldBatch, PoissonField

    sc, ev, _, P, x = control_workload(cells, scenario)
    cfg, delta, acc = ev.field, sc.pursuers.radius, ev.accuracy
    rng = np.random.default_rng(0)
    teams = [P + rng.normal(0.0, 0.05, P.shape) for _ in range(size)]
    pts = [x[None, :]] * size

    def make():
        return PoissonField(
            sc.world, cells=cells, C=cfg.C, q=cfg.q, g=cfg.g,
            pursuer_q=cfg.pursuer_q, pursuer_g=cfg.pursuer_g,
        )  # fmt: skip

    t = time.perf_counter()
    lone = [make() for _ in range(size)]
    setup_lone = time.perf_counter() - t
    t = time.perf_counter()
    FieldBatch(make(), size, threads=1)
    setup_batch = time.perf_counter() - t

    def run(solve_all) -> float:
        sols = solve_all(teams, None)
        ts = []
        for _ in range(steps):
            moved = [p + 0.01 for p in teams]
            t = time.perf_counter()
            sols = solve_all(moved, sols)
            ts.append(time.perf_counter() - t)
        return 1e3 * statistics.median(ts) / size

    def lone_all(teams, prev):
        prev = prev or [None] * size
        return [
            f.solve(p, delta, x0=s, accuracy=acc, points=q)
            for f, p, s, q in zip(lone, teams, prev, pts, strict=True)
        ]

    per = {}
    for threads in sorted({1, min(size, os.cpu_count() or 1)}):
        with FieldBatch(make(), size, threads=threads) as batch:
            per[threads] = run(
                lambda teams, prev, b=batch: b.solve(
                    teams, delta, x0=prev, accuracy=acc, points=pts
                )
            )
    return BatchRow(cells, size, 1e3 * setup_lone, 1e3 * setup_batch, run(lone_all), per)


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
        "| step / PyAMG solve to 1e-8 |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r.grid or f'{r.cells}×{r.cells}'} | {r.steps} | {r.setup_ms:.1f} "
            f"| {r.solve_ms:.2f} "
            f"({r.iterations:.2f}) "
            f"| {r.evader_ms:.2f} | {r.pursuers_ms:.3f} | {r.simulator_ms:.2f} "
            f"| {r.step_ms:.2f} | {r.steps_per_s:.0f} | {r.pyamg_solve_ms:.2f} "
            f"| {r.step_ms / r.pyamg_solve_ms:.2f} |"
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
        f"| grid | unknowns | **evade** ms (iters) | PyAMG solve only: k CG iterations to "
        f"{bound} ms (k) | PyAMG set-up + k iterations ms | PyAMG solve only / evade "
        "| PyAMG set-up + solve / evade | error of evade's solve (∇V angle / N cells) "
        f"| error of PyAMG at k | at k − 1 | warm start alone within {bound} |"
    )
    lines = [head, "|" + "---|" * 11]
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
                + peers
                + f"| {bold}{_spread(r.ratios(r.pyamg_solve_ms, on), '.1f', '×')}{bold} "
                f"| {_spread(r.ratios(r.pyamg_setup_solve_ms, on), '.0f', '×')} "
                f"| {_errors(err)} " + tail
            )
    return "\n".join(lines)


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
        "can know that without iterating; both do at least one iteration). Times: median "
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


# issue 8's targets: (grid, × PyAMG solve only, × PyAMG set-up + solve)
TARGETS = {256: (15.0, 30.0), 1024: (15.0, 50.0)}
RATIO_TARGET = 18.0  # time(1024²) / time(256²)
STEP_TARGET = 0.1  # whole step at 256² over PyAMG's solve alone
RATE_TARGET = 2000.0  # whole steps per second at 64²

#: the verdict of a speed target met only against the peers that do more work
ONLY_1E8 = "met on the 1e-8 comparison, not on equal terms"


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
    """Issue 8's targets next to what was measured (``steps``: whole-step rows; ``runs``:
    accuracy along runs). The speed targets against PyAMG are judged on equal terms."""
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
    if 256 in by and 1024 in by:
        ratio = by[1024].control_ms / by[256].control_ms
        copy = by[1024].copy_ms / by[256].copy_ms
        got = f"{ratio:.1f} (a plain copy of the arrays: {copy:.1f})"
        line(f"time(1024²)/time(256²) ≤ {RATIO_TARGET:g}", got, ratio <= RATIO_TARGET)
    sb = {r.cells: r for r in steps}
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
    if 64 in sb:
        got = sb[64].steps_per_s
        line(f"whole steps per second at 64² ≥ {RATE_TARGET:,.0f}", f"{got:,.0f}",
             got >= RATE_TARGET)  # fmt: skip
    if 1024 in by:
        line("peak memory of a 1024² field < 400 MB (issue 3)", f"{by[1024].peak_mb:.0f} MB",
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


def run(args) -> int:
    """Run the planar benchmark for parsed ``args``; print the tables (and write them)."""
    load = load_average()
    if args.quick:
        cells, repeats = args.cells or [64, 128], 3
    else:
        cells, repeats = args.cells or [256, 1024], args.repeats
    rows = []
    for c in cells:
        rows.append(measure(c, repeats=repeats))
        print(f"  {c}×{c} done", file=sys.stderr, flush=True)
    rate_cells = 64 if args.quick else 256
    rate = simulation_rate(cells=rate_cells, steps=20 if args.quick else 200)
    equal = [r.equal for r in rows if r.equal is not None]
    text = (
        "## The control update against PyAMG on equal terms\n\n"
        + equal_preface(equal, EQUAL_WHAT) + "\n\n" + equal_table(equal)
        + "\n\n## Peers to a 1e-8 residual (more work than the control update)\n\n"
        + OLD_WHAT + "\n\n" + table(rows, rate, rate_cells)
    )  # fmt: skip
    step_rows = [
        step_breakdown(c, steps=20 if args.quick else 300)
        for c in ([64] if args.quick else [64, 256])
    ]
    text += (
        "\n\n## The whole simulation step\n\nPyAMG's solve here is its solve alone to 1e-8 "
        "on the last step's system, from the evader's last solution.\n\n" + step_table(step_rows)
    )
    acc_rows = [
        accuracy_along_run(c, steps=40 if args.quick else 300, every=2 if args.quick else 5)
        for c in ([64] if args.quick else [64, 256])
    ]
    text += (
        "\n\n## Accuracy of the control updates along a run\n\nThe default run; every "
        "few steps the evader's field (accuracy rule, extrapolated warm start) against a "
        "direct solve of the same system.\n\n" + accuracy_table(acc_rows)
    )
    batch_rows = [
        batch_breakdown(c, size=4 if args.quick else 8)
        for c in ([64] if args.quick else [64, 256])
    ]
    text += (
        "\n\n## Batches of fields (`FieldBatch`)\n\nFields of one world, each with its own "
        "pursuers, set up once (shared static geometry) and solved together on a thread pool "
        "(the compiled kernels release the GIL; two cores here).\n\n" + batch_table(batch_rows)
    )
    print(text)
    goals = targets(rows, rate, rate_cells, step_rows, acc_rows)
    print()
    print(goals)
    if args.write:
        body = text + "\n\n## Targets (issue 8)\n\n" + TARGETS_NOTE + "\n\n" + goals
        _write_report(args.write, body, args, load)
    return 0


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
