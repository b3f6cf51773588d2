"""``evade.testing``: every registered policy keeps the contract, and broken ones are caught."""

import contextlib
import time

import numpy as np
import pytest

import evade.policies as policies
from evade import (
    EvaderConfig,
    FieldConfig,
    PursuersConfig,
    Rectangle,
    Scenario,
    SimConfig,
    World,
    register_evader,
    register_pursuer,
)
from evade.policies import policy_names
from evade.testing import (
    CONTRACT,
    PolicyCheckError,
    check_all_policies,
    check_policy,
    check_scenario,
    check_states,
)

HARMONIC_TARGET = (8.5, 5.0)  # free in two-in-clutter
OPTIONS = {"harmonic": {"target": HARMONIC_TARGET}}


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """Options of the learned evader and team: random networks for the check scenario."""
    from evade.policies.checkpoint import export_checkpoint, random_layers
    from evade.policies.observation import Observer

    folder = tmp_path_factory.mktemp("checkpoints")
    out = {}
    for kind in ("evader", "pursuer"):
        spec = Observer(check_scenario()).spec(kind)
        path = folder / f"{kind}.npz"
        layers = random_layers([spec.obs_size, 16, spec.action_size])
        meta = dict(trainer="test", seed=0, steps=0, env_id="none")
        probes = np.zeros((1, spec.obs_size), np.float32)
        export_checkpoint(path, layers, spec, probes=probes, metadata=meta)
        out[kind, "learned"] = {"checkpoint": str(path)}
    return out


# --------------------------------------------------------------------------------------------
# every registered policy


@pytest.mark.parametrize("name", policy_names("evader"))
def test_every_registered_evader_keeps_the_contract(name, learned):
    check_policy("evader", name, learned.get(("evader", name), OPTIONS.get(name)))


@pytest.mark.parametrize("name", policy_names("pursuer"))
def test_every_registered_pursuer_team_keeps_the_contract(name, learned):
    check_policy("pursuer", name, learned.get(("pursuer", name), OPTIONS.get(name)))


def test_the_harmonic_target_is_in_the_free_space():
    assert bool(check_scenario().world.contains(HARMONIC_TARGET)[0])


def test_check_all_policies_leaves_out_a_learned_policy_without_a_checkpoint(learned):
    # no example checkpoint exists for a game: given none, the learned policies are left out
    checked = check_all_policies(["pursuer"], steps=1)
    assert ("pursuer", "learned") not in checked
    assert checked == [("pursuer", n) for n in policy_names("pursuer") if n != "learned"]


def test_check_all_policies_checks_every_name(learned):
    checked = check_all_policies(options={**OPTIONS, **learned}, steps=1)
    assert checked == [("evader", n) for n in policy_names("evader")] + [
        ("pursuer", n) for n in policy_names("pursuer")
    ]


def test_check_all_policies_uses_a_policys_example_options():
    # the harmonic evader needs a target: without options its example_options give one
    world = check_scenario().world
    target = policies.policy_class("evader", "harmonic").example_options(world)["target"]
    assert world.signed_distance([target])[0] < -0.5
    checked = check_all_policies(["evader"], steps=1)
    assert ("evader", "harmonic") in checked


class _NeedsGain:
    """A policy with a required option and no example of it (test only)."""

    def __init__(self, ctx, *, gain):
        self.v = np.zeros(2)

    def act(self, state):
        return self.v

    def info(self):
        return {}


def test_check_all_policies_reports_a_missing_required_option():
    with (
        _registered("evader", "test-needs-gain", _NeedsGain),
        pytest.raises(PolicyCheckError, match="'test-needs-gain'.*'build'.*gain") as info,
    ):
        check_all_policies(["evader"], steps=1)
    assert any(f.name == "test-needs-gain" and f.rule == "build" for f in info.value.failures)


# --------------------------------------------------------------------------------------------
# the states it feeds


def test_check_states_are_in_the_free_space_and_start_at_rest():
    s = check_scenario()
    states = check_states(s, seed=4, steps=3, random_states=3)
    assert len(states) == 1 + 3 + 3
    assert [st.step for st in states] == list(range(7))
    first = states[0]
    assert first.t == 0.0
    np.testing.assert_array_equal(first.evader, s.evader.start)
    np.testing.assert_array_equal(first.pursuers, s.pursuer_starts)
    assert not np.any(first.evader_velocity) and not np.any(first.pursuer_velocities)
    for st in states:
        pts = np.vstack([st.evader, st.pursuers])
        assert np.all(s.world.contains(pts))
        assert np.linalg.norm(st.evader_velocity) <= s.evader.speed * (1 + 1e-9)
        assert np.all(np.linalg.norm(st.pursuer_velocities, axis=1) <= s.pursuers.speed + 1e-9)
    # the later states move: they are not copies of the first
    assert not np.allclose(states[1].evader, first.evader)
    assert not np.allclose(states[-1].pursuers, states[-2].pursuers)
    # and they are reproducible from the seed
    again = check_states(s, seed=4, steps=3, random_states=3)
    for a, b in zip(states, again, strict=True):
        np.testing.assert_array_equal(a.pursuers, b.pursuers)
        np.testing.assert_array_equal(a.evader_velocity, b.evader_velocity)


def test_kind_is_checked():
    with pytest.raises(ValueError, match="kind"):
        check_policy("referee", "flee")


def test_unknown_names_break_the_registered_rule():
    with pytest.raises(PolicyCheckError, match="'no-such'.*'registered'") as info:
        check_policy("evader", "no-such")
    assert info.value.rule == "registered"


def test_a_custom_scenario_is_used():
    s = Scenario(
        world=World(boundary=Rectangle((0, 0), (6, 4))),
        field=FieldConfig(cells=32),
        evader=EvaderConfig(policy="flee", start=(3.0, 2.0), speed=0.7),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((0.5, 0.5), (5.5, 3.5), (5.5, 0.5)), speed=0.4
        ),
        sim=SimConfig(dt=0.1),
    )
    check_policy("pursuer", "surround-block", scenario=s)
    with _registered("pursuer", "_test-testing-fast-team", _team(lambda self, s: 0.5)) as name:
        # 0.5 > the scenario's pursuer speed 0.4: caught with this scenario's speeds ...
        with pytest.raises(PolicyCheckError, match="'speed'"):
            check_policy("pursuer", name, scenario=s)
        # ... and not with the default one (speed 1)
        check_policy("pursuer", name)


# --------------------------------------------------------------------------------------------
# broken policies are rejected, each for its own rule


@contextlib.contextmanager
def _registered(kind, name, cls):
    assert name not in policy_names(kind)
    (register_evader if kind == "evader" else register_pursuer)(name)(cls)
    try:
        yield name
    finally:
        policies.unregister(kind, name)
    assert name not in policy_names(kind)


class _Base:
    def __init__(self, ctx):
        self.ctx = ctx

    def info(self):
        return {}


def _evader(act):
    return type("_Evader", (_Base,), {"act": act})


def _team(per_pursuer_speed):
    """A team heading +x at ``per_pursuer_speed(self, state)``."""

    def act(self, state):
        v = np.zeros((self.ctx.team_size, 2))
        v[:, 0] = per_pursuer_speed(self, state)
        return v

    return type("_Team", (_Base,), {"act": act})


def _unit_away(self, state):
    r = np.asarray(state.evader) - np.asarray(state.pursuers)[0]
    return self.ctx.speed * r / np.linalg.norm(r)


def test_a_correct_custom_policy_passes():
    with _registered("evader", "_test-testing-good", _evader(_unit_away)) as name:
        check_policy("evader", name)
    with _registered("pursuer", "_test-testing-good-team", _team(lambda self, s: 1.0)) as name:
        check_policy("pursuer", name)


def _global_random(self, state):
    return 0.5 * self.ctx.speed * np.random.uniform(-1, 1, 2)  # noqa: NPY002


def _clock(self, state):
    a = (time.perf_counter_ns() % 1000) / 1000.0 * 2 * np.pi
    return 0.5 * self.ctx.speed * np.array([np.cos(a), np.sin(a)])


class _Counter(_Base):
    calls = 0  # shared by every instance

    def act(self, state):
        type(self).calls += 1
        return np.array([0.0, 0.1 * (type(self).calls % 2)])


def _moves_evader(self, state):
    state.evader[0] += 1e-3
    return np.zeros(2)


def _normalises_velocity(self, state):
    v = state.evader_velocity
    n = np.linalg.norm(v)
    if n > 0:
        v /= n  # in place: the caller's array changes
    return self.ctx.speed * v


class _ChangesALaterState(_Base):
    """Keeps the state it is given and changes it at the next step."""

    last = None

    def act(self, state):
        if self.last is not None:
            self.last.evader[:] = state.evader
        self.last = state
        return np.zeros(2)


def _moves_pursuers(self, state):
    np.clip(state.pursuers, 2.0, 8.0, out=state.pursuers)  # in place
    return np.zeros((self.ctx.team_size, 2))


BROKEN = [
    # (rule, kind, act or class)
    ("shape", "evader", _evader(lambda self, s: np.zeros(3))),
    ("shape", "evader", _evader(lambda self, s: np.zeros((1, 2)))),
    ("shape", "evader", _evader(lambda self, s: None)),
    ("shape", "pursuer", _evader(lambda self, s: np.zeros(2))),  # one velocity for a team
    ("shape", "pursuer", _evader(lambda self, s: np.zeros((self.ctx.team_size + 1, 2)))),
    ("speed", "evader", _evader(lambda self, s: 2.0 * _unit_away(self, s))),
    ("speed", "evader", _evader(lambda self, s: (1 + 1e-6) * _unit_away(self, s))),
    ("speed", "pursuer", _team(lambda self, s: [1.0, 1.0 + 1e-6])),  # one pursuer too fast
    ("finite", "evader", _evader(lambda self, s: np.array([np.nan, 0.0]))),
    ("finite", "evader", _evader(lambda self, s: np.array([0.0, np.inf]))),
    ("finite", "pursuer", _team(lambda self, s: np.nan)),
    ("deterministic", "evader", _evader(_global_random)),
    ("deterministic", "evader", _evader(_clock)),
    ("deterministic", "evader", _Counter),
    ("state unchanged", "evader", _evader(_moves_evader)),
    ("state unchanged", "evader", _evader(_normalises_velocity)),
    ("state unchanged", "pursuer", _evader(_moves_pursuers)),
    ("state unchanged", "evader", _ChangesALaterState),
    ("info", "evader", type("_NoInfo", (), {"__init__": _Base.__init__, "act": _unit_away})),
    ("info", "evader", type("_ListInfo", (_Base,), {"act": _unit_away, "info": lambda s: []})),
    ("build", "evader", type("_Fails", (_Base,), {"__init__": lambda self, ctx: 1 / 0})),
    ("act", "evader", _evader(lambda self, s: s.no_such_field)),
]


@pytest.mark.parametrize(
    ("rule", "kind", "cls"), BROKEN, ids=[f"{r}-{k}-{i}" for i, (r, k, _) in enumerate(BROKEN)]
)
def test_a_broken_policy_is_rejected_naming_the_rule(rule, kind, cls):
    assert rule in CONTRACT
    name = f"_test-testing-broken-{len(rule)}-{id(cls)}"
    with _registered(kind, name, cls), pytest.raises(PolicyCheckError) as info:
        check_policy(kind, name)
    err = info.value
    assert isinstance(err, AssertionError)
    assert (err.kind, err.name, err.rule) == (kind, name, rule), str(err)
    assert f"{kind} policy {name!r}" in str(err) and f"rule {rule!r}" in str(err)


def test_the_speed_rule_allows_rounding():
    with _registered(
        "evader",
        "_test-testing-rounding",
        _evader(lambda self, s: (1 + 1e-12) * _unit_away(self, s)),
    ) as name:
        check_policy("evader", name)
