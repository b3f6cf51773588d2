"""The shipped learned policies: each named one is there, registered as a preset, small,
loads without PyTorch with its probes matched, agrees with its training record, and runs
on maps it was not trained on with the team size it was trained for."""

import json

import numpy as np
import pytest

from evade import Starts, load_scenario, simulate
from evade.policies import policy_names, preset_of
from evade.policies.checkpoint import load_checkpoint
from evade.policies.learned import SHIPPED_DIR, resolve_checkpoint, shipped_checkpoints
from evade.scenarios.options import with_policies
from evade.sim import sample_starts

TEAMS = (
    "ppo-ring-of-eight-vs-poisson",
    "ppo-ring-of-eight-vs-flee",
    "ppo-two-in-clutter-vs-poisson",
    "ppo-two-in-clutter-vs-flee",
)
EVADERS = ("ppo-ring-of-eight", "ppo-two-in-clutter")
SHIPPED = TEAMS + EVADERS
#: maps none of them was trained on (ring-of-eight and two-in-clutter)
UNSEEN = ("round-room", "depot")


def _record(name: str) -> dict:
    return json.loads((SHIPPED_DIR / f"{name}.json").read_text(encoding="utf-8"))


def test_every_named_policy_is_shipped_and_registered():
    assert set(SHIPPED) <= set(shipped_checkpoints())
    for name in SHIPPED:
        kind = "pursuer" if name in TEAMS else "evader"
        assert name in policy_names(kind)
        assert preset_of(kind, name).options["checkpoint"] == name
        assert (SHIPPED_DIR / f"{name}.npz").stat().st_size < 1_000_000


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_checkpoint_agrees_with_its_record(name):
    ck = load_checkpoint(resolve_checkpoint(name))  # checks the probes on load
    assert ck.check_probes() <= 1.0  # the error over its tolerance (1e-5 relative)
    rec = _record(name)
    spec = ck.spec
    assert rec["role"] == spec.role == ("pursuer" if name in TEAMS else "evader")
    game = load_scenario(rec["scenario"])
    assert (spec.team_size, spec.dim) == (game.pursuers.count, game.world.dim)
    assert ck.metadata["steps"] == rec["steps"] >= rec["curve"][-1]["steps"]
    assert ck.metadata["seed"] == rec["seed"]
    assert rec["wall_s"] < 30 * 60  # each run fits in 30 minutes


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_runs_on_maps_it_was_not_trained_on(name):
    spec = load_checkpoint(resolve_checkpoint(name)).spec
    team = name in TEAMS
    for m in UNSEEN:
        base = load_scenario(m).with_(starts=Starts(min_separation=2.0, count=spec.team_size))
        base = load_scenario(base)
        s = sample_starts(base, np.random.default_rng([3, len(m)]))
        s = with_policies(
            s,
            steps=40,
            **(
                {"pursuers": name, "evader": "flee"}
                if team
                else {"evader": name, "pursuers": "pure-pursuit"}
            ),
        )
        r = simulate(s)
        X = np.concatenate([r.evader[:, None], r.pursuers], axis=1)  # (T, L + 1, d)
        assert X.shape[1:] == (spec.team_size + 1, 2)
        assert np.isfinite(X).all()
        world = s.world
        assert (world.signed_distance(X.reshape(-1, 2)) <= 1e-9).all()  # in the free space
        step = np.linalg.norm(np.diff(X, axis=0), axis=2)
        assert step.max() <= max(s.pursuers.speed, s.evader.speed) * s.sim.dt * (1 + 1e-9)
        moving = r.pursuers if team else r.evader[:, None]
        # the learned side acts: its steps average a tenth of its top speed at least
        top = (s.pursuers.speed if team else s.evader.speed) * s.sim.dt
        assert np.linalg.norm(np.diff(moving, axis=0), axis=-1).mean() > 0.1 * top
