"""The Stable-Baselines3 adapters (``evade.envs.sb3``; the ``train`` extra, skipped without it):
SB3's own checker on the single environments, the VecEnv semantics against the single
environments stepped by hand, SB3's NaN and monitor wrappers, and a short PPO run of each
form. ``make test-train`` runs this file in the trainer's venv."""

from __future__ import annotations

import doctest
import warnings

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("gymnasium")

from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecMonitor

import evade  # noqa: F401  (registers the environments)
from evade import EvadeError
from evade.envs import sb3
from evade.envs.single import EvadeEnv, PursueEnv
from evade.envs.vector import EvadeVectorEnv

# open-square has fixed starts: every episode's first observation is the same
SCENE = dict(scenario="open-square", pursuers="pure-pursuit")
# evader 0 runs into pursuer 0 and is caught at step CAUGHT_AT; the others survive to the limit
CAUGHT_AT = 53
EVADER_DIRS = np.array([[-0.83, -0.55], [1.0, 0.0], [0.0, 1.0]], dtype=np.float32)
LIMIT = 70
PURSUE_LIMIT = 120


@pytest.mark.parametrize(
    "make",
    [
        lambda: EvadeEnv(max_episode_steps=20, **SCENE),
        lambda: PursueEnv(scenario="open-square", evader="flee", max_episode_steps=20),
    ],
)
def test_sb3_check_env_passes_on_the_single_environments(make):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's checker warns about what it would not like
        check_env(make(), warn=True, skip_render_check=True)


@pytest.mark.parametrize("fields", [{}, dict(field_features=True, field_cells=64)])
def test_the_episode_form_is_a_vecenv_with_sb3_semantics(fields):
    """Every episode as the single environment stepped by hand: the same observations,
    rewards and ends; at an end ``terminal_observation`` is the episode's true last
    observation, ``TimeLimit.truncated`` tells the step limit from a capture, and the
    observation returned is the next episode's first (with the field features too, whose
    fields are solved again for the episodes started anew)."""
    n = len(EVADER_DIRS)
    kw = dict(SCENE, max_episode_steps=LIMIT, **fields)
    vec = sb3.make_vec_env("evade/Evade-v0", n, seed=7, **kw)
    assert isinstance(vec, VecEnv) and isinstance(vec, sb3.EpisodeVecEnv)
    assert isinstance(vec.venv, EvadeVectorEnv) and vec.num_envs == n
    singles = [EvadeEnv(**kw) for _ in range(n)]
    first = np.stack([e.reset(seed=7 + k)[0] for k, e in enumerate(singles)])
    obs = vec.reset()
    assert isinstance(obs, np.ndarray)  # the observations alone, no info
    np.testing.assert_array_equal(obs, first)
    assert [i["step"] for i in vec.reset_infos] == [0] * n
    ended = np.zeros(n, dtype=bool)
    for _ in range(LIMIT):
        obs, rewards, dones, infos = vec.step(EVADER_DIRS)
        assert dones.dtype == bool and rewards.shape == (n,) and len(infos) == n
        for k, e in enumerate(singles):
            if ended[k]:
                continue
            o, r, te, tr, _ = e.step(EVADER_DIRS[k])
            assert rewards[k] == pytest.approx(r) and dones[k] == (te or tr)
            assert infos[k]["TimeLimit.truncated"] == (tr and not te)
            if not dones[k]:
                np.testing.assert_allclose(obs[k], o, atol=1e-6)
                assert "terminal_observation" not in infos[k]
                continue
            ended[k] = True
            np.testing.assert_allclose(infos[k]["terminal_observation"], o, atol=1e-6)
            assert infos[k]["captured"] == te and infos[k]["step"] == e.core.engine.step_count
            np.testing.assert_allclose(obs[k], first[k], atol=1e-6)  # the next one's first
            assert not np.allclose(obs[k], o)
            assert vec.reset_infos[k]["step"] == 0
    assert ended.all()
    # evader 0 was caught, the others reached the limit
    assert singles[0].core.captured and not any(e.core.captured for e in singles[1:])
    assert singles[0].core.engine.step_count == CAUGHT_AT
    vec.close()


def test_the_pursuer_form_gives_every_pursuer_a_slot():
    """``make_pursuer_vec_env``: slot b·L + i is pursuer i of episode b with its own view,
    its own action and the team's reward, checked against ``Pursue-v0`` stepped by hand
    with the same actions; every slot of an ended episode ends with its own last
    observation."""
    B, L, n = 3, 4, None
    kw = dict(scenario="open-square", evader="random-walk", max_episode_steps=PURSUE_LIMIT)
    vec = sb3.make_pursuer_vec_env(B, seed=11, **kw)
    assert isinstance(vec, sb3.PursuerVecEnv) and vec.num_envs == B * L and vec.team_size == L
    n = vec.observation_space.shape[0]
    d = vec.action_space.shape[0]
    singles = [PursueEnv(**kw) for _ in range(B)]
    first = np.stack([e.reset(seed=11 + b)[0] for b, e in enumerate(singles)])
    obs = vec.reset()
    assert obs.shape == (B * L, n)
    np.testing.assert_array_equal(obs, first.reshape(B * L, n))
    assert [i["agent"] for i in vec.reset_infos[:L]] == [f"pursuer_{i}" for i in range(L)]
    # the pursuers of episodes 1 and 2 chase the evader (their observation's first other),
    # those of episode 0 stand still: 1 and 2 end in a capture, 0 at the step limit
    chase = np.repeat([False, True, True], L)
    ended = np.zeros(B, dtype=bool)
    kinds = set()
    for _ in range(PURSUE_LIMIT):
        toward = obs[:, 2 * d : 3 * d]
        acts = np.where(chase[:, None], toward / np.linalg.norm(toward, axis=1)[:, None], 0.0)
        obs, rewards, dones, infos = vec.step(acts)
        for b, e in enumerate(singles):
            if ended[b]:
                continue
            o, r, te, tr, _ = e.step(acts[b * L : (b + 1) * L].reshape(-1))
            rows = slice(b * L, (b + 1) * L)
            np.testing.assert_allclose(rewards[rows], r, atol=1e-6)
            assert dones[rows].tolist() == [te or tr] * L
            assert [i["agent"] for i in infos[rows]] == [f"pursuer_{i}" for i in range(L)]
            if not (te or tr):
                np.testing.assert_allclose(obs[rows], o.reshape(L, n), atol=1e-6)
                continue
            ended[b] = True
            kinds.add("captured" if te else "truncated")
            last = np.stack([i["terminal_observation"] for i in infos[rows]])
            np.testing.assert_allclose(last, o.reshape(L, n), atol=1e-6)  # each its own
            assert all(i["TimeLimit.truncated"] == (tr and not te) for i in infos[rows])
            # the next episode's first (open-square's fixed starts, nobody moving yet)
            np.testing.assert_array_equal(obs[rows], first[b].reshape(L, n))
    assert ended.all() and kinds == {"captured", "truncated"}
    vec.close()


def test_sb3_nan_check_and_monitor_wrappers_see_whole_episodes():
    n = len(EVADER_DIRS)
    base = sb3.make_vec_env("evade/Evade-v0", n, max_episode_steps=LIMIT, seed=0, **SCENE)
    vec = VecMonitor(VecCheckNan(base, raise_exception=True, check_inf=True))
    vec.reset()
    returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
    episodes = []
    for _ in range(2 * LIMIT):
        _, rewards, dones, infos = vec.step(EVADER_DIRS)
        returns += rewards
        lengths += 1
        for k in np.flatnonzero(dones):
            ep = infos[k]["episode"]
            assert ep["l"] == lengths[k] and ep["r"] == pytest.approx(returns[k], abs=1e-4)
            episodes.append((k, int(ep["l"])))
            returns[k], lengths[k] = 0.0, 0
    # evader 0 is caught at the same step in every episode, the others run to the limit
    assert sorted(set(episodes)) == [(0, CAUGHT_AT), (1, LIMIT), (2, LIMIT)]
    assert episodes.count((0, CAUGHT_AT)) == 2
    vec.close()


def test_seeds_make_the_same_run_and_attributes_reach_the_native_environment():
    kw = dict(scenario="open-square", evader="random-walk", max_episode_steps=15)

    def run(seed):
        vec = sb3.make_pursuer_vec_env(2, **kw)
        assert vec.seed(seed) == [seed] * 4 + [seed + 1] * 4
        out = [vec.reset()]
        for _ in range(40):  # across two automatic resets
            out.append(vec.step(np.full((8, 2), 0.3))[0])
        return vec, np.stack(out)

    vec, a = run(5)
    _, b = run(5)
    _, c = run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # the slots are episodes of one native environment: its attributes, one per index
    assert vec.get_attr("render_mode") == [None] * 8
    assert vec.get_attr("num_envs", indices=[0, 3]) == [2, 2]
    vec.set_attr("custom_flag", 3)
    assert vec.venv.custom_flag == 3
    assert vec.env_method("_who", indices=[1]) == ["pursuer teams"]
    assert vec.env_is_wrapped(Monitor) == [False] * 8
    with pytest.raises(AttributeError):
        vec.get_attr("no_such_attribute")


def test_render_tiles_one_frame_per_episode():
    vec = sb3.make_vec_env(
        "evade/Evade-v0", 3, scenario="open-square", render_mode="rgb_array", render_width=32
    )
    vec.reset()
    frames = vec.get_images()
    assert len(frames) == 3 and frames[0].ndim == 3 and frames[0].dtype == np.uint8
    big = vec.render()
    assert big.ndim == 3 and big.shape[0] >= frames[0].shape[0] and big.shape[2] == 3


def test_bad_input_gets_one_clear_error():
    with pytest.raises(EvadeError, match="env_id"):
        sb3.make_vec_env("CartPole-v1", 2)
    with pytest.raises(EvadeError, match="autoreset_mode"):
        sb3.make_vec_env("evade/Evade-v0", 2, autoreset_mode="SameStep")
    native = EvadeVectorEnv(2, scenario="open-square")  # NEXT_STEP: the wrong autoreset
    with pytest.raises(EvadeError, match="SAME_STEP"):
        sb3.EpisodeVecEnv(native)
    with pytest.raises(EvadeError, match="PursueVectorEnv"):
        sb3.PursuerVecEnv(native)
    with pytest.raises(AttributeError):
        _ = sb3.NoSuchClass
    vec = sb3.make_pursuer_vec_env(2, scenario="open-square", evader="flee")
    vec.reset()
    with pytest.raises(EvadeError, match=r"shape \(8, 2\), got \(2, 8\)"):
        vec.step(np.zeros((2, 8)))  # the team's actions, not one per pursuer
    with pytest.raises(EvadeError, match="finite"):
        vec.step(np.full((8, 2), np.nan))
    with pytest.raises(EvadeError, match="step_async"):
        vec.step_wait()


@pytest.mark.parametrize("form", ["episodes", "pursuers"])
def test_a_short_ppo_run_learns_on_each_form(form):
    if form == "episodes":
        vec = sb3.make_vec_env("evade/Evade-v0", 4, max_episode_steps=40, seed=0, **SCENE)
    else:
        vec = sb3.make_pursuer_vec_env(
            2, scenario="open-square", evader="flee", max_episode_steps=40, seed=0
        )
    vec = VecMonitor(vec)
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=384)
    assert model.num_timesteps >= 384
    assert len(model.ep_info_buffer) > 0  # whole episodes went through the monitor
    obs = vec.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (vec.num_envs, *vec.action_space.shape)
    assert np.isfinite(action).all()


def test_the_module_examples_run():
    failed, attempted = doctest.testmod(
        sb3, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS
    )
    assert attempted > 5 and failed == 0


def test_the_training_script_exports_a_checkpoint_the_learned_policies_run(tmp_path):
    """benchmarks/train.py end to end on a tiny budget: PPO's network exported, its probes
    held by the NumPy forward on load, and the learned team and evader acting in runs."""
    import importlib.util
    import json
    import sys
    from pathlib import Path

    from evade import load_scenario, simulate
    from evade.policies.checkpoint import load_checkpoint

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "train.py"
    spec = importlib.util.spec_from_file_location("evade_train_script", path)
    train = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = train  # its dataclasses look their module up
    spec.loader.exec_module(train)
    for name in ("ppo-two-in-clutter-vs-flee", "ppo-two-in-clutter"):
        ck, rec = train.train(train.RUNS[name], tmp_path, seed=3, steps=1024)
        assert (tmp_path / f"{name}.npz").exists()
        assert json.loads((tmp_path / f"{name}.json").read_text())["steps"] == rec["steps"]
        loaded = load_checkpoint(tmp_path / f"{name}.npz")  # the probe check runs on load
        assert loaded.metadata["seed"] == 3 and loaded.spec == ck.spec
    s = load_scenario("two-in-clutter").with_(sim=dict(steps=20))
    team = s.with_(pursuers=dict(policy="learned", params={
        "checkpoint": str(tmp_path / "ppo-two-in-clutter-vs-flee.npz")}))  # fmt: skip
    ev = s.with_(evader=dict(policy="learned", params={
        "checkpoint": str(tmp_path / "ppo-two-in-clutter.npz")}))  # fmt: skip
    for sc in (team, ev):
        r = simulate(sc)
        assert r.steps > 0 and np.all(np.isfinite(r.evader))


def test_the_ppo_example_runs(tmp_path):
    """examples/train_evader_ppo.py, on a tiny budget: it trains, evaluates and reports."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "train_evader_ppo.py"
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, str(script), "--steps", "256", "--envs", "2", "--episodes", "1"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert "learned (PPO): caught" in out.stdout and "standing still: caught" in out.stdout


def test_a_warm_started_run_clones_its_teacher_and_reproduces_from_its_seed(tmp_path):
    """A pursuer run with a teacher: the clone's mean action fits the teacher's actions
    (far better than the actions' own spread), the record says how it was made, and two runs
    from one seed write the same checkpoint, array for array."""
    import importlib.util
    import json
    import sys
    from dataclasses import replace
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "train.py"
    spec = importlib.util.spec_from_file_location("evade_train_script_warm", path)
    train = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = train
    spec.loader.exec_module(train)
    run = replace(train.RUNS["ppo-ring-of-eight-vs-flee"], demo_episodes=3, dagger=1,
                  clone_epochs=20, episodes=2)  # fmt: skip
    assert run.teacher == "pure-pursuit"
    O, A, G = train._demonstrations(run, "flee", seed=0)
    assert O.shape[0] == A.shape[0] == G.shape[0] > 0 and A.shape[1] == 2
    assert np.all(np.linalg.norm(A, axis=1) <= 1 + 1e-6)
    for out in (tmp_path / "a", tmp_path / "b"):
        train.train(run, out, seed=5, steps=512)
    rec = json.loads((tmp_path / "a" / f"{run.name}.json").read_text())
    warm = rec["warm_start"]
    assert warm["teacher"] == "pure-pursuit" and warm["against"] == ["flee"]
    assert warm["samples"] > len(O)  # the first demonstrations and a DAgger round
    assert warm["action_mse"] < 0.1 * float(A.var(axis=0).sum())
    a = np.load(tmp_path / "a" / f"{run.name}.npz", allow_pickle=False)
    b = np.load(tmp_path / "b" / f"{run.name}.npz", allow_pickle=False)
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        if k == "extra":  # metadata: the same but for the wall time
            ea, eb = (json.loads(str(x[k])) for x in (a, b))
            assert ea.pop("wall_s") > 0 and eb.pop("wall_s") > 0 and ea == eb
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
