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
  environment steps per second; the vector env with its default threads (the machine's
  cores, where the scripted evader solves a field), on one thread, and split over 2 worker
  processes (``workers=2``: each steps half the episodes, its own interpreter lock; the
  processes' start-up and first steps, when they load their compiled kernels, are not
  timed).
- What batching can give at most: the Poisson configuration's V-cycles and compiled kernels
  per episode-step (:func:`floor`), which bound the batched rows' ratios.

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
    for a in acts[:2]:  # untimed: worker processes load their compiled kernels at first use
        envs.step(a)
    t = time.perf_counter()
    for k in range(rounds):
        envs.step(acts[k])
    rate = rounds * num_envs / (time.perf_counter() - t)
    envs.close()
    return rate


#: the modules whose functions are compiled kernels (Numba), for the floor's profile
_KERNEL_FILES = ("kernel", "nb_plane", "nb_space", "nb_common")


def _kernels_s(prof) -> float:
    """The compiled kernels' own time in a profile (seconds)."""
    import pstats

    st = pstats.Stats(prof).stats
    return sum(
        v[2]
        for (fn, _, _), v in st.items()
        if any(k in os.path.basename(fn) for k in _KERNEL_FILES)
    )


def _cycle_ms(field) -> float:
    """One V-cycle of ``field``'s hierarchy on its last system, ms (median of 50)."""
    rhs = np.ones(field.shape)
    times = []
    for _ in range(50):
        r = rhs.copy()
        t = time.perf_counter()
        field.hierarchy.cycle(r)
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def floor(kwargs: dict, steps: int) -> dict:
    """What one episode-step of ``evade/Pursue-v0`` with ``kwargs`` costs at the least, for
    bounds on what batching its episodes can give: its CG iterations per step (each one
    V-cycle of the evader's field), one V-cycle's time, the compiled kernels' time per step
    (the sum of their own times in a profiled run of the same steps) and the plain step's."""
    import cProfile

    import gymnasium as gym

    import evade  # noqa: F401

    def run(profile=None):
        env = gym.make("evade/Pursue-v0", disable_env_checker=True, **kwargs).unwrapped
        env.reset(seed=0)
        env.action_space.seed(1)
        acts = [env.action_space.sample() for _ in range(steps)]
        its = []
        t = time.perf_counter()
        if profile is not None:
            profile.enable()
        for k in range(steps):
            _, _, term, trunc, _ = env.step(acts[k])
            its.append(env.core.engine.evader.solution.iterations)
            if term or trunc:
                env.reset(seed=k)
        if profile is not None:
            profile.disable()
        return (time.perf_counter() - t) / steps, its, env

    run()  # compiled and warm
    step_s, its, env = run()
    prof = cProfile.Profile()
    run(prof)
    return {
        "iterations": float(np.mean(its)),
        "cycle_ms": _cycle_ms(env.core.engine.evader.field),
        "kernels_ms": 1e3 * _kernels_s(prof) / steps,
        "step_ms": 1e3 * step_s,
        "cores": os.cpu_count() or 1,
    }


def step_floor(evader: str, steps: int) -> dict:
    """The whole simulation step of the benchmarks' run (``ring-of-eight``, ``make bench``'s
    step table) at 64 cells with ``evader``: its time and its compiled kernels' (a profiled
    run of the same steps), ms."""
    import cProfile

    from evade.bench.plane import paper_run
    from evade.sim import Engine

    sc = paper_run(evader).with_(field=dict(cells=64), sim=dict(steps=steps))

    def run(profile=None):
        eng = Engine(sc, stop_on_capture=False)
        eng.reset()
        t = time.perf_counter()
        if profile is not None:
            profile.enable()
        while not eng.done:
            eng.step()
        if profile is not None:
            profile.disable()
        return (time.perf_counter() - t) / eng.step_count

    run()
    step_s = min(run(), run())
    prof = cProfile.Profile()
    run(prof)
    return {"step_ms": 1e3 * step_s, "kernels_ms": 1e3 * _kernels_s(prof) / steps}


def floor_table(f: dict, mpe2: float) -> str:
    """The bounds that ``floor``'s numbers put on batching: a batch of episodes on ``cores``
    cores spends at least each episode's V-cycles (or its compiled kernels) per episode-step,
    shared out over the cores; everything else (Python, the environment) counted free."""
    cyc = f["iterations"] * f["cycle_ms"]
    P = f["cores"]
    rows = [
        ("CG iterations (V-cycles) per step", f"{f['iterations']:.2f}"),
        ("one V-cycle of the evader's field, ms", f"{f['cycle_ms']:.3f}"),
        ("its V-cycles per step, ms", f"{cyc:.3f}"),
        ("its compiled kernels per step (V-cycles included; profiled run), ms",
         f"{f['kernels_ms']:.3f}"),
        ("the single environment's step, ms", f"{f['step_ms']:.3f}"),
        (f"vector / single at most, on {P} cores, the V-cycles alone: step·{P} / V-cycles",
         f"{f['step_ms'] * P / cyc:.1f}×"),
        (f"vector / single at most, on {P} cores, the compiled kernels: step·{P} / kernels",
         f"{f['step_ms'] * P / f['kernels_ms']:.1f}×"),
        (f"vector / MPE2 at most, on {P} cores, the V-cycles alone",
         f"{1e3 * P / cyc / mpe2:.1f}×"),
        (f"vector / MPE2 at most, on {P} cores, the compiled kernels",
         f"{1e3 * P / f['kernels_ms'] / mpe2:.1f}×"),
        ("single / MPE2 at most, the compiled kernels alone (one core)",
         f"{1e3 / f['kernels_ms'] / mpe2:.2f}×"),
    ]  # fmt: skip
    out = ["| Pursue-v0 vs Poisson, ring-of-eight (8, 5), random actions | value |", "|---|---|"]
    out += [f"| {a} | {b} |" for a, b in rows]
    return "\n".join(out)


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
        (
            "Evade-v0 vs pure pursuit (3, 2)",
            f"vector environment, {num_envs} episodes, 2 worker processes",
        ): (
            lambda: _gym_vector("evade/Evade-v0", {**single_kw, "workers": 2}, 4 * steps, num_envs)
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
            f"vector environment, {num_envs} episodes, 1 thread",
        ): (lambda: _gym_vector("evade/Pursue-v0", {**ring_kw, "threads": 1}, steps, num_envs)),
        (
            "Pursue-v0 vs Poisson, ring-of-eight (8, 5)",
            f"vector environment, {num_envs} episodes, 2 worker processes",
        ): (lambda: _gym_vector("evade/Pursue-v0", {**ring_kw, "workers": 2}, steps, num_envs)),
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
    ring_kw = {"scenario": "ring-of-eight", "evader": "poisson", "field_cells": 64}
    mpe2 = next(v for g, c, v in rows if g.startswith("8 pursuers") and c.startswith("MPE2"))
    text += (
        "\n\n## What batching can give at most\n\n"
        "The least an episode-step of the Poisson configuration costs, whatever the batching: "
        "its own CG iterations (one V-cycle each) and its other compiled kernels (system "
        "update, warm start, basins, ...), which a batch must still do for every episode to "
        "give each episode the single evader's numbers. Shared out over the machine's cores "
        "with everything else free, they bound the ratios the batched rows above can reach "
        f"({max(args.steps // 4, 10)} steps, one run):\n\n"
        + floor_table(floor(ring_kw, max(args.steps // 4, 10)), mpe2)
    )
    rows2 = [
        "| the whole step at 64² (`make bench`'s run) | step ms | compiled kernels ms | "
        "steps/s | steps/s at most (the kernels alone) |",
        "|---|---|---|---|---|",
    ]
    for ev in ("poisson", "poisson-paper"):
        f = step_floor(ev, 300 if not args.tiny else 10)
        rows2.append(
            f"| `{ev}` | {f['step_ms']:.3f} | {f['kernels_ms']:.3f} | {1e3 / f['step_ms']:,.0f} "
            f"| {1e3 / f['kernels_ms']:,.0f} |"
        )
    text += (
        "\n\nThe whole simulation step at 64 cells, one episode (the step's other work "
        "counted free in the last column):\n\n" + "\n".join(rows2)
    )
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
