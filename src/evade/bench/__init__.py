"""The field-solver benchmarks behind ``benchmarks/bench_field.py`` and ``evade bench``.

``--dim 2`` (the default): the planar field's control update against PyAMG on equal terms
(the same system, the same warm start, PyAMG stopped at the fewest iterations within the
accuracy rule's bounds), then against SciPy and PyAMG to a 1e-8 residual, whole simulation
steps, accuracy along a run and batches (:mod:`.plane`). ``--dim 3``: the
3-D field's control update at 64³ and 128³ against PyAMG the same two ways, and whole steps
of ``cage-3d`` (:mod:`.space`). Timings are not tests; the tests run tiny versions.
"""

from __future__ import annotations

from .plane import (
    accuracy_along_run,
    batch_breakdown,
    control_workload,
    copy_ms,
    equal_terms,
    fewest_iterations,
    measure,
    simulation_rate,
    step_breakdown,
    workload,
)
from .plane import run as run_2d
from .report import (
    AccuracyRow,
    BatchRow,
    EqualRow,
    Row,
    StepRow,
    accuracy_table,
    batch_table,
    equal_table,
    machine,
    step_table,
    table,
    targets,
)
from .space import Row3, cube_cage, measure_3d, run_3d, table_3d, targets_3d

__all__ = [
    "AccuracyRow", "BatchRow", "EqualRow", "Row", "Row3", "StepRow", "accuracy_along_run",
    "accuracy_table", "add_arguments", "batch_breakdown", "batch_table", "control_workload",
    "copy_ms", "cube_cage", "equal_table", "equal_terms", "fewest_iterations", "machine",
    "main", "measure", "measure_3d", "run", "run_2d", "run_3d",
    "simulation_rate", "step_breakdown", "step_table", "table", "table_3d", "targets",
    "targets_3d", "workload",
]  # fmt: skip


def add_arguments(p) -> None:
    """The benchmark's options, shared by the script and ``evade bench``."""
    p.add_argument("--quick", action="store_true", help="small grids, a few seconds")
    p.add_argument(
        "--cells", type=int, nargs="*",
        help="grids to run (default 256 1024; with --dim 3: 64 128 cells along each side)",
    )  # fmt: skip
    p.add_argument(
        "--repeats", type=int, default=7,
        help="runs per timing (median; the equal-terms comparison: at least 5, interleaved)",
    )  # fmt: skip
    p.add_argument("--write", metavar="PATH", help="also write the table (markdown) to PATH")
    p.add_argument(
        "--dim", type=int, choices=(2, 3), default=2,
        help="2: the planar field's tables; 3: the 3-D field's",
    )  # fmt: skip


def run(args) -> int:
    """Run the benchmark ``args.dim`` asks for; print its tables (and write them)."""
    from ..core.errors import EvadeError

    if args.cells is not None and any(c < 16 for c in args.cells):
        raise EvadeError("--cells: every grid needs at least 16 cells")
    if args.repeats < 1:
        raise EvadeError(f"--repeats: must be at least 1, got {args.repeats}")
    if getattr(args, "dim", 2) == 3:
        return run_3d(args)
    return run_2d(args)


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="bench_field", description=__doc__.splitlines()[0])
    add_arguments(p)
    return run(p.parse_args(argv))
