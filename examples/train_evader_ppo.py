"""A short PPO run on ``evade/Evade-v0`` with Stable-Baselines3 (the suite runs it on a tiny
budget when the ``train`` extra is installed).

    pip install -e '.[rl,train]'      # or: make train-env
    python examples/train_evader_ppo.py --steps 50000

A learned evader against two pure-pursuit pursuers in the cluttered room: eight episodes
stepped together by evade's natively batched vector environment, behind Stable-Baselines3's
``VecEnv`` API (:func:`evade.envs.sb3.make_vec_env`), then the learned policy's capture rate
next to a standing evader's on the same seeds. The scripted evaders' numbers on the same
scene come from the tournament: ``evade tournament --scenarios two-in-clutter --evaders
poisson,flee --pursuers pure-pursuit``.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import evade  # noqa: F401  (registers evade/Evade-v0)


def evaluate(policy, episodes: int, seed: int) -> tuple[float, float]:
    """Capture rate and mean survival (s) of ``policy(obs) -> action`` on Evade-v0."""
    env = gym.make("evade/Evade-v0", scenario="two-in-clutter", pursuers="pure-pursuit")
    caught, alive = 0, []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
        caught += int(info["captured"])
        alive.append(info["t"])
    return caught / episodes, float(np.mean(alive))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=50_000, help="training environment steps")
    ap.add_argument("--envs", type=int, default=8, help="episodes stepped together")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=20, help="evaluation episodes of each")
    args = ap.parse_args()

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from evade.envs.sb3 import make_vec_env

    venv = VecMonitor(
        make_vec_env(
            "evade/Evade-v0", args.envs, seed=args.seed, scenario="two-in-clutter",
            pursuers="pure-pursuit",
        )
    )  # fmt: skip
    model = PPO("MlpPolicy", venv, seed=args.seed, verbose=1)
    model.learn(total_timesteps=args.steps)

    learned = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
    still = lambda obs: np.zeros(2, dtype=np.float32)  # noqa: E731
    for name, pol in (("learned (PPO)", learned), ("standing still", still)):
        rate, alive = evaluate(pol, episodes=args.episodes, seed=1000)
        print(f"{name:>16}: caught {rate:.0%}, mean survival {alive:.1f} s")


if __name__ == "__main__":
    main()
