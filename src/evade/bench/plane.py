"""The planar field-solver benchmark (``benchmarks/bench_field.py``, ``evade bench``).

Workload: the default scenario (``ring-of-eight``) run at the benchmark's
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
import statistics
import sys
import time
import tracemalloc

import numpy as np

from .report import (
    EQUAL_WHAT,
    MIN_REPEATS,
    MOST_ITERATIONS,
    OLD_WHAT,
    TARGETS_NOTE,
    TOL,
    WARM_STEPS,
    AccuracyRow,
    BatchRow,
    EqualRow,
    Row,
    StepRow,
    _write_report,
    accuracy_table,
    batch_table,
    equal_preface,
    equal_table,
    load_average,
    step_table,
    table,
    targets,
)
from .report import ONLY_1E8 as ONLY_1E8  # re-exported: these lived here
from .report import RATE_TARGET as RATE_TARGET
from .report import RATIO_TARGET as RATIO_TARGET
from .report import STEP_TARGET as STEP_TARGET
from .report import TARGETS as TARGETS
from .report import _errors as _errors
from .report import _git_rev as _git_rev
from .report import _spread as _spread
from .report import machine as machine
from .report import speed_target as speed_target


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


#: the evader the field benchmarks measure by default: the paper's plain field (the
#: comparison the field's speed targets were set on); the whole-step table adds the
#: registered default ``poisson`` (the strongest setting)
PAPER_EVADER = "poisson-paper"


def paper_run(evader: str = PAPER_EVADER):
    """The benchmarks' run: the built-in ``ring-of-eight`` with ``evader`` (default the
    paper's plain field, ``poisson-paper``)."""
    from ..scenarios import load_scenario

    return load_scenario("ring-of-eight").with_(evader=dict(policy=evader))


def workload(scenario=None):
    """(scenario, pursuers before, pursuers after one step, the evader's position)."""
    from ..sim import simulate

    sc = paper_run() if scenario is None else scenario
    res = simulate(sc.with_(sim=dict(steps=1)), stop_on_capture=False)
    return sc, res.pursuers[0], res.pursuers[1], res.evader[1]


def control_workload(cells: int, scenario=None, steps: int = WARM_STEPS, *, discs: bool = False):
    """The default simulation at ``cells`` after ``steps`` steps: ``(scenario, evader policy,
    its last solution, the pursuers and the evader now)``; the next control update solves
    for these pursuers from that solution. With ``discs=True`` a sixth item, ``(centres,
    radius)``: the discs the evader's next solve is for (its ``reach`` grows them,
    :meth:`~evade.policies.evaders.poisson.PoissonEvader.discs_for`)."""
    from ..sim import Engine

    sc = paper_run() if scenario is None else scenario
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
    reference: str = "the direct solve", cycle=None,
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
    + ``k`` iterations; ``cycle()``, when given, runs one V-cycle of the update's hierarchy
    (timed right after each update, with the hierarchy at the update's system).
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
    ctl, its, hms, hits, so, ss, cyc = [], [], [], [], [], [], []
    for _ in range(max(repeats, MIN_REPEATS)):
        rewind()
        ms, out = _ms(control)
        ctl.append(ms)
        its.append(out.iterations)
        if cycle is not None:
            cyc.append(_ms(cycle)[0])
        if held is not None:
            rewind()
            ms, out = _ms(lambda: control(held))
            hms.append(ms)
            hits.append(out.iterations)
        so.append(_ms(lambda: solve(ml, steps))[0])
        ss.append(_ms(lambda: solve(pyamg.ruge_stuben_solver(A), steps))[0])
    return EqualRow(
        grid, A.shape[0], (float(bounds[0]), float(bounds[1])), ctl, its, k, so, ss, own,
        err, before, error(x0), reference, held, hms, hits, held_error, cyc,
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
        rhs = b.reshape(field.shape)
        equal = equal_terms(
            grid, A, b, x0, error, bounds, rewind, control, repeats,
            cycle=lambda: field.hierarchy.cycle(rhs),
        )  # fmt: skip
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
    from ..sim import simulate

    sc = paper_run()
    sc = sc.with_(field=dict(cells=cells), sim=dict(steps=steps))
    simulate(sc.with_(sim=dict(steps=2)))  # compile and warm caches
    t = time.perf_counter()
    res = simulate(sc, stop_on_capture=False)
    return res.steps / (time.perf_counter() - t)


def step_breakdown(cells: int, steps: int = 100, scenario=None, peers: bool = True) -> StepRow:
    """Time a run of the default simulation at ``cells``, split into its parts.

    The run is :func:`paper_run` (or ``scenario``) stepped by :class:`~evade.Engine`
    without stopping at capture, after one warm-up run (compiled kernels loaded). The field
    solve is timed inside the evader's step, so "evader" is what the policy does besides.
    """
    from ..sim import Engine

    sc = paper_run() if scenario is None else scenario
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
    cycle_ms = math.nan
    if field is not None and field.hierarchy is not None:
        rhs = np.ones(field.shape)
        cycle_ms = _median_ms(lambda: field.hierarchy.cycle(rhs.copy()), 20)
    return StepRow(
        cells, n, 1e3 * setup, solve * ms, (spent["evader"] - solve) * ms,
        spent["pursuers"] * ms, (total - spent["evader"] - spent["pursuers"]) * ms,
        total * ms, pyamg_ms, float(np.mean(its)) if its else math.nan, grid,
        sc.evader.policy, cycle_ms,
    )  # fmt: skip


def accuracy_along_run(cells: int, steps: int = 300, every: int = 5, scenario=None):
    """Run the default simulation at ``cells`` and compare the evader's field, every
    ``every`` steps, with a direct solve for the same pursuers (where the evader is free)."""
    from ..sim import Engine

    sc = paper_run() if scenario is None else scenario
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
        step_breakdown(c, steps=20 if args.quick else 300, scenario=paper_run(ev))
        for c in ([64] if args.quick else [64, 256])
        for ev in (PAPER_EVADER, "poisson")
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
        body = text + "\n\n## Targets\n\n" + TARGETS_NOTE + "\n\n" + goals
        _write_report(args.write, body, args, load)
    return 0
