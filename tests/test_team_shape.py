"""The team's shape (evade.geometry.formation.team_shape): closed forms, a brute-force
reference for the widest empty cone, invariances, and the outputs that carry it."""

import csv
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import evade
from evade import load_scenario, simulate, team_shape
from evade.geometry import formation
from evade.sim import write_trajectory_csv
from evade.tournament import EPISODE_COLUMNS, SUMMARY_COLUMNS, episode_scenario, plan_tournament

TAU = 2 * math.pi


def ring(k, radius=1.0, phase=0.0, centre=(0.0, 0.0)):
    a = phase + TAU * np.arange(k) / k
    return np.asarray(centre) + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = math.pi * (1 + math.sqrt(5)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


DIRECTIONS = fibonacci_sphere(60_000)  # neighbours about 0.015 rad apart


def brute_cone(x, P):
    """2·max over many sampled directions u of the angle to the nearest bearing: a lower
    bound of the widest empty cone's apex angle, within twice the sampling spacing."""
    B = np.asarray(P, float) - x
    B = B[np.linalg.norm(B, axis=1) > 0]
    B /= np.linalg.norm(B, axis=1, keepdims=True)
    return 2 * np.arccos(np.clip(DIRECTIONS @ B.T, -1, 1)).min(axis=1).max()


CIRCLE = 2 * np.pi * (np.arange(20_000) + 0.5) / 20_000


def brute_plane_gap(x, P):
    """2·max over many sampled directions of the angle to the nearest bearing, in the plane
    (within twice the sampling spacing of the largest gap between consecutive bearings)."""
    R = np.asarray(P, float) - x
    R = R[np.linalg.norm(R, axis=1) > 0]
    a = np.arctan2(R[:, 1], R[:, 0])
    d = np.abs((CIRCLE[:, None] - a[None, :] + np.pi) % TAU - np.pi)
    return 2 * d.min(axis=1).max() if len(a) else TAU


# ---------------------------------------------------------------------------------------------
# closed forms


@pytest.mark.parametrize("k", [2, 3, 4, 5, 8, 13])
def test_k_evenly_round_the_evader(k):
    c = (1.5, -2.0)
    s = team_shape(c, ring(k, radius=2.5, phase=0.7, centre=c))
    assert s.gap == pytest.approx(TAU / k, abs=1e-12)
    assert s.spread == pytest.approx(2.5, abs=1e-12)  # the centroid is the ring's centre


def test_one_pursuer_and_a_pursuer_at_the_evader():
    assert team_shape([0.0, 0.0], [[3.0, 4.0]]) == (0.0, pytest.approx(TAU))
    assert team_shape(np.zeros(3), [[0.0, 0.0, 1.0]]).gap == pytest.approx(TAU)
    # one pursuer on the evader: its bearing is left out; the other one alone gives 2π
    s = team_shape([1.0, 1.0], [[1.0, 1.0], [1.0, 3.0]])
    assert s.gap == pytest.approx(TAU) and s.spread == pytest.approx(1.0)
    assert team_shape(np.zeros(3), np.zeros((3, 3))).gap == pytest.approx(TAU)  # no bearing


def test_all_on_one_side_in_the_plane():
    # bearings spread over an arc of width w: the gap is 2π − w, whatever lies between
    rng = np.random.default_rng(3)
    for w in (0.0, 0.4, 2.0, 3.0, 3.1):
        a = np.concatenate([[0.0, w], rng.uniform(0, w, 4)]) + 1.0
        r = rng.uniform(0.5, 3, a.size)
        P = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
        assert team_shape([0.0, 0.0], P).gap == pytest.approx(TAU - w, abs=1e-9)


def test_two_pursuers_straight_across_give_pi():
    assert team_shape([0.0, 0.0], [[0.0, 1.0], [0.0, -2.0]]).gap == pytest.approx(math.pi)
    assert team_shape(np.zeros(3), [[0, 0, 1.0], [0, 0, -2.0]]).gap == pytest.approx(math.pi)


def test_platonic_solids_round_the_evader():
    octahedron = np.vstack([np.eye(3), -np.eye(3)])  # empty cones about (±1, ±1, ±1)
    assert team_shape(np.zeros(3), octahedron).gap == pytest.approx(2 * math.acos(1 / 3**0.5))
    cube = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    assert team_shape(np.zeros(3), cube).gap == pytest.approx(2 * math.acos(1 / 3**0.5))
    tetra = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    s = team_shape(np.zeros(3), 2 * tetra)  # an empty cone about each face's centre
    assert s.gap == pytest.approx(2 * math.acos(1 / 3))
    assert s.spread == pytest.approx(2 * math.sqrt(3))


def test_a_cone_of_bearings_leaves_its_complement():
    # k bearings at angle β from an axis: the empty cone round the opposite axis has
    # half-angle π − β
    for beta in (0.3, 1.0, 1.4):
        for k in (3, 5):
            a = TAU * np.arange(k) / k
            P = np.stack(
                [np.sin(beta) * np.cos(a), np.sin(beta) * np.sin(a), np.full(k, np.cos(beta))], -1
            )
            assert team_shape(np.zeros(3), P).gap == pytest.approx(TAU - 2 * beta, abs=1e-9)


@pytest.mark.parametrize("k", [2, 3, 4, 8])
def test_bearings_in_a_plane_through_a_3d_evader_give_max_of_the_plane_gap_and_pi(k):
    R = Rotation.random(random_state=k).as_matrix()
    flat = np.c_[ring(k, phase=0.2), np.zeros(k)] @ R.T
    assert team_shape(np.zeros(3), flat).gap == pytest.approx(max(TAU / k, math.pi))
    # bearings in a plane but bunched (plane gap over π): the same number as in the plane
    rng = np.random.default_rng(k)
    for _ in range(10):
        a = rng.uniform(0, TAU, k + 1)
        plane = np.c_[np.cos(a), np.sin(a)] * rng.uniform(0.5, 2, (k + 1, 1))
        g2 = float(team_shape(np.zeros(2), plane).gap)
        g3 = team_shape(np.zeros(3), np.c_[plane, np.zeros(k + 1)] @ R.T).gap
        assert g3 == pytest.approx(max(g2, math.pi), abs=1e-9)


# ---------------------------------------------------------------------------------------------
# references


def test_the_cone_matches_dense_sampling_of_directions():
    rng = np.random.default_rng(7)
    for trial in range(30):
        L = int(rng.integers(1, 10))
        x = rng.normal(size=3)
        P = x + rng.normal(size=(L, 3))
        if trial % 3 == 0:  # all in one half-space
            P[:, 2] = x[2] + np.abs(P[:, 2] - x[2]) + 0.2
        got = float(team_shape(x, P).gap)
        ref = brute_cone(x, P)
        assert ref <= got + 1e-9  # every direction bounds it from below
        assert got - ref < 0.03, (trial, got, ref)


def test_the_cone_matches_the_hull_when_the_team_surrounds_the_evader():
    # origin inside the bearings' hull: the widest empty cap sits on the nearest facet
    rng = np.random.default_rng(11)
    done = 0
    while done < 20:
        B = rng.normal(size=(int(rng.integers(4, 14)), 3))
        B /= np.linalg.norm(B, axis=1, keepdims=True)
        hull = ConvexHull(B)
        offsets = -hull.equations[:, 3]  # n·x = offset on each facet, n outward
        if offsets.min() <= 1e-6:
            continue  # the evader not strictly inside
        P = B * rng.uniform(0.3, 4.0, (len(B), 1))
        assert team_shape(np.zeros(3), P).gap == pytest.approx(
            2 * math.acos(offsets.min()), abs=1e-9
        )
        done += 1


def test_the_plane_gap_matches_dense_sampling_of_directions():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(60, 2))
    P = x[:, None, :] + rng.normal(size=(60, 6, 2)) * rng.uniform(0.1, 3, (60, 6, 1))
    P[::4, 2:] = P[::4, :1] + rng.normal(size=(15, 4, 2)) * 0.05  # some bunched
    got = team_shape(x, P).gap
    want = np.array([brute_plane_gap(x[t], P[t]) for t in range(60)])
    assert np.all(want <= got + 1e-9)
    np.testing.assert_allclose(got, want, atol=2 * TAU / len(CIRCLE))


def test_the_two_ways_in_space_agree(monkeypatch):
    # up to _ALL_TRIPLES pursuers every triple of bearings is tried; above, the hull's faces
    rng = np.random.default_rng(13)
    x = rng.normal(size=(120, 3))
    for L in (4, 7, 12, 16):
        P = x[:, None, :] + rng.normal(size=(120, L, 3))
        P[::2, :, 2] = x[::2, None, 2] + np.abs(P[::2, :, 2] - x[::2, None, 2])  # one side
        P[::7, 1] = x[::7]  # a pursuer on the evader
        monkeypatch.setattr(formation, "_ALL_TRIPLES", 100)
        every = team_shape(x, P).gap
        monkeypatch.setattr(formation, "_ALL_TRIPLES", 0)
        faces = team_shape(x, P).gap
        np.testing.assert_allclose(faces, every, atol=1e-9)


def test_a_large_team_in_space():
    rng = np.random.default_rng(17)
    for L in (17, 40):
        P = rng.normal(size=(L, 3))
        P[:, 0] = np.abs(P[:, 0]) + 0.1  # the evader at the origin, outside their hull
        got = float(team_shape(np.zeros(3), P).gap)
        ref = brute_cone(np.zeros(3), P)
        assert ref <= got + 1e-9 and got - ref < 0.03
    # a flat ring of 40 at the evader's height leaves it the vertical: π
    a = TAU * np.arange(40) / 40
    flat = np.stack([np.cos(a), np.sin(a), np.zeros(40)], axis=-1)
    assert team_shape(np.zeros(3), flat).gap == pytest.approx(math.pi, abs=1e-9)
    # 25 on two opposite rays: π
    two = np.array([[0, 0, 1.0]] * 20 + [[0, 0, -1.0]] * 5)
    assert team_shape(np.zeros(3), two).gap == pytest.approx(math.pi)


def test_leading_axes_are_kept_and_each_instant_is_its_own():
    rng = np.random.default_rng(2)
    x, P = rng.normal(size=(4, 5, 3)), rng.normal(size=(4, 5, 7, 3))
    s = team_shape(x, P)
    assert s.spread.shape == s.gap.shape == (4, 5)
    one = team_shape(x[2, 3], P[2, 3])
    assert s.gap[2, 3] == pytest.approx(float(one.gap)) and s.spread[2, 3] == one.spread


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="pursuers"):
        team_shape([0.0], [[1.0]])
    with pytest.raises(ValueError, match="evader"):
        team_shape([0.0, 0.0, 0.0], [[1.0, 2.0]])
    with pytest.raises(ValueError, match="no pursuers"):
        team_shape([0.0, 0.0], np.zeros((0, 2)))


# ---------------------------------------------------------------------------------------------
# invariances

coords = st.floats(-5, 5, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    L=st.integers(1, 7),
    seed=st.integers(0, 2**32 - 1),
    shift=st.lists(coords, min_size=3, max_size=3),
    scale=st.floats(0.2, 5.0),
)
def test_rotation_translation_scale_and_order_leave_it(dim, L, seed, shift, scale):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=dim)
    P = x + rng.normal(size=(L, dim))
    base = team_shape(x, P)
    if dim == 2:
        a = rng.uniform(0, TAU)
        R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    else:
        R = Rotation.random(random_state=seed).as_matrix()
    if rng.random() < 0.5:
        R = R @ np.diag([-1.0, *([1.0] * (dim - 1))])  # a reflection too
    t = np.asarray(shift[:dim])
    moved = team_shape(scale * x @ R.T + t, scale * P[rng.permutation(L)] @ R.T + t)
    assert moved.gap == pytest.approx(float(base.gap), abs=1e-7)
    assert moved.spread == pytest.approx(scale * float(base.spread), rel=1e-9, abs=1e-12)
    assert 0.0 <= base.gap <= TAU + 1e-12


# ---------------------------------------------------------------------------------------------
# the outputs that carry it

SHAPE_KEYS = {
    "mean_spread", "min_spread", "final_spread", "mean_gap", "final_gap", "gap_over_pi_fraction",
}  # fmt: skip


@pytest.fixture(scope="module")
def small_run():
    s = load_scenario("open-square").with_(
        evader=dict(policy="flee"), pursuers=dict(radius=0.5), sim=dict(steps=12)
    )
    return simulate(s)


def test_the_result_carries_it_per_step_and_in_its_metrics(small_run, tmp_path):
    r = small_run
    want = team_shape(r.evader, r.pursuers)
    np.testing.assert_array_equal(r.spread, want.spread)
    np.testing.assert_array_equal(r.gap, want.gap)
    assert r.spread.shape == r.gap.shape == r.times.shape
    m = r.metrics()
    assert SHAPE_KEYS <= set(m)
    assert m["mean_spread"] == pytest.approx(r.spread.mean())
    assert m["min_spread"] == pytest.approx(r.spread.min())
    assert m["final_gap"] == pytest.approx(r.gap[-1])
    assert m["gap_over_pi_fraction"] == pytest.approx(np.mean(r.gap > math.pi + 1e-9))
    json.dumps(m)  # JSON-ready
    path = write_trajectory_csv(tmp_path / "trajectory.csv", r)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    np.testing.assert_allclose([float(row["gap"]) for row in rows], r.gap, rtol=1e-9)
    np.testing.assert_allclose([float(row["spread"]) for row in rows], r.spread, rtol=1e-9)


def test_a_tournament_carries_it_in_episodes_and_summary(tmp_path):
    s = load_scenario("open-square").with_(field=dict(cells=32), pursuers=dict(radius=0.5))
    table = evade.tournament(
        [s], "flee", "pure-pursuit", seeds=2, steps=6, workers=0, out=tmp_path / "t", plots=False
    )
    for c in ("mean_spread", "min_spread", "mean_gap", "gap_over_pi_fraction"):
        assert c in EPISODE_COLUMNS
    for c in ("mean_spread", "mean_min_spread", "mean_gap", "mean_gap_over_pi_fraction"):
        assert c in SUMMARY_COLUMNS
    with open(tmp_path / "t" / "episodes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[-1] == "seconds"
    gaps = [float(r["mean_gap"]) for r in rows]
    assert all(0 < g <= TAU for g in gaps)
    assert table[0]["mean_gap"] == pytest.approx(np.mean(gaps))
    assert table[0]["mean_min_spread"] == pytest.approx(
        np.mean([float(r["min_spread"]) for r in rows])
    )
    with open(tmp_path / "t" / "summary.csv", newline="") as fh:
        summary = list(csv.DictReader(fh))
    assert float(summary[0]["mean_spread"]) == pytest.approx(table[0]["mean_spread"])
    # each episode run alone gives the same shape numbers
    plan = plan_tournament([s], "flee", "pure-pursuit", 2, steps=6)
    for ep, row in zip(plan.episodes, table.episodes, strict=True):
        m = simulate(episode_scenario(ep)).metrics()
        assert row["seed"] == ep.seed
        for c in ("mean_spread", "min_spread", "mean_gap", "gap_over_pi_fraction"):
            assert row[c] == m[c]  # written with repr: exact
