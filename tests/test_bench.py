"""The benchmark keeps working (a tiny run; its timings are not asserted)."""

import math

from evade import bench as _bench


def test_bench_tiny_run_reports_a_consistent_row():
    row = _bench.measure(64, repeats=1)
    assert row.unknowns == 64 * 64
    for t in (row.spsolve_ms, row.cold_ms, row.warm_ms, row.control_ms):
        assert t > 0 and math.isfinite(t)
    # the control update solves the same system as the direct reference, within the bounds
    assert row.angle_deg < 0.5 and row.equilibrium_cells <= 1.0 and row.value_rel < 1e-2
    assert 1 <= row.control_iterations < row.warm_iterations  # it stops earlier than 1e-8
    text = _bench.table([row], rate=123.0, rate_cells=64)
    assert "64×64" in text and "123 steps per second" in text
    goals = _bench.targets([row], None, 64, [_bench.step_breakdown(64, steps=3, peers=False)])
    assert "N within one cell" in goals and "whole steps per second at 64²" in goals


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
    row = _bench.measure_3d(32, steps=2, peers=False)
    assert row.grid == (32, 32, 32) and row.steps == 2
    assert row.control_ms > 0 and row.control_iterations >= 1
    assert row.angle_deg < 0.5 and row.equilibrium_cells <= 1.0  # vs the 1e-12 solve
    assert row.peak_mb > 0
    text = _bench.table_3d([row])
    assert "32×32×32" in text and "control update" in text
    goals = _bench.targets_3d([row], None)
    assert goals.startswith("| target | measured | met |")
