"""The simulator's fast paths give, to the bit, what the plain array code gives.

Every fast path (the scalar signed distance and normal of a world, the threshold test that
skips far obstacles, the mover traced on floats, the engine's and the pursuer teams' inlined
norms and speed caps) is compared here with a straightforward reference on random inputs:
equal means equal as floats, zeros' signs included.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evade import (
    Circle,
    EvadeError,
    EvaderConfig,
    Polygon,
    PursuersConfig,
    Rectangle,
    Scenario,
    SimConfig,
    World,
    load_scenario,
)
from evade.core.numeric import TINY, cap_speed, unit
from evade.policies import State, make_pursuers
from evade.policies.pursuers import basic as pursuers_basic
from evade.sim import Engine, Mover
from evade.sim import engine as engine_module
from evade.sim.capture import closest_approach

SETTINGS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def same(a, b) -> bool:
    """Bit-for-bit equality of two float arrays (NaN equal to NaN, −0.0 not equal to 0.0)."""
    a = np.ascontiguousarray(np.asarray(a, dtype=float))
    b = np.ascontiguousarray(np.asarray(b, dtype=float))
    return a.shape == b.shape and a.tobytes() == b.tobytes()


# --------------------------------------------------------------------------------------------
# references: the plain code the fast paths replace


def ref_rectangle(r: Rectangle, P) -> np.ndarray:
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    c = np.array([(r.lower[0] + r.upper[0]) / 2, (r.lower[1] + r.upper[1]) / 2])
    half = np.array([(r.upper[0] - r.lower[0]) / 2, (r.upper[1] - r.lower[1]) / 2])
    d = np.abs(P - c) - half
    outside = np.hypot(np.maximum(d[:, 0], 0.0), np.maximum(d[:, 1], 0.0))
    inside = np.minimum(np.maximum(d[:, 0], d[:, 1]), 0.0)
    return outside + inside


def ref_polygon(poly: Polygon, P) -> np.ndarray:
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    A = np.array(poly.vertices, dtype=float)
    B = np.roll(A, -1, axis=0)
    E = B - A
    W = P[:, None, :] - A[None, :, :]
    t = np.clip(np.einsum("nmk,mk->nm", W, E) / np.einsum("mk,mk->m", E, E), 0.0, 1.0)
    D = W - t[..., None] * E[None]
    dist = np.sqrt(np.min(np.einsum("nmk,nmk->nm", D, D), axis=1))
    y = P[:, 1:2]
    cond = (A[None, :, 1] > y) != (B[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = A[None, :, 0] + (y - A[None, :, 1]) * E[None, :, 0] / E[None, :, 1]
    inside = np.sum(cond & (P[:, 0:1] < xcross), axis=1) % 2 == 1
    return np.where(inside, -dist, dist)


def ref_shape(s, P) -> np.ndarray:
    if isinstance(s, Rectangle):
        return ref_rectangle(s, P)
    if isinstance(s, Polygon):
        return ref_polygon(s, P)
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    return np.hypot(P[:, 0] - s.center[0], P[:, 1] - s.center[1]) - s.radius


def ref_phi(world: World, P) -> np.ndarray:
    phi = ref_shape(world.boundary, P)
    for o in world.obstacles:
        phi = np.maximum(phi, -ref_shape(o, P))
    return phi


def ref_normal(world: World, P) -> np.ndarray:
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    eps = 1e-6 * world.size
    dx, dy = np.array([eps, 0.0]), np.array([0.0, eps])
    g = np.column_stack(
        [
            ref_phi(world, P + dx) - ref_phi(world, P - dx),
            ref_phi(world, P + dy) - ref_phi(world, P - dy),
        ]
    )
    n = np.linalg.norm(g, axis=1, keepdims=True)
    return np.divide(g, n, out=np.zeros_like(g), where=n > 0)


# --------------------------------------------------------------------------------------------
# random worlds, and points on, near and far from their walls


@st.composite
def polygons(draw, cx, cy, size):
    """A star-shaped (so simple) polygon round (cx, cy)."""
    m = draw(st.integers(3, 7))
    angles = np.sort(np.array(draw(st.lists(st.floats(0.0, 2 * np.pi), min_size=m, max_size=m))))
    if np.min(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) < 0.2:
        angles = np.linspace(0.0, 2 * np.pi, m, endpoint=False) + angles[0]
    radii = draw(st.lists(st.floats(0.4 * size, size), min_size=m, max_size=m))
    try:
        return Polygon(
            [
                (cx + r * math.cos(a), cy + r * math.sin(a))
                for a, r in zip(angles, radii, strict=True)
            ]
        )
    except EvadeError:
        # an angular gap wider than half a turn can let the closing edge cross another one:
        # take the regular polygon on these angles' count instead
        ring = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
        return Polygon([(cx + size * math.cos(a), cy + size * math.sin(a)) for a in ring])


@st.composite
def worlds(draw):
    kind = draw(st.sampled_from(["rectangle", "circle", "polygon"]))
    if kind == "rectangle":
        boundary = Rectangle((0.0, 0.0), (draw(st.floats(4.0, 12.0)), draw(st.floats(4.0, 12.0))))
    elif kind == "circle":
        boundary = Circle((5.0, 5.0), draw(st.floats(3.0, 6.0)))
    else:
        boundary = Polygon([(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)])
    obstacles = []
    for _ in range(draw(st.integers(0, 5))):
        cx, cy = draw(st.floats(0.5, 9.5)), draw(st.floats(0.5, 9.5))
        shape = draw(st.sampled_from(["circle", "rectangle", "polygon"]))
        if shape == "circle":
            obstacles.append(Circle((cx, cy), draw(st.floats(0.2, 1.5))))
        elif shape == "rectangle":
            w, h = draw(st.floats(0.3, 3.0)), draw(st.floats(0.3, 3.0))
            obstacles.append(Rectangle((cx, cy), (cx + w, cy + h)))
        else:
            obstacles.append(draw(polygons(cx, cy, draw(st.floats(0.4, 1.5)))))
    return World(boundary=boundary, obstacles=tuple(obstacles))


def probe_points(world: World, rng, n: int = 300) -> np.ndarray:
    """Points anywhere round the room, and points on and within round-off of every wall."""
    x0, y0, x1, y1 = world.bounds
    P = [rng.uniform([x0 - 1, y0 - 1], [x1 + 1, y1 + 1], size=(n, 2))]
    for s in (world.boundary, *world.obstacles):
        ring = s.outline(32)
        k = rng.integers(0, len(ring) - 1, size=40)
        t = rng.uniform(0.0, 1.0, size=(40, 1))
        on = ring[k] + t * (ring[k + 1] - ring[k])
        jitter = rng.choice([0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1e-3], size=(40, 1))
        P += [on, on + jitter * rng.normal(size=(40, 2))]
    return np.vstack(P)


# --------------------------------------------------------------------------------------------
# geometry


@SETTINGS
@given(world=worlds(), seed=st.integers(0, 2**32 - 1))
def test_shape_distances_match_the_plain_formulas(world, seed):
    P = probe_points(world, np.random.default_rng(seed))
    for s in (world.boundary, *world.obstacles):
        d = s.signed_distance(P)
        assert same(d, ref_shape(s, P))
        assert same(s.contains(P), ref_shape(s, P) < 0.0)
        assert all(same(s._sd1(x, y), v) for (x, y), v in zip(P.tolist(), d, strict=True))
        if isinstance(s, Rectangle):
            for level in (0.0, -1e-6, -0.3, -2.0):
                assert same(s._exceeds(P, level), d > level)


@SETTINGS
@given(world=worlds(), seed=st.integers(0, 2**32 - 1))
def test_world_fast_paths_match_the_plain_maximum(world, seed):
    P = probe_points(world, np.random.default_rng(seed))
    phi = world.signed_distance(P)
    assert same(phi, ref_phi(world, P))
    assert same(world.normal(P), ref_normal(world, P))
    assert world._fast_ok
    # a few points at a time take the scalar path: the same numbers, zeros' signs included
    for k in range(0, min(len(P), 40), 3):
        few = np.ascontiguousarray(P[k : k + 3], dtype=float)
        assert same(world.signed_distance(few), ref_phi(world, few))
    assert all(same(world._phi1(x, y), v) for (x, y), v in zip(P.tolist(), phi, strict=True))
    N = np.array([world._normal1(x, y) for x, y in P.tolist()])
    assert same(N, world.normal(P))
    for level in (0.0, -1e-7, -1e-6 * world.size, -0.05, -1.0):
        assert same(world._exceeds(P, level), phi > level)


def test_a_point_on_two_walls_keeps_the_sign_of_the_zero_np_maximum_keeps():
    # the room's wall and an obstacle's side meet at x = 0: the pieces give +0.0 and −0.0
    world = World(boundary=Rectangle((0, 0), (10, 10)), obstacles=(Rectangle((-2, 3), (0, 5)),))
    phi = world.signed_distance([[0.0, 4.0]])
    assert same(world._phi1(0.0, 4.0), phi[0])
    assert same(phi, ref_phi(world, [[0.0, 4.0]]))
    assert same(world.signed_distance(np.array([[0.0, 4.0]])), phi)  # the few-point path
    # and with the pieces the other way round
    world = World(boundary=Rectangle((-2, 3), (0, 5)), obstacles=(Rectangle((0, 0), (10, 10)),))
    assert same(world._phi1(0.0, 4.0), world.signed_distance([[0.0, 4.0]])[0])


def test_user_shapes_take_the_plain_path():
    class Blob(Circle):
        def signed_distance(self, points):
            return super().signed_distance(points) * 2.0

    world = World(obstacles=(Blob((5.0, 5.0), 1.0),))
    assert not world._fast_ok
    assert not Mover(world).fast
    assert Mover(World(obstacles=(Circle((5.0, 5.0), 1.0),))).fast


# --------------------------------------------------------------------------------------------
# moves


@SETTINGS
@given(
    world=worlds(),
    seed=st.integers(0, 2**32 - 1),
    scale=st.sampled_from([0.0, 0.01, 0.05, 0.3, 1.0, 4.0]),
)
def test_fast_moves_are_the_plain_moves(world, seed, scale):
    rng = np.random.default_rng(seed)
    P = probe_points(world, rng, 200)
    X = P[world.signed_distance(P) < 0.0][:60]
    if len(X) == 0:
        return
    D = rng.normal(size=X.shape) * scale * rng.uniform(0.0, 1.0, size=(len(X), 1))
    fast, plain = Mover(world), Mover(world)
    plain.fast = False
    assert fast.fast
    for i in range(0, len(X), 7):  # teams of a few agents, as the engine moves them
        out = fast.move(X[i : i + 7], D[i : i + 7])
        assert same(out, plain.move(X[i : i + 7], D[i : i + 7]))
        assert np.all(world.signed_distance(out) < 0.0)


def test_fast_moves_keep_the_plain_errors():
    m = Mover(World())
    with pytest.raises(ValueError):
        m.move(np.zeros((0, 2)), np.zeros((0, 2)))


@pytest.mark.parametrize("name", ["ring-of-eight", "two-in-clutter", "round-room"])
@pytest.mark.parametrize("evader", ["straight", "flee", "random-walk"])
def test_an_engine_with_plain_moves_runs_the_same(name, evader):
    base = load_scenario(name)
    sc = base.with_(
        evader=dict(policy=evader, params={"heading": 77.0} if evader == "straight" else {}),
        pursuers=dict(policy="pure-pursuit", params={}),
        sim=dict(steps=120),
    )
    runs = []
    for fast in (True, False):
        eng = Engine(sc, stop_on_capture=False)
        eng.reset()
        eng._mover.fast = fast
        while not eng.done:
            eng.step()
        runs.append(eng.result())
    a, b = runs
    assert same(a.evader, b.evader) and same(a.pursuers, b.pursuers) and same(a.dm, b.dm)
    assert a.captured == b.captured and a.capture_time == b.capture_time


# --------------------------------------------------------------------------------------------
# the engine's and the pursuers' inlined vector helpers


vectors = st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=1, max_size=12).map(
    lambda v: np.array(v, dtype=float)
)


@SETTINGS
@given(V=vectors, vmax=st.floats(0.01, 40.0), x=st.tuples(st.floats(-50, 50), st.floats(-50, 50)))
def test_inlined_norms_and_caps_are_the_library_ones(V, vmax, x):
    assert same(pursuers_basic._row_norms(V), np.linalg.norm(V, axis=1))
    assert same(pursuers_basic._unit(V, np.linalg.norm(V, axis=1, keepdims=True)), unit(V))
    assert same(pursuers_basic._cap_speed(V.copy(), vmax), cap_speed(V, vmax))
    col = np.full((len(V), 1), vmax)
    col[0] = 0.5 * vmax
    want = np.vstack([cap_speed(V[:1], 0.5 * vmax), cap_speed(V[1:], vmax)])
    assert same(engine_module._cap_speed(V.copy(), col), want)
    x = np.array(x)
    assert engine_module._dm(x, V) == float(np.min(np.linalg.norm(V - x, axis=1)))


def ref_surround_block(policy, state: State) -> np.ndarray:
    """SurroundBlock.act as first written (np.linalg.norm, unit, column_stack, cap_speed)."""
    x = np.asarray(state.evader, dtype=float)
    xdot = np.asarray(state.evader_velocity, dtype=float).reshape(2)
    P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
    r = P - x
    rho = np.linalg.norm(r, axis=1)
    er = unit(r)
    et = np.column_stack([-er[:, 1], er[:, 0]])
    speed_e = float(np.linalg.norm(xdot))
    sin_gap = et @ xdot
    cos_gap = er @ xdot
    side = np.where(np.abs(sin_gap) > 1e-9 * speed_e, np.sign(sin_gap), 0.0)
    gap = np.abs(np.arctan2(sin_gap, cos_gap))
    omega = np.minimum(policy.turn_rate, gap / policy.ctx.dt)
    W = -policy.closing_speed * er + (rho * omega * side)[:, None] * et
    if policy.feedforward:
        W = W + xdot
    return cap_speed(W, policy.ctx.speed)


@SETTINGS
@given(
    P=vectors,
    x=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    xv=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    feedforward=st.booleans(),
    gains=st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0)),
)
def test_pursuer_teams_match_their_plain_formulas(P, x, xv, feedforward, gains, make_ctx):
    ctx = make_ctx(field=None, team_size=len(P))
    state = State(
        t=0.0, step=0, evader=np.array(x), evader_velocity=np.array(xv), pursuers=P,
        pursuer_velocities=np.zeros_like(P),
    )  # fmt: skip
    params = dict(closing_speed=gains[0], turn_rate=gains[1], feedforward=feedforward)
    sb = make_pursuers("surround-block", ctx, params)
    assert same(sb.act(state), ref_surround_block(sb, state))
    pp = make_pursuers("pure-pursuit", ctx, {})
    assert same(pp.act(state), ctx.speed * unit(np.array(x) - P))
    # a pursuer on the evader: unit() gives zero there
    state0 = State(0.0, 0, P[0].copy(), np.array(xv), P, np.zeros_like(P))
    assert same(sb.act(state0), ref_surround_block(sb, state0))
    assert same(pp.act(state0), ctx.speed * unit(P[0] - P))


def ref_closest_approach(r0, r1, eps):
    D = r1 - r0
    a = np.einsum("ij,ij->i", D, D)
    b = np.einsum("ij,ij->i", r0, D)
    c = np.einsum("ij,ij->i", r0, r0)
    ts = np.clip(np.divide(-b, a, out=np.zeros_like(a), where=a > 0), 0.0, 1.0)
    closest = np.sqrt(np.maximum(c + 2 * b * ts + a * ts**2, 0.0))
    hit = closest <= eps
    if not np.any(hit):
        return None, float(np.min(closest))
    taus = []
    for i in np.flatnonzero(hit):
        ci = c[i] - eps**2
        if ci <= 0.0:
            taus.append(0.0)
            continue
        disc = max(b[i] ** 2 - a[i] * ci, 0.0)
        taus.append(float(np.clip((-b[i] - math.sqrt(disc)) / a[i], 0.0, 1.0)))
    return min(taus), float(np.min(closest))


@SETTINGS
@given(r0=vectors, shift=st.floats(-3, 3), eps=st.floats(0.0, 5.0), seed=st.integers(0, 99))
def test_closest_approach_matches_its_plain_formula(r0, shift, eps, seed):
    rng = np.random.default_rng(seed)
    r1 = r0 + shift * rng.normal(size=r0.shape)
    r1[0] = r0[0]  # one still pair: a = 0
    assert closest_approach(r0, r1, eps) == ref_closest_approach(r0, r1, eps)


def test_steps_record_the_same_equilibrium_rows():
    s = Scenario(
        world=World(obstacles=(Circle((5.0, 5.0), 1.0),)),
        evader=EvaderConfig(policy="straight", start=(2.0, 2.0), params={"heading": 45.0}),
        pursuers=PursuersConfig(policy="pure-pursuit", starts=((9.0, 1.0),), speed=0.5),
        sim=SimConfig(steps=40),
    )
    eng = Engine(s)
    eng.reset()
    while not eng.done:
        eng.step()
    res = eng.result()
    assert res.equilibrium.shape == (41, 2) and np.all(np.isnan(res.equilibrium))
    assert np.all(s.world.contains(res.evader))
    assert np.all(s.world.signed_distance(res.evader) < 0.0)
    assert np.isclose(TINY, 1e-12)


def test_a_move_from_a_concave_corner_is_no_longer_than_asked():
    """Sliding out of the corner where an obstacle meets the room's wall: the target pushed
    off the obstacle landed far along it, and the move came out longer than asked. Both
    paths now keep it within its length, and still agree to the bit."""
    world = World(
        boundary=Polygon(((0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10))),
        obstacles=(Rectangle((1.0, 5.0), (4.0, 6.0)), Circle((1.0, 1.0), 1.0)),
    )
    X = np.array([[3.9999975, 6.0000025]])
    D = np.array([[-0.46436857, -0.77094865]])
    fast, plain = Mover(world), Mover(world)
    plain.fast = False
    out = fast.move(X, D)
    assert same(out, plain.move(X, D))
    assert np.linalg.norm(out - X) <= np.linalg.norm(D) + 1e-9
    assert np.all(world.signed_distance(out) < 0.0)
