"""Scenario files: parsing, round trips, the built-ins, and one test per class of bad input."""

import copy
import math
import tomllib

import pytest

from evade import (
    Circle,
    EvadeError,
    EvaderConfig,
    FieldConfig,
    Polygon,
    PursuersConfig,
    Rectangle,
    Ring,
    Scenario,
    SimConfig,
    World,
    builtin_scenarios,
    load_scenario,
)
from evade.scenarios import (
    DEFAULT_SCENARIO,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    validate_scenario,
)

FULL = """
name = "full"
description = "every key once"

[world]
boundary = { rectangle = [[0, 0], [10, 8]] }
obstacles = [
    { circle = { center = [3, 3], radius = 1 } },
    { rectangle = [[6, 1], [7, 4]] },
    { polygon = [[1, 6], [3, 6.5], [2, 7.5]] },
]

[field]
cells = 100
C = 2.0
q = 0.5
g = 1
pursuer_q = 3.0
pursuer_g = 0.25

[evader]
policy = "straight"
start = [5, 5]
speed = 1.5
heading = 45

[pursuers]
policy = "surround-block"
starts = [[1, 1], [9, 7]]
speed = 0.8
radius = 0.4
capture_radius = 0.2
turn_rate = 0.3
feedforward = false

[sim]
dt = 0.02
steps = 50
seed = 7
"""

BASE = {
    "world": {"boundary": {"rectangle": [[0, 0], [10, 10]]}},
    "field": {"cells": 64},
    "evader": {"policy": "straight", "start": [5, 5]},
    "pursuers": {"policy": "pure-pursuit", "starts": [[1, 1], [9, 9], [1, 9], [9, 1]]},
    "sim": {"steps": 10},
}


def with_(**changes):
    """BASE with ``section.key`` entries replaced (``None`` deletes the key)."""
    d = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        *parents, key = dotted.split("__")
        node = d
        for p in parents:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(key, None)
        else:
            node[key] = value
    return d


def test_full_file_parses_every_key(tmp_path):
    path = tmp_path / "full.toml"
    path.write_text(FULL)
    s = load_scenario(path)
    assert s.name == "full" and s.description == "every key once"
    assert s.world.boundary == Rectangle((0, 0), (10, 8))
    assert s.world.obstacles == (
        Circle((3, 3), 1),
        Rectangle((6, 1), (7, 4)),
        Polygon([(1, 6), (3, 6.5), (2, 7.5)]),
    )
    assert s.field == FieldConfig(cells=100, C=2.0, q=0.5, g=1.0, pursuer_q=3.0, pursuer_g=0.25)
    assert s.evader == EvaderConfig("straight", (5.0, 5.0), 1.5, {"heading": 45.0})
    assert isinstance(s.evader.params["heading"], float)  # ints accepted for floats
    assert s.pursuers.starts == ((1.0, 1.0), (9.0, 7.0))
    assert s.pursuers.params == {"turn_rate": 0.3, "feedforward": False}
    assert (s.pursuers.speed, s.pursuers.radius, s.pursuers.capture_radius) == (0.8, 0.4, 0.2)
    assert s.sim == SimConfig(dt=0.02, steps=50, seed=7)


def test_missing_sections_take_the_defaults(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text("[pursuers]\nstarts = [[1, 1]]\n")
    s = load_scenario(path)
    assert s.name == "minimal"  # the file's stem
    assert s.world == World()
    assert s.field == FieldConfig()
    assert s.evader == EvaderConfig()
    assert s.sim == SimConfig()
    assert s.pursuers == PursuersConfig(starts=((1.0, 1.0),))


def test_ring_and_phase():
    s = scenario_from_dict(with_(pursuers__starts=None, pursuers__ring={"count": 6, "radius": 2}))
    assert s.pursuers.ring == Ring(6, 2.0, 0.0)
    assert s.pursuer_starts.shape == (6, 2)
    s = scenario_from_dict(
        with_(pursuers__starts=None, pursuers__ring={"count": 4, "radius": 2, "phase": 90})
    )
    assert s.pursuer_starts[0] == pytest.approx([5.0, 7.0])


def test_round_trip_dict_and_toml(tmp_path):
    path = tmp_path / "full.toml"
    path.write_text(FULL)
    s = load_scenario(path)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    again = tmp_path / "again.toml"
    again.write_text(scenario_to_toml(s))
    assert load_scenario(again) == s


def test_round_trip_circle_room_and_ring():
    s = Scenario(
        world=World(boundary=Circle((0, 0), 5), obstacles=[Circle((2, 2), 0.5)]),
        evader=EvaderConfig(policy="flee", start=(0.0, 0.0)),
        pursuers=PursuersConfig(ring=Ring(5, 2.5, 10.0)),
        name="round",
    )
    validate_scenario(s)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(s))) == s


def test_builtins_listed_with_descriptions():
    b = builtin_scenarios()
    assert {"ring-of-eight", "two-in-clutter", "open-square", "round-room"} <= set(b)
    assert DEFAULT_SCENARIO == "ring-of-eight"
    assert all(isinstance(d, str) and d for d in b.values())


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_each_builtin_loads_validates_and_round_trips(name):
    s = load_scenario(name)
    assert s.name == name
    assert validate_scenario(s) is s
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(s))) == s
    # the grid resolves δ and a Poisson run stays affordable (see the brief; a 3-D field
    # has cells³ unknowns and is re-assembled every step so far)
    lo, hi = (96, 128) if s.world.dim == 2 else (16, 48)
    assert lo <= s.field.cells <= hi
    assert s.pursuers.radius >= 1.5 * s.grid_spacing


def test_ring_of_eight_matches_the_paper_setup():
    s = load_scenario("ring-of-eight")
    assert s.pursuers.policy == "surround-block" and s.pursuers.count == 8
    assert s.evader.policy == "poisson"
    assert s.evader.speed == s.pursuers.speed
    assert len(s.world.obstacles) >= 3
    two = load_scenario("two-in-clutter")
    assert two.pursuers.count == 2 and len(two.world.obstacles) >= 3


def test_round_room_has_a_circular_boundary():
    assert isinstance(load_scenario("round-room").world.boundary, Circle)


def test_policy_options_from_python_are_checked():
    s = Scenario(pursuers=PursuersConfig(starts=((1.0, 1.0),), params={"turn_rat": 1.0}))
    with pytest.raises(EvadeError, match=r"^pursuers\.turn_rat: unknown key"):
        validate_scenario(s)


def test_python_built_values_are_checked():
    s = Scenario(pursuers=PursuersConfig(starts=((1.0, 1.0),), radius=-1.0))
    with pytest.raises(EvadeError, match=r"^pursuers\.radius: must be positive"):
        validate_scenario(s)
    s = Scenario(sim=SimConfig(steps=0), pursuers=PursuersConfig(starts=((1.0, 1.0),)))
    with pytest.raises(EvadeError, match=r"^sim\.steps: must be positive"):
        validate_scenario(s)


def test_stationary_pursuers_are_allowed():
    s = scenario_from_dict(with_(pursuers__speed=0))
    assert s.pursuers.speed == 0.0


# ---------------------------------------------------------------------------------------------
# bad input: (changes to BASE, the field the message must start with, a phrase in it)

BAD = {
    "unknown top key": ({"extra": 1}, "extra", "allowed at the top level"),
    "unknown section key": ({"sim__stepz": 3}, "sim.stepz", "dt, steps, seed"),
    "unknown world key": ({"world__walls": []}, "world.walls", "boundary, obstacles"),
    "unknown ring key": (
        {"pursuers__starts": None, "pursuers__ring": {"count": 3, "radius": 2, "r": 1}},
        "pursuers.ring.r",
        "count, radius, phase",
    ),
    "section not a table": ({"sim": 3}, "sim", "expected a table"),
    "bool is not a number": ({"evader__speed": True}, "evader.speed", "a boolean"),
    "string is not a number": ({"sim__dt": "0.1"}, "sim.dt", "expected a number"),
    "float is not an int": ({"field__cells": 64.0}, "field.cells", "expected an integer"),
    "bool is not an int": ({"sim__steps": True}, "sim.steps", "expected an integer"),
    "nan": ({"field__C": math.nan}, "field.C", "finite"),
    "inf": ({"pursuers__speed": math.inf}, "pursuers.speed", "finite"),
    "negative radius": ({"pursuers__radius": -0.3}, "pursuers.radius", "must be positive"),
    "zero capture radius": (
        {"pursuers__capture_radius": 0},
        "pursuers.capture_radius",
        "must be positive",
    ),
    "zero evader speed": ({"evader__speed": 0}, "evader.speed", "must be positive"),
    "negative pursuer speed": ({"pursuers__speed": -1}, "pursuers.speed", "zero or positive"),
    "zero dt": ({"sim__dt": 0.0}, "sim.dt", "must be positive"),
    "zero steps": ({"sim__steps": 0}, "sim.steps", "must be positive"),
    "negative seed": ({"sim__seed": -1}, "sim.seed", "zero or positive"),
    "too few cells": ({"field__cells": 2}, "field.cells", ">= 4"),
    "zero q": ({"field__q": 0}, "field.q", "must be positive"),
    "negative ring radius": (
        {"pursuers__starts": None, "pursuers__ring": {"count": 3, "radius": -2}},
        "pursuers.ring.radius",
        "must be positive",
    ),
    "zero ring count": (
        {"pursuers__starts": None, "pursuers__ring": {"count": 0, "radius": 2}},
        "pursuers.ring.count",
        "must be positive",
    ),
    "ring without radius": (
        {"pursuers__starts": None, "pursuers__ring": {"count": 3}},
        "pursuers.ring.radius",
        "missing",
    ),
    "starts and ring": (
        {"pursuers__ring": {"count": 3, "radius": 2}},
        "pursuers.ring",
        "not both",
    ),
    "no pursuers": ({"pursuers__starts": None}, "pursuers", "no pursuers"),
    "empty starts": ({"pursuers__starts": []}, "pursuers.starts", "at least one"),
    "start not a point": ({"evader__start": [1, 2, 3]}, "evader.start", "expected a point"),
    "unknown evader policy": ({"evader__policy": "teleport"}, "evader.policy", "known: "),
    "unknown pursuer policy": ({"pursuers__policy": "telepathy"}, "pursuers.policy", "voronoi"),
    "unknown policy option": ({"evader__headingz": 3}, "evader.headingz", "heading"),
    "wrong option type": ({"evader__heading": "north"}, "evader.heading", "expected a number"),
    "wrong bool option type": (
        {"pursuers__policy": "surround-block", "pursuers__feedforward": 1},
        "pursuers.feedforward",
        "a boolean",
    ),
    "evader in an obstacle": (
        {"world__obstacles": [{"circle": {"center": [5, 5], "radius": 1}}]},
        "evader.start",
        "inside world.obstacles[0]",
    ),
    "evader outside": ({"evader__start": [11, 5]}, "evader.start", "outside the boundary"),
    "pursuer outside": (
        {"pursuers__starts": [[1, 1], [2, 2], [3, 3], [12, 3]]},
        "pursuers.starts[3]",
        "outside the boundary",
    ),
    "pursuer in an obstacle": (
        {"world__obstacles": [{"rectangle": [[8, 8], [9.5, 9.5]]}]},
        "pursuers.starts[1]",
        "inside world.obstacles[0]",
    ),
    "ring member outside": (
        {"pursuers__starts": None, "pursuers__ring": {"count": 8, "radius": 6}},
        "pursuers.ring member 0",
        "outside the boundary",
    ),
    "pursuer on the evader": (
        {"pursuers__starts": [[5.05, 5]]},
        "pursuers.starts[0]",
        "capture_radius",
    ),
    "grid too coarse": (
        {"field__cells": 32, "pursuers__radius": 0.3},
        "pursuers.radius",
        "use field.cells >= 50",
    ),
    "shape with two kinds": (
        {"world__obstacles": [{"circle": {"center": [1, 1], "radius": 1}, "rectangle": []}]},
        "world.obstacles[0]",
        "exactly one of circle, rectangle, polygon",
    ),
    "unknown shape": ({"world__boundary": {"square": 10}}, "world.boundary", "exactly one of"),
    "circle without radius": (
        {"world__obstacles": [{"circle": {"center": [1, 1]}}]},
        "world.obstacles[0].circle.radius",
        "missing",
    ),
    "negative circle radius": (
        {"world__obstacles": [{"circle": {"center": [1, 1], "radius": -1}}]},
        "world.obstacles[0].circle.radius",
        "must be positive",
    ),
    "flat rectangle": (
        {"world__obstacles": [{"rectangle": [[1, 1], [1, 2]]}]},
        "world.obstacles[0].rectangle",
        "zero width",
    ),
    "two-vertex polygon": (
        {"world__obstacles": [{"polygon": [[1, 1], [2, 2]]}]},
        "world.obstacles[0].polygon",
        "at least 3",
    ),
    "bad polygon vertex": (
        {"world__obstacles": [{"polygon": [[1, 1], [2, "x"], [3, 1]]}]},
        "world.obstacles[0].polygon[1][1]",
        "expected a number",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_the_field(case):
    changes, field, phrase = BAD[case]
    with pytest.raises(EvadeError) as info:
        scenario_from_dict(with_(**changes))
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{field}: "), msg
    assert phrase in msg, msg


def test_bad_file_message_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[pursuers]\nstarts = [[1, 1]]\nradius = -0.3\n")
    with pytest.raises(EvadeError, match=r"^pursuers\.radius: must be positive, got -0\.3"):
        load_scenario(path)
    with pytest.raises(EvadeError, match="bad.toml"):
        load_scenario(path)


def test_toml_syntax_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[sim]\ndt = = 0.1\n")
    with pytest.raises(EvadeError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "invalid TOML" in msg and "line 2" in msg
    assert "\n" not in msg


def test_missing_file_lists_the_builtins(tmp_path):
    with pytest.raises(EvadeError) as info:
        load_scenario(tmp_path / "nope.toml")
    msg = str(info.value)
    assert "nope.toml" in msg
    for name in builtin_scenarios():
        assert name in msg
    with pytest.raises(EvadeError, match="built-ins: "):
        load_scenario("ring-of-nine")


def test_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(EvadeError, match="is not a file"):
        load_scenario(tmp_path)


def test_non_utf8_file(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(EvadeError, match="UTF-8"):
        load_scenario(path)
