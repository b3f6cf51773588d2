"""The vector environments' ``workers``: episodes split over processes give every episode the
in-process numbers, bit for bit; errors, dead workers and closing."""

from __future__ import annotations

import gc
import os
import signal

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import evade  # noqa: E402, F401  (registers the environments)
from evade import EvadeError, load_scenario  # noqa: E402
from evade.sim.batch import BatchEngine  # noqa: E402


def _make(env_id, workers, **kwargs):
    return gym.make_vec(env_id, vectorization_mode="vector_entry_point", workers=workers,
                        **kwargs)  # fmt: skip


def _same_run(env_id, steps, **kwargs):
    """The in-process environment and one on 2 workers, stepped alike: every return equal to
    the bit; returns the pair (still open) and how many episodes ended."""
    a, b = _make(env_id, 1, **kwargs), _make(env_id, 2, **kwargs)
    oa, ia = a.reset(seed=7)
    ob, ib = b.reset(seed=7)
    np.testing.assert_array_equal(oa, ob)
    for key in ia:
        np.testing.assert_array_equal(ia[key], ib[key])
    rng = np.random.default_rng(3)
    ends = restarts = 0
    was = np.zeros(a.num_envs, dtype=bool)
    for _ in range(steps):
        acts = rng.uniform(-1.2, 1.2, a.action_space.shape).astype(np.float32)
        ra, rb = a.step(acts), b.step(acts)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        assert ra[4].keys() == rb[4].keys()
        for key in ra[4]:
            np.testing.assert_array_equal(ra[4][key], rb[4][key])
        restarts += int((was & (ra[4]["step"] == 0)).sum())
        was = ra[2] | ra[3]
        ends += int(was.sum())
    return a, b, ends, restarts


def test_pursue_on_two_workers_is_the_in_process_run_to_the_bit():
    a, b, ends, restarts = _same_run(
        "evade/Pursue-v0", 50, num_envs=3, scenario="ring-of-eight", field_cells=56,
        max_episode_steps=15, render_mode="rgb_array", render_width=48,
    )  # fmt: skip
    assert b.unwrapped.core.bounds.tolist() == [0, 1, 3]
    assert ends >= 3 and restarts >= 3  # episodes ended and started again (autoreset)
    np.testing.assert_array_equal(a.render(), b.render())
    # a list of seeds (None: drawn from the generator, which both have in the same state)
    seeds = [5, None, 9]
    np.testing.assert_array_equal(a.reset(seed=seeds)[0], b.reset(seed=seeds)[0])
    # an error in a worker comes back as its own type and message; the workers stay in step
    core = b.unwrapped.core
    with pytest.raises(ValueError, match="reshape") as err:
        core.advance([], np.zeros((3, 1, 7)), np.ones(3, dtype=bool))
    assert any("worker process" in n for n in err.value.__notes__)
    acts = np.full(a.action_space.shape, 0.5, dtype=np.float32)
    for x, y in zip(a.step(acts)[:4], b.step(acts)[:4], strict=True):
        np.testing.assert_array_equal(x, y)
    procs = list(core._procs)
    assert all(p.is_alive() for p in procs) and len(set(core.pids)) == 2
    a.close()
    b.close()
    assert not any(p.is_alive() for p in procs)  # closing stops the workers
    with pytest.raises(EvadeError, match="^workers: .*closed"):
        core.positions()


def test_evade_on_two_workers_is_the_in_process_run_to_the_bit():
    a, b, ends, restarts = _same_run(
        "evade/Evade-v0", 25, num_envs=4, scenario="two-in-clutter", max_episode_steps=10
    )
    assert ends >= 4 and restarts >= 4
    a.close()
    procs = list(b.unwrapped.core._procs)
    del b  # an environment dropped without close() stops its workers too
    gc.collect()
    assert not any(p.is_alive() for p in procs)


def test_a_workers_error_is_its_own_and_a_dead_worker_is_clear():
    s = load_scenario(
        load_scenario("open-square").with_(
            starts=dict(mode="uniform", min_separation=13.5), evader=dict(policy="flee")
        )
    )
    envs = _make("evade/Evade-v0", 2, num_envs=3, scenario=s)
    with pytest.raises(EvadeError, match="^starts: could not place the evader") as err:
        envs.reset(seed=0)
    assert any("worker process 0 (pid" in n for n in err.value.__notes__)
    core = envs.unwrapped.core
    os.kill(core.pids[1], signal.SIGKILL)
    died = r"^workers: worker process 1 \(pid \d+, episodes 1 to 2\) died \(exit code -9\)"
    with pytest.raises(EvadeError, match=died):
        envs.reset(seed=0)
    assert not any(p.is_alive() for p in core._procs)  # the other one stopped too
    with pytest.raises(EvadeError, match="^workers: "):
        envs.step(envs.action_space.sample())
    envs.close()


@pytest.mark.parametrize("workers", [0, -1, 4, 2.5, "two"])
def test_workers_outside_one_to_num_envs_is_a_clear_error(workers):
    for env_id in ("evade/Evade-v0", "evade/Pursue-v0"):
        with pytest.raises(EvadeError, match="^workers: "):
            _make(env_id, workers, num_envs=3, scenario="open-square", evader="flee")


def test_the_automatic_threads_count_the_cores_given():
    s = load_scenario("open-square").with_(evader=dict(policy="poisson"), field=dict(cells=56))
    be = BatchEngine(s, 4, cores=1)
    for k in range(4):
        be.reset(k, seed=k)
    be.step()
    assert be.threads == 1
    with pytest.raises(EvadeError, match="^cores: "):
        BatchEngine(s, 4, cores=0)


def test_same_step_autoreset_on_two_workers_is_the_in_process_run_to_the_bit():
    from gymnasium.vector import AutoresetMode

    kw = dict(num_envs=3, scenario="two-in-clutter", max_episode_steps=7,
              autoreset_mode=AutoresetMode.SAME_STEP)  # fmt: skip
    a, b = _make("evade/Evade-v0", 1, **kw), _make("evade/Evade-v0", 2, **kw)
    np.testing.assert_array_equal(a.reset(seed=11)[0], b.reset(seed=11)[0])
    rng = np.random.default_rng(4)
    finals = 0
    for _ in range(20):
        acts = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        ra, rb = a.step(acts), b.step(acts)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert ra[4].keys() == rb[4].keys()
        for key in ra[4]:
            if key == "final_obs":
                for u, v in zip(ra[4][key], rb[4][key], strict=True):
                    if u is None:
                        assert v is None
                    else:
                        np.testing.assert_array_equal(u, v)
                        finals += 1
            elif key == "final_info":
                u, v = ra[4][key], rb[4][key]
                assert u.keys() == v.keys()
                for k in u:
                    np.testing.assert_array_equal(u[k], v[k])
            else:
                np.testing.assert_array_equal(ra[4][key], rb[4][key])
    assert finals >= 3  # episodes ended (every 7 steps) and started again within the step
    a.close()
    b.close()
