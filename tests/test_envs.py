"""The RL environments (issue 11): Gymnasium's and PettingZoo's own checkers, the physics being
the simulator's, the batched forms equal to the single ones, and clear errors."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import (  # noqa: E402  (its import warns about old pettingzoo APIs)
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
)

import evade  # noqa: E402, F401  (registers the environments)
from evade import EvadeError, load_scenario, make_pursuers, simulate  # noqa: E402
from evade.envs import pursuit_evasion_v0  # noqa: E402
from evade.envs.core import EnvCore, Observer  # noqa: E402
from evade.envs.single import EvadeEnv, PursueEnv  # noqa: E402
from evade.sim import policy_context  # noqa: E402

# PettingZoo suggests names like "player_0"; the issue names the evader "evader"
NAMING = "ignore:We recommend agents to be named"


@pytest.fixture
def strict():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message="We recommend agents to be named")
        yield


# -- Gymnasium ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("evade/Evade-v0", dict(scenario="two-in-clutter")),
        ("evade/Evade-v0", dict(scenario="open-square", field_features=True, field_cells=64)),
        ("evade/Pursue-v0", dict(scenario="two-in-clutter", field_cells=64)),
        ("evade/Pursue-v0", dict(scenario="open-square", evader="flee", field_features=True,
                                 field_cells=64)),
        ("evade/Evade-v0", dict(scenario="open-cube-3d", field_features=True, field_cells=32)),
        ("evade/Pursue-v0", dict(scenario="open-cube-3d", evader="flee")),
        ("evade/Evade-v0", dict(scenario="tb3-arena")),
        ("evade/Pursue-v0", dict(scenario="depot", evader="flee")),
    ],
)  # fmt: skip
def test_gymnasium_check_env_passes_with_warnings_as_errors(env_id, kwargs, strict):
    env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=50, **kwargs)
    check_env(env.unwrapped)  # every declared render mode too (through the spec)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_both_ids_are_registered_on_import():
    assert {"evade/Evade-v0", "evade/Pursue-v0"} <= set(gym.registry)
    assert gym.spec("evade/Evade-v0").vector_entry_point == "evade.envs.vector:EvadeVectorEnv"


def test_observations_lie_in_their_space_and_rays_read_the_walls():
    env = gym.make("evade/Evade-v0", scenario="open-square", n_rays=4).unwrapped
    obs, _ = env.reset(seed=3)
    x = np.asarray(env.core.engine.state.evader)
    # the room is [0, 10]²: the reading along +x is 10 − x over the diagonal, unless a
    # pursuer stands in the way (rays meet walls only)
    n = env.core.obs_size
    rays = obs[n - 4 :]
    diag = np.hypot(10.0, 10.0)
    assert np.allclose(rays, [(10 - x[0]) / diag, (10 - x[1]) / diag, x[0] / diag, x[1] / diag],
                       atol=1e-6)  # fmt: skip
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)


def test_actions_outside_the_box_are_clipped_and_bad_ones_named():
    a = gym.make("evade/Evade-v0", scenario="open-square", evader=None).unwrapped
    b = gym.make("evade/Evade-v0", scenario="open-square").unwrapped
    a.reset(seed=1)
    b.reset(seed=1)
    oa = a.step(np.array([5.0, -7.0]))[0]
    ob = b.step(np.array([1.0, -1.0]))[0]
    assert np.array_equal(oa, ob)
    with pytest.raises(EvadeError, match="action of the evader: every entry must be finite"):
        a.step(np.array([np.nan, 0.0]))
    with pytest.raises(EvadeError, match=r"action of the evader: expected shape \(2,\)"):
        a.step(np.zeros(3))
    p = gym.make("evade/Pursue-v0", scenario="open-square", evader="flee").unwrapped
    p.reset(seed=0)
    with pytest.raises(EvadeError, match="action of the pursuer team"):
        p.step(np.full(8, np.inf))


def test_bad_keyword_arguments_get_one_clear_error():
    with pytest.raises(EvadeError, match="render_mode: unknown mode 'ansi'"):
        EvadeEnv(render_mode="ansi")
    with pytest.raises(EvadeError, match="evader.policy"):
        gym.make("evade/Pursue-v0", evader="no-such-evader")
    with pytest.raises(EvadeError, match="rewards: unknown term 'bonus'"):
        gym.make("evade/Evade-v0", rewards={"bonus": 1.0})
    with pytest.raises(EvadeError, match="max_episode_steps"):
        EvadeEnv(max_episode_steps=0)


def test_rewards_terminate_at_capture_and_truncate_at_the_limit():
    # a learned evader that stands still in the ring of eight is caught
    env = gym.make("evade/Evade-v0", scenario="ring-of-eight", rewards={"capture": 7.0}).unwrapped
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(2))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and not trunc and info["captured"]
    assert r == -7.0 and total == pytest.approx(0.05 * (steps - 1) - 7.0)
    # the environment's own limit, and Gymnasium's TimeLimit that gym.make puts on top
    for short in (
        EvadeEnv("open-square", max_episode_steps=5),
        gym.make("evade/Evade-v0", scenario="open-square", max_episode_steps=5),
    ):
        short.reset(seed=0)
        outs = [short.step(np.zeros(2)) for _ in range(5)]
        assert [o[3] for o in outs] == [False] * 4 + [True]
        assert not any(o[2] for o in outs)


def test_dm_shaping_adds_the_change_of_dm():
    kw = dict(scenario="open-square", evader="flee")
    a = gym.make("evade/Pursue-v0", rewards={"dm_shaping": 2.0}, **kw).unwrapped
    b = gym.make("evade/Pursue-v0", **kw).unwrapped
    a.reset(seed=4)
    b.reset(seed=4)
    dm0 = a.core.engine.dm
    act = np.tile([0.5, -0.5], 4)
    ra = a.step(act)[1]
    rb = b.step(act)[1]
    assert ra == pytest.approx(rb - 2.0 * (a.core.engine.dm - dm0))


def test_a_pursue_episode_with_pure_pursuit_actions_is_the_simulators_run():
    """The environment adds no physics: a team that acts like pure pursuit through the
    actions moves exactly as `evade run` (simulate) moves the pure-pursuit team."""
    s = load_scenario("two-in-clutter").with_(
        evader=dict(policy="flee", params={}), pursuers=dict(policy="pure-pursuit", params={}),
        sim=dict(steps=400, seed=11),
    )  # fmt: skip
    ref = simulate(s)
    env = gym.make("evade/Pursue-v0", scenario=s, evader="flee").unwrapped
    env.reset(seed=11)
    team = make_pursuers("pure-pursuit", policy_context(s, "pursuer", np.random.default_rng(0)))
    X = [env.core.engine.agent_arrays()[0]]
    speed = s.pursuers.speed
    while True:
        v = np.asarray(team.act(env.core.engine.state)) / speed
        _, _, term, trunc, _ = env.step(v.ravel())
        X.append(env.core.engine.agent_arrays()[0])
        if term or trunc:
            break
    X = np.array(X)
    assert ref.captured and term
    assert len(X) == len(ref.evader)
    np.testing.assert_allclose(X[:, 0], ref.evader, atol=1e-9, rtol=0)
    np.testing.assert_allclose(X[:, 1:], ref.pursuers, atol=1e-9, rtol=0)


# -- PettingZoo --------------------------------------------------------------------------


def _mod(**kw):
    """The module convention with default keyword arguments bound (what the checkers call)."""

    class M:
        @staticmethod
        def parallel_env(**k):
            return pursuit_evasion_v0.parallel_env(**{**kw, **k})

        @staticmethod
        def env(**k):
            return pursuit_evasion_v0.env(**{**kw, **k})

    return M


@pytest.mark.parametrize(
    "kw",
    [
        dict(scenario="open-square"),
        dict(scenario="two-in-clutter", scripted={"evader": "poisson"}, field_cells=64),
        dict(scenario="ring-of-eight", scripted={"pursuer_0": "pure-pursuit",
                                                 "pursuer_5": "pure-pursuit"}),
        dict(scenario="open-cube-3d", field_features=True, field_cells=32),
        dict(scenario="tb3-arena"),
    ],
)  # fmt: skip
def test_pettingzoo_checkers_pass(kw, strict):
    m = _mod(**kw)
    parallel_api_test(m.parallel_env(max_cycles=40), num_cycles=60)
    parallel_seed_test(lambda: m.parallel_env(max_cycles=30), num_cycles=30)
    api_test(m.env(max_cycles=30), num_cycles=40)
    render_test(lambda render_mode=None: m.env(render_mode=render_mode, max_cycles=10))
    max_cycles_test(m)


def test_agents_and_spaces():
    penv = pursuit_evasion_v0.parallel_env(scenario="two-in-clutter")
    assert penv.possible_agents == ["evader", "pursuer_0", "pursuer_1"]
    for a in penv.possible_agents:
        assert penv.observation_space(a) is penv.observation_space(a)
        assert penv.action_space(a) is penv.action_space(a)
    sc = pursuit_evasion_v0.parallel_env(scenario="two-in-clutter", scripted={"evader": "flee"})
    assert sc.possible_agents == ["pursuer_0", "pursuer_1"]
    with pytest.raises(EvadeError, match="scripted: unknown agent 'pursuer_9'"):
        pursuit_evasion_v0.parallel_env(scenario="two-in-clutter", scripted={"pursuer_9": "x"})
    with pytest.raises(EvadeError, match="one team policy"):
        pursuit_evasion_v0.parallel_env(
            scenario="two-in-clutter",
            scripted={"pursuer_0": "pure-pursuit", "pursuer_1": "voronoi"},
        )
    penv.reset(seed=0)
    with pytest.raises(EvadeError, match="action of pursuer_1: every entry must be finite"):
        penv.step({"evader": [0, 0], "pursuer_0": [0, 0], "pursuer_1": [np.nan, 0]})


def test_same_seed_same_episode_and_partly_scripted_team():
    # the ring's phase drawn at every reset from the reset's seed
    ring = load_scenario("ring-of-eight").with_(starts=dict(mode="ring"))

    def run(seed):
        penv = pursuit_evasion_v0.parallel_env(
            scenario=ring, scripted={"evader": "poisson", "pursuer_3": "voronoi"},
            field_cells=64, max_cycles=25,
        )  # fmt: skip
        obs, _ = penv.reset(seed=seed)
        for a in penv.possible_agents:
            penv.action_space(a).seed(5)
        out = [obs]
        while penv.agents:
            acts = {a: penv.action_space(a).sample() for a in penv.agents}
            out.append(penv.step(acts)[0])
        return out

    a, b, c = run(2), run(2), run(3)
    assert all(np.array_equal(x[k], y[k]) for x, y in zip(a, b, strict=True) for k in x) and len(
        a
    ) == len(b)
    assert not np.array_equal(a[0]["pursuer_0"], c[0]["pursuer_0"])
    assert "pursuer_3" not in a[0]


def test_pettingzoo_registry_makes_the_environment():
    import pettingzoo

    if not hasattr(pettingzoo, "make"):
        pytest.skip("this PettingZoo has no registry")
    penv = pettingzoo.make("parallel", "evade/pursuit_evasion-v0", scenario="open-square")
    assert penv.possible_agents[0] == "evader"
    aec = pettingzoo.make("aec", "evade/pursuit_evasion-v0", scenario="open-square", max_cycles=3)
    aec.reset(seed=0)
    assert aec.agent_selection == "evader"


# -- the batched vector environments -----------------------------------------------------


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("evade/Evade-v0", dict(scenario="two-in-clutter", field_features=True,
                                field_cells=64)),
        ("evade/Pursue-v0", dict(scenario="ring-of-eight", field_cells=64)),
        ("evade/Evade-v0", dict(scenario="open-cube-3d", field_features=True, field_cells=32)),
        ("evade/Pursue-v0", dict(scenario="tb3-arena", evader="flee")),
    ],
)  # fmt: skip
def test_the_vector_environment_steps_every_episode_as_the_single_one(env_id, kwargs, strict):
    n = 3
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=12, **kwargs)  # fmt: skip
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    # the environment's own limit (gym.make would put Gymnasium's TimeLimit on top instead)
    cls = {"evade/Evade-v0": EvadeEnv, "evade/Pursue-v0": PursueEnv}
    singles = [cls[env_id](max_episode_steps=12, **kwargs) for _ in range(n)]
    obs, _ = envs.reset(seed=[10, 11, 12])
    for k, e in enumerate(singles):
        o, _ = e.reset(seed=10 + k)
        np.testing.assert_array_equal(obs[k], o)
    rng = np.random.default_rng(0)
    done = np.zeros(n, dtype=bool)
    for _ in range(12):
        acts = rng.uniform(-1.2, 1.2, envs.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, _ = envs.step(acts)
        assert envs.observation_space.contains(obs)
        for k, e in enumerate(singles):
            if done[k]:
                continue
            o, r, te, tr, _ = e.step(acts[k])
            np.testing.assert_allclose(obs[k], o, atol=1e-6)
            assert (rew[k], term[k], trunc[k]) == pytest.approx((r, te, tr))
            done[k] = te or tr
    assert done.all()  # truncated at 12 steps at the latest
    # the next step starts the finished episodes again: reward 0, not done
    obs, rew, term, trunc, _ = envs.step(envs.action_space.sample())
    assert not term.any() and not trunc.any() and np.all(rew == 0.0)
    envs.close()


@pytest.mark.parametrize("fields", [{}, dict(field_features=True, field_cells=64)])
def test_same_step_autoreset_starts_the_ended_episodes_within_the_step(fields):
    """``SAME_STEP``: the step that ends an episode returns the next one's first observation,
    the last one in ``final_obs``; the ``NEXT_STEP`` environment, stepped the same way, shows
    that last observation at that step and the first of the next one a step later. The
    episodes that go on are untouched by the others' new start (their fields too)."""
    kw = dict(scenario="open-square", pursuers="pure-pursuit", max_episode_steps=60, **fields)
    mode = gym.vector.AutoresetMode
    same, nxt = (
        gym.make_vec("evade/Evade-v0", num_envs=3, vectorization_mode="vector_entry_point",
                     autoreset_mode=m, **kw)
        for m in (mode.SAME_STEP, mode.NEXT_STEP)
    )  # fmt: skip
    assert same.metadata["autoreset_mode"] is mode.SAME_STEP
    first, _ = same.reset(seed=3)
    np.testing.assert_array_equal(first, nxt.reset(seed=3)[0])
    # evader 0 runs into pursuer 0 (caught), the others stand still
    acts = np.zeros((3, 2), dtype=np.float32)
    acts[0] = [-0.83, -0.55]
    for _ in range(60):
        obs, rew, term, trunc, info = same.step(acts)
        o2, r2, te2, tr2, i2 = nxt.step(acts)
        np.testing.assert_array_equal(rew, r2)
        np.testing.assert_array_equal(term, te2)
        np.testing.assert_array_equal(trunc, tr2)
        if term.any() or trunc.any():
            break
        np.testing.assert_array_equal(obs, o2)
        assert "final_obs" not in info
    assert term.tolist() == [True, False, False] and not trunc.any()
    np.testing.assert_array_equal(info["_final_obs"], term)
    np.testing.assert_array_equal(info["final_obs"][0], o2[0])  # the true last one
    assert info["final_obs"][1] is None
    np.testing.assert_array_equal(obs[0], first[0])  # open-square's fixed start
    assert not np.array_equal(info["final_obs"][0], obs[0])
    np.testing.assert_array_equal(obs[1:], o2[1:])
    assert info["step"][0] == 0 and info["final_info"]["step"][0] == i2["step"][0] > 0
    o3, r3, te3, tr3, _ = nxt.step(acts)  # NEXT_STEP starts it only now
    np.testing.assert_array_equal(o3[0], obs[0])
    assert r3[0] == 0 and not te3[0] and not tr3[0]
    for _ in range(3):  # the others go on exactly as without the new start beside them
        obs, *_ = same.step(acts)
        np.testing.assert_array_equal(obs[1:], o3[1:])
        o3, *_ = nxt.step(acts)
    with pytest.raises(EvadeError, match="autoreset_mode"):
        gym.make_vec("evade/Evade-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode="Disabled")  # fmt: skip


def test_the_vector_environment_renders_every_episode():
    envs = gym.make_vec(
        "evade/Evade-v0", num_envs=2, vectorization_mode="vector_entry_point",
        scenario="open-square", render_mode="rgb_array", render_width=64,
    )  # fmt: skip
    envs.reset(seed=0)
    frames = envs.render()
    assert frames.shape[0] == 2 and frames.shape[3] == 3 and frames.dtype == np.uint8


# -- the parts ---------------------------------------------------------------------------


def test_compiled_and_numpy_observations_agree_with_ties():
    for name in ("two-in-clutter", "ring-of-eight", "cage-3d"):
        s = load_scenario(name)
        n, d = s.pursuers.count + 1, s.world.dim
        rng = np.random.default_rng(1)
        X = rng.uniform(2, 8, (4, n, d))
        V = rng.uniform(-1, 1, (4, n, d))
        X[1, 2] = X[1, 1]  # two pursuers at the same place
        a = Observer(s)(X, V)
        b = Observer(s, use_numba=False)(X, V)
        np.testing.assert_array_equal(a, b)


def test_observation_order_puts_the_evader_first_for_pursuers():
    s = load_scenario("open-square")
    core = EnvCore(s, ["evader"], n_rays=0)
    core.reset(0)
    X, _ = core.positions()
    O = core.observe()
    d = 2
    # the evader's first other is its nearest pursuer
    near = 1 + int(np.argmin(np.linalg.norm(X[1:] - X[0], axis=1)))
    np.testing.assert_allclose(O[0, 2 * d : 3 * d], (X[near] - X[0]) / core.observer.diag,
                               rtol=1e-6)  # fmt: skip
    for i in range(1, len(X)):
        np.testing.assert_allclose(O[i, 2 * d : 3 * d], (X[0] - X[i]) / core.observer.diag,
                                   rtol=1e-6)  # fmt: skip


# found from this file, not from the directory pytest is started in
BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_envs.py"


def test_the_benchmark_runs_in_its_tiny_mode(tmp_path):
    import runpy
    import sys

    pytest.importorskip("mpe2")
    out = tmp_path / "rl.md"
    argv = sys.argv
    sys.argv = ["bench_envs.py", "--tiny", "--write", str(out)]
    try:
        with pytest.raises(SystemExit) as ex:
            runpy.run_path(str(BENCH), run_name="__main__")
    finally:
        sys.argv = argv
    assert ex.value.code == 0
    text = out.read_text()
    assert "simple_tag_v4" in text and "evade ParallelEnv" in text
