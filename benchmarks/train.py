"""Train the shipped learned policies with Stable-Baselines3's PPO, each from its seed.

    pip install -e '.[rl,train]'                     # or: make train-env
    python benchmarks/train.py --list                # the runs and their budgets
    python benchmarks/train.py ppo-two-in-clutter-vs-flee --out DIR
    python benchmarks/train.py all --out src/evade/policies/checkpoints

Each run trains one network and writes ``NAME.npz`` (the checkpoint format of
:mod:`evade.policies.checkpoint`: plain arrays, read and run in NumPy) and ``NAME.json``
(its budget, wall time, hyperparameters and learning curve: the mean return of the episodes
ended in each rollout):

- pursuer teams, ``ppo-MAP-vs-EVADER``: one network shared by every pursuer, each acting on
  its own observation (:func:`evade.envs.sb3.make_pursuer_vec_env`), trained against the
  scripted ``EVADER`` (``poisson``, the default Poisson evader, or ``flee``);
- evaders, ``ppo-MAP``: trained in ``evade/Evade-v0`` against the scripted teams at once
  (pure pursuit, Voronoi, surround-and-block: each rollout has episodes of all three).

Every random choice flows from ``--seed`` (the environments' episodes, PPO's sampling and
its network's initialization); PyTorch runs on one thread so that a run is the same on any
machine with the same versions (the lock file's). The budget of a run is its number of
environment steps (``--steps``; the table's default fits in 30 minutes on the 2-core
machine the shipped ones were trained on), never its wall time, so a run reproduces.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Run:
    """One shipped policy: what it learns, where, against whom, and its budget."""

    name: str
    role: str  # "pursuer" (a shared-parameter team) or "evader"
    scenario: str
    opponents: tuple[str, ...]
    steps: int  # environment steps (one per slot: a pursuer's or an evader's step)
    episodes: int = 16  # episodes stepped together
    field_cells: int = 64  # the scripted Poisson evader's grid while training
    max_episode_steps: int = 300
    dm_shaping: float = 10.0
    capture: float = 10.0  # the reward the team gets (the evader loses) at a capture
    hyper: dict = field(default_factory=dict)
    #: a pursuer team's warm start: cloned from this scripted team before PPO (None: none)
    teacher: str | None = None
    demo_episodes: int = 64  # the teacher's episodes recorded for the clone
    demo_noise: float = 0.1  # Gaussian noise on the teacher's executed actions (DART)
    clone_epochs: int = 30  # passes of the clone's regression over the demonstrations
    dagger: int = 3  # DAgger rounds after the first clone (the clone drives, the teacher labels)
    log_std: float = -1.0  # PPO's initial log σ after a warm start (the default is 0)
    #: episodes' starts drawn from their seeds (``[starts]``: "ring", the ring's phase; "uniform",
    #: anywhere free, 3 from the evader); None: the map's own starts
    starts: str | None = None


#: PPO's settings for every run (Stable-Baselines3's names)
PPO_SETTINGS = dict(
    n_steps=128, batch_size=2048, n_epochs=4, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95,
    clip_range=0.2, ent_coef=0.0,
)  # fmt: skip
#: the network: two hidden layers of 64, tanh (a checkpoint of about 40 KB)
NET = dict(pi=[64, 64], vf=[64, 64])

_TEAMS = ("pure-pursuit", "voronoi", "surround-block")
RUNS = {
    r.name: r
    for r in (
        Run("ppo-ring-of-eight-vs-poisson", "pursuer", "ring-of-eight", ("poisson",), 4_000_000,
            capture=100.0, teacher="pure-pursuit"),
        Run("ppo-ring-of-eight-vs-flee", "pursuer", "ring-of-eight", ("flee",), 5_000_000,
            capture=100.0, teacher="pure-pursuit", starts="ring"),
        Run("ppo-two-in-clutter-vs-poisson", "pursuer", "two-in-clutter", ("poisson",),
            1_200_000, capture=100.0, teacher="voronoi", starts="uniform"),
        Run("ppo-two-in-clutter-vs-flee", "pursuer", "two-in-clutter", ("flee",), 9_000_000,
            capture=100.0),
        Run("ppo-ring-of-eight", "evader", "ring-of-eight", _TEAMS, 2_000_000),
        Run("ppo-two-in-clutter", "evader", "two-in-clutter", _TEAMS, 6_000_000),
    )
}  # fmt: skip


def _scenario(run: Run):
    """The run's map, with its ``[starts]`` when the run draws them."""
    from evade import Starts, load_scenario

    if run.starts is None:
        return run.scenario
    st = Starts(mode="ring") if run.starts == "ring" else Starts(min_separation=3.0)
    return load_scenario(load_scenario(run.scenario).with_(starts=st))


def _vec(run: Run, opponent: str, seed: int, threads: int | None = None):
    from evade.envs.sb3 import make_pursuer_vec_env, make_vec_env

    kw = dict(scenario=_scenario(run), max_episode_steps=run.max_episode_steps,
              rewards={"dm_shaping": run.dm_shaping, "capture": run.capture},
              threads=threads)  # fmt: skip
    if run.role == "pursuer":
        cells = {"field_cells": run.field_cells} if opponent.startswith("poisson") else {}
        return make_pursuer_vec_env(run.episodes, seed=seed, evader=opponent, **kw, **cells)
    return make_vec_env("evade/Evade-v0", run.episodes, seed=seed, pursuers=opponent, **kw)


def _demonstrations(run: Run, opponent: str, seed: int, driver=None, first: int = 0):
    """The teacher team's own actions for what each of its pursuers observes, in
    ``run.demo_episodes`` episodes of the run's game (the training environment's observations
    and rewards), with each step's discounted team return.

    The team executes its actions (or, with ``driver``, a function of the observations, that
    function's: DAgger, Ross et al. 2011) with Gaussian noise of ``run.demo_noise`` (clipped
    to [-1, 1]) while the teacher's clean ones are recorded, so the states include recoveries
    from mistakes (DART: Laskey et al. 2017). Returns (obs (N, n), actions (N, d), returns
    (N,)).
    """
    from evade.envs.core import EnvCore, agent_names, env_scenario

    cells = run.field_cells if opponent.startswith("poisson") else None
    sc = env_scenario(_scenario(run), evader=opponent, pursuers=run.teacher, field_cells=cells)
    core = EnvCore(sc, agent_names(int(sc.pursuers.count))[1:],
                   max_steps=run.max_episode_steps,
                   rewards={"dm_shaping": run.dm_shaping, "capture": run.capture})  # fmt: skip
    rng = np.random.default_rng([seed, 7, first])
    speed = float(sc.pursuers.speed)
    gamma = float({**PPO_SETTINGS, **run.hyper}["gamma"])
    O, A, G = [], [], []
    for ep in range(run.demo_episodes):
        # seeds of their own, apart from the environments' and the study's
        obs = core.reset(seed=1_000_000 + 1000 * seed + first + ep)
        eo, ea, er = [], [], []
        done = False
        while not done:
            eng = core.engine
            act = np.asarray(eng.pursuers.act(eng.state), dtype=float) / speed
            act /= np.maximum(np.linalg.norm(act, axis=1, keepdims=True), 1.0)
            eo.append(obs[1:])
            ea.append(act)
            do = act if driver is None else driver(obs[1:])
            noisy = np.clip(do + run.demo_noise * rng.standard_normal(act.shape), -1.0, 1.0)
            obs, reward, terminated, truncated = core.step(noisy)
            er.append(-reward)  # the team's reward: the evader's negated
            done = terminated or truncated
        g, ret = 0.0, np.empty(len(er))
        for k in range(len(er) - 1, -1, -1):
            g = er[k] + gamma * g
            ret[k] = g
        O.append(np.concatenate(eo))
        A.append(np.concatenate(ea))
        G.append(np.repeat(ret, len(eo[0])))
    return (np.concatenate(O).astype(np.float32), np.concatenate(A).astype(np.float32),
            np.concatenate(G).astype(np.float32))  # fmt: skip


def _warm_start(model, run: Run, seed: int) -> dict:
    """Clone ``run.teacher`` into ``model``'s policy before PPO: its mean action regressed on
    the teacher's actions and its value on the teacher's returns (mean squared errors, Adam),
    then ``log σ`` set to ``run.log_std``. Returns what the record says about it."""
    import torch

    t0 = time.perf_counter()
    pol = model.policy
    gen = torch.Generator().manual_seed(int(seed))
    opt = torch.optim.Adam(pol.parameters(), lr=1e-3)

    def heads(x):
        f = pol.extract_features(x)
        fp, fv = f if isinstance(f, tuple) else (f, f)
        return (pol.action_net(pol.mlp_extractor.forward_actor(fp)),
                pol.value_net(pol.mlp_extractor.forward_critic(fv)).squeeze(-1))  # fmt: skip

    def drive(obs):
        with torch.no_grad():
            return heads(torch.as_tensor(obs, dtype=torch.float32))[0].numpy().astype(float)

    # the teacher against the run's evader and against flee (the evader the targets use)
    against = tuple(dict.fromkeys((*run.opponents, "flee")))
    data = []
    for k in range(run.dagger + 1):  # then the clone drives, the teacher labels what it meets
        data += [_demonstrations(run, e, seed, drive if k else None, 10_000 * j + 100 * k)
                 for j, e in enumerate(against)]  # fmt: skip
        O, A, G = (np.concatenate(c) for c in zip(*data, strict=True))
        X, Y, R = (torch.as_tensor(v) for v in (O, A, G))
        scale = float(max(G.std(), 1.0))
        for _ in range(run.clone_epochs):
            perm = torch.randperm(len(X), generator=gen)
            for i in range(0, len(X), 256):
                idx = perm[i : i + 256]
                mean, value = heads(X[idx])
                loss = ((mean - Y[idx]) ** 2).mean() + (((value - R[idx]) / scale) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    with torch.no_grad():
        mean, value = heads(X)
        pol.log_std.fill_(run.log_std)
    return {
        "teacher": run.teacher, "against": list(against), "episodes": run.demo_episodes,
        "noise": run.demo_noise, "dagger": run.dagger, "samples": len(X),
        "epochs": run.clone_epochs,
        "action_mse": round(float(((mean - Y) ** 2).mean()), 6),
        "value_rmse": round(float(((value - R) ** 2).mean().sqrt()), 4),
        "log_std": run.log_std, "wall_s": round(time.perf_counter() - t0, 1),
    }  # fmt: skip


def record_text(record: dict) -> str:
    """A run's record as JSON text: one line a learning-curve point, the rest indented."""
    head = {k: v for k, v in record.items() if k != "curve"}
    text = json.dumps(head, indent=1)[:-2]
    points = ",\n  ".join(json.dumps(c) for c in record.get("curve", []))
    return text + ',\n "curve": [\n  ' + points + "\n ]\n}\n"


def _concat(vecs):
    """One Stable-Baselines3 ``VecEnv`` of the slots of ``vecs`` side by side (the same
    spaces): the evader's rollouts meet every scripted team at once."""
    from stable_baselines3.common.vec_env import VecEnv

    if len(vecs) == 1:
        return vecs[0]

    class Concat(VecEnv):
        def __init__(self):
            self.parts = list(vecs)
            self.cuts = np.cumsum([0] + [v.num_envs for v in self.parts])
            first = self.parts[0]
            super().__init__(int(self.cuts[-1]), first.observation_space, first.action_space)

        def reset(self):
            return np.concatenate([v.reset() for v in self.parts])

        def step_async(self, actions):
            for v, a, b in zip(self.parts, self.cuts[:-1], self.cuts[1:], strict=True):
                v.step_async(actions[a:b])

        def step_wait(self):
            out = [v.step_wait() for v in self.parts]
            infos = [i for o in out for i in o[3]]
            return (np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out]),
                    np.concatenate([o[2] for o in out]), infos)  # fmt: skip

        def close(self):
            for v in self.parts:
                v.close()

        def seed(self, seed=None):
            return [s for v in self.parts for s in v.seed(seed)]

        def _each(self, indices):
            idx = range(self.num_envs) if indices is None else np.atleast_1d(indices)
            return [(int(np.searchsorted(self.cuts, i, side="right")) - 1, int(i)) for i in idx]

        def get_attr(self, name, indices=None):
            return [self.parts[p].get_attr(name, [i - self.cuts[p]])[0]
                    for p, i in self._each(indices)]  # fmt: skip

        def set_attr(self, name, value, indices=None):
            for p, i in self._each(indices):
                self.parts[p].set_attr(name, value, [i - self.cuts[p]])

        def env_method(self, name, *args, indices=None, **kwargs):
            return [self.parts[p].env_method(name, *args, indices=[i - self.cuts[p]], **kwargs)[0]
                    for p, i in self._each(indices)]  # fmt: skip

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._each(indices)]

    return Concat()


def _layers(model) -> list[tuple[np.ndarray, np.ndarray]]:
    """The policy network of an SB3 ``MlpPolicy`` as (W, b) pairs: its hidden layers, then
    the action head (the Gaussian's mean)."""
    import torch.nn as nn

    linear = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    linear.append(model.policy.action_net)
    return [(m.weight.detach().cpu().numpy().copy(), m.bias.detach().cpu().numpy().copy())
            for m in linear]  # fmt: skip


def _mean_actions(model, obs: np.ndarray) -> np.ndarray:
    """The trainer's own mean action for each observation (before any clipping)."""
    import torch

    with torch.no_grad():
        t = torch.as_tensor(obs, dtype=torch.float32)
        dist = model.policy.get_distribution(t)
        return dist.distribution.mean.cpu().numpy().astype(np.float64)


def train(
    run: Run, out: Path, seed: int = 0, steps: int | None = None, verbose: int = 0,
    threads: int | None = None,
):  # fmt: skip
    """Train ``run`` (``steps`` environment steps, default its own) and write
    ``out/NAME.npz`` and ``out/NAME.json``; returns the checkpoint and the record."""
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor

    from evade import load_scenario
    from evade.policies.checkpoint import export_checkpoint
    from evade.policies.observation import Observer

    torch.set_num_threads(1)
    budget = int(run.steps if steps is None else steps)
    curve: list[tuple[int, float, float]] = []  # (steps, mean return, capture fraction)

    class Curve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns, self.caught = [], []

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done and "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
                    self.caught.append(bool(info.get("captured", False)))
            return True

        def _on_rollout_end(self) -> None:
            if self.returns:
                curve.append((int(self.num_timesteps), float(np.mean(self.returns)),
                              float(np.mean(self.caught))))  # fmt: skip
            self.returns, self.caught = [], []

    t0 = time.perf_counter()
    # every opponent's episodes side by side: each rollout meets them all
    vec = VecMonitor(_concat([_vec(run, opp, seed + 1000 * k, threads)
                              for k, opp in enumerate(run.opponents)]))  # fmt: skip
    model = PPO(
        "MlpPolicy", vec, seed=seed, device="cpu", verbose=verbose,
        policy_kwargs=dict(net_arch=NET, activation_fn=torch.nn.Tanh),
        **{**PPO_SETTINGS, **run.hyper},
    )  # fmt: skip
    warm = _warm_start(model, run, seed) if run.teacher else None
    model.learn(total_timesteps=budget, callback=Curve())
    wall = time.perf_counter() - t0

    # probes: observations the policy meets (a reset and a few steps of the first opponent)
    probe_env = vec
    obs = [probe_env.reset()]
    rng = np.random.default_rng(seed)
    for _ in range(3):
        a = rng.uniform(-1, 1, (probe_env.num_envs, *probe_env.action_space.shape))
        obs.append(probe_env.step(a.astype(np.float32))[0])
    probes = np.concatenate(obs)[:64].astype(np.float32)
    sc = load_scenario(run.scenario)
    spec = Observer(sc).spec(run.role)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(
        trainer=f"stable-baselines3 {stable_baselines3.__version__} PPO", seed=seed,
        steps=int(model.num_timesteps), env_id="evade/Pursue-v0" if run.role == "pursuer"
        else "evade/Evade-v0", scenario=run.scenario, opponents=list(run.opponents),
        wall_s=round(wall, 1),
    )  # fmt: skip
    ck = export_checkpoint(
        out / f"{run.name}.npz", _layers(model), spec, activation="tanh", output="clip",
        metadata=meta, probes=probes, probe_outputs=_mean_actions(model, probes),
    )  # fmt: skip
    record = {
        "name": run.name, "role": run.role, "scenario": run.scenario,
        "opponents": list(run.opponents), "seed": seed, "steps": int(model.num_timesteps),
        "wall_s": round(wall, 1), "episodes": run.episodes, "field_cells": run.field_cells,
        "max_episode_steps": run.max_episode_steps, "dm_shaping": run.dm_shaping,
        "capture": run.capture, "warm_start": warm, "starts": run.starts,
        "threads": threads,
        "ppo": {**PPO_SETTINGS, **run.hyper}, "net": NET, "torch": torch.__version__,
        "curve": [{"steps": s, "mean_return": round(r, 4), "captured": round(c, 4)}
                  for s, r, c in curve],
    }  # fmt: skip
    (out / f"{run.name}.json").write_text(record_text(record), encoding="utf-8")
    vec.close()
    return ck, record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("name", nargs="?", help="a run of --list, or 'all'")
    ap.add_argument("--list", action="store_true", help="list the runs and their budgets")
    ap.add_argument("--out", type=Path, default=Path("out/train"), help="where to write")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, help="environment steps (default: the run's own)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing checkpoint")
    ap.add_argument("--dm-shaping", type=float, help="override the run's DM shaping")
    ap.add_argument("--capture", type=float, help="override the run's capture reward")
    ap.add_argument("--teacher", help="a pursuer team's warm start: the scripted team to "
                    "clone before PPO, or 'none' (default: the run's own)")  # fmt: skip
    ap.add_argument("--starts", choices=("ring", "uniform"), help="an experiment: episodes "
                    "from starts drawn from their seeds (default: the map's own)")  # fmt: skip
    ap.add_argument("--threads", type=int, help="the environments' threads (default: auto; "
                    "the results do not depend on it)")  # fmt: skip
    ap.add_argument("-v", "--verbose", action="count", default=0)
    args = ap.parse_args(argv)
    if args.list or not args.name:
        for r in RUNS.values():
            print(f"{r.name:32s} {r.role:8s} {r.scenario:15s} vs {','.join(r.opponents):34s} "
                  f"{r.steps:>10,d} steps")  # fmt: skip
        return 0
    names = list(RUNS) if args.name == "all" else [args.name]
    unknown = [n for n in names if n not in RUNS]
    if unknown:
        print(f"train.py: unknown run {unknown[0]!r} (known: {', '.join(RUNS)}, all)",
              file=sys.stderr)  # fmt: skip
        return 2
    for n in names:
        target = args.out / f"{n}.npz"
        if target.exists() and not args.force:
            print(f"train.py: {target} exists (give --force to overwrite it)", file=sys.stderr)
            return 2
    for n in names:
        run = RUNS[n]
        if args.dm_shaping is not None:
            run = replace(run, dm_shaping=args.dm_shaping)
        if args.capture is not None:
            run = replace(run, capture=args.capture)
        if args.starts is not None:
            run = replace(run, starts=args.starts)
        if args.teacher is not None:
            if run.role != "pursuer":
                print(f"train.py: --teacher: {n} is an evader's run (a warm start is a "
                      "team's)", file=sys.stderr)  # fmt: skip
                return 2
            run = replace(run, teacher=None if args.teacher == "none" else args.teacher)
        _, rec = train(run, args.out, seed=args.seed, steps=args.steps,
                       verbose=args.verbose, threads=args.threads)  # fmt: skip
        last = rec["curve"][-1] if rec["curve"] else {}
        print(
            f"{n}: {rec['steps']:,d} steps in {rec['wall_s']} s, last rollout's mean return "
            f"{last.get('mean_return', float('nan')):.3g} -> {args.out / (n + '.npz')}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
