"""Throughput of evade's RL environments against PettingZoo MPE2's ``simple_tag_v4``.

    python benchmarks/bench_envs.py                      # the table, writes nothing
    python benchmarks/bench_envs.py --write docs/rl_performance.md
    python benchmarks/bench_envs.py --tiny               # a few steps of each (the tests)

Every configuration is measured in the same run, in interleaved rounds (the best round of
each is kept), on one core (thread counts pinned before NumPy is imported):

- MPE2 ``simple_tag_v4`` (the version locked in ``requirements/lock.txt``; the table names
  it), parallel API, continuous actions, one good agent against 3
  adversaries and 2 obstacles, and against 8 adversaries and 5 obstacles; fixed actions
  (every agent 0.5 on each of its action entries), as the issue measured it, and a row with
  the same pre-drawn random actions evade gets.
- evade's ``pursuit_evasion_v0`` ParallelEnv with the same agents and obstacles (a 10 × 10
  room, circular obstacles of radius 0.6 at seeded places), every agent learned (no field
  solved), actions a pre-drawn random sequence in [-1, 1] (a fixed action drives every agent
  into a corner, where each step slides along two walls: that is measured too).
- The same ParallelEnv on the built-in ``ring-of-eight`` scenario (9 agents, a cluttered
  room), random actions against every agent pushing down-left (action (-1, -1)): the agents
  end pressed into the triangle and the room's corner, and every step of each is cut at a
  wall and slid along it (its ratio to the random actions is printed).
- The same ParallelEnv with the Poisson evader scripted (64 cells) against 8 learned pursuers.
- ``evade/Evade-v0`` and ``evade/Pursue-v0``: the single environment against the natively
  batched vector one (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``),
  environment steps per second.

Episodes that end are reset inside the timed loop, as a training loop would.
"""

import argparse
import os
import sys
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

#: the MPE2 environment measured (``simple_tag_v3`` until MPE2 1.2 renamed it)
MPE2_ENV = "simple_tag_v4"


def mpe2_version() -> str:
    """The installed MPE2's version, for the table."""
    from importlib.metadata import version

    return version("mpe2")


def _mpe(adversaries: int, obstacles: int, steps: int, fixed: bool) -> float:
    import importlib

    tag = importlib.import_module(f"mpe2.{MPE2_ENV}")
    env = tag.parallel_env(
        num_good=1, num_adversaries=adversaries, num_obstacles=obstacles,
        max_cycles=10**9, continuous_actions=True,
    )  # fmt: skip
    env.reset(seed=0)
    agents = list(env.agents)
    rng = np.random.default_rng(1)
    shapes = {a: env.action_space(a).shape for a in agents}
    if fixed:
        seq = [{a: np.full(shapes[a], 0.5, dtype=np.float32) for a in agents}] * steps
    else:  # MPE2's continuous actions are in [0, 1]
        seq = [
            {a: rng.uniform(0, 1, shapes[a]).astype(np.float32) for a in agents}
            for _ in range(steps)
        ]
    t = time.perf_counter()
    for acts in seq:
        env.step(acts)
    return steps / (time.perf_counter() - t)


def _scene(pursuers: int, obstacles: int):
    from evade import Circle, World, load_scenario

    rng = np.random.default_rng(7)
    shapes = []
    while len(shapes) < obstacles:
        c = rng.uniform(1.5, 8.5, 2)
        if (
            all(np.hypot(*(c - np.array(o.center))) > 1.6 for o in shapes)
            and np.hypot(*(c - 5.0)) > 1.2
        ):
            shapes.append(Circle(tuple(c), 0.6))
    angles = 2 * np.pi * np.arange(pursuers) / pursuers
    starts = tuple((5.0 + 4.0 * np.cos(a), 5.0 + 4.0 * np.sin(a)) for a in angles)
    s = load_scenario("open-square")
    return s.with_(
        world=World(obstacles=shapes),
        evader=dict(start=(5.0, 5.0), policy="poisson", params={}),
        pursuers=dict(starts=starts, radius=0.3, policy="pure-pursuit", params={}),
        field=dict(cells=64),
        sim=dict(steps=10**6),
    )


def _evade_parallel(scene, steps: int, scripted=None, fixed: float | None = None) -> float:
    from evade.envs import pursuit_evasion_v0

    env = pursuit_evasion_v0.parallel_env(scenario=scene, scripted=scripted, max_cycles=500)
    env.reset(seed=0)
    names = list(env.possible_agents)
    rng = np.random.default_rng(1)
    if fixed is not None:  # every agent the action (fixed, fixed)
        A = np.full((steps, len(names), 2), fixed, dtype=np.float32)
    else:
        A = rng.uniform(-1, 1, (steps, len(names), 2)).astype(np.float32)
    t = time.perf_counter()
    for k in range(steps):
        env.step(dict(zip(names, A[k], strict=True)))
        if not env.agents:
            env.reset(seed=k)
    return steps / (time.perf_counter() - t)


def _gym_single(env_id: str, kwargs: dict, steps: int) -> float:
    import gymnasium as gym

    import evade  # noqa: F401  (registers the ids)

    env = gym.make(env_id, disable_env_checker=True, **kwargs).unwrapped
    env.reset(seed=0)
    env.action_space.seed(1)
    acts = [env.action_space.sample() for _ in range(steps)]
    t = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = env.step(acts[k])
        if term or trunc:
            env.reset(seed=k)
    return steps / (time.perf_counter() - t)


def _gym_vector(env_id: str, kwargs: dict, steps: int, num_envs: int) -> float:
    import gymnasium as gym

    import evade  # noqa: F401

    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        **kwargs)  # fmt: skip
    envs.reset(seed=0)
    envs.action_space.seed(1)
    rounds = max(1, steps // num_envs)
    acts = [envs.action_space.sample() for _ in range(rounds)]
    t = time.perf_counter()
    for k in range(rounds):
        envs.step(acts[k])
    rate = rounds * num_envs / (time.perf_counter() - t)
    envs.close()
    return rate


def measure(steps: int, rounds: int, num_envs: int) -> list[tuple[str, str, float]]:
    """(group, configuration, steps per second) rows, the best of ``rounds``."""
    small, large = _scene(3, 2), _scene(8, 5)
    single_kw = {"scenario": small, "pursuers": "pure-pursuit"}
    pursue_kw = {"scenario": large, "evader": "poisson", "field_cells": 64}
    # the configuration: ring-of-eight at 64 cells (8 pursuers, 5 obstacles), the
    # Poisson evader with its default options, and the paper's plain field beside it
    ring_kw = {"scenario": "ring-of-eight", "evader": "poisson", "field_cells": 64}
    paper_kw = {**ring_kw, "evader": "poisson-paper"}
    ring = "ring-of-eight (9 agents), all learned"
    jobs = {
        ("3 pursuers, 2 obstacles", f"MPE2 {MPE2_ENV}, fixed actions"): lambda: _mpe(
            3, 2, steps, True
        ),
        ("3 pursuers, 2 obstacles", f"MPE2 {MPE2_ENV}, random actions"): lambda: _mpe(
            3, 2, steps, False
        ),
        ("3 pursuers, 2 obstacles", "evade ParallelEnv, all learned"): lambda: _evade_parallel(
            small, steps
        ),
        ("3 pursuers, 2 obstacles", "evade ParallelEnv, all learned, fixed actions"): (
            lambda: _evade_parallel(small, steps, fixed=0.5)
        ),
        ("8 pursuers, 5 obstacles", f"MPE2 {MPE2_ENV}, fixed actions"): lambda: _mpe(
            8, 5, steps, True
        ),
        ("8 pursuers, 5 obstacles", "evade ParallelEnv, all learned"): lambda: _evade_parallel(
            large, steps
        ),
        ("8 pursuers, 5 obstacles", "evade ParallelEnv, Poisson evader scripted (64 cells)"): (
            lambda: _evade_parallel(large, max(steps // 4, 10), scripted={"evader": "poisson"})
        ),
        (ring, "evade ParallelEnv, random actions"): (
            lambda: _evade_parallel("ring-of-eight", steps)
        ),
        (ring, "evade ParallelEnv, every agent pushing into an obstacle"): (
            lambda: _evade_parallel("ring-of-eight", steps, fixed=-1.0)
        ),
        ("Evade-v0 vs pure pursuit (3, 2)", "single environment"): lambda: _gym_single(
            "evade/Evade-v0", single_kw, steps
        ),
        ("Evade-v0 vs pure pursuit (3, 2)", f"vector environment, {num_envs} episodes"): (
            lambda: _gym_vector("evade/Evade-v0", single_kw, 4 * steps, num_envs)
        ),
        ("Pursue-v0 vs Poisson (8, 5)", "single environment"): lambda: _gym_single(
            "evade/Pursue-v0", pursue_kw, max(steps // 4, 10)
        ),
        ("Pursue-v0 vs Poisson (8, 5)", f"vector environment, {num_envs} episodes"): (
            lambda: _gym_vector("evade/Pursue-v0", pursue_kw, steps, num_envs)
        ),
        ("Pursue-v0 vs Poisson, ring-of-eight (8, 5)", "single environment"): (
            lambda: _gym_single("evade/Pursue-v0", ring_kw, max(steps // 4, 10))
        ),
        (
            "Pursue-v0 vs Poisson, ring-of-eight (8, 5)",
            f"vector environment, {num_envs} episodes",
        ): (lambda: _gym_vector("evade/Pursue-v0", ring_kw, steps, num_envs)),
        (
            "Pursue-v0 vs Poisson, ring-of-eight (8, 5)",
            f"vector environment, {num_envs} episodes, 2 threads",
        ): (lambda: _gym_vector("evade/Pursue-v0", {**ring_kw, "threads": 2}, steps, num_envs)),
        ("Pursue-v0 vs Poisson, ring-of-eight (8, 5)", "single environment, `poisson-paper`"): (
            lambda: _gym_single("evade/Pursue-v0", paper_kw, max(steps // 4, 10))
        ),
    }
    best: dict = {}
    for _ in range(rounds):
        for key, job in jobs.items():
            best[key] = max(best.get(key, 0.0), job())
    return [(g, c, v) for (g, c), v in best.items()]


def table(rows) -> str:
    base = {}
    for g, c, v in rows:
        if c.startswith("MPE2") and "fixed" in c:
            base[g] = v
    first, first_name = {}, {}
    for g, c, v in rows:
        first.setdefault(g, v)
        first_name.setdefault(g, c.removeprefix("evade ParallelEnv, "))
    out = [
        f"Peer: MPE2 {mpe2_version()} (`mpe2.{MPE2_ENV}`), measured in the same run.",
        "",
        "| group | configuration | steps/s | ratio |",
        "|---|---|---|---|",
    ]
    for g, c, v in rows:
        ref = base.get(g, first[g])
        name = "MPE2 (fixed)" if g in base else f"the {first_name[g]}"
        out.append(f"| {g} | {c} | {v:,.0f} | {v / ref:.2f}× {name} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps per measurement")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (best kept)")
    ap.add_argument("--num-envs", type=int, default=32, help="episodes of the vector envs")
    ap.add_argument("--tiny", action="store_true", help="a few steps of everything")
    ap.add_argument("--write", metavar="FILE", help="also write the table (markdown) here")
    args = ap.parse_args(argv)
    if args.tiny:
        args.steps, args.rounds, args.num_envs = 20, 1, 4
    rows = measure(args.steps, args.rounds, args.num_envs)
    text = table(rows)
    print(text)
    if args.write:
        from evade.bench.report import machine

        head = (
            "# RL environment throughput\n\n"
            "`python benchmarks/bench_envs.py --write docs/rl_performance.md` "
            f"({args.steps} steps a measurement, best of {args.rounds} interleaved rounds, one "
            f"core; {machine()}). Timings on this machine move "
            "by ±25 %; compare the ratios, measured in the same run.\n\n"
        )
        with open(args.write, "w", encoding="utf-8") as fh:
            fh.write(head + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
