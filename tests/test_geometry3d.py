"""The 3-D shapes and worlds (issue 9's first part): exact signed distances against
independent closest-point references, the 1-Lipschitz property, normals, and the errors for
mixed or unsupported input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evade import Box, Circle, Cylinder, EvadeError, Rectangle, Sphere, World
from evade.scenarios.shapes import shape_from_dict, shape_to_dict

coords = st.floats(-6.0, 6.0, allow_nan=False)
points = st.lists(st.tuples(coords, coords, coords), min_size=1, max_size=20)


def _box_reference(P, lo, hi):
    """Outside: the distance to the clamped (closest) point; inside: minus the nearest face."""
    P = np.asarray(P, float)
    q = np.clip(P, lo, hi)
    out = np.linalg.norm(P - q, axis=1)
    inside = np.all((P > lo) & (P < hi), axis=1)
    depth = np.minimum(P - lo, hi - P).min(axis=1)
    return np.where(inside, -depth, out)


def _cylinder_reference(P, c, r, z0, z1):
    P = np.asarray(P, float)
    v = P[:, :2] - c
    rho = np.linalg.norm(v, axis=1)
    scale = np.where(rho > r, r / np.maximum(rho, 1e-300), 1.0)
    q = np.column_stack([c + v * scale[:, None], np.clip(P[:, 2], z0, z1)])
    out = np.linalg.norm(P - q, axis=1)
    inside = (rho < r) & (P[:, 2] > z0) & (P[:, 2] < z1)
    depth = np.minimum(r - rho, np.minimum(P[:, 2] - z0, z1 - P[:, 2]))
    return np.where(inside, -depth, out)


@settings(max_examples=60, deadline=None)
@given(points)
def test_box_distance_equals_the_closest_point_reference(P):
    b = Box((-1.0, -2.0, 0.5), (2.0, 1.0, 3.0))
    ref = _box_reference(P, np.array(b.lower), np.array(b.upper))
    assert np.allclose(b.signed_distance(P), ref, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(points)
def test_cylinder_distance_equals_the_closest_point_reference(P):
    c = Cylinder((0.5, -0.5), 1.5, (-1.0, 2.0))
    ref = _cylinder_reference(P, np.array(c.center), 1.5, -1.0, 2.0)
    assert np.allclose(c.signed_distance(P), ref, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(points, points)
def test_signed_distances_are_1_lipschitz(A, B):
    n = min(len(A), len(B))
    A, B = np.array(A[:n]), np.array(B[:n])
    w = World(
        boundary=Box((-5, -5, -5), (5, 5, 5)),
        obstacles=[
            Sphere((1, 1, 1), 1.2),
            Cylinder((-2, 2), 0.8, (-3, 3)),
            Box((2, -4, -1), (4, -2, 1)),
        ],
    )
    for s in (*w.obstacles, w.boundary):
        gap = np.abs(s.signed_distance(A) - s.signed_distance(B))
        assert np.all(gap <= np.linalg.norm(A - B, axis=1) + 1e-12)
    gap = np.abs(w.signed_distance(A) - w.signed_distance(B))
    assert np.all(gap <= np.linalg.norm(A - B, axis=1) + 1e-12)


def test_sphere_and_the_3d_world():
    s = Sphere((1.0, 2.0, 3.0), 0.5)
    assert s.signed_distance([[1.0, 2.0, 3.0], [1.0, 2.0, 4.0]]).tolist() == [-0.5, 0.5]
    assert s.bounds == (0.5, 1.5, 2.5, 1.5, 2.5, 3.5) and s.dim == 3
    w = World(boundary=Box((0, 0, 0), (10, 10, 4)), obstacles=[Cylinder((5, 5), 1.0, (0, 4)), s])
    assert w.dim == 3 and w.size == 10.0 and w.bounds == (0, 0, 0, 10, 10, 4)
    assert w.feature_size == 0.5
    assert w.contains([[8, 8, 2], [5, 5, 2], [1, 2, 3], [8, 8, 5]]).tolist() == [
        True, False, False, False,
    ]  # fmt: skip
    # normals point out of the free space: into the floor, into the pillar, out of the ball
    n = w.normal([[8.0, 8.0, 0.05], [5.0, 6.05, 2.0], [1.0, 2.0, 3.55]])
    assert np.allclose(n, [[0, 0, -1], [0, -1, 0], [0, 0, -1]], atol=1e-6)
    # a spherical room
    ball = World(boundary=Sphere((0, 0, 0), 3.0))
    assert float(ball.signed_distance([[0, 0, 1.0]])[0]) == pytest.approx(-2.0)


def test_shapes_are_validated():
    with pytest.raises(EvadeError, match=r"^box: corners .* give a zero width"):
        Box((0, 0, 0), (1, 0, 1))
    with pytest.raises(EvadeError, match=r"^sphere\.radius: must be positive"):
        Sphere((0, 0, 0), 0.0)
    with pytest.raises(EvadeError, match=r"^cylinder: z must be \[bottom, top\]"):
        Cylinder((0, 0), 1.0, (2.0, 1.0))
    with pytest.raises(EvadeError, match=r"^sphere\.center: expected a point \[x, y, z\]"):
        Sphere((0, 0), 1.0)


def test_2d_and_3d_shapes_do_not_mix():
    with pytest.raises(EvadeError, match=r"^world\.obstacles\[1\]: a 2-D circle in a 3-D room"):
        World(
            boundary=Box((0, 0, 0), (1, 1, 1)),
            obstacles=[Sphere((0.5, 0.5, 0.5), 0.1), Circle((0.5, 0.5), 0.1)],
        )
    with pytest.raises(EvadeError, match=r"^world\.obstacles\[0\]: a 3-D box in a 2-D room"):
        World(boundary=Rectangle((0, 0), (1, 1)), obstacles=[Box((0, 0, 0), (1, 1, 1))])
    with pytest.raises(EvadeError, match=r"^world\.boundary: a 3-D room is a box or a sphere"):
        World(boundary=Cylinder((0, 0), 1.0, (0, 1)))


def test_3d_shapes_in_scenario_files_round_trip_and_explain_errors():
    specs = [
        {"box": [[0.0, 0.0, 0.0], [10.0, 10.0, 4.0]]},
        {"sphere": {"center": [1.0, 2.0, 3.0], "radius": 0.5}},
        {"cylinder": {"center": [1.0, 2.0], "radius": 0.5, "z": [0.0, 3.0]}},
    ]
    for spec in specs:
        assert shape_to_dict(shape_from_dict(spec, "world.boundary")) == spec
    bad = [
        (
            {"box": [[0, 0], [1, 1]]},
            r"^world\.obstacles\[1\]\.box\[0\]: expected a point \[x, y, z\]",
        ),
        ({"cylinder": {"center": [1, 2], "radius": 0.5}}, r"cylinder\.z: missing"),
        (
            {"sphere": {"center": [1, 2, 3], "radius": 1, "r": 2}},
            r"^world\.obstacles\[1\]\.sphere\.r: unknown key",
        ),
    ]
    for spec, msg in bad:
        with pytest.raises(EvadeError, match=msg):
            shape_from_dict(spec, "world.obstacles[1]")


_CUBE = """name = "cube"
[world]
boundary = { box = [[0, 0, 0], [10, 10, 4]] }
obstacles = [{ cylinder = { center = [5, 5], radius = 1, z = [0, 4] } }]
[field]
cells = 20
[evader]
policy = "flee"
start = START
[pursuers]
policy = "pure-pursuit"
starts = [[1, 1, 1], [1, 8, 3]]
radius = RADIUS
[sim]
steps = 20
"""


def _cube(tmp_path, start="[8, 8, 2]", radius="1.0"):
    path = tmp_path / "cube.toml"
    path.write_text(_CUBE.replace("START", start).replace("RADIUS", radius))
    return path


def test_a_3d_scenario_runs_from_the_command_line(tmp_path):
    from evade import load_scenario
    from evade.cli.main import main

    out = tmp_path / "out"
    assert main(["run", str(_cube(tmp_path)), "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "animation.gif", "dm.png", "field.png", "metrics.json", "scenario.toml",
        "trajectory.csv", "trajectory.png",
    ]  # fmt: skip
    head = (out / "trajectory.csv").read_text().splitlines()[0]
    assert head.startswith("step,t,evader_x,evader_y,evader_z,p0_x,p0_y,p0_z")
    again = load_scenario(out / "scenario.toml")  # the written scenario reads back
    assert again.world.dim == 3 and again.evader.start == (8.0, 8.0, 2.0)


@pytest.mark.parametrize(
    ("start", "radius", "message"),
    [
        ("[8, 8]", "1.0", "evader.start: expected a point [x, y, z]"),
        ("[5, 5, 2]", "1.0", "evader.start: (5, 5, 2) is inside world.obstacles[0] (cylinder)"),
        ("[8, 8, 2]", "0.2", "pursuers.radius: 0.2 is too small for the field grid"),
    ],
)
def test_bad_3d_input_gets_one_clear_line(tmp_path, capsys, start, radius, message):
    from evade.cli.main import main

    out = tmp_path / "out"
    assert main(["run", str(_cube(tmp_path, start, radius)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()
