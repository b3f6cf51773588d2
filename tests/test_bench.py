"""The benchmark keeps working (a tiny run; its timings are not asserted)."""

import math

from evade import bench as _bench


def test_bench_tiny_run_reports_a_consistent_row():
    row = _bench.measure(64, repeats=1)
    assert row.unknowns == 64 * 64
    for t in (row.spsolve_ms, row.cold_ms, row.warm_ms):
        assert t > 0 and math.isfinite(t)
    # the fast update solves the same system as the direct reference
    assert row.value_rel < 1e-6 and row.angle_deg < 0.5 and row.equilibrium_cells <= 1.0
    text = _bench.table([row], rate=123.0, rate_cells=64)
    assert "64×64" in text and "123 steps per second" in text
    goals = _bench.targets([row], None, 64)
    assert "V within 1e-6 relative" in goals
