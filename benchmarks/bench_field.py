"""Benchmark of the evasion-field solver against SciPy and PyAMG (issue 3).

    python benchmarks/bench_field.py            # 256² and 1024², writes nothing
    python benchmarks/bench_field.py --quick    # small grids, seconds
    python benchmarks/bench_field.py --write docs/performance.md

Runs on one core: the thread counts are pinned before NumPy is imported.
"""

import os
import sys

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from evade.bench import main  # noqa: E402  (after the thread pinning above)

if __name__ == "__main__":
    sys.exit(main())
