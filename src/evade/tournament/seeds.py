"""Seed material: ``numpy.random.SeedSequence`` entropy hashed (SHA-256) from an episode's key.

The start positions come from ``("starts", base_seed, scenario, seed)`` — the same starts for
every evader, pursuer team and swept value of a scenario and seed (paired comparisons) — and
the simulation seed (``sim.seed``, the policies' random streams) from ``("sim", base_seed,
scenario, evader, pursuers, seed, swept values)``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["entropy", "sim_seed", "starts_seed_sequence"]


def entropy(*parts) -> list[int]:
    """SeedSequence entropy from a key: SHA-256 of its JSON, as eight 32-bit words."""
    text = json.dumps(parts, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    digest = hashlib.sha256(text.encode("ascii")).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4)]


def starts_seed_sequence(base_seed: int, scenario: str, seed: int) -> np.random.SeedSequence:
    """The SeedSequence of the start-sampling stream of (scenario, seed)."""
    return np.random.SeedSequence(entropy("starts", base_seed, scenario, seed))


def sim_seed(
    base_seed: int,
    scenario: str,
    evader: str,
    pursuers: str,
    seed: int,
    point: Sequence[tuple[str, Any]],
) -> int:
    """The simulation seed (``sim.seed``) of an episode: 63 bits of its SeedSequence."""
    sim = np.random.SeedSequence(
        entropy(
            "sim",
            base_seed,
            scenario,
            evader,
            pursuers,
            seed,
            [list(p) for p in point],
        )
    )
    return int(sim.generate_state(2, dtype=np.uint64)[0] >> np.uint64(1))
