"""Benchmark of the evasion-field solver against PyAMG and SciPy.

The headline: the control update against PyAMG on equal terms (the same system, the same warm
start, PyAMG stopped at the fewest iterations within the accuracy rule's bounds); then the
peers to a 1e-8 residual, whole steps, accuracy along a run and batches.

    python benchmarks/bench_field.py            # 256² and 1024², writes nothing
    python benchmarks/bench_field.py --quick    # small grids, seconds
    python benchmarks/bench_field.py --write docs/performance.md
    python benchmarks/bench_field.py --dim 3 --write docs/performance3d.md   # 64³ and 128³

Runs on one core: the thread counts are pinned before NumPy is imported.
"""

import os
import sys

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from evade.bench import main  # noqa: E402  (after the thread pinning above)

if __name__ == "__main__":
    sys.exit(main())
