"""The Poisson evader's options (``lead``, ``reach``, ``race``, ``trapped``, ``no_return``): off by
default."""

import dataclasses

import numpy as np
import pytest

from evade import (
    Engine,
    EvadeError,
    Rectangle,
    World,
    load_scenario,
    make_evader,
    scenario_from_dict,
    simulate,
)


@pytest.fixture(scope="module")
def ctx_for(make_ctx):
    """This file's contexts: two pursuers (δ = 0.3, capture radius 0.15) at 0.8 of the
    evader's speed 1."""

    def ctx_for(world=None, cells=64):
        return make_ctx(world, cells=cells, pursuer_speed=0.8, team_size=2)

    return ctx_for


def test_lead_solves_for_the_extrapolated_pursuers_inside_the_free_space(ctx_for, make_state):
    world = World(obstacles=[Rectangle((6.0, 0.0), (7.0, 10.0))])
    ev = make_evader("poisson", ctx_for(world), {"lead": 1.0, "reach": 0.0})
    # one pursuer in the open, one running at the obstacle's face (x = 6) from x = 5.4
    s = make_state([2.0, 8.0], [[2.0, 2.0], [5.4, 5.0]], [[0.5, 0.3], [0.8, 0.0]])
    ev.act(s)
    centres = ev.solution._groups[0].centres
    np.testing.assert_allclose(centres[0], [2.5, 2.3])  # x_p + lead·v, far from walls
    assert centres[1][0] < 6.0 and centres[1][0] > 5.4 + 0.4  # stopped short of the face
    np.testing.assert_allclose(centres[1][1], 5.0)
    assert np.all(world.signed_distance(centres) < 0.0)
    np.testing.assert_allclose(ev.led_pursuers(s), centres)
    # the pursuers' real positions are not changed
    np.testing.assert_allclose(s.pursuers, [[2.0, 2.0], [5.4, 5.0]])


def test_lead_keeps_a_pursuer_at_a_wall_from_going_deeper_into_it(ctx_for, make_state):
    ev = make_evader("poisson", ctx_for(), {"lead": 2.0})
    # on the room's wall y = 0 already (signed distance 0), moving along it and into it
    s = make_state([5.0, 6.0], [[3.0, 0.1], [7.0, 4.0]], [[0.4, -0.4], [0.0, 0.0]])
    c = ev.led_pursuers(s)
    phi = World().signed_distance(c)
    assert phi[0] <= 0.0
    assert c[0][0] > 3.0  # it still moves on along the wall's side
    np.testing.assert_allclose(c[1], [7.0, 4.0])  # a pursuer at rest stays


def test_lead_is_checked(ctx_for):
    with pytest.raises(EvadeError, match="evader.lead"):
        make_evader("poisson", ctx_for(), {"lead": -0.5})


@pytest.mark.parametrize("lead", [0.0, 0.5])
def test_lead_zero_is_the_default_step_for_step(lead):
    s = load_scenario("round-room").with_(
        field=dict(cells=64), pursuers=dict(speed=0.8), sim=dict(steps=60)
    )
    base = simulate(s)
    led = s.with_(evader=dict(params={"lead": lead}))
    other = simulate(led)
    if lead == 0.0:
        np.testing.assert_array_equal(other.evader, base.evader)
        np.testing.assert_array_equal(other.pursuers, base.pursuers)
        return
    # what lead does: it answers the pursuers where they will be. Each step of the run is,
    # to the bit, the plain evader's step (one fresh evader fed the run's states in turn)
    # for the pursuers moved on along their velocities: lead·v ahead where that stays in
    # the free space, and somewhere on that segment, never inside a wall, where it does not
    eng = Engine(led)
    eng.reset()
    seen = []
    act = eng.evader.act

    def recording(state):
        v = act(state)
        seen.append((state, v, eng.evader.led_pursuers(state)))
        return v

    eng.evader.act = recording
    while not eng.done:
        eng.step()
    np.testing.assert_array_equal(eng.result().evader, other.evader)  # the run simulated
    plain = Engine(s)
    plain.reset()
    h = plain.evader.field.h
    ahead = checked = 0
    for state, v, C in seen:
        P, V = state.pursuers, state.pursuer_velocities
        F = P + lead * V
        clear = [
            bool(np.all(s.world.signed_distance(np.linspace(p, f, 20)) < -h))
            and np.linalg.norm(f - state.evader) > s.pursuers.radius + 3 * h
            for p, f in zip(P, F, strict=True)
        ]
        np.testing.assert_array_equal(C[clear], F[clear])
        checked += sum(clear)
        # on the segment from the pursuer toward F, in the free space
        t = np.einsum("ij,ij->i", C - P, F - P) / np.maximum(
            np.einsum("ij,ij->i", F - P, F - P), 1e-300
        )
        np.testing.assert_allclose(C, P + t[:, None] * (F - P), atol=1e-12)
        assert np.all((t >= 0.0) & (t <= 1.0 + 1e-12))
        assert np.all(s.world.signed_distance(C) <= 1e-12)
        ahead += int(np.sum(t * np.linalg.norm(V, axis=1) > 0.0))
        moved = dataclasses.replace(state, pursuers=C)
        np.testing.assert_array_equal(plain.evader.act(moved), v)
    # most discs were led (two pursuers, moving from step 1 on), most of them the full lead·v
    assert ahead > 1.5 * len(seen) and checked > 1.5 * len(seen)
    assert not np.array_equal(other.evader, base.evader)


@pytest.mark.parametrize(
    ("pursuer", "velocity"),
    [((3.0, 5.0), (0.0, 0.8)), ((3.0, 5.0), (0.0, -0.8)), ((5.0, 3.0), (0.8, 0.0))],
)
def test_lead_turns_the_step_away_from_where_a_crossing_pursuer_goes(
    ctx_for, make_state, pursuer, velocity
):
    # a pursuer 2 from the evader crossing its line of sight: the plain step runs from where
    # it is, the led one from where it will be, so the step turns against the pursuer's
    # velocity, more for a longer lead, and the field's maximum moves that way too
    s = make_state([5.0, 5.0], [pursuer], [velocity])
    V = np.asarray(velocity)
    steps, tops = {}, {}
    for lead in (0.0, 0.5, 1.0):
        ev = make_evader("poisson", ctx_for(), {"lead": lead})
        steps[lead] = ev.act(s)
        tops[lead] = ev.equilibrium
        np.testing.assert_allclose(np.linalg.norm(steps[lead]), 1.0)  # at full speed
    turn = {lead: float((steps[lead] - steps[0.0]) @ V) for lead in (0.5, 1.0)}
    assert turn[1.0] < turn[0.5] < -0.05
    assert (tops[1.0] - tops[0.0]) @ V < (tops[0.5] - tops[0.0]) @ V < 0.0
    # and it still runs away from the pursuer
    away = (np.asarray([5.0, 5.0]) - pursuer) / 2.0
    assert steps[0.5] @ away > 0.9


def test_lead_never_puts_the_evader_inside_a_disc(ctx_for, make_state):
    ctx = ctx_for()
    ev = make_evader("poisson", ctx, {"lead": 3.0, "reach": 0.0})
    # a pursuer running straight at the evader, 2 away, would pass through it in 3 s
    s = make_state([5.0, 5.0], [[3.0, 5.0], [8.0, 8.0]], [[0.8, 0.0], [0.0, 0.0]])
    v = ev.act(s)
    c = ev.solution._groups[0].centres
    gap = ctx.pursuer_radius + 2.0 * ev.field.h
    assert gap <= np.linalg.norm(c[0] - s.evader) < gap + 0.25 * ev.field.h + 1e-9
    assert c[0][0] > 3.0 and c[0][1] == 5.0
    assert bool(ev.solution.inside(s.evader)[0])  # the field is solved around the evader
    assert np.linalg.norm(v) > 0.0


# --- reach: each pursuer's disc grown into the region it reaches before the evader ---------


def test_reach_grows_the_disc_into_the_apollonius_region(ctx_for, make_state):
    ctx = ctx_for()  # pursuers at 0.8 of the evader's speed, δ = 0.3, h = 10/64
    ev = make_evader("poisson", ctx, {"reach": 1.0, "reach_speed": "max"})
    x, p = np.array([5.0, 5.0]), np.array([3.0, 5.0])
    C, R = ev.reach_discs(x, [p, [8.0, 8.0]])
    k, D, delta = 0.8, 2.0, 0.3
    rho = k * D / (1 - k * k)
    # the points the pursuer reaches first: the Apollonius disc |y − p| < k|y − x|, centred
    # (p − k²x)/(1 − k²), radius kD/(1 − k²); the field's disc is that one grown by δ
    np.testing.assert_allclose(C[0], (p - k * k * x) / (1 - k * k))
    np.testing.assert_allclose(R[0], rho + delta)
    t = np.linspace(0.0, 2 * np.pi, 13)
    rim = C[0] + rho * np.column_stack([np.cos(t), np.sin(t)])
    np.testing.assert_allclose(
        np.linalg.norm(rim - p, axis=1), k * np.linalg.norm(rim - x, axis=1), atol=1e-12
    )
    # it holds the pursuer's own disc, and its near side is at the meeting point less δ
    assert np.linalg.norm(C[0] - p) + delta <= R[0] + 1e-12
    np.testing.assert_allclose(np.linalg.norm(C[0] - x) - R[0], D / (1 + k) - delta)
    ev.act(make_state(x, [p, [8.0, 8.0]], np.zeros((2, 2))))
    grp = ev.solution._groups[0]
    np.testing.assert_allclose(grp.centres, C)
    np.testing.assert_allclose(grp.radii, R)
    assert bool(ev.solution.inside(x)[0])
    assert not bool(ev.solution.inside(x - [D / (1 + k), 0.0])[0])  # the meeting point


def test_reach_keeps_the_evader_out_of_the_grown_discs(ctx_for):
    ctx = ctx_for()
    ev = make_evader("poisson", ctx, {"reach": 1.0, "reach_speed": "max"})
    h, delta = ev.field.h, ctx.pursuer_radius
    x = np.array([5.0, 5.0])
    for D in [0.31, 0.5, 0.8, 1.0, 3.0]:
        C, R = ev.reach_discs(x, [[5.0 - D, 5.0]])
        gap = np.linalg.norm(C[0] - x) - R[0]
        # never nearer than 2h, nor nearer than the plain disc where that is nearer
        assert gap >= min(2.0 * h, D - delta) - 1e-12
        assert R[0] >= delta
    # a pursuer as fast as the evader: the capped disc, its edge on the bisector less δ
    fast = make_evader("poisson", ctx_for(), {"reach": 1.25, "reach_speed": "max"})
    C, R = fast.reach_discs(x, [[3.0, 5.0]])
    np.testing.assert_allclose(R[0], 2.0 * World().size + delta)
    np.testing.assert_allclose(np.linalg.norm(C[0] - x) - R[0], 1.0 - delta)


def test_reach_with_the_current_speed_grows_only_moving_pursuers(ctx_for):
    ev = make_evader("poisson", ctx_for(), {"reach": 1.0, "reach_speed": "current"})
    x = [5.0, 5.0]
    P = [[3.0, 5.0], [8.0, 8.0]]
    C, R = ev.reach_discs(x, P, [[0.8, 0.0], [0.0, 0.0]])
    limit = {"reach": 1.0, "reach_speed": "max"}
    ref, Rref = make_evader("poisson", ctx_for(), limit).reach_discs(x, P)
    np.testing.assert_allclose(C[0], ref[0])  # at full speed: as with the speed limit
    np.testing.assert_allclose(R[0], Rref[0])
    np.testing.assert_allclose(C[1], P[1])  # at rest: the plain disc
    np.testing.assert_allclose(R[1], 0.3)
    C, R = ev.reach_discs(x, P, [[0.4, 0.0], [0.0, 0.0]])  # half speed: k = 0.4
    np.testing.assert_allclose(R[0], 0.4 * 2.0 / (1 - 0.16) + 0.3)


@pytest.mark.parametrize("speed", ["current", "max", "closing", "seen"])
def test_reach_discs_compiled_and_numpy_give_the_same_numbers(speed, ctx_for):
    pytest.importorskip("numba")
    rng = np.random.default_rng(11)
    for reach in (0.25, 1.0, 1.6):
        ev = make_evader("poisson", ctx_for(), {"reach": reach, "reach_speed": speed})
        for _ in range(300):
            x = rng.uniform(0.0, 10.0, 2)
            P = rng.uniform(0.0, 10.0, (int(rng.integers(1, 9)), 2))
            if rng.random() < 0.1:
                P[0] = x  # a pursuer on the evader: its plain disc
            V = rng.normal(0.0, 0.6, P.shape)
            a = ev.reach_discs(x, P, V, compiled=True)
            b = ev.reach_discs(x, P, V, compiled=False)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])


def test_reach_speed_seen_keeps_the_fastest_speed_of_each_pursuer(ctx_for, make_state):
    # a pursuer that ran at 0.8 and then stopped (waiting at a doorway, say) keeps the disc of
    # its 0.8; "current" shrinks it back to the plain disc as soon as it stops
    seen = make_evader("poisson", ctx_for(), {"reach": 1.0, "reach_speed": "seen"})
    current = make_evader("poisson", ctx_for(), {"reach": 1.0, "reach_speed": "current"})
    x = [5.0, 5.0]
    P = [[3.0, 5.0], [8.0, 8.0]]
    for V in ([[0.8, 0.0], [0.0, 0.1]], [[0.0, 0.0], [0.0, 0.3]], [[0.0, 0.2], [0.0, 0.0]]):
        s = make_state(x, P, V)
        seen.act(s)
        current.act(s)
    np.testing.assert_allclose(seen.fastest_seen(make_state(x, P, np.zeros((2, 2)))), [0.8, 0.3])
    C, R = seen.discs
    ref, Rref = current.reach_discs(x, P, [[0.8, 0.0], [0.0, 0.3]])  # the fastest speeds
    np.testing.assert_allclose(C, ref)
    np.testing.assert_allclose(R, Rref)
    assert current.discs[1][0] < R[0]  # "current" took the last step's 0.2
    # the speeds as given, or the norms of the velocities when none are given
    np.testing.assert_allclose(seen.reach_discs(x, P, speeds=[0.8, 0.3])[1], Rref)
    np.testing.assert_allclose(seen.reach_discs(x, P, [[0.0, 0.8], [0.3, 0.0]])[1], Rref)
    # a new evader has seen nothing: the state's own speeds
    fresh = make_evader("poisson", ctx_for(), {"reach": 1.0, "reach_speed": "seen"})
    np.testing.assert_allclose(fresh.fastest_seen(make_state(x, P, [[0.0, 0.4], [0.0, 0.0]])),
                               [0.4, 0.0])  # fmt: skip


def test_reach_is_checked(ctx_for):
    with pytest.raises(EvadeError, match="evader.reach"):
        make_evader("poisson", ctx_for(), {"reach": -1.0})
    with pytest.raises(EvadeError, match="evader.reach_speed"):
        make_evader("poisson", ctx_for(), {"reach": 0.5, "reach_speed": "mean"})


def test_reach_grows_apollonius_balls_in_space(ctx_for, make_state):
    # in 3-D the points a pursuer reaches first form the Apollonius ball |y − p| < k|y − x|:
    # the grown ball is that one grown by δ, checked on its rim in every direction, and the
    # field is solved for one radius per ball
    from evade import Box

    world = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    ctx = ctx_for(world, cells=16)  # pursuers at 0.8 of the evader's speed, δ = 0.3
    ev = make_evader("poisson", ctx, {"reach": 1.0, "reach_speed": "max"})
    x, p = np.array([3.0, 2.0, 2.0]), np.array([0.8, 2.4, 2.2])
    k, delta = 0.8, 0.3
    D = float(np.linalg.norm(p - x))
    rho = k * D / (1 - k * k)
    for compiled in (True, False):
        C, R = ev.reach_discs(x, [p], compiled=compiled)
        np.testing.assert_allclose(C[0], (p - k * k * x) / (1 - k * k))
        np.testing.assert_allclose(R[0], rho + delta)
    rng = np.random.default_rng(3)
    u = rng.normal(size=(50, 3))
    rim = C[0] + rho * u / np.linalg.norm(u, axis=1)[:, None]
    np.testing.assert_allclose(
        np.linalg.norm(rim - p, axis=1), k * np.linalg.norm(rim - x, axis=1), atol=1e-12
    )
    P = np.array([p, [0.5, 0.5, 0.5]])
    ev.act(make_state(x, P, np.zeros((2, 3))))
    C, R = ev.reach_discs(x, P)
    grp = ev.solution._groups[0]
    np.testing.assert_allclose(grp.centres, C)
    np.testing.assert_allclose(grp.radii, R)
    assert bool(ev.solution.inside(x)[0])
    near = x + (D / (1 + k) - delta - 0.3) * (p - x) / D  # short of the grown ball
    assert bool(ev.solution.inside(near)[0]) and not bool(ev.solution.inside(p)[0])
    meet = x + (D / (1 + k)) * (p - x) / D  # the meeting point is inside it
    assert not bool(ev.solution.inside(meet)[0])


@pytest.mark.parametrize("option", ["race", "no_return"])
def test_the_planar_ways_out_are_refused_in_space(ctx_for, option):
    from evade import Box

    world = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    with pytest.raises(EvadeError, match=rf"^evader\.{option}: .*planar only"):
        make_evader("poisson", ctx_for(world, cells=16), {option: 0.5})


def test_the_default_is_the_strongest_setting_and_poisson_paper_the_plain_field(ctx_for):
    from evade import Box
    from evade.policies.evaders.poisson import STRONG_OPTIONS, STRONG_REACH

    ev = make_evader("poisson-paper", ctx_for())
    assert (ev.reach, ev.reach_speed, ev.trapped) == (0.0, "current", "nearest")
    ev = make_evader("poisson", ctx_for())
    assert (ev.reach, ev.reach_speed, ev.trapped) == (STRONG_REACH, "current", "flee")
    space = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    ev = make_evader("poisson", ctx_for(space, cells=16))  # grown balls not measured in space
    assert (ev.reach, ev.trapped) == (0.0, "flee")
    assert STRONG_REACH == 0.25
    strongest = make_evader("poisson", ctx_for(), dict(STRONG_OPTIONS))
    assert (strongest.reach, strongest.reach_speed, strongest.trapped) == (
        STRONG_REACH,
        "current",
        "flee",
    )
    with pytest.raises(TypeError):
        STRONG_OPTIONS["reach"] = 1.0  # read-only
    s = load_scenario("round-room").with_(
        field=dict(cells=64), pursuers=dict(speed=0.8), sim=dict(steps=60)
    )
    base = simulate(s.with_(evader=dict(policy="poisson-paper")))
    strong = simulate(s.with_(evader=dict(policy="poisson-paper", params={"reach": STRONG_REACH})))
    assert not np.array_equal(strong.evader, base.evader)
    default = simulate(s.with_(evader=dict(policy="poisson")))
    same = simulate(s.with_(evader=dict(policy="poisson-paper", params=dict(STRONG_OPTIONS))))
    np.testing.assert_array_equal(default.evader, same.evader)


@pytest.mark.parametrize("params", [{"reach": 0.0}, {"reach": 0.0, "reach_speed": "max"}])
def test_reach_zero_is_the_plain_field(params):
    # reach = 0 solves for the pursuers' own discs: the field of the plain radius δ
    s = load_scenario("round-room").with_(
        field=dict(cells=64), pursuers=dict(speed=0.8), sim=dict(steps=40),
        evader=dict(policy="poisson-paper"),
    )  # fmt: skip
    plain = simulate(s.with_(evader=dict(params=params)))
    np.testing.assert_array_equal(plain.evader, simulate(s).evader)  # the paper's default
    eng = Engine(s.with_(evader=dict(params=params)))
    eng.reset()
    for _ in range(5):
        seen = eng.state.pursuers.copy()
        eng.step()
        P, radius = eng.evader.discs
        np.testing.assert_array_equal(P, seen)
        assert radius == s.pursuers.radius


def test_reach_with_the_closing_speed_counts_only_motion_toward_the_evader(ctx_for):
    ev = make_evader("poisson", ctx_for(), {"reach": 1.0, "reach_speed": "closing"})
    x, P = [5.0, 5.0], [[3.0, 5.0], [5.0, 8.0]]
    # the first closes at 0.4 (and moves sideways at 0.4), the second runs along y = 8
    C, R = ev.reach_discs(x, P, [[0.4, 0.4], [0.8, 0.0]])
    np.testing.assert_allclose(R[0], 0.4 * 2.0 / (1 - 0.16) + 0.3)
    np.testing.assert_allclose(C[1], P[1])
    np.testing.assert_allclose(R[1], 0.3)
    C, R = ev.reach_discs(x, P, [[-0.8, 0.0], [0.0, 0.0]])  # running away: plain
    np.testing.assert_allclose(C[0], P[0])
    np.testing.assert_allclose(R[0], 0.3)


# --- race: leave the basin only by a way out the evader gets to before the pursuers -------


def _race_by_brute_force(x, Y, P, speeds, race, *, v_e=1.0, r_c=0.15, n=120):
    """Whether the evader wins the race to each point y of ``Y``, found by brute force, not
    by the time formula: it runs straight there (``T = |y − x|/v_e``); pursuer i can be
    anywhere within ``race·s_i·T`` of where it is by then, that disc sampled on a polar
    grid (``n`` rings, ``4n`` rays); the race is lost when a sample lies within ``r_c`` of y.
    Returns the verdicts and whether each is sure: a loss always is (the sample is
    reachable), a win when the samples miss by more than their spacing."""
    rays = np.linspace(0.0, 2.0 * np.pi, 4 * n, endpoint=False)
    disc = np.linspace(0.0, 1.0, n)[:, None, None] * np.stack([np.cos(rays), np.sin(rays)], -1)
    wins, sure = [], []
    for y in np.asarray(Y, dtype=float):
        T = np.linalg.norm(y - x) / v_e
        least, err = np.inf, 0.0
        for p, s in zip(np.asarray(P, dtype=float), speeds, strict=True):
            R = race * s * T
            least = min(least, float(np.linalg.norm(p + R * disc - y, axis=-1).min()))
            err = max(err, R * (1.0 / (n - 1) + np.pi / (4 * n)))
        wins.append(bool(least >= r_c))
        sure.append(bool(least < r_c or least - err > r_c + 1e-9))
    return np.array(wins), np.array(sure)


def test_race_open_compares_the_times_to_each_point(ctx_for, make_state):
    ctx = ctx_for()  # evader speed 1, pursuers 0.8, capture radius 0.15
    ev = make_evader("poisson", ctx, {"race": 1.0, "race_speed": "max"})
    x = np.array([5.0, 5.0])
    P = np.array([[5.0, 2.0], [9.0, 9.0]])
    ev.act(make_state(x, P, np.zeros((2, 2))))
    # (5, 6.5): 1.5 s for the evader, (4.5 − 0.15)/0.8 ≈ 5.4 s for the pursuer: open
    # (5, 3): 2 s for the evader, (1 − 0.15)/0.8 ≈ 1.06 s for the pursuer: closed
    Y = np.array([[5.0, 6.5], [5.0, 3.0]])
    np.testing.assert_array_equal(ev.race_open(x, Y), [True, False])
    # at half the pursuers' speed (race = 0.5) the pursuer gets within 1 − 0.8 = 0.2 of
    # (5, 3) while the evader runs its 2: the evader wins both
    half = make_evader("poisson", ctx_for(), {"race": 0.5, "race_speed": "max"})
    half.act(make_state(x, P, np.zeros((2, 2))))
    for r, ev_r in ((1.0, ev), (0.5, half)):
        wins, sure = _race_by_brute_force(x, Y, P, [0.8, 0.8], r)
        assert sure.all()
        np.testing.assert_array_equal(ev_r.race_open(x, Y), wins)
    np.testing.assert_array_equal(half.race_open(x, Y), [True, True])


def test_race_speed_current_times_each_pursuer_at_its_own_speed(ctx_for, make_state):
    ctx = ctx_for()  # evader speed 1, pursuers' limit 0.8, capture radius 0.15
    ev = make_evader("poisson", ctx, {"race": 1.0, "race_speed": "current"})
    x = np.array([5.0, 5.0])
    P = np.array([[5.0, 2.0], [9.0, 5.0]])
    # the first pursuer creeps (0.1), the second is at rest
    ev.act(make_state(x, P, [[0.0, 0.1], [0.0, 0.0]]))
    Y = np.array([[5.0, 3.0], [8.5, 5.0], [5.0, 2.1]])
    # (5, 3): the creeping pursuer needs (1 − 0.15)/0.1 = 8.5 s against the evader's 2 s:
    # open; (8.5, 5): the resting one never gets there: open; (5, 2.1): within the capture
    # radius of the first one already: closed. With the speed limit the first two close
    # too: 1.06 s against 2 s, 0.44 s against 3.5 s
    np.testing.assert_array_equal(ev.race_open(x, Y), [True, True, False])
    limit = make_evader("poisson", ctx_for(), {"race": 1.0, "race_speed": "max"})
    limit.act(make_state(x, P, [[0.0, 0.1], [0.0, 0.0]]))
    np.testing.assert_array_equal(limit.race_open(x, Y), [False, False, False])
    for r in (0.1, 0.5, 2.0):
        fast = make_evader("poisson", ctx_for(), {"race": r, "race_speed": "current"})
        fast.act(make_state(x, P, [[0.0, 0.1], [0.0, 0.0]]))
        wins, sure = _race_by_brute_force(x, Y, P, [0.1, 0.0], r)
        assert sure.all()
        np.testing.assert_array_equal(fast.race_open(x, Y), wins)


@pytest.mark.parametrize("speed", ["max", "current", "seen"])
def test_race_open_agrees_with_a_brute_force_race_on_random_scenes(ctx_for, make_state, speed):
    rng = np.random.default_rng({"max": 1, "current": 2, "seen": 3}[speed])
    agree = {True: 0, False: 0}
    unsure = 0
    for race in (0.25, 0.5, 1.0, 2.0):
        for _ in range(4):
            ev = make_evader("poisson", ctx_for(), {"race": race, "race_speed": speed})
            x = rng.uniform(3.0, 7.0, 2)
            P = rng.uniform(1.0, 9.0, (int(rng.integers(1, 4)), 2))
            V1, V2 = rng.normal(0.0, 0.4, (2, *P.shape))
            V1[rng.random(len(P)) < 0.3] = 0.0  # some at rest
            ev.act(make_state(x, P, V1))  # "seen" keeps the faster of the two steps
            ev.act(make_state(x, P, V2))
            speeds = {
                "max": np.full(len(P), 0.8),
                "current": np.linalg.norm(V2, axis=1),
                "seen": np.maximum(np.linalg.norm(V1, axis=1), np.linalg.norm(V2, axis=1)),
            }[speed]
            Y = rng.uniform(1.0, 9.0, (6, 2))
            Y = np.vstack([Y, P[0] + rng.normal(0.0, 0.3, 2)])  # one near a pursuer
            wins, sure = _race_by_brute_force(x, Y, P, speeds, race)
            got = ev.race_open(x, Y)
            np.testing.assert_array_equal(got[sure], wins[sure])
            unsure += int(np.sum(~sure))
            for w in wins[sure]:
                agree[bool(w)] += 1
    assert unsure <= 6 and agree[True] >= 25 and agree[False] >= 25, (unsure, agree)


def test_race_speed_seen_times_a_waiting_pursuer_at_its_fastest_speed(ctx_for, make_state):
    # a pursuer that came at 0.8 and now waits at rest still closes the way out near it;
    # with "current" a pursuer at rest closes nothing
    x = np.array([5.0, 5.0])
    P = np.array([[5.0, 2.0], [9.0, 9.0]])
    Y = np.array([[5.0, 3.0]])  # 2 s for the evader, (1 − 0.15)/0.8 ≈ 1.06 s for the pursuer
    opened = {}
    for speed in ("seen", "current"):
        ev = make_evader("poisson", ctx_for(), {"race": 1.0, "race_speed": speed})
        ev.act(make_state(x, P, [[0.0, 0.8], [0.0, 0.0]]))
        ev.act(make_state(x, P, np.zeros((2, 2))))
        opened[speed] = bool(ev.race_open(x, Y)[0])
    assert opened == {"seen": False, "current": True}


def test_race_speed_is_checked(ctx_for):
    with pytest.raises(EvadeError, match="evader.race_speed"):
        make_evader("poisson", ctx_for(), {"race": 0.5, "race_speed": "fastest"})
    with pytest.raises(EvadeError, match="evader.reach_speed"):
        make_evader("poisson", ctx_for(), {"reach": 0.5, "reach_speed": "fastest"})
    with pytest.raises(EvadeError, match="evader.trapped"):
        make_evader("poisson", ctx_for(), {"race": 0.5, "trapped": "hide"})


def test_race_speed_current_traps_the_evader_in_a_ring_at_full_speed():
    # the voronoi ring moves every pursuer at its limit from the second step on, so racing
    # them at their own speeds closes every gap as the limit does: the evader stays near
    # the centre (the plain evader runs > 0.5 for a gap, see the next test)
    s = _ring(20)
    current = simulate(s.with_(evader=dict(params={"race": 1.0, "race_speed": "current"})))
    sp = np.linalg.norm(np.diff(current.pursuers, axis=0), axis=2) / s.sim.dt
    assert np.all(sp[1:] > 0.8 - 1e-9)
    assert np.max(np.linalg.norm(current.evader[2:] - current.evader[0], axis=1)) < 0.15


def test_race_speed_current_lets_the_evader_out_of_a_slow_ring():
    # the README's ring closes at 0.15 of the evader's speed, but its pursuers may move at
    # the evader's speed: racing them at that limit closes every gap and keeps the evader
    # inside; at their own speeds it leaves through a gap, as the plain evader does
    s = load_scenario("ring-of-eight").with_(field=dict(cells=64), sim=dict(steps=100))

    def left_the_ring(params):
        r = simulate(s.with_(evader=dict(params={**s.evader.params, **params})))
        c = r.pursuers.mean(axis=1)
        inner = np.linalg.norm(r.pursuers - c[:, None, :], axis=2).min(axis=1)
        return bool(np.any(np.linalg.norm(r.evader - c, axis=1) > inner))

    assert left_the_ring({})
    assert not left_the_ring({"race": 0.5, "race_speed": "max"})
    assert left_the_ring({"race": 0.5, "race_speed": "current"})
    # the fastest speeds seen so far are this ring's slow ones too: out, as with "current"
    seen = {"reach": 0.25, "reach_speed": "seen", "race": 1.0, "race_speed": "seen"}
    assert left_the_ring({**seen, "trapped": "flee"})
    assert not left_the_ring({**seen, "race_speed": "max", "trapped": "flee"})


def _ring(steps):
    return load_scenario("ring-of-eight").with_(
        field=dict(cells=64),
        pursuers=dict(policy="voronoi", speed=0.8, params={}),
        sim=dict(steps=steps),
    )


def test_race_keeps_a_trapped_evader_at_its_basins_maximum():
    # inside a ring of eight at 0.8 every gap closes before the evader gets there: with the
    # race it stays at the ring's centre instead of running for the gap toward N
    s = _ring(20)
    plain = simulate(s)
    raced = simulate(s.with_(evader=dict(params={"race": 1.0, "race_speed": "max"})))
    assert np.linalg.norm(plain.evader[-1] - plain.evader[0]) > 0.5
    assert np.linalg.norm(raced.evader[-1] - raced.evader[0]) < 0.1
    assert raced.dm[-1] > plain.dm[-1]


def test_trapped_flee_takes_the_flee_evaders_heading_when_every_way_out_is_closed():
    # inside the ring of eight at 0.8 every gap closes before the evader gets there (about
    # 0.8 s for the pursuers against 1.9 s): trapped, it moves as the flee evader would in
    # its state (walls and every pursuer), or straight away from the nearest pursuer
    from evade.policies.common import flee_nearest
    from evade.policies.evaders.basic import FleeEvader

    a = np.arange(8) * np.pi / 4
    ring = np.column_stack([5.0 + 2.0 * np.cos(a), 5.0 + 2.0 * np.sin(a)])
    s = _ring(5).with_(evader=dict(start=[5.3, 4.8]), pursuers=dict(ring=None, starts=ring))
    steps = {}
    for trapped in ("flee", "nearest"):
        eng = Engine(
            s.with_(evader=dict(params={"race": 1.0, "race_speed": "max", "trapped": trapped}))
        )
        state = eng.reset()
        steps[trapped] = eng.evader.act(state)
    flee = FleeEvader(eng.evader.ctx).act(state)
    np.testing.assert_allclose(steps["flee"], flee)
    np.testing.assert_allclose(steps["nearest"], flee_nearest(state.evader, state.pursuers, 1.0))
    assert np.linalg.norm(steps["flee"] - steps["nearest"]) > 0.1


def test_trapped_flee_also_takes_the_flee_heading_inside_a_disc(ctx_for, make_state):
    # inside a pursuer's disc the field says nothing: the evader steps straight away from the
    # nearest pursuer, or with trapped = "flee" takes the flee evader's heading (walls and
    # every pursuer), with or without the race
    from evade.policies.common import flee_nearest
    from evade.policies.evaders.basic import FleeEvader

    x = np.array([0.4, 1.2])  # 0.25 from the first pursuer, 0.4 from the wall x = 0
    P = np.array([[0.6, 1.05], [3.0, 3.5]])
    s = make_state(x, P, np.zeros((2, 2)))
    flee = FleeEvader(ctx_for()).act(s)
    for params in (
        {"trapped": "flee"},
        {"trapped": "flee", "race": 1.0, "race_speed": "max", "reach": 0.25},
    ):
        np.testing.assert_allclose(make_evader("poisson", ctx_for(), params).act(s), flee)
    nearest = make_evader("poisson-paper", ctx_for(), {}).act(s)
    np.testing.assert_allclose(nearest, flee_nearest(x, P, 1.0))
    assert np.linalg.norm(nearest - flee) > 0.1


def test_the_flee_step_holds_out_longer_in_a_closing_ring():
    # the ring of eight closing at 0.8 (Voronoi) catches every evader; within δ of the ring
    # the nearest-pursuer step runs the evader toward the others, the flee heading keeps it
    # between them: it is caught later, about as late as the flee evader itself
    from evade.policies.evaders.poisson import STRONG_OPTIONS

    s = _ring(80).with_(evader=dict(policy="poisson-paper"))
    times = {}
    for name, params in (("grown", {"reach": 0.25}), ("strongest", dict(STRONG_OPTIONS))):
        r = simulate(s.with_(evader=dict(params={**s.evader.params, **params})))
        assert r.captured
        times[name] = r.capture_time
    flee = simulate(s.with_(evader=dict(policy="flee", params={})))
    assert times["strongest"] > times["grown"] + 0.5
    assert times["strongest"] >= flee.capture_time - 0.1


def test_poisson_strong_is_poisson_with_the_strongest_options(ctx_for):
    from evade.policies.evaders.poisson import STRONG_OPTIONS

    s = _ring(30)
    strong = simulate(s.with_(evader=dict(policy="poisson-strong")))
    paper = s.with_(evader=dict(policy="poisson-paper"))
    same = simulate(paper.with_(evader=dict(params={**s.evader.params, **STRONG_OPTIONS})))
    np.testing.assert_array_equal(strong.evader, same.evader)
    default = simulate(s.with_(evader=dict(policy="poisson")))  # the same setting
    np.testing.assert_array_equal(default.evader, same.evader)
    # any option may still be given (here the plain field back)
    plain = simulate(s.with_(evader=dict(policy="poisson-strong", params={"reach": 0.0})))
    ref = simulate(paper.with_(evader=dict(params={**s.evader.params, "trapped": "flee"})))
    np.testing.assert_array_equal(plain.evader, ref.evader)
    # in a 3-D world, where discs are not grown, it keeps the flee step only
    from evade import Box

    world = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    ev = make_evader("poisson-strong", ctx_for(world, cells=16))
    assert (ev.reach, ev.trapped) == (0.0, "flee")


def test_race_is_checked(ctx_for):
    with pytest.raises(EvadeError, match="evader.race"):
        make_evader("poisson", ctx_for(), {"race": -0.5})
    with pytest.raises(EvadeError, match="evader.race"):
        make_evader("poisson", ctx_for(), {"race": "fast"})
    from evade import Box

    world = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    with pytest.raises(EvadeError, match="evader.race"):
        make_evader("poisson", ctx_for(world, cells=16), {"race": 1.0})
    make_evader("poisson", ctx_for(world, cells=16), {"race": 0.0})  # off: any world


def _off_is_the_default(s, params: dict, option: str, other_options: dict) -> None:
    """``params`` with ``option`` = 0 runs as the default (``other_options`` kept) step for
    step; with ``option`` > 0 the run differs."""
    base = simulate(s.with_(evader=dict(params=other_options)) if other_options else s)
    other = simulate(s.with_(evader=dict(params=params)))
    if params[option] == 0.0:
        np.testing.assert_array_equal(other.evader, base.evader)
        np.testing.assert_array_equal(other.pursuers, base.pursuers)
        np.testing.assert_array_equal(other.equilibrium, base.equilibrium)
    else:
        assert not np.array_equal(other.evader, base.evader)


@pytest.mark.parametrize(
    "params",
    [
        {"race": 0.0, "race_speed": "max"},
        {"race": 0.0, "reach": 0.25},
        {"race": 1.0, "race_speed": "max"},
    ],
)
def test_race_zero_is_the_default_step_for_step(params):
    _off_is_the_default(
        _ring(40), params, "race", {k: v for k, v in params.items() if k != "race"}
    )


def test_race_zero_is_the_default_on_an_open_room():
    s = load_scenario("round-room").with_(
        field=dict(cells=64), pursuers=dict(speed=0.8), sim=dict(steps=60)
    )
    base = simulate(s)
    other = simulate(s.with_(evader=dict(params={"race": 0.0})))
    np.testing.assert_array_equal(other.evader, base.evader)
    np.testing.assert_array_equal(other.pursuers, base.pursuers)


# --- no_return: hysteresis on the basin, no turning back through the pass just crossed ----


def _pillars(steps):
    # the suite's hall of nine pillars, two voronoi pursuers at 0.8, seed 0's starts: the
    # plain evader flips across the pass between the pillars at (5, 2.5) and (5, 5)
    pillars = [
        {"circle": {"center": [2.5 * i, 2.5 * j], "radius": 0.6}}
        for j in (1, 2, 3)
        for i in (1, 2, 3)
    ]
    return scenario_from_dict(
        {
            "name": "pillars",
            "world": {"boundary": {"rectangle": [[0, 0], [10, 10]]}, "obstacles": pillars},
            "field": {"cells": 64},
            "evader": {"policy": "poisson", "start": [4.813824875450826, 3.683425875818699]},
            "pursuers": {
                "policy": "voronoi",
                "speed": 0.8,
                "starts": [
                    [9.234359584576664, 7.361495820309939],
                    [0.7367565860488934, 5.313867578852676],
                ],
            },
            "sim": {"steps": steps, "seed": 9125169517304134399},
        }
    )


def _flips(E, step=0.05):
    """Steps at full speed that end where the evader was two steps before (within a fifth)."""
    d = np.linalg.norm(np.diff(E, axis=0), axis=1)
    two = np.linalg.norm(E[2:] - E[:-2], axis=1)
    return int(np.sum((two < 0.2 * step) & (d[1:] > 0.8 * step)))


def test_no_return_stops_the_flips_across_a_pass():
    s = _pillars(80)
    plain = simulate(s)
    kept = simulate(s.with_(evader=dict(params={"no_return": 0.3})))
    assert _flips(plain.evader) > 40  # steps 3-70: back and forth at x ≈ 4.96 ↔ 5.01
    assert _flips(kept.evader) <= 2
    assert kept.dm[-1] > plain.dm[-1]


def test_no_return_remembers_the_basin_left_and_drops_the_kept_pass(ctx_for, make_state):
    s = _pillars(20)
    ev = make_evader("poisson", ctx_for(s.world), {"no_return": 0.3})
    st = make_state(s.evader.start, s.pursuers.starts, np.zeros((2, 2)))
    ev.act(st)
    sol = ev.solution
    Vf = np.where(sol.free, sol.V, -np.inf).ravel()
    G = ev._grid
    _up, roots = G.basins(Vf)
    own = int(roots[G.cell(np.asarray(s.evader.start))])
    # a last position in another basin: a crossing, that basin is the one left
    other = np.flatnonzero(np.isfinite(Vf) & (roots != own))
    assert other.size
    f = ev.exits  # the exit filter: it remembers the basin left
    f._prev = G.centres[other[0]].copy()
    x = np.asarray(s.evader.start, dtype=float)
    back, crossed = f.basin_left(G, x, Vf, roots, own)
    assert back == int(roots[other[0]]) and crossed  # the evader drops its kept pass then
    np.testing.assert_allclose(f._left, G.centres[back])
    # no crossing since, and still another basin: remembered
    assert f.basin_left(G, x, Vf, roots, own) == (back, False)
    # back across: the basin left is now the first one
    assert f.basin_left(G, x, Vf, roots, back) == (own, True)
    # the basin left is the evader's own (the two merged): forgotten
    f._prev = None
    assert f.basin_left(G, x, Vf, roots, own) == (-1, False)
    assert f._left is None


def test_no_return_is_checked(ctx_for):
    with pytest.raises(EvadeError, match="evader.no_return"):
        make_evader("poisson", ctx_for(), {"no_return": -0.1})
    with pytest.raises(EvadeError, match="evader.no_return"):
        make_evader("poisson", ctx_for(), {"no_return": "yes"})


@pytest.mark.parametrize(
    "params",
    [{"no_return": 0.0}, {"no_return": 0.0, "race": 0.5, "race_speed": "max"}, {"no_return": 0.3}],
)
def test_no_return_zero_is_the_default_step_for_step(params):
    rest = {k: v for k, v in params.items() if k != "no_return"}
    _off_is_the_default(_pillars(80), params, "no_return", rest)


def test_no_return_zero_is_the_default_on_the_ring():
    s = _ring(40)
    base = simulate(s)
    other = simulate(s.with_(evader=dict(params={"no_return": 0.0})))
    np.testing.assert_array_equal(other.evader, base.evader)
    np.testing.assert_array_equal(other.pursuers, base.pursuers)
