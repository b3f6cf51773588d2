"""Learned policies: the checkpoint format and its loader, the NumPy forward, the shared
observation, and the ``learned`` evader and team wherever a policy runs."""

import json
import pickle
import zipfile

import numpy as np
import pytest

from evade import EvadeError, cli, load_scenario, simulate
from evade.policies import learned as learned_mod
from evade.policies import make_pursuers, policy_names, preset_of, unregister
from evade.policies.checkpoint import (
    export_checkpoint,
    load_checkpoint,
    random_layers,
)
from evade.policies.learned import (
    LearnedEvader,
    LearnedPursuers,
    resolve_checkpoint,
    shipped_checkpoints,
)
from evade.policies.observation import ObservationSpec, Observer
from evade.policies.registry import register_learned_preset
from evade.sim import Engine, policy_context

META = dict(trainer="test", seed=0, steps=0, env_id="evade/Pursue-v0")


def make_checkpoint(path, scenario, role, *, hidden=(16,), seed=0, field_features=False, **kw):
    """A random MLP for ``role`` in ``scenario``, exported; its probes are random inputs."""
    spec = Observer(scenario).spec(role, field_features)
    layers = random_layers([spec.obs_size, *hidden, spec.action_size], seed=seed)
    probes = np.random.default_rng(seed + 1).uniform(-1, 1, (5, spec.obs_size))
    export_checkpoint(path, layers, spec, probes=probes.astype(np.float32), metadata=META, **kw)
    return path


@pytest.fixture
def clutter():
    return load_scenario("two-in-clutter")


@pytest.fixture
def team_file(tmp_path, clutter):
    return make_checkpoint(tmp_path / "team.npz", clutter, "pursuer")


def _one_line_naming(exc_info, path, phrase):
    msg = str(exc_info.value)
    assert "\n" not in msg
    assert str(path) in msg, msg
    assert phrase in msg, msg


# -- the forward ---------------------------------------------------------------------------


def test_the_forward_is_the_matrix_products_it_stores(tmp_path):
    # an independent reference: each layer written out as W @ x + b, the activation between
    rng = np.random.default_rng(4)
    spec = ObservationSpec("evader", team_size=3, dim=2, n_rays=8)
    n = spec.obs_size
    W1, b1 = rng.normal(size=(12, n)), rng.normal(size=12)
    W2, b2 = rng.normal(size=(7, 12)), rng.normal(size=7)
    W3, b3 = rng.normal(size=(2, 7)), rng.normal(size=2)
    mean, std = rng.normal(size=n), rng.uniform(0.5, 2.0, n)
    X = rng.uniform(-1, 1, (9, n))
    for activation, f in (("tanh", np.tanh), ("relu", lambda z: np.maximum(z, 0.0))):
        for output in ("clip", "tanh"):
            path = tmp_path / f"{activation}-{output}.npz"
            ck = export_checkpoint(
                path, [(W1, b1), (W2, b2), (W3, b3)], spec, activation=activation,
                output=output, metadata=META, probes=X[:3], obs_mean=mean, obs_std=std,
                obs_clip=1.5,
            )  # fmt: skip
            for x in X:
                z = np.clip((x - mean) / std, -1.5, 1.5)
                h = f(W1 @ z + b1)
                h = f(W2 @ h + b2)
                m = W3 @ h + b3
                want = np.tanh(m) if output == "tanh" else np.clip(m, -1.0, 1.0)
                np.testing.assert_allclose(ck.mean(x), m, rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(ck.act(x), want, rtol=1e-12, atol=1e-12)
            assert np.max(np.abs(ck.act(X))) <= 1.0


def test_the_probes_hold_the_forward_to_the_trainers_outputs(tmp_path):
    spec = ObservationSpec("pursuer", team_size=2, dim=2, n_rays=4)
    layers = random_layers([spec.obs_size, 8, 2], seed=1)
    X = np.random.default_rng(2).uniform(-1, 1, (6, spec.obs_size)).astype(np.float32)
    # the trainer's float32 outputs: the same products, in float32
    h = X
    W, b = layers[0]
    h = np.tanh(h @ W.T + b)
    W, b = layers[1]
    y32 = (h @ W.T + b).astype(np.float32)
    ck = export_checkpoint(tmp_path / "ok.npz", layers, spec, probes=X, probe_outputs=y32,
                           metadata=META)  # fmt: skip
    assert ck.check_probes() <= 1.0
    # a trainer whose weights were transposed, or another activation, is caught
    bad = y32.copy()
    bad[3, 1] += 1e-3
    with pytest.raises(EvadeError, match="misses the stored probe outputs") as e:
        export_checkpoint(tmp_path / "bad.npz", layers, spec, probes=X, probe_outputs=bad,
                          metadata=META)  # fmt: skip
    _one_line_naming(e, tmp_path / "bad.npz", "probe 3, output 1")
    assert not (tmp_path / "bad.npz").exists()  # refused before it was written
    with pytest.raises(EvadeError, match="misses"):
        export_checkpoint(tmp_path / "relu.npz", layers, spec, activation="relu", probes=X,
                          probe_outputs=y32, metadata=META)  # fmt: skip


# -- the loader's refusals -----------------------------------------------------------------


def test_missing_truncated_and_corrupt_files_are_one_line_naming_the_file(tmp_path, team_file):
    with pytest.raises(EvadeError) as e:
        load_checkpoint(tmp_path / "nope.npz")
    _one_line_naming(e, tmp_path / "nope.npz", "no such file")
    data = team_file.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(EvadeError) as e:
        load_checkpoint(cut)
    _one_line_naming(e, cut, "truncated or corrupt")
    flipped = bytearray(data)
    for k in range(len(data) // 3, len(data) // 3 + 64):
        flipped[k] ^= 0xFF
    bad = tmp_path / "flipped.npz"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(EvadeError) as e:
        load_checkpoint(bad)
    _one_line_naming(e, bad, "truncated or corrupt")
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(EvadeError) as e:
        load_checkpoint(empty)
    _one_line_naming(e, empty, "not an .npz archive")


def test_pickled_payloads_are_refused_unloaded(tmp_path):
    # an object array inside an .npz, and a bare pickle: neither is ever unpickled
    ran = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (open, (str(ran), "w"))

    boxed = tmp_path / "boxed.npz"
    np.savez(boxed, format=np.array("evade.mlp"), weight_0=np.array([Payload()], dtype=object))
    with pytest.raises(EvadeError) as e:
        load_checkpoint(boxed)
    _one_line_naming(e, boxed, "'weight_0' holds pickled objects")
    bare = tmp_path / "bare.npz"
    bare.write_bytes(pickle.dumps(Payload()))
    with pytest.raises(EvadeError) as e:
        load_checkpoint(bare)
    _one_line_naming(e, bare, "pickled data")
    assert not ran.exists()


def test_foreign_archives_are_refused(tmp_path, team_file):
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3), b=np.ones(2))
    with pytest.raises(EvadeError) as e:
        load_checkpoint(other)
    _one_line_naming(e, other, "not an evade checkpoint (no 'format' entry")
    z = tmp_path / "notes.npz"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("notes.txt", "hello")
    with pytest.raises(EvadeError) as e:
        load_checkpoint(z)
    _one_line_naming(e, z, "not an evade checkpoint (it holds 'notes.txt'")
    npy = tmp_path / "one.npz"
    with open(npy, "wb") as f:
        np.save(f, np.zeros(4))
    with pytest.raises(EvadeError) as e:
        load_checkpoint(npy)
    _one_line_naming(e, npy, "one .npy array")
    # an entry of ours changed: another format, a layer of the wrong width, an extra entry
    entries = dict(np.load(team_file, allow_pickle=False))
    for change, phrase in (
        ({"format": np.array("other.net")}, "format 'other.net'"),
        ({"version": np.array(2)}, "format version 2"),
        ({"weight_0": entries["weight_0"][:, :-1]}, "layer 0"),
        ({"activation": np.array("gelu")}, "activation 'gelu' unknown"),
        ({"obs_size": np.array(7)}, "obs_size 7"),
        ({"surprise": np.zeros(1)}, "unknown entry 'surprise'"),
        ({"weight_0": entries["weight_0"] * np.nan}, "non-finite"),
    ):
        f = tmp_path / "changed.npz"
        np.savez(f, **{**entries, **change})
        with pytest.raises(EvadeError) as e:
            load_checkpoint(f)
        _one_line_naming(e, f, phrase)


def test_a_checkpoint_reads_back_what_was_exported(tmp_path, clutter, team_file):
    ck = load_checkpoint(team_file)
    assert ck.spec == Observer(clutter).spec("pursuer")
    assert dict(ck.metadata) == META
    with np.load(team_file, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
        assert json.loads(str(z["extra"])) == {}
    assert team_file.stat().st_size < 2**20


# -- the observation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "field_features"), [("ring-of-eight", False), ("open-square", True)]
)
def test_the_policy_sees_the_environments_observation_to_the_bit(tmp_path, name, field_features):
    from evade.envs.core import EnvCore

    s = load_scenario(name)
    path = make_checkpoint(tmp_path / "p.npz", s, "pursuer", field_features=field_features)
    core = EnvCore(s, ["evader"], field_features=field_features, max_steps=20)
    obs = core.reset(seed=3)
    eng = core.engine
    team = make_pursuers("learned", policy_context(s, "pursuer", np.random.default_rng(0)),
                         {"checkpoint": str(path)})  # fmt: skip
    rng = np.random.default_rng(5)
    for _ in range(6):
        v = team.act(eng.state)
        seen = team.info()["observation"]
        assert seen.dtype == np.float32 and np.array_equal(seen, obs)
        ck = team.checkpoint
        assert np.array_equal(v, ck.act(obs[1:]) * s.pursuers.speed)
        obs, _, term, trunc = core.step(rng.uniform(-1, 1, (1, 2)))
        if term or trunc:
            break


def test_the_environments_keep_every_observation_name():
    import evade.envs.core as core
    import evade.envs.obskernel as kernel
    from evade.policies import observation

    for name in ("Observer", "field_features"):
        assert getattr(core, name) is getattr(observation, name)
    assert callable(kernel.observe) and callable(kernel.observe_full)


# -- the policies ----------------------------------------------------------------------------


def test_a_learned_team_acts_in_an_engine_run(tmp_path, clutter, team_file):
    s = clutter.with_(pursuers=dict(policy="learned", params={"checkpoint": str(team_file)}),
                      sim=dict(steps=8))  # fmt: skip
    eng = Engine(s)
    eng.reset(seed=1)
    ck = load_checkpoint(team_file)
    obs = Observer(s)
    for _ in range(5):
        st = eng.state
        X = np.vstack([st.evader, st.pursuers])
        V = np.vstack([st.evader_velocity, st.pursuer_velocities])
        o = obs.observe_one(X, V)
        # one shared network, each pursuer on its own observation
        want = np.stack([ck.act(o[i]) for i in (1, 2)]) * s.pursuers.speed
        got = eng.pursuers.act(st)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(got, ck.act(o[1:]) * s.pursuers.speed)
        eng.step()
    r1, r2 = simulate(s), simulate(s)
    np.testing.assert_array_equal(r1.pursuers, r2.pursuers)
    assert np.ptp(r1.pursuers[:, 0, 0]) > 0  # it moved


def test_the_learned_policies_keep_the_policy_contract(tmp_path):
    from evade.testing import check_policy, check_scenario

    s = check_scenario()
    ev = make_checkpoint(tmp_path / "e.npz", s, "evader")
    pu = make_checkpoint(tmp_path / "p.npz", s, "pursuer")
    check_policy("evader", "learned", {"checkpoint": str(ev)})
    check_policy("pursuer", "learned", {"checkpoint": str(pu)})


def test_a_checkpoint_of_another_game_is_refused_naming_both(tmp_path, clutter, team_file):
    def build(scenario, cls, path):
        role = "evader" if cls is LearnedEvader else "pursuer"
        return cls(policy_context(scenario, role, np.random.default_rng(0)), checkpoint=str(path))

    ring = load_scenario("ring-of-eight")
    with pytest.raises(EvadeError) as e:
        build(ring, LearnedPursuers, team_file)
    _one_line_naming(e, team_file, "trained for 2 pursuers in 2-D (observation size 20)")
    assert "this scenario has 8 pursuers in 2-D (observation size 44)" in str(e.value)
    assert str(e.value).startswith("pursuers.checkpoint: ")
    cube = load_scenario("open-cube-3d")
    with pytest.raises(EvadeError, match="this scenario has .* pursuers in 3-D"):
        build(cube, LearnedPursuers, team_file)
    with pytest.raises(EvadeError, match=r"^evader.checkpoint: .* trained as a pursuer"):
        build(clutter, LearnedEvader, team_file)
    with pytest.raises(EvadeError, match=r"^evader.checkpoint: the learned policy needs"):
        LearnedEvader(policy_context(clutter, "evader", np.random.default_rng(0)))


def test_shipped_names_resolve_from_the_checkpoint_folder(tmp_path, monkeypatch, clutter):
    assert isinstance(shipped_checkpoints(), list)
    monkeypatch.setattr(learned_mod, "SHIPPED_DIR", tmp_path / "shipped")
    with pytest.raises(EvadeError, match=r"unknown checkpoint 'pair' \(shipped: none yet"):
        resolve_checkpoint("pair", "pursuers.checkpoint")
    (tmp_path / "shipped").mkdir()
    make_checkpoint(tmp_path / "shipped" / "pair.npz", clutter, "pursuer", seed=7)
    assert shipped_checkpoints() == ["pair"]
    assert resolve_checkpoint("pair") == tmp_path / "shipped" / "pair.npz"
    with pytest.raises(EvadeError, match=r"unknown checkpoint 'trio' \(shipped: pair;"):
        resolve_checkpoint("trio")
    # a preset names it, as the trained ones will
    register_learned_preset("pursuer", "test-pair", "pair", summary="a test team")
    try:
        assert "test-pair" in policy_names("pursuer")
        assert preset_of("pursuer", "test-pair").options["checkpoint"] == "pair"
        s = clutter.with_(pursuers=dict(policy="test-pair"), sim=dict(steps=3))
        r = simulate(s)
        assert r.pursuers.shape == (4, 2, 2)
    finally:
        unregister("pursuer", "test-pair")


def test_a_learned_team_is_a_scripted_opponent_in_the_environments(team_file):
    pytest.importorskip("gymnasium")
    from evade.envs.single import EvadeEnv

    env = EvadeEnv(scenario="two-in-clutter", pursuers={"policy": "learned",
                                                        "checkpoint": str(team_file)})  # fmt: skip
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(2, np.float32))
    assert obs.shape == env.observation_space.shape


# -- the command line ------------------------------------------------------------------------

SCENE = """
name = "learned-duel"
[world]
boundary = {{ rectangle = [[0, 0], [10, 10]] }}
[field]
cells = 32
[evader]
policy = "flee"
start = [5, 5]
[pursuers]
policy = "learned"
checkpoint = "{checkpoint}"
starts = [[1, 8], [8, 1]]
radius = 0.5
[sim]
steps = 10
"""


def _scene(tmp_path, checkpoint) -> str:
    path = tmp_path / "duel.toml"
    path.write_text(SCENE.format(checkpoint=str(checkpoint).replace("\\", "/")))
    return str(path)


def test_a_learned_team_runs_a_tournament_from_the_command_line(tmp_path, capsys):
    from evade import scenario_from_dict

    ck = tmp_path / "duel-team.npz"
    s = scenario_from_dict(
        {"world": {"boundary": {"rectangle": [[0, 0], [10, 10]]}}, "field": {"cells": 32},
         "pursuers": {"starts": [[1, 8], [8, 1]], "radius": 0.5}}
    )  # fmt: skip
    make_checkpoint(ck, s, "pursuer")
    out = tmp_path / "tour"
    argv = ["tournament", "--scenarios", _scene(tmp_path, ck), "--evaders", "flee,straight",
            "--pursuers", "learned", "--seeds", "2", "--workers", "0", "--no-plots",
            "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "learned" in text
    rows = (out / "episodes.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and all(",learned," in r for r in rows[1:])


@pytest.mark.parametrize("command", ["tournament", "run"])
def test_a_bad_checkpoint_stops_the_command_line_with_one_line(tmp_path, capsys, command):
    bad = tmp_path / "garbage.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    out = tmp_path / "out"
    scene = _scene(tmp_path, bad)
    if command == "tournament":
        argv = ["tournament", "--scenarios", scene, "--evaders", "flee", "--pursuers",
                "learned", "--seeds", "1", "--workers", "0", "--out", str(out)]  # fmt: skip
    else:
        argv = ["run", scene, "--out", str(out), "--frames", "2"]
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("evade: error: ") and "Traceback" not in captured.err
    assert str(bad) in lines[0] and "truncated or corrupt" in lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["duel.toml", "garbage.npz"]


def test_all_names_the_runnable_policies_and_the_learned_presets(team_file):
    """``all`` leaves out the ``learned`` policies themselves (no network without a
    checkpoint) and keeps every other policy and a preset that names a checkpoint."""
    from evade.policies.registry import (
        parse_policy_names,
        policy_names,
        register_learned_preset,
        unregister,
    )

    register_learned_preset("pursuer", "test-all-team", str(team_file))
    try:
        names = parse_policy_names("all", "pursuer", "--pursuers")
        assert "learned" not in names and "test-all-team" in names
        assert set(names) == set(policy_names("pursuer")) - {"learned"}
        assert "learned" not in parse_policy_names("all", "evader", "--evaders")
    finally:
        unregister("pursuer", "test-all-team")


def test_a_shipped_checkpoint_with_its_record_is_a_registered_preset(tmp_path, team_file):
    """A checkpoint in the shipped folder with its training record beside it is registered
    as a preset of its role, named as its file; a record without its checkpoint, or of no
    known role, is not."""
    import json
    import shutil

    from evade.policies import registry

    shutil.copy(team_file, tmp_path / "test-shipped-team.npz")
    (tmp_path / "test-shipped-team.json").write_text(json.dumps(
        {"role": "pursuer", "scenario": "two-in-clutter", "opponents": ["flee"]}))  # fmt: skip
    (tmp_path / "test-no-file.json").write_text(json.dumps({"role": "pursuer"}))
    shutil.copy(team_file, tmp_path / "test-no-role.npz")
    (tmp_path / "test-no-role.json").write_text("{}")
    try:
        assert registry._register_shipped(tmp_path) == [("pursuer", "test-shipped-team")]
        p = registry.preset_of("pursuer", "test-shipped-team")
        assert p.base == "learned" and dict(p.options) == {"checkpoint": "test-shipped-team"}
        assert "two-in-clutter" in p.summary and "flee" in p.summary
        assert "test-no-file" not in registry.policy_names("pursuer")
        assert registry._register_shipped(tmp_path) == []  # a name taken is left alone
    finally:
        registry.unregister("pursuer", "test-shipped-team")


def test_a_learned_preset_is_checked_on_a_scenario_of_its_own_game(tmp_path):
    """The policy checker runs a learned preset on a built-in scenario of its checkpoint's
    team size and dimension (ring-of-eight for a team of eight), not on the default check
    scenario of two pursuers, where it could not be built; a game no built-in scenario has
    falls back to the default, and the build rule names both sizes."""
    from evade.policies.registry import register_learned_preset
    from evade.testing import PolicyCheckError, check_all_policies, check_policy, scenario_for

    ring = load_scenario("ring-of-eight")
    eight = make_checkpoint(tmp_path / "eight.npz", ring, "pursuer")
    register_learned_preset("pursuer", "test-eight", str(eight))
    try:
        s = scenario_for("pursuer", "test-eight")
        assert (s.name, s.pursuers.count, s.field.cells) == ("ring-of-eight", 8, 64)
        assert scenario_for("pursuer", "learned", {"checkpoint": str(eight)}).name == (
            "ring-of-eight"
        )
        check_policy("pursuer", "test-eight")
        assert ("pursuer", "test-eight") in check_all_policies(["pursuer"], steps=1)
    finally:
        unregister("pursuer", "test-eight")
    # five pursuers: no built-in scenario has that team; the check says why it fails
    five = load_scenario("open-square").with_(
        pursuers=dict(starts=[[1.0, 1.0], [9.0, 1.0], [1.0, 9.0], [9.0, 9.0], [5.0, 1.0]])
    )
    odd = make_checkpoint(tmp_path / "five.npz", five, "pursuer")
    assert scenario_for("pursuer", "learned", {"checkpoint": str(odd)}).name == "two-in-clutter"
    with pytest.raises(PolicyCheckError, match="trained for 5 pursuers") as e:
        check_policy("pursuer", "learned", {"checkpoint": str(odd)})
    assert e.value.rule == "build"
