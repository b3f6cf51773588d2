"""Reinforcement-learning environments over the simulator (the ``rl`` extra).

- Gymnasium: ``evade/Evade-v0`` (learn the evader against a scripted team) and
  ``evade/Pursue-v0`` (learn the pursuer team against a scripted evader, by default the
  Poisson evader), each with a natively batched vector form
  (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).
- PettingZoo: :mod:`evade.envs.pursuit_evasion_v0` (``parallel_env``, ``env``), agents
  ``evader`` and ``pursuer_0`` … ``pursuer_{L-1}``, any of them scripted.

Importing :mod:`evade` registers them with Gymnasium (and PettingZoo's registry, where the
installed version has one) when those are installed; the environment classes themselves are
imported only when an environment is made, through ``"module:Class"`` entry points.
"""

from __future__ import annotations

import importlib.util

__all__ = ["ENV_IDS", "register_envs"]

#: Gymnasium id → (entry point, vector entry point)
ENV_IDS = {
    "evade/Evade-v0": ("evade.envs.single:EvadeEnv", "evade.envs.vector:EvadeVectorEnv"),
    "evade/Pursue-v0": ("evade.envs.single:PursueEnv", "evade.envs.vector:PursueVectorEnv"),
}
PETTINGZOO_ID = "evade/pursuit_evasion-v0"

_done = False


def register_envs() -> bool:
    """Register the environments with Gymnasium and PettingZoo (whichever is installed);
    returns whether Gymnasium was there. Idempotent; :mod:`evade` calls it on import."""
    global _done
    if _done:
        return True
    if importlib.util.find_spec("gymnasium") is None:
        return False
    import gymnasium

    for env_id, (entry, vector_entry) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=entry, vector_entry_point=vector_entry)
    if importlib.util.find_spec("pettingzoo") is not None:
        import pettingzoo

        register = getattr(pettingzoo, "register", None)
        if register is not None:
            for kind in ("parallel", "aec"):
                registry = getattr(pettingzoo, f"{kind}_registry")
                if PETTINGZOO_ID not in registry:
                    target = "parallel_env" if kind == "parallel" else "env"
                    register(kind, PETTINGZOO_ID, f"evade.envs.pursuit_evasion_v0:{target}")
    _done = True
    return True
