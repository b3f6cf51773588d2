"""The scenario writer: ``load(write(s)) == s`` over generated scenarios (Hypothesis).

The scenarios are valid by construction: the agents start in a disc around the room's centre
that the obstacles keep out of, and the grid resolves the pursuer discs. Names, descriptions
and string options are any text (quotes, backslashes, control characters, any script); the
numbers any finite float the field takes.
"""

import math
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from evade import (
    Box,
    Circle,
    Cylinder,
    EvadeError,
    EvaderConfig,
    FieldConfig,
    Polygon,
    PursuersConfig,
    Rectangle,
    Ring,
    Scenario,
    Shell,
    SimConfig,
    Sphere,
    Starts,
    World,
    load_scenario,
    validate_scenario,
)
from evade.core.validate import MAX_MAGNITUDE
from evade.policies import policy_names, policy_options
from evade.scenarios import scenario_from_dict, scenario_to_dict, scenario_to_toml

INT64 = (-(2**63), 2**63 - 1)
# any text a file can hold (a lone surrogate is refused: see the last test), with the
# characters a TOML string must escape (quotes, backslashes, the control characters and DEL)
# drawn often
TEXT = st.text(
    st.one_of(
        st.characters(exclude_categories=["Cs"]),
        st.sampled_from('"\\\x7f\x00\x08\t\n\r\x1b\u2028'),
    ),
    max_size=40,
)
# every number of a scenario is within 1e12 (docs/bounds.md)
ANY_FLOAT = st.floats(-MAX_MAGNITUDE, MAX_MAGNITUDE)
ANY_INT = (-int(MAX_MAGNITUDE), int(MAX_MAGNITUDE))
ANY_ANGLE = st.floats(0, 2 * math.pi)


def _positive(lo=None, hi=None):
    if lo is None:
        return st.floats(min_value=0.0, exclude_min=True, allow_infinity=False)
    return st.floats(min_value=lo, max_value=hi)


def _nonnegative():
    return st.floats(min_value=0.0, allow_infinity=False)


# a step speed × dt between 1e-5 and 2.5: within the bounds of every room drawn here
SPEED = st.floats(0.01, 5.0)
DT = st.floats(1e-3, 0.5)


def _polar(center, rho, angle):
    return tuple(c + rho * f(angle) for c, f in zip(center, (math.cos, math.sin), strict=True))


# ---------------------------------------------------------------------------------------------
# rooms: (world, centre, free radius): the disc (ball) of that radius round the centre is
# inside the boundary and clear of every obstacle


@st.composite
def _star_polygon(draw, center, radius):
    """A simple polygon inside the disc (``center``, ``radius``): star-shaped round it."""
    k = draw(st.integers(3, 6))
    pts = []
    for j in range(k):
        jitter = draw(st.floats(0.0, 0.8))
        angle = 2 * math.pi * (j + jitter) / k
        pts.append(_polar(center, draw(st.floats(0.3, 1.0)) * radius, angle))
    return Polygon(tuple(pts))


@st.composite
def planar_rooms(draw):
    center = (draw(st.floats(-100, 100)), draw(st.floats(-100, 100)))
    kind = draw(st.sampled_from(["rectangle", "circle", "polygon"]))
    if kind == "rectangle":
        a, b = draw(st.floats(2, 30)), draw(st.floats(2, 30))
        boundary = Rectangle((center[0] - a, center[1] - b), (center[0] + a, center[1] + b))
        free = min(a, b)
    elif kind == "circle":
        free = draw(st.floats(2, 30))
        boundary = Circle(center, free)
    else:  # a regular polygon, turned
        k, radius, turn = draw(st.integers(3, 8)), draw(st.floats(2, 30)), draw(ANY_ANGLE)
        boundary = Polygon(
            tuple(_polar(center, radius, turn + 2 * math.pi * j / k) for j in range(k))
        )
        free = radius * math.cos(math.pi / k)
    obstacles = []
    for _ in range(draw(st.integers(0, 4))):
        size = draw(st.floats(0.05, 0.2)) * free
        at = _polar(center, 0.76 * free + size + draw(st.floats(0, 0.5)) * free, draw(ANY_ANGLE))
        shape = draw(st.sampled_from(["circle", "rectangle", "polygon"]))
        if shape == "circle":
            obstacles.append(Circle(at, size))
        elif shape == "rectangle":
            h = size / math.sqrt(2)
            obstacles.append(Rectangle((at[0] - h, at[1] - h), (at[0] + h, at[1] + h)))
        else:
            obstacles.append(draw(_star_polygon(at, size)))
    return World(boundary=boundary, obstacles=tuple(obstacles)), center, 0.75 * free


@st.composite
def solid_rooms(draw):
    center = tuple(draw(st.floats(-100, 100)) for _ in range(3))
    if draw(st.booleans()):
        half = [draw(st.floats(2, 30)) for _ in range(3)]
        boundary = Box(
            tuple(c - h for c, h in zip(center, half, strict=True)),
            tuple(c + h for c, h in zip(center, half, strict=True)),
        )
        free = min(half)
    else:
        free = draw(st.floats(2, 30))
        boundary = Sphere(center, free)
    obstacles = []
    for _ in range(draw(st.integers(0, 3))):
        size = draw(st.floats(0.05, 0.2)) * free
        # a direction on the sphere: away from the centre by more than the free radius
        z = draw(st.floats(-1, 1))
        angle = draw(ANY_ANGLE)
        r = math.sqrt(1 - z * z)
        d = 0.76 * free + size * math.sqrt(3) + draw(st.floats(0, 0.5)) * free
        at = (
            center[0] + d * r * math.cos(angle),
            center[1] + d * r * math.sin(angle),
            center[2] + d * z,
        )
        shape = draw(st.sampled_from(["sphere", "box", "cylinder"]))
        if shape == "sphere":
            obstacles.append(Sphere(at, size))
        elif shape == "box":
            obstacles.append(Box(tuple(c - size / 2 for c in at), tuple(c + size / 2 for c in at)))
        else:
            obstacles.append(Cylinder(at[:2], size / 2, (at[2] - size / 2, at[2] + size / 2)))
    return World(boundary=boundary, obstacles=tuple(obstacles)), center, 0.75 * free


# ---------------------------------------------------------------------------------------------
# policies and their options, of the types their signatures take


def _option_value(draw, param):
    """A value of the option's annotated type; None (left out in the file) where allowed."""
    annotation = str(param.annotation)
    if "None" in annotation and draw(st.integers(0, 3)) == 0:
        return None
    base = annotation.split("|")[0].strip()
    if base.startswith("tuple"):
        return [draw(ANY_FLOAT), draw(ANY_FLOAT)]
    return draw(
        {
            "float": ANY_FLOAT,
            "int": st.integers(*ANY_INT),
            "bool": st.booleans(),
            "str": TEXT,
        }[base]
    )


@st.composite
def policies(draw, kind):
    name = draw(st.sampled_from(policy_names(kind)))
    options = policy_options(kind, name, kind)
    keys = draw(st.lists(st.sampled_from(sorted(options)), unique=True)) if options else []
    return name, {k: _option_value(draw, options[k]) for k in keys}


# ---------------------------------------------------------------------------------------------
# scenarios


@st.composite
def scenarios(draw):
    world, center, free = draw(st.one_of(planar_rooms(), solid_rooms()))
    dim = world.dim
    # the evader near the centre; every pursuer within `free` of the centre
    offset = draw(st.floats(0, 0.05)) * free
    if dim == 2:
        start = _polar(center, offset, draw(ANY_ANGLE))
    else:
        start = (center[0], center[1], center[2] + offset)
    # the evader starts outside every pursuer's disc: at least 0.1 free from each pursuer,
    # the discs at most 3 capture radii = 0.09 free
    capture = draw(st.floats(0.01, 0.03)) * free
    team = draw(st.sampled_from(["starts", "ring"] if dim == 2 else ["starts", "shell"]))
    placement = {}
    if team == "starts":
        points = []
        for _ in range(draw(st.integers(1, 5))):
            rho = draw(st.floats(0.3, 0.75)) * free  # > 0.1 free from the evader
            if dim == 2:
                points.append(_polar(center, rho, draw(ANY_ANGLE)))
            else:
                points.append((center[0] + rho, center[1], center[2] - offset))
        placement["starts"] = tuple(points)
    elif team == "ring":
        placement["ring"] = Ring(
            count=draw(st.integers(1, 12)),
            radius=draw(st.floats(0.15, 0.5)) * free,
            phase=draw(ANY_FLOAT),
        )
    else:
        rotation = tuple(draw(st.floats(-1, 1)) for _ in range(4))
        assume(math.hypot(*rotation) > 0.1)
        placement["shell"] = Shell(
            count=draw(st.integers(1, 20)),
            radius=draw(st.floats(0.15, 0.5)) * free,
            rotation=rotation,
        )
    radius = draw(st.floats(0.5, 3.0)) * capture
    # a grid within the memory bound: at most about 1540² or 175³ cells
    radius = max(radius, world.size / (1000 if dim == 2 else 90))
    # the evader starts outside every pursuer's disc
    if team == "starts":
        nearest = min(math.dist(start, p) for p in placement["starts"])
    else:
        nearest = placement[team].radius - offset
    assume(nearest > 1.01 * radius)
    cells = max(4, math.ceil(1.5 * world.size / radius)) + draw(st.integers(0, 20))
    # within the field's bounds (docs/bounds.md): q × size ≥ 1e-7 cells², g/q ≤ 1e5 C size²
    optional = st.one_of(st.none(), st.floats(0.1, 10.0))
    field = FieldConfig(
        cells=cells,
        C=draw(st.floats(1e-3, 1e3)),
        q=draw(st.floats(0.1, 10.0)),
        g=draw(st.floats(0.0, 10.0)),
        pursuer_q=draw(optional),
        pursuer_g=draw(st.one_of(st.none(), st.floats(0.0, 10.0))),
    )
    evader_policy, evader_params = draw(policies("evader"))
    pursuer_policy, pursuer_params = draw(policies("pursuer"))
    s = Scenario(
        world=world,
        field=field,
        evader=EvaderConfig(
            policy=evader_policy, start=start, speed=draw(SPEED), params=evader_params
        ),
        pursuers=PursuersConfig(
            policy=pursuer_policy,
            speed=draw(st.one_of(st.just(0.0), SPEED)),
            radius=radius,
            capture_radius=capture,
            params=pursuer_params,
            **placement,
        ),
        sim=SimConfig(
            dt=draw(DT),
            steps=draw(st.integers(1, 10**5)),
            seed=draw(st.integers(0, INT64[1])),
        ),
        name=draw(TEXT),
        description=draw(TEXT),
        starts=draw(st.one_of(st.none(), _starts(team, max(radius, capture), world))),
        sweep=draw(_sweeps(team, cells)),
    )
    return validate_scenario(s)


@st.composite
def _starts(draw, team, radius, world):
    # (uniform starts in 3-D: validate_scenario reads 2-D bounds there, so planar only)
    mode = "ring" if team != "starts" and (world.dim == 3 or draw(st.booleans())) else "uniform"
    if mode == "uniform" and world.dim == 3:
        return None
    clearance = draw(st.one_of(st.none(), st.floats(0, 0.49 * world.size)))
    if mode == "ring":
        separation = draw(st.floats(radius * 1.01, radius * 100))
        return Starts(mode="ring", min_separation=separation, clearance=clearance)
    lo, hi = world.bounds[: world.dim], world.bounds[world.dim :]
    diagonal = math.dist(lo, hi)
    return Starts(
        mode="uniform",
        min_separation=draw(st.floats(radius * 1.01, diagonal * 0.99)),
        clearance=clearance,
        count=draw(st.one_of(st.none(), st.integers(1, 8))),
    )


def _sweeps(team, cells):
    """A few sweeps every combination of which stays valid."""
    distinct = {"unique": True, "min_size": 1, "max_size": 3}
    paths = {
        "sim.steps": st.lists(st.integers(1, 10**6), **distinct),
        "sim.dt": st.lists(DT, **distinct),
        "evader.speed": st.lists(SPEED, **distinct),
        "field.cells": st.lists(st.integers(cells, cells + 20), **distinct),
        "field.g": st.lists(st.floats(0.0, 10.0), **distinct),
        "pursuers.speed": st.lists(SPEED, **distinct),
        "pursuers.params.turn_rate": st.lists(st.floats(0.0, 1e3), **distinct),
    }
    if team == "ring":
        paths["pursuers.count"] = st.lists(st.integers(1, 12), **distinct)
    return st.lists(st.sampled_from(sorted(paths)), unique=True, max_size=3).flatmap(
        lambda keys: st.tuples(*(st.tuples(st.just(k), paths[k].map(tuple)) for k in keys))
    )


def _without_none_options(s: Scenario) -> Scenario:
    """``s`` as its file holds it: options set to None left out (their default)."""
    return s.with_(
        evader={"params": {k: v for k, v in s.evader.params.items() if v is not None}},
        pursuers={"params": {k: v for k, v in s.pursuers.params.items() if v is not None}},
    )


# ---------------------------------------------------------------------------------------------
# the round trips


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_written_toml_reads_back_as_the_same_scenario(s):
    text = scenario_to_toml(s)
    want = _without_none_options(s)
    assert scenario_from_dict(tomllib.loads(text)) == want
    # the dict the text is built from holds the same
    assert scenario_from_dict(scenario_to_dict(want)) == want
    # and through a file, as `load_scenario` reads one
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.toml"
        path.write_text(text, encoding="utf-8")
        assert load_scenario(str(path)) == want


def test_strings_that_need_escapes_are_written_as_toml():
    # DEL and the other control characters must be escaped in a TOML string; quotes and
    # backslashes too; non-ASCII text is kept as it is
    base = load_scenario("open-square")
    for text in ["a\x7fb", 'say "hi"\\', "tab\tnew\nline\r\x00\x1b", "évadé ✓ 追跡 \u2028"]:
        s = base.with_(name=text, description=text[::-1])
        out = scenario_to_toml(s)
        assert scenario_from_dict(tomllib.loads(out)) == s
        assert out.count("\n") == scenario_to_toml(base).count("\n")  # one line each


def test_what_toml_cannot_hold_is_a_clear_error():
    s = load_scenario("open-square").with_(sim={"seed": 2**64})
    with pytest.raises(EvadeError, match=r"^sim\.seed: 18446744073709551616 does not fit"):
        scenario_to_toml(s)
    harmonic = load_scenario("open-square").with_(
        evader={"policy": "harmonic", "params": {"target": [1.0, None]}}
    )
    with pytest.raises(EvadeError, match=r"^evader\.target\[1\]: cannot write None"):
        scenario_to_toml(harmonic)


def test_a_name_no_file_can_hold_is_refused_naming_the_field():
    s = load_scenario("open-square")
    with pytest.raises(EvadeError, match=r"^name: not valid Unicode text: '\\ud800' at 2"):
        validate_scenario(s.with_(name="ab\ud800c"))
    with pytest.raises(EvadeError, match=r"^description: not valid Unicode"):
        validate_scenario(s.with_(description="\udfff"))
