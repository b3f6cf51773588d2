"""Unit tests of the built-in policies, one ``act`` at a time (no simulator)."""

import ast
import dataclasses
import inspect
import math
import re

import numpy as np
import pytest

from evade import (
    Circle,
    EvadeError,
    FieldConfig,
    PoissonField,
    Polygon,
    Rectangle,
    World,
    make_evader,
    make_pursuers,
)
from evade.policies import policy_class, policy_names, policy_options, preset_of
from evade.policies.pursuers.voronoi import room_polygon, voronoi_cell

# --------------------------------------------------------------------------------------------
# registry and options


def _parameters(cls) -> dict[str, tuple[str, str]]:
    """The numpydoc ``Parameters`` entries of ``cls``'s own docstring: name -> (its type
    line, its description); ``a, b : float`` documents both."""
    lines = inspect.cleandoc(cls.__dict__.get("__doc__") or "").splitlines()
    if "Parameters" not in lines:
        return {}
    i = lines.index("Parameters") + 2
    out, names = {}, []
    for k in range(i, len(lines)):
        line = lines[k]
        if line and not line.startswith(" "):
            if k + 1 < len(lines) and set(lines[k + 1]) == {"-"}:
                break  # the next section
            head, _, spec = line.partition(" : ")
            names = [n.strip() for n in head.split(",")]
            for n in names:
                out[n] = (spec.strip(), "")
        elif names:
            for n in names:
                out[n] = (out[n][0], (out[n][1] + " " + line.strip()).strip())
    return out


def _documented(cls, option):
    """The entry of ``option`` in the docstring of ``cls`` or of the nearest base class that
    documents it, and that class."""
    for c in cls.__mro__:
        entries = _parameters(c)
        if option in entries:
            return (*entries[option], c)
    raise AssertionError(f"{cls.__qualname__}: option {option!r} is not documented")


def _in_doc(value) -> list[str]:
    """How a docstring may give an option's value: TOML (``metric = "geodesic"``) or Python."""
    toml = f'"{value}"' if isinstance(value, str) else repr(value)
    return [toml, repr(value)]


def _wrong_type(annotation):
    """A value of a type the annotation does not allow."""
    annotation = str(annotation)  # "float | None", or "<class 'bool'>" for a bare type
    if "bool" in annotation:
        return "yes"
    if "float" in annotation or "int" in annotation:
        return "0.5"  # a number in a string
    return 1.5  # for a string (a name) or a point


@pytest.mark.parametrize(
    ("kind", "name"),
    [("evader", n) for n in policy_names("evader")]
    + [("pursuer", n) for n in policy_names("pursuer")],
)
def test_every_registered_policy_documents_its_options(kind, name, make_ctx, tmp_path):
    # every option of every registered policy is in its docstring (or, for a policy that
    # takes another's options, in that one's) with its default; an alias that changes a
    # default names the new value in its own docstring. The scenario files' option check
    # accepts each documented default and refuses a value of the wrong type; a policy
    # builds with every documented default given explicitly, and with each documented choice.
    from evade.scenarios.options import check_params
    from evade.scenarios.schema import EVADER_KEYS, PURSUER_KEYS

    cls = policy_class(kind, name)
    section, reserved = ("evader", EVADER_KEYS) if kind == "evader" else ("pursuers", PURSUER_KEYS)
    options = policy_options(kind, name)
    documented = set()
    for c in cls.__mro__:
        documented |= set(_parameters(c))
        if _parameters(c):
            break
    assert documented - {"ctx"} == set(options), (name, "documented but not an option")
    given = {}
    for opt, p in options.items():
        assert p.annotation is not p.empty, (name, opt)
        spec, text, where = _documented(cls, opt)
        m = re.search(r"default (.+)$", spec)
        if m:
            doc_default = ast.literal_eval(m.group(1))
        else:  # "optional": None, said what it stands for; or required
            assert spec.endswith("optional") or "(required)" in text, (name, opt, spec)
            doc_default = None
        preset = preset_of(kind, name)
        if p.default == doc_default:
            pass
        elif preset is not None and opt in preset.options:
            # a preset's defaults are data in the registry, not a class with its own docstring
            assert p.default == preset.options[opt], (name, opt)
        else:  # an alias's own default, named in its own docstring
            assert where is not cls, (name, opt, p.default, doc_default)
            own = inspect.cleandoc(cls.__doc__)
            assert any(
                f"{opt} = {v}" in own or f"('{opt}', {v})" in own for v in _in_doc(p.default)
            ), (name, opt, p.default)
        if spec.startswith("{"):  # a choice: the default is one, and each one builds
            choices = ast.literal_eval(spec[: spec.index("}") + 1])
            # the default is one of them, or None where the option is optional
            assert p.default in choices or (p.default is None and spec.endswith("optional")), (
                name,
                opt,
            )
            for value in sorted(choices):
                policy_class(kind, name)(make_ctx(team_size=2), **{opt: value})
        if "(required)" in text:
            with pytest.raises(EvadeError, match=rf"^{section}\.{opt}"):
                policy_class(kind, name)(make_ctx(team_size=2))
        else:
            given[opt] = p.default
            assert check_params(section, name, {opt: p.default}, reserved) == {opt: p.default}
        with pytest.raises(EvadeError, match=rf"^{section}\.{opt}: expected "):
            check_params(section, name, {opt: _wrong_type(p.annotation)}, reserved)
        with pytest.raises(EvadeError, match=rf"^{section}\.{opt}: expected "):
            check_params(section, name, {opt: {"a": 1}}, reserved)
    if "target" in options:  # a required option: somewhere to go
        given["target"] = (8.0, 5.0)
    if "checkpoint" in options:  # a required option: a network trained for the game
        given["checkpoint"] = _checkpoint_for(tmp_path, make_ctx(team_size=2), kind)
    policy_class(kind, name)(make_ctx(team_size=2), **given)


def _checkpoint_for(folder, ctx, kind) -> str:
    """A random network's checkpoint for ``kind`` in the game of ``ctx``."""
    from evade.policies.checkpoint import export_checkpoint, random_layers
    from evade.policies.observation import Observer

    spec = Observer.for_context(ctx).spec(kind)
    path = folder / f"{kind}.npz"
    export_checkpoint(path, random_layers([spec.obs_size, 8, spec.action_size]), spec,
                      probes=np.zeros((1, spec.obs_size), np.float32),
                      metadata=dict(trainer="test", seed=0, steps=0, env_id="none"))  # fmt: skip
    return str(path)


def test_the_teams_and_evaders_have_the_options_the_docs_name():
    assert set(policy_options("pursuer", "surround-block")) == {
        "closing_speed",
        "turn_rate",
        "feedforward",
        "metric",
        "geodesic_cells",
    }
    for name in ("pure-pursuit", "voronoi"):
        assert {"metric", "geodesic_cells"} <= set(policy_options("pursuer", name))
    assert "heading" in policy_options("evader", "straight")
    assert "target" in policy_options("evader", "harmonic")
    assert not policy_options("evader", "random-walk")
    assert not policy_options("evader", "modified-hpf")


# --------------------------------------------------------------------------------------------
# simple evaders


@pytest.mark.parametrize("heading", [0.0, 90.0, 210.0, -45.0])
def test_straight_moves_at_full_speed_along_its_heading(heading, make_ctx, make_state):
    ev = make_evader("straight", make_ctx(speed=1.7), {"heading": heading})
    v = ev.act(make_state((5, 5), [(1, 1)]))
    psi = math.radians(heading)
    np.testing.assert_allclose(v, 1.7 * np.array([math.cos(psi), math.sin(psi)]), atol=1e-12)


def test_flee_runs_straight_away_from_a_lone_pursuer_in_the_open(make_ctx, make_state):
    world = World(boundary=Rectangle((-50, -50), (50, 50)))
    ev = make_evader("flee", make_ctx(world, speed=2.0))
    v = ev.act(make_state((3.0, 4.0), [(0.0, 0.0)]))
    np.testing.assert_allclose(v, 2.0 * np.array([0.6, 0.8]), atol=1e-12)


def test_flee_weights_near_pursuers_more_and_is_pushed_off_walls(make_ctx, make_state):
    world = World(boundary=Rectangle((-50, -50), (50, 50)))
    ev = make_evader("flee", make_ctx(world), {"influence": 0.0})
    # near pursuer on the left at distance 1, far one on the right at distance 3
    v = ev.act(make_state((0.0, 0.0), [(-1.0, 0.0), (3.0, 0.0)]))
    np.testing.assert_allclose(v, [1.0, 0.0], atol=1e-12)
    # a wall just below, pursuer far away to the left: the wall term lifts the heading
    room = World(boundary=Rectangle((0, 0), (10, 10)))
    ev = make_evader("flee", make_ctx(room), {"influence": 1.0, "wall_gain": 1.0})
    v = ev.act(make_state((5.0, 0.2), [(1.0, 0.2)]))
    assert v[1] > 0.5 and v[0] > 0.0
    assert np.linalg.norm(v) == pytest.approx(1.0)
    ev0 = make_evader("flee", make_ctx(room), {"influence": 0.0})
    assert ev0.act(make_state((5.0, 0.2), [(1.0, 0.2)]))[1] == pytest.approx(0.0, abs=1e-12)


def test_random_walk_increments_are_uniform_on_minus_a_plus_a(make_ctx, make_state):
    speed = 1.3
    ev = make_evader("random-walk", make_ctx(speed=speed, seed=7))
    s = make_state((5, 5), [(1, 1)])
    V = np.array([ev.act(s) for _ in range(4000)])
    a = speed / math.sqrt(2.0)
    n = len(V)
    assert np.all(np.abs(V) <= a)
    assert np.all(np.linalg.norm(V, axis=1) <= speed)
    # mean 0 and variance a²/3 per component, within 4 standard errors
    for k in range(2):
        u = V[:, k]
        assert abs(u.mean()) < 4 * a / math.sqrt(3 * n)
        var_se = a**2 * math.sqrt(4 / 45 / n)  # sd of the sample variance of U(-a, a)
        assert abs(u.var() - a**2 / 3) < 4 * var_se
        # uniform: each quarter of [-a, a] holds a quarter of the draws
        counts = np.histogram(u, bins=4, range=(-a, a))[0]
        assert np.all(np.abs(counts - n / 4) < 4 * math.sqrt(n * 0.25 * 0.75))
    # x and y independent
    assert abs(np.corrcoef(V[:, 0], V[:, 1])[0, 1]) < 4 / math.sqrt(n)


def test_random_walk_uses_the_context_rng_only(make_ctx, make_state):
    a = make_evader("random-walk", make_ctx(seed=3))
    b = make_evader("random-walk", make_ctx(seed=3))
    c = make_evader("random-walk", make_ctx(seed=4))
    s = make_state((5, 5), [(1, 1)])
    A = np.array([a.act(s) for _ in range(5)])
    B = np.array([b.act(s) for _ in range(5)])
    C = np.array([c.act(s) for _ in range(5)])
    np.testing.assert_array_equal(A, B)
    assert not np.allclose(A, C)


# --------------------------------------------------------------------------------------------
# field evaders


@pytest.mark.parametrize("tol", [None, 1e-8])  # the accuracy rule / a residual
def test_poisson_evader_climbs_the_field_and_exposes_its_equilibrium(tol, make_ctx, make_state):
    ctx = make_ctx(cells=48, pursuer_radius=0.5)
    ev = make_evader("poisson", ctx, {"tol": tol})
    P = [(2.0, 2.0), (2.0, 8.0)]
    x = np.array([4.0, 5.0])
    v = ev.act(make_state(x, P))
    sol = PoissonField(World(), cells=48).solve(pursuers=P, radius=0.5, tol=1e-12)
    g = sol.gradient(x)[0]
    assert ev.solution is not None
    # the accuracy rule's bounds are 0.05 cells and 0.05°; the 1e-8 residual is far tighter
    eq_tol, angle_tol = (0.05 * sol.field.h, 0.05) if tol is None else (1e-7, 1e-5)
    assert np.linalg.norm(ev.equilibrium - sol.equilibrium()) <= eq_tol
    assert np.linalg.norm(v) == pytest.approx(1.0, rel=1e-9)  # far from N: full speed
    cos = float(v @ g) / (np.linalg.norm(v) * np.linalg.norm(g))
    assert np.degrees(np.arccos(min(cos, 1.0))) <= angle_tol
    assert v[0] > 0  # away from the two pursuers on the left


def test_poisson_evader_flees_when_inside_a_pursuer_disc(make_ctx, make_state):
    ev = make_evader("poisson", make_ctx(cells=48, pursuer_radius=0.5))
    v = ev.act(make_state((5.2, 5.0), [(5.0, 5.0)]))
    np.testing.assert_allclose(v, [1.0, 0.0], atol=1e-12)


def test_poisson_evader_shortens_its_step_at_the_equilibrium(make_ctx, make_state):
    ctx = make_ctx(cells=48, pursuer_radius=0.5, speed=1.0, dt=0.5)
    P = [(1.0, 1.0), (9.0, 9.0)]
    ev = make_evader("poisson", ctx)
    ev.act(make_state((5.0, 5.0), P))
    N = ev.equilibrium
    x = N + np.array([0.1, -0.05])  # a step of speed·dt = 0.5 would overshoot by far
    v = ev.act(make_state(x, P))
    s = np.linalg.norm(v) * ctx.dt
    assert s < 0.3
    assert np.linalg.norm(x + v * ctx.dt - N) < np.linalg.norm(x - N)
    plain = make_evader("poisson", ctx, {"line_search": False})
    assert np.linalg.norm(plain.act(make_state(x, P))) == pytest.approx(1.0)


def test_poisson_evader_mode_is_checked(make_ctx):
    with pytest.raises(EvadeError, match=r"^evader\.mode: unknown mode 'uphill'"):
        make_evader("poisson", make_ctx(cells=32), {"mode": "uphill"})
    with pytest.raises(EvadeError, match=r"^evader\.lookahead"):
        make_evader("poisson", make_ctx(cells=32), {"lookahead": 0.5})


def _ring(n=8, R=1.6, centre=(5.0, 5.0)):
    a = 2 * np.pi * np.arange(n) / n
    return np.column_stack([centre[0] + R * np.cos(a), centre[1] + R * np.sin(a)])


@pytest.fixture
def ring_ctx(make_ctx):
    # a still ring of 8 (δ = 0.4, gaps of 0.42): a local maximum inside, N outside
    return make_ctx(field=FieldConfig(cells=48, pursuer_q=3.0), pursuer_radius=0.4, team_size=8)


# Tests of the evader's step logic compare it with an independent solve at a 1e-8 residual,
# so the evaders there stop at that residual too (``tol``); the default accuracy rule, which
# stops as soon as ∇V's direction and N are within 0.05° and 0.05 cells, has tests of its own.
EXACT = {"tol": 1e-8}


def test_poisson_gradient_mode_is_plain_ascent_stopping_at_the_maximum_along_its_heading(
    make_state, ring_ctx
):
    # An independent check of the step, not the secant formula again: the heading is ∇V's,
    # and the step ends where V stops rising along it, found by brute force (the first sign
    # change of the directional derivative on a fine sampling of the full step), or is the
    # full step when V rises all the way. A long step (dt = 0.5) makes both cases occur.
    ctx = dataclasses.replace(ring_ctx, dt=0.5)
    P = _ring()
    sol = PoissonField.from_config(ctx.world, ctx.field).solve(pursuers=P, radius=0.4)
    full = ctx.speed * ctx.dt
    kinds = set()
    for x in ([5.3, 4.8], [4.9, 5.05], [5.0, 5.6], [5.1, 5.1], [5.02, 4.97]):
        x = np.array(x)
        v = make_evader("poisson", ctx, {"mode": "gradient", **EXACT}).act(make_state(x, P))
        g = sol.gradient(x)[0]
        np.testing.assert_allclose(v / np.linalg.norm(v), g / np.linalg.norm(g), atol=1e-9)
        s = float(np.linalg.norm(v)) * ctx.dt
        d = g / np.linalg.norm(g)
        sigma = np.linspace(0.0, full, 4001)
        D = sol.gradient(x + sigma[:, None] * d) @ d
        falls = np.flatnonzero(D < 0)
        if len(falls) == 0:
            kinds.add("full")
            assert s == pytest.approx(full, rel=1e-12), x
        else:
            kinds.add("stopped")
            peak = sigma[falls[0]]
            assert s < full and abs(s - peak) < 0.01 * full, (x, s, peak)
    assert kinds == {"full", "stopped"}


def test_poisson_equilibrium_mode_heads_for_a_gap_and_climbs_like_gradient_at_n(
    make_state, ring_ctx
):
    ctx = ring_ctx
    P = _ring()
    ev = make_evader("poisson", ctx, EXACT)  # mode="equilibrium" is the default
    x = np.array([5.1, 4.9])
    v = ev.act(make_state(x, P))
    N = ev.equilibrium
    assert np.linalg.norm(N - (5.0, 5.0)) > 2.0 and np.allclose(ev.target, N)
    assert ev.path is not None  # N is in another basin: it follows a path
    grad = make_evader("poisson", ctx, {"mode": "gradient", **EXACT}).act(make_state(x, P))
    assert v @ grad < 0.9 * np.linalg.norm(v) * np.linalg.norm(grad)  # not plain ascent
    assert np.linalg.norm(v) == pytest.approx(1.0)
    # the heading points at a gap between two neighbouring pursuers, not at one of them
    ang = np.degrees(np.arctan2(v[1], v[0])) % 45.0
    assert 8.0 < ang < 37.0
    # next to N, in its basin, both modes take the same (secant) step
    y = N + np.array([0.12, -0.07])
    ev.act(make_state(y, P))
    np.testing.assert_allclose(
        ev.act(make_state(y, P)),
        make_evader("poisson", ctx, {"mode": "gradient", **EXACT}).act(make_state(y, P)),
        atol=1e-12,
    )


def test_poisson_equilibrium_target_has_hysteresis(make_ctx, make_state):
    # a column of still pursuers splits the room into two basins; shifting it makes one
    # side's maximum higher than the other's by a chosen fraction of the field's range
    ctx = make_ctx(cells=48, pursuer_radius=0.4)
    ev = make_evader("poisson", ctx)  # switch_margin = 0.05

    def column(shift):
        return np.column_stack([np.full(9, 5.0 + shift), np.arange(1.0, 10.0)])

    x = (2.5, 5.0)
    ev.act(make_state(x, column(0.2)))  # left higher by ~12 % of the range
    assert ev.target[0] < 5.0 and ev.equilibrium[0] < 5.0
    ev.act(make_state(x, column(-0.05)))  # right higher by ~3 %: keep the left one
    assert ev.equilibrium[0] > 5.0 and ev.target[0] < 5.0
    ev.act(make_state(x, column(-0.2)))  # right higher by ~12 %: switch
    assert ev.target[0] > 5.0
    np.testing.assert_allclose(ev.target, ev.equilibrium)
    fresh = make_evader("poisson", ctx, {"switch_margin": 0.0})
    fresh.act(make_state(x, column(0.2)))
    fresh.act(make_state(x, column(-0.05)))  # no hysteresis: it follows N at once
    assert fresh.target[0] > 5.0


def test_harmonic_evader_needs_a_target_and_heads_for_it(make_ctx, make_state):
    with pytest.raises(EvadeError, match=r"^evader\.target: the harmonic evader needs a target"):
        make_evader("harmonic", make_ctx(cells=48))
    with pytest.raises(EvadeError, match=r"^evader\.target"):
        make_evader("harmonic", make_ctx(cells=48), {"target": (20.0, 5.0)})
    ev = make_evader("harmonic", make_ctx(cells=48, pursuer_radius=0.5), {"target": (8.0, 5.0)})
    v = ev.act(make_state((2.0, 5.0), [(5.0, 9.0)]))
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert v[0] > 0.9  # toward the target, slightly away from the pursuer above
    v = ev.act(make_state((7.99, 5.0), [(5.0, 9.0)]))  # on the target: step onto it
    np.testing.assert_allclose((7.99, 5.0) + v * 0.05, (8.0, 5.0), atol=1e-12)


# --------------------------------------------------------------------------------------------
# pursuers


def test_pure_pursuit_heads_at_the_evader(make_ctx, make_state):
    team = make_pursuers("pure-pursuit", make_ctx(speed=2.0, team_size=3))
    P = np.array([[0.0, 0.0], [8.0, 5.0], [5.0, 9.0]])
    V = team.act(make_state((5.0, 5.0), P))
    U = np.array([[5.0, 5.0], [-3.0, 0.0], [0.0, -4.0]])
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    np.testing.assert_allclose(V, 2.0 * U, atol=1e-12)


def test_surround_block_law_in_the_evader_frame(make_ctx, make_state):
    c, k = 0.3, 0.2
    team = make_pursuers(
        "surround-block",
        make_ctx(speed=10.0, team_size=4),
        {"closing_speed": c, "turn_rate": k, "feedforward": False},
    )
    x = np.array([5.0, 5.0])
    xdot = np.array([0.0, 1.0])  # evader heading +y (φ = 90°)
    # pursuers at θ = 0°, 90° (ahead), 180°, 270° (behind), distance 2
    P = x + 2.0 * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    V = team.act(make_state(x, P, evader_velocity=xdot))
    # θ = 0: sin(φ − θ) = 1 > 0 → +e_t = +y; θ = 180°: sin(−90°) < 0 → −e_t = +y too
    expect = np.array(
        [[-c, 2 * k], [0.0, -c], [c, 2 * k], [0.0, c]]  # ahead/behind: no tangential part
    )
    np.testing.assert_allclose(V, expect, atol=1e-12)
    # feed-forward adds the evader's velocity; the cap scales the sum down
    team = make_pursuers(
        "surround-block",
        make_ctx(speed=1.0, team_size=4),
        {"closing_speed": c, "turn_rate": k, "feedforward": True},
    )
    V = team.act(make_state(x, P, evader_velocity=xdot))
    # by hand: ẋ = (0, 1) added to each row, then rows faster than 1 scaled down to 1,
    # keeping their direction: (∓c, 2k + 1) → unit vectors, (0, 1 − c) kept (c = 0.3),
    # (0, 1 + c) → (0, 1)
    u = np.array([-c, 2 * k + 1]) / math.hypot(c, 2 * k + 1)
    np.testing.assert_allclose(V[0], u, atol=1e-12)
    np.testing.assert_allclose(V[1], [0.0, 1 - c], atol=1e-12)
    np.testing.assert_allclose(V[2], u * [-1, 1], atol=1e-12)
    np.testing.assert_allclose(V[3], [0.0, 1.0], atol=1e-12)


def test_surround_block_default_closing_speed_is_half_the_speed(make_ctx, make_state):
    team = make_pursuers("surround-block", make_ctx(speed=1.6))
    assert team.closing_speed == pytest.approx(0.8)
    V = team.act(make_state((5.0, 5.0), [(8.0, 5.0)]))  # evader at rest: radial only
    np.testing.assert_allclose(V, [[-0.8, 0.0]], atol=1e-12)


def test_voronoi_cell_of_a_hand_case():
    room = room_polygon(World(boundary=Rectangle((0, 0), (10, 10))))
    e = (5.0, 5.0)
    # bisectors: x = 7 (with (9, 5)), y = 3 (with (5, 1)); (9.5, 5) gives x = 7.25: redundant
    P = [(9.0, 5.0), (5.0, 1.0), (9.5, 5.0)]
    verts, labels = voronoi_cell(room, e, P)
    area = 0.5 * np.sum(
        verts[:, 0] * np.roll(verts[:, 1], -1) - np.roll(verts[:, 0], -1) * verts[:, 1]
    )
    assert area == pytest.approx(7.0 * 7.0)
    got = {tuple(np.round(v, 9)) for v in verts}
    assert got == {(0.0, 3.0), (7.0, 3.0), (7.0, 10.0), (0.0, 10.0)}
    edges = {}
    for k, lab in enumerate(labels):
        a, b = verts[k], verts[(k + 1) % len(verts)]
        if lab >= 0:
            edges[int(lab)] = (np.linalg.norm(b - a), 0.5 * (a + b))
    assert set(edges) == {0, 1}
    assert edges[0][0] == pytest.approx(7.0)
    np.testing.assert_allclose(edges[0][1], (7.0, 6.5))
    assert edges[1][0] == pytest.approx(7.0)
    np.testing.assert_allclose(edges[1][1], (3.5, 3.0))
    # every vertex is at least as close to the evader as to every pursuer
    for v in verts:
        de = np.linalg.norm(v - e)
        assert all(de <= np.linalg.norm(v - np.array(p)) + 1e-9 for p in P)


def test_voronoi_pursuers_head_for_their_edge_midpoints(make_ctx, make_state):
    world = World(boundary=Rectangle((0, 0), (10, 10)))
    team = make_pursuers("voronoi", make_ctx(world, speed=1.0, team_size=3))
    P = np.array([(9.0, 5.0), (5.0, 1.0), (9.5, 5.0)])
    V = team.act(make_state((5.0, 5.0), P))
    aims = np.array([(7.0, 6.5), (3.5, 3.0), (5.0, 5.0)])  # the third has no edge
    U = aims - P
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    np.testing.assert_allclose(V, U, atol=1e-9)


def test_room_polygon_shapes():
    sq = room_polygon(World(boundary=Rectangle((1, 2), (4, 6))))
    assert len(sq) == 4
    circ = room_polygon(World(boundary=Circle((0, 0), 2.0)), 64)
    assert len(circ) == 64
    np.testing.assert_allclose(np.linalg.norm(circ, axis=1), 2.0)
    cw = [(0, 0), (0, 3), (3, 3), (3, 0)]  # clockwise input comes back counter-clockwise
    poly = room_polygon(World(boundary=Polygon(cw)))
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert area2 == pytest.approx(18.0)
    # a round room: the evader's cell against one pursuer is a half-disc-like polygon
    verts, labels = voronoi_cell(circ, (0.0, 0.0), [(1.0, 0.0)])
    assert np.all(verts[:, 0] <= 0.5 + 1e-12)
    assert np.sum(labels == 0) == 1
