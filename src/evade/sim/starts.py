"""Start positions drawn from a seed, as a scenario's ``[starts]`` section says."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core.errors import EvadeError
from .config import Ring, Scenario, Shell

__all__ = ["sample_starts"]

# start sampling: candidates per batch, batches per agent, attempts of a whole configuration
_BATCH = 64
_BATCHES = 32
_ATTEMPTS = 50
_RING_TRIES = 1000


def sample_starts(scenario: Scenario, rng: np.random.Generator) -> Scenario:
    """The scenario with start positions drawn as its ``[starts]`` section says (and the
    section removed); unchanged when it has none. Raises EvadeError when no placement is
    found within a bounded number of tries."""
    st = scenario.starts
    if st is None:
        return scenario
    world = scenario.world
    pu = scenario.pursuers
    clearance = float(pu.radius if st.clearance is None else st.clearance)
    if st.mode == "ring" and pu.shell is not None:
        shell = pu.shell
        centre = np.asarray(scenario.evader.start, dtype=float)
        for _ in range(_RING_TRIES):
            q = rng.normal(size=4)  # a uniformly random rotation
            sh = Shell(
                int(shell.count),
                float(shell.radius),
                tuple(float(v) for v in q / np.linalg.norm(q)),
            )
            if np.all(world.signed_distance(sh.positions(centre)) < -clearance):
                return replace(scenario, pursuers=replace(pu, shell=sh, starts=None), starts=None)
        raise EvadeError(
            f"starts: no rotation of the shell ({shell.count} pursuers, radius "
            f"{shell.radius:g}) keeps every member {clearance:g} from the walls and obstacles "
            f"after {_RING_TRIES} tries"
        )
    if st.mode == "ring":
        ring = pu.ring
        centre = np.asarray(scenario.evader.start, dtype=float)
        for _ in range(_RING_TRIES):
            r = Ring(int(ring.count), float(ring.radius), float(rng.uniform(0.0, 360.0)))
            if np.all(world.signed_distance(r.positions(centre)) < -clearance):
                return replace(scenario, pursuers=replace(pu, ring=r, starts=None), starts=None)
        raise EvadeError(
            f"starts: no phase of the ring ({ring.count} pursuers, radius {ring.radius:g}) "
            f"keeps every member {clearance:g} from the walls and obstacles after "
            f"{_RING_TRIES} tries"
        )
    if st.mode != "uniform":
        raise EvadeError(f"starts.mode: unknown mode {st.mode!r} (one of ring, uniform)")
    count = int(st.count if st.count is not None else pu.count)
    sep = float(st.min_separation)
    apart = 2.0 * float(pu.radius)
    d = world.dim
    lo, hi = np.array(world.bounds[:d]), np.array(world.bounds[d:])
    for _ in range(_ATTEMPTS):
        evader = None
        placed: list[np.ndarray] = []
        for agent in range(count + 1):
            point = None
            for _ in range(_BATCHES):
                C = rng.uniform(lo, hi, size=(_BATCH, d))
                ok = world.signed_distance(C) < -clearance
                if agent > 0:
                    ok &= np.linalg.norm(C - evader, axis=1) >= sep
                    for q in placed:
                        ok &= np.linalg.norm(C - q, axis=1) >= apart
                hits = np.flatnonzero(ok)
                if hits.size:
                    point = C[hits[0]]
                    break
            if point is None:
                break
            if agent == 0:
                evader = point
            else:
                placed.append(point)
        if len(placed) == count:
            return replace(
                scenario,
                evader=replace(scenario.evader, start=tuple(float(v) for v in evader)),
                pursuers=replace(
                    pu, starts=tuple(tuple(float(v) for v in q) for q in placed), ring=None
                ),
                starts=None,
            )
    raise EvadeError(
        f"starts: could not place the evader and {count} pursuers in the free space "
        f"(clearance {clearance:g}, min_separation {sep:g}, pursuers {apart:g} apart) after "
        f"{_ATTEMPTS} attempts; lower starts.min_separation, starts.clearance or the count"
    )
