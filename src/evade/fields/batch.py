"""Many independent fields of one world, set up once and solved together."""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

from ..core import validate
from ..core.errors import EvadeError
from .poisson import PoissonField
from .solution import FieldSolution

__all__ = ["FieldBatch"]

#: from this many cells a batch solves its members on several threads by default (measured
#: here: 1.6× per field on two cores at 256², slower than one thread at 64²)
PARALLEL_CELLS = 128 * 128


class FieldBatch:
    """``size`` independent evasion fields of one world: for vectorized environments and
    for running many episodes of one scenario side by side.

    The grid and the static geometry (walls, obstacles: the expensive part of the set-up)
    are computed once and shared; each member has its own system, multigrid hierarchy and
    warm start (:meth:`PoissonField.replica`). :meth:`solve` solves every member for its own
    pursuers, on ``threads`` threads: the compiled kernels release the GIL, so members run
    on all cores at once. A member's solution is exactly the one a lone field solving the
    same sequence of problems gives.

    Parameters
    ----------
    field : PoissonField
        The first member; the others are its replicas.
    size : int
        Members (≥ 1).
    threads : int, optional
        Threads solving the members; 1 solves them one after the other in the calling
        thread. Default: the machine's cores (at most ``size``) for grids of at least
        :data:`PARALLEL_CELLS` cells, else 1.

    Examples
    --------
    >>> from evade import FieldBatch, PoissonField, World
    >>> batch = FieldBatch(PoissonField(World(), cells=32), size=3, threads=1)
    >>> sols = batch.solve([[(2.0, 2.0)], [(8.0, 8.0)], [(2.0, 8.0)]], radius=0.6)
    >>> [bool(s.value([[5.0, 5.0]])[0] > 0) for s in sols]
    [True, True, True]
    >>> (sols[0].equilibrium() > 5.0).tolist()  # away from the pursuer at (2, 2)
    [True, True]
    """

    def __init__(self, field: PoissonField, size: int, threads: int | None = None):
        if not isinstance(field, PoissonField):
            raise EvadeError(f"field: expected a PoissonField, got {type(field).__name__}")
        size = validate.integer(size, "size", minimum=1)
        if threads is None:
            # small grids are bound by Python, which threads cannot share out
            big = math.prod(field.shape) >= PARALLEL_CELLS
            threads = min(size, os.cpu_count() or 1) if big else 1
        self.threads = validate.integer(threads, "threads", minimum=1)
        self.fields = [field] + [field.replica() for _ in range(size - 1)]
        self._pool: ThreadPoolExecutor | None = None

    def __len__(self) -> int:
        return len(self.fields)

    def solve(
        self,
        pursuers,
        radius: float | None = None,
        *,
        x0=None,
        tol: float = 1e-8,
        method: str = "multigrid",
        accuracy=None,
        points=None,
    ) -> list[FieldSolution]:
        """Solve member ``k`` for ``pursuers[k]`` (an (L, d) array each; L may differ).

        ``x0`` and ``points`` are None or one entry per member (a member's previous solution
        and its evader's position, as for :meth:`PoissonField.solve`); ``radius``, ``tol``,
        ``method`` and ``accuracy`` are shared.
        """
        n = len(self.fields)
        pursuers = self._per_member(pursuers, "pursuers", required=True)
        x0 = self._per_member(x0, "x0")
        points = self._per_member(points, "points")

        def one(k: int) -> FieldSolution:
            return self.fields[k].solve(
                pursuers[k], radius, x0=x0[k], tol=tol, method=method, accuracy=accuracy,
                points=points[k],
            )  # fmt: skip

        if self.threads == 1 or n == 1:
            return [one(k) for k in range(n)]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="evade-field")
        return list(self._pool.map(one, range(n)))

    def _per_member(self, values, name: str, required: bool = False) -> list:
        n = len(self.fields)
        if values is None:
            if required:
                raise EvadeError(f"{name}: expected one entry per member ({n})")
            return [None] * n
        values = list(values)
        if len(values) != n:
            raise EvadeError(f"{name}: expected one entry per member ({n}), got {len(values)}")
        return values

    def close(self) -> None:
        """Stop the worker threads (a later :meth:`solve` starts them again)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self) -> FieldBatch:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
