"""The benchmark keeps working (a tiny run; its timings are not asserted)."""

import dataclasses
import math

import numpy as np
import pytest

from evade import bench as _bench
from evade.bench import plane
from evade.fields import FieldSolution


def _check_equal_row(eq, bounds=(0.05, 0.05)):
    """An equal-terms row: interleaved repeats of one and the same update, PyAMG stopped at
    the fewest iterations within the accuracy rule's bounds."""
    assert eq.bounds == bounds
    n = len(eq.control_ms)
    assert n >= plane.MIN_REPEATS
    assert len(eq.pyamg_solve_ms) == len(eq.pyamg_setup_solve_ms) == n
    assert all(t > 0 and math.isfinite(t) for t in eq.control_ms + eq.pyamg_solve_ms)
    # each repeat is the same update (the field rewound to the previous step before it)
    assert len(set(eq.control_iterations)) == 1 and eq.control_iterations[0] >= 1
    assert eq.pyamg_iterations >= 1
    assert eq.within(eq.pyamg_error)  # the k-iteration iterate meets the bounds ...
    if eq.pyamg_iterations == 1:
        assert eq.pyamg_error_before is None
    else:  # ... and the (k − 1)-iteration one does not
        assert not eq.within(eq.pyamg_error_before)
    if eq.within(eq.control_error):  # evade's update is within the bounds: no second row
        assert eq.held_tol is None and eq.held_ms == []
    else:  # it is not (the rule's estimate missed): evade held to them, timed as often
        assert eq.within(eq.held_error) and len(eq.held_ms) == n
    # set-up + solve does the solve's work and more
    assert min(eq.pyamg_setup_solve_ms) > min(eq.pyamg_solve_ms)


def test_bench_tiny_run_reports_a_consistent_row():
    pytest.importorskip("pyamg")
    row = _bench.measure(64, repeats=1)
    assert row.unknowns == 64 * 64
    for t in (row.spsolve_ms, row.cold_ms, row.warm_ms, row.control_ms):
        assert t > 0 and math.isfinite(t)
    # the control update solves the same system as the direct reference, within the bounds
    assert row.angle_deg < 0.5 and row.equilibrium_cells <= 1.0 and row.value_rel < 1e-2
    assert 1 <= row.control_iterations < row.warm_iterations  # it stops earlier than 1e-8
    eq = row.equal
    _check_equal_row(eq)
    assert eq.unknowns == row.unknowns and eq.grid == "64×64"
    assert row.control_ms == pytest.approx(np.median(eq.control_ms))
    assert math.isclose(eq.control_error[0], row.angle_deg, rel_tol=1e-9, abs_tol=1e-12)
    # the headline names both PyAMG peers and the bounds; the second table is labelled 1e-8
    head = _bench.equal_table([eq])
    assert "PyAMG solve only: k CG iterations to 0.05° / 0.05 cells" in head
    assert "PyAMG set-up + k iterations ms" in head and "64×64" in head
    assert "PyAMG set-up+solve to 1e-8 ms" in _bench.table([row], rate=1.0)
    text = _bench.table([row], rate=123.0, rate_cells=64)
    assert "64×64" in text and "123 steps per second" in text
    goals = _bench.targets([row], None, 64, [_bench.step_breakdown(64, steps=3, peers=False)])
    assert "N within one cell" in goals and "whole steps per second at 64²" in goals
    # a speed target is judged on equal terms, with the 1e-8 ratio next to it
    as_256 = dataclasses.replace(row, cells=256)
    line = next(x for x in _bench.targets([as_256], None, 64).splitlines() if "solve only" in x)
    got = float(np.median(eq.ratios(eq.pyamg_solve_ms)))
    old = row.speedup(row.pyamg_solve_ms)
    want = plane.TARGETS[256][0]
    verdict = "yes" if got >= want else plane.ONLY_1E8 if old >= want else "no"
    assert "equal terms:" in line and "to 1e-8:" in line and line.endswith(f"| {verdict} |")


def _update_64():
    """The control update of the default run at 64², its system and the field's own start."""
    _, ev, prev, _, x, (P, delta) = plane.control_workload(64, discs=True)
    field = ev.field
    field.solve(*ev.discs, tol=0.5)  # the workspace at the previous step's discs
    st, _, area, phi_c = field.assemble(P, delta)
    x0 = field.warm_start(prev, st)
    area, phi_c = area.copy(), phi_c.copy()
    return field, ev, prev, x, P, delta, x0, area, phi_c


def test_the_pyamg_peer_starts_where_the_update_starts_and_stops_at_the_fewest_iterations():
    pyamg = pytest.importorskip("pyamg")
    field, ev, prev, x, P, delta, x0, area, phi_c = _update_64()
    kw = dict(tol=1e-8, accuracy=ev.accuracy, points=x[None, :])
    # the start handed to PyAMG is the one the control update itself starts from
    own = field.solve(P, delta, x0=prev, **kw)
    given = field.solve(P, delta, x0=x0, **kw)
    assert own.iterations == given.iterations
    np.testing.assert_array_equal(own.V, given.V)

    A, b = field.system(P, delta)
    ref = field.solve(P, delta, method="direct")
    gr, nr = ref.gradient([x])[0], ref.equilibrium()

    def error(v):
        sol = FieldSolution(field, np.reshape(v, field.shape), area, phi_c, [], [], 0, "")
        g = sol.gradient([x])[0]
        cos = float(g @ gr) / float(np.linalg.norm(g) * np.linalg.norm(gr))
        return math.degrees(math.acos(min(1.0, cos))), float(
            np.linalg.norm(sol.equilibrium() - nr) / field.h
        )

    ml = pyamg.ruge_stuben_solver(A.tocsr())
    start = x0.ravel()
    # tol = 0 runs exactly the iterations asked for
    res = []
    ml.solve(b, x0=start, tol=0.0, maxiter=3, accel="cg", residuals=res)
    assert len(res) == 4
    # all iterates from one run, then the first within tight bounds (so that k > 1)
    iterates = []

    def keep(v):
        iterates.append(v.copy())

    ml.solve(b, x0=start, tol=0.0, maxiter=12, accel="cg", callback=keep)
    bounds = (1e-4, 1e-4)
    errs = [error(v) for v in iterates]
    first = next(i + 1 for i, e in enumerate(errs) if e[0] <= bounds[0] and e[1] <= bounds[1])
    assert first > 1
    k, err, before = plane.fewest_iterations(
        lambda k: ml.solve(b, x0=start, tol=0.0, maxiter=k, accel="cg"), error, bounds
    )
    assert k == first
    assert err == pytest.approx(errs[k - 1]) and before == pytest.approx(errs[k - 2])
    assert plane.fewest_iterations(lambda k: iterates[0], lambda v: (1.0, 1.0), bounds, 4)[0] == 0

    # the whole comparison at these bounds: the rule's update (0.05°, 0.05 cells) is outside
    # them, so evade is also held to them, at the largest power-of-ten residual that is
    def rewind():
        field.solve(*ev.discs, tol=0.5)

    def control(tol=None):
        if tol is not None:
            return field.solve(P, delta, x0=prev, tol=tol)
        return field.solve(P, delta, x0=prev, **kw)

    eq = plane.equal_terms("64×64", A, b, x0, error, bounds, rewind, control)
    _check_equal_row(eq, bounds)
    assert eq.pyamg_iterations == k and not eq.within(eq.control_error)
    assert eq.held_tol is not None and min(eq.held_iterations) > max(eq.control_iterations)
    if eq.held_tol < 0.1:  # the next larger tolerance is outside
        rewind()
        assert not eq.within(error(np.nan_to_num(control(10 * eq.held_tol).V)))
    text = _bench.equal_table([eq])
    assert "outside the bounds" in text and f"stopped at residual {eq.held_tol:g}" in text
    # a target is judged against the held solve
    got, _ = plane.speed_target(eq, "solve", 1.0, 1.0)
    held = eq.ratios(eq.pyamg_solve_ms, held=True)
    assert f"{np.median(held):.1f}×" in got and f"residual {eq.held_tol:g}" in got


def test_step_breakdown_parts_add_up_to_the_step():
    row = _bench.step_breakdown(64, steps=3, peers=False)
    assert row.steps == 3
    parts = (row.solve_ms, row.evader_ms, row.pursuers_ms, row.simulator_ms)
    assert all(p >= 0 and math.isfinite(p) for p in parts)
    assert math.isclose(sum(parts), row.step_ms, rel_tol=1e-9)
    assert row.solve_ms > 0 and row.setup_ms > 0  # the Poisson evader solved its field
    text = _bench.step_table([row])
    assert "64×64" in text and "whole step ms" in text


def test_accuracy_along_a_run_and_batches_are_reported():
    acc = _bench.accuracy_along_run(64, steps=6, every=2)
    assert acc.checked >= 1 and acc.steps == 6
    assert acc.worst_angle_deg < 0.5 and acc.worst_equilibrium_cells <= 1.0
    assert "worst ∇V angle" in _bench.accuracy_table([acc])
    row = _bench.batch_breakdown(64, size=2, steps=2)
    assert row.size == 2 and row.lone_ms > 0 and all(t > 0 for t in row.batch_ms.values())
    assert "64×64" in _bench.batch_table([row])


def test_bench_3d_tiny_run_reports_its_targets():
    pytest.importorskip("pyamg")
    row = _bench.measure_3d(32, steps=2, peer_repeats=0)  # no peers to 1e-8
    assert row.grid == (32, 32, 32) and row.steps == 2
    assert row.control_ms > 0 and row.control_iterations >= 1
    assert row.angle_deg < 0.5 and row.equilibrium_cells <= 1.0  # vs the 1e-12 solve
    assert row.peak_mb > 0
    _check_equal_row(row.equal)
    assert row.equal.grid == "32×32×32" and "1e-12" in row.equal.reference
    assert "32×32×32" in _bench.equal_table([row.equal])
    assert math.isnan(row.pyamg_solve_ms) and math.isnan(row.pyamg_setup_solve_ms)
    text = _bench.table_3d([row])
    assert "32×32×32" in text and "to 1e-8" in text
    goals = _bench.targets_3d([row], None)
    assert goals.startswith("| target | measured | met |")


def test_the_update_in_v_cycles_is_its_median_over_the_cycles_median():
    from evade.bench.report import CYCLES_TARGET, cycle_target

    eq = _bench.EqualRow.__new__(_bench.EqualRow)
    eq.control_ms, eq.vcycle_ms = [3.0, 2.0, 9.0], [1.0, 1.0, 0.5]
    text, ok = cycle_target(eq)
    assert text.startswith("3.0 V-cycles") and ok is (3.0 <= CYCLES_TARGET)
    eq.control_ms = [1.5, 2.0, 2.5]
    assert cycle_target(eq)[1] is True
    eq.vcycle_ms = []
    assert cycle_target(eq) is None
