"""The shared validators of evade.core.validate: what each accepts, refuses, and says; the
bounds on magnitudes and memory at the boundary (docs/bounds.md), and the CLI on a failed
solve."""

import importlib
import math
import re
import tracemalloc

import numpy as np
import pytest

from evade import (
    Circle,
    FieldConfig,
    Rectangle,
    Ring,
    World,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    simulate,
    validate_scenario,
)
from evade.core.errors import EvadeError, SolverError
from evade.core.validate import (
    MEMORY_LIMIT,
    check_keys,
    check_memory,
    integer,
    is_integer,
    is_number,
    memory_limit,
    number,
    point,
    sequence,
    show,
    string,
    table,
    type_name,
)
from evade.fields import PoissonField
from evade.geometry import load_map
from evade.scenarios.schema import (
    BYTES_PER_CELL,
    BYTES_PER_STEP,
    BYTES_PER_STEP_COORDINATE,
    MIN_WALL_ABSORPTION,
)


def test_show_and_type_name():
    assert show(True) == "true" and show(False) == "false"
    assert show("ring") == '"ring"'
    assert show(0.5) == "0.5"
    long = show(list(range(100)))
    assert len(long) == 60 and long.endswith("...")
    assert type_name(True) == "a boolean"
    assert type_name(3) == "an integer"
    assert type_name(3.0) == "a number"
    assert type_name("x") == "a string"
    assert type_name({}) == "a table"
    assert type_name([]) == type_name(()) == "a list"
    assert type_name(None) == "NoneType"


@pytest.mark.parametrize("value", [1, 1.5, -2, np.float64(0.5), np.int32(3), np.uint8(2)])
def test_is_number_accepts(value):
    assert is_number(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1", None, 1j, [1], {}])
def test_is_number_refuses(value):
    assert not is_number(value)


def test_is_integer():
    assert is_integer(3) and is_integer(np.int64(3)) and is_integer(np.uint16(3))
    assert not is_integer(True)
    assert not is_integer(3.0)
    assert not is_integer(np.float64(3.0))
    assert not is_integer("3")


def test_number_values():
    assert number(2, "a") == 2.0 and isinstance(number(2, "a"), float)
    assert number(np.float32(0.25), "a") == 0.25
    assert number(0, "a", nonnegative=True) == 0.0
    assert number(-1.5, "a") == -1.5


@pytest.mark.parametrize(
    ("value", "kw", "message"),
    [
        (True, {}, r"^sim\.dt: expected a number, got true \(a boolean\)$"),
        ("0.1", {}, r'^sim\.dt: expected a number, got "0\.1" \(a string\)$'),
        (math.nan, {}, r"^sim\.dt: must be finite, got nan$"),
        (math.inf, {}, r"^sim\.dt: must be finite, got inf$"),
        (-math.inf, {"nonnegative": True}, r"^sim\.dt: must be finite"),
        (0, {"positive": True}, r"^sim\.dt: must be positive, got 0$"),
        (-0.3, {"positive": True}, r"^sim\.dt: must be positive, got -0\.3$"),
        (-1, {"nonnegative": True}, r"^sim\.dt: must be zero or positive, got -1$"),
    ],
)
def test_number_refuses(value, kw, message):
    with pytest.raises(EvadeError, match=message):
        number(value, "sim.dt", **kw)


def test_integer():
    assert integer(4, "field.cells", minimum=4) == 4
    assert type(integer(np.int64(7), "n")) is int
    with pytest.raises(EvadeError, match=r"^n: expected an integer, got 4\.0 \(a number\)$"):
        integer(4.0, "n")
    with pytest.raises(EvadeError, match=r"^n: expected an integer, got true \(a boolean\)$"):
        integer(True, "n")
    with pytest.raises(EvadeError, match=r"^n: must be positive, got 0$"):
        integer(0, "n", minimum=1)
    with pytest.raises(EvadeError, match=r"^n: must be zero or positive, got -1$"):
        integer(-1, "n", minimum=0)
    with pytest.raises(EvadeError, match=r"^field\.cells: must be >= 4, got 2$"):
        integer(2, "field.cells", minimum=4)


def test_string_and_table():
    assert string("x", "name") == "x"
    with pytest.raises(EvadeError, match=r"^name: expected a string, got 3 \(an integer\)$"):
        string(3, "name")
    d = {"a": 1}
    assert table(d, "sim") is d
    with pytest.raises(EvadeError, match=r"^sim: expected a table, got \[1\] \(a list\)$"):
        table([1], "sim")


def test_sequence():
    assert sequence((1, 2), "xs") == [1, 2]
    rows = sequence(np.zeros((3, 2)), "xs")
    assert len(rows) == 3 and rows[0].shape == (2,)
    for bad in ("ab", {"a": 1}, 3, np.float64(1.0)):
        with pytest.raises(EvadeError, match=r"^xs: expected a list, got "):
            sequence(bad, "xs")


def test_point():
    assert point([1, 2], "p") == (1.0, 2.0)
    assert point((1, 2, 3), "p") == (1.0, 2.0, 3.0)
    assert point(np.array([1.5, 2.5]), "p", dim=2) == (1.5, 2.5)
    assert all(type(c) is float for c in point(np.array([1, 2]), "p"))
    with pytest.raises(EvadeError, match=r"^evader\.start: expected a point \[x, y\], got "):
        point([1, 2, 3], "evader.start", dim=2)
    with pytest.raises(EvadeError, match=r"^p: expected a point \[x, y, z\], got \[1, 2\]$"):
        point([1, 2], "p", dim=3)
    with pytest.raises(EvadeError, match=r"^p: expected a point \[x, y\] or \[x, y, z\]"):
        point([1], "p")
    for bad in ("12", b"12", {"x": 1, "y": 2}, 5, np.float64(1.0), np.zeros((2, 2))):
        with pytest.raises(EvadeError, match=r"^p: expected a point"):
            point(bad, "p", dim=2)
    with pytest.raises(EvadeError, match=r"^p\[1\]: must be finite, got nan$"):
        point([0, math.nan], "p")
    with pytest.raises(EvadeError, match=r'^p\[0\]: expected a number, got "1" \(a string\)$'):
        point(["1", 2], "p")
    with pytest.raises(EvadeError, match=r"^p\[0\]: expected a number, got true"):
        point([True, 2], "p")


def test_check_keys():
    check_keys({"dt": 1, "steps": 2}, ("dt", "steps", "seed"), "sim")
    with pytest.raises(
        EvadeError, match=r"^sim\.dtt: unknown key \(allowed in \[sim\]: dt, steps\)$"
    ):
        check_keys({"dtt": 1}, ("dt", "steps"), "sim")
    with pytest.raises(EvadeError, match=r"^nme: unknown key \(allowed at the top level: name"):
        check_keys({"nme": 1}, ["name"], "")
    with pytest.raises(EvadeError, match=r"and options\)$"):
        check_keys({"x": 1}, ("a",), "evader", extra=" and options")


def test_errors_are_value_errors():
    with pytest.raises(ValueError, match="^q: "):
        number(None, "q")


# -- the bounds on magnitudes and memory (docs/bounds.md) ----------------------------------


def test_number_bounds_the_magnitude():
    assert number(1e12, "x") == 1e12 and number(-1e12, "x") == -1e12
    for bad, shown in [
        (1e308, "1e+308"),
        (-2e12, "-2e+12"),
        (10**400, "1e+400"),
        (2**63, "9.22e+18"),
    ]:
        with pytest.raises(
            EvadeError,
            match=rf"^field\.g: must be at most 1e\+12 in magnitude, got {re.escape(shown)} \(",
        ):
            number(bad, "field.g")
    # an integer beyond the floats is refused like any other too large number, not an OverflowError
    with pytest.raises(EvadeError, match=r"^p\[0\]: must be at most 1e\+12"):
        point([10**400, 0], "p")


def test_integer_maximum_and_long_integers_in_messages():
    assert integer(4096, "n", maximum=4096) == 4096
    with pytest.raises(EvadeError, match=r"^n: must be <= 4096, got 4097$"):
        integer(4097, "n", maximum=4096)
    with pytest.raises(EvadeError, match=r"^n: must be positive, got -1e\+30$"):
        integer(-(10**30), "n", minimum=1)
    assert (
        show(10**16) == "1e+16" and show(-(2**63)) == "-9.22e+18" and show(10**15) == str(10**15)
    )


def test_memory_bound_and_its_environment_variable(monkeypatch):
    monkeypatch.delenv("EVADE_MEMORY_LIMIT", raising=False)
    assert memory_limit() == MEMORY_LIMIT == 4 * 2**30
    check_memory(MEMORY_LIMIT, "field.cells", "a grid")  # at the bound: accepted
    with pytest.raises(
        EvadeError,
        match=r"^field\.cells: a grid needs about 8 GiB, more than the memory bound of 4 GiB "
        r"\(set EVADE_MEMORY_LIMIT in GiB to raise it; docs/bounds\.md\)$",
    ):
        check_memory(2 * MEMORY_LIMIT, "field.cells", "a grid")
    with pytest.raises(EvadeError, match=r"needs far more than the memory bound"):
        check_memory(math.inf, "field.cells", "a grid")
    monkeypatch.setenv("EVADE_MEMORY_LIMIT", "16")
    assert memory_limit() == 16 * 2**30
    check_memory(2 * MEMORY_LIMIT, "field.cells", "a grid")
    for bad in ("lots", "-1", "0", "nan", "inf"):
        monkeypatch.setenv("EVADE_MEMORY_LIMIT", bad)
        with pytest.raises(EvadeError, match=r"^EVADE_MEMORY_LIMIT: expected a positive number"):
            memory_limit()


@pytest.fixture(scope="module")
def square():
    return load_scenario("open-square")  # 10 x 10, 96 cells, C = q = g = 1, dt = 0.05


def _refused(scenario, message):
    with pytest.raises(EvadeError, match=message):
        validate_scenario(scenario)


def test_the_wall_value_bound(square):
    # g / q <= 1e5 · C · size²: exactly at the bound accepted, above it refused
    validate_scenario(square.with_(field=dict(g=1e5 * 1.0 * 10.0**2)))
    validate_scenario(square.with_(field=dict(g=2e5 * 100, C=2.0)))
    _refused(
        square.with_(field=dict(g=1.01e7)),
        r"^field\.g: the wall value field\.g / field\.q = 1\.01e\+07 / 1 is more than 100000 × "
        r"field\.C × world\.size² = 1e\+07",
    )
    _refused(
        square.with_(field=dict(pursuer_q=1e-9)),
        r"^field\.g: the wall value field\.g / field\.pursuer_q = 1 / 1e-09",
    )


def test_the_wall_absorption_bound(square):
    # q · size >= 1e-7 · cells²: for 96 cells in a room of 10, q >= 9.216e-5
    validate_scenario(square.with_(field=dict(q=9.3e-5, g=0.0)))
    _refused(
        square.with_(field=dict(q=9.1e-5, g=0.0)),
        r"^field\.q: 9\.1e-05 is too small for field\.cells = 96 in a room of size 10: need q × "
        r"world\.size >= 1e-07 × field\.cells² \(q >= 9\.22e-05\)",
    )


def test_the_wall_absorption_bound_is_where_the_solver_fails():
    # the bound is ten times inside the measured failure: above it the multigrid-CG reaches
    # its tolerance, a hundred times below it does not (a SolverError, never a wrong field)
    world = World(boundary=Rectangle((0, 0), (10, 10)), obstacles=[Circle((3, 3), 1.0)])
    cells = 64
    least = MIN_WALL_ABSORPTION * cells**2 / 10.0
    pursuer = np.array([[7.0, 7.0]])
    field = PoissonField.from_config(world, FieldConfig(cells=cells, q=least, g=0.0))
    sol = field.solve(pursuers=pursuer, radius=0.5)
    assert np.all(np.isfinite(sol.gradient(np.array([[5.0, 6.0]]))))
    weak = PoissonField.from_config(world, FieldConfig(cells=cells, q=least / 100, g=0.0))
    with pytest.raises(SolverError):
        weak.solve(pursuers=pursuer, radius=0.5)


def test_a_step_longer_than_the_room_or_too_short_is_refused(square):
    validate_scenario(square.with_(sim=dict(dt=10.0)))  # a step of exactly the room
    _refused(
        square.with_(sim=dict(dt=20.0)),
        r"^evader\.speed: a step of evader\.speed × sim\.dt = 1 × 20 = 20 is longer than the "
        r"room \(world\.size = 10\); lower evader\.speed or sim\.dt$",
    )
    _refused(square.with_(pursuers=dict(speed=1e6)), r"^pursuers\.speed: a step of pursuers")
    _refused(
        square.with_(sim=dict(dt=1e-12)),
        r"^evader\.speed: a step of evader\.speed × sim\.dt = 1 × 1e-12 = 1e-12 is shorter than "
        r"1e-09 × world\.size = 1e-08",
    )
    validate_scenario(square.with_(pursuers=dict(speed=0.0), sim=dict(dt=1e-8)))  # still


def test_the_memory_bound_refuses_huge_grids_runs_and_teams(square, monkeypatch):
    monkeypatch.delenv("EVADE_MEMORY_LIMIT", raising=False)
    _refused(
        square.with_(field=dict(cells=10**6)),
        r"^field\.cells: a field grid of about 1000000 × 1000000 cells needs about 4\.77e\+05 "
        r"GiB, more than the memory bound of 4 GiB",
    )
    _refused(square.with_(field=dict(cells=2**63)), r"^field\.cells: a field grid of about 9\.22e")
    _refused(square.with_(sim=dict(steps=10**9)), r"^sim\.steps: a run of 1000000000 steps")
    ring = load_scenario("ring-of-eight")
    validate_scenario(ring.with_(pursuers=dict(ring=Ring(count=1000, radius=2.0))))
    for count in (1001, 10**9):
        _refused(
            ring.with_(pursuers=dict(ring=Ring(count=count, radius=2.0))),
            rf"^pursuers\.ring\.count: {count} pursuers, more than the most a team may have "
            r"\(1000; docs/bounds\.md\)$",
        )
    cube = load_scenario("open-cube-3d")
    _refused(
        cube.with_(field=dict(cells=300)), r"^field\.cells: a field grid of about 300 × 300 × 300"
    )
    monkeypatch.setenv("EVADE_MEMORY_LIMIT", "16")
    validate_scenario(cube.with_(field=dict(cells=300)))  # 13 GiB: within a 16 GiB bound


def test_the_memory_estimate_bounds_what_a_run_allocates(square):
    # the documented estimate (512 bytes a cell and the record of the run) is an upper bound
    # of what a run of a fresh grid allocates (tracemalloc sees NumPy's arrays)
    s = square.with_(field=dict(cells=224), sim=dict(steps=30))
    validate_scenario(s)
    grid = (224 + 2) ** 2
    per_step = BYTES_PER_STEP + BYTES_PER_STEP_COORDINATE * (4 + 2) * 2
    estimate = grid * BYTES_PER_CELL + 31 * per_step
    tracemalloc.start()
    try:
        simulate(s)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= estimate, (peak, estimate)
    assert peak >= estimate / 8  # and not a wild overestimate


def test_the_room_and_its_features_are_bounded(square):
    d = scenario_to_dict(square)

    def refused(world, message):
        with pytest.raises(EvadeError, match=message):
            scenario_from_dict({**d, "world": {**d["world"], **world}})

    refused(
        {"boundary": {"rectangle": [[0, 0], [1e-7, 1e-7]]}},
        r"^world\.boundary: the room's size 1e-07 is below the least room size 1e-06$",
    )
    refused(
        {"boundary": {"rectangle": [[1e8, 0], [1e8 + 10, 10]]}},
        r"^world\.boundary: the room \(size 10\) reaches 1e\+08 from the origin, more than "
        r"1e\+06 × its size",
    )
    refused(
        {"obstacles": [{"circle": {"center": [3, 3], "radius": 9e-5}}]},
        r"^world\.obstacles\[0\]: circle is 9e-05 thick at its thinnest, below 1e-05 × "
        r"world\.size = 0\.0001$",
    )
    scenario_from_dict({**d, "world": {**d["world"], "obstacles": [
        {"circle": {"center": [3, 3], "radius": 1e-4}}]}})  # fmt: skip


def test_the_evader_starts_outside_every_disc(square):
    # open-square's nearest pursuer starts 4.61 from the evader
    validate_scenario(square.with_(pursuers=dict(radius=4.6), field=dict(cells=96)))
    _refused(
        square.with_(pursuers=dict(radius=4.7)),
        r"^pursuers\.starts\[1\]: starts 4\.61 from the evader, within pursuers\.radius = 4\.7",
    )
    clutter = load_scenario("two-in-clutter")
    _refused(
        clutter.with_(starts=dict(min_separation=0.25)),
        r"^starts\.min_separation: 0\.25 must exceed pursuers\.radius = 0\.3",
    )


def test_uniform_starts_in_3d_are_checked_against_the_room_diagonal():
    cube = load_scenario("open-cube-3d")
    validate_scenario(cube.with_(starts=dict(min_separation=17.0)))
    _refused(
        cube.with_(starts=dict(min_separation=17.5)),
        r"^starts\.min_separation: 17\.5 is more than the room's diagonal 17\.3$",
    )


def test_a_shell_rotation_must_be_divisible_by_its_norm():
    d = scenario_to_dict(load_scenario("cage-3d"))
    for q in ([1e-308, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0]):
        d["pursuers"]["shell"]["rotation"] = q
        with pytest.raises(
            EvadeError,
            match=r"^pursuers\.shell\.rotation: expected a quaternion \[w, x, y, z\] of norm",
        ):
            scenario_from_dict(d)


def test_a_map_image_too_large_is_refused_from_its_header(tmp_path):
    yaml_text = (
        "image: big.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    (tmp_path / "map.yaml").write_text(yaml_text, encoding="utf-8")
    # 9000 x 9000 pixels declared, four bytes given: the header alone is refused
    (tmp_path / "big.pgm").write_bytes(b"P5\n9000 9000\n255\n\xfe\xfe\xfe\xfe")
    with pytest.raises(
        EvadeError,
        match=r"^world\.map\.image: a map of 9000 x 9000 pixels \(big\.pgm\) needs about "
        r"19\.3 GiB",
    ):
        load_map(tmp_path / "map.yaml")
    # beyond Pillow's own bound (a decompression bomb) it is refused all the same
    (tmp_path / "big.pgm").write_bytes(b"P5\n30000 30000\n255\n\xfe")
    with pytest.raises(EvadeError, match=r"^world\.map\.image: "):
        load_map(tmp_path / "map.yaml")


@pytest.mark.parametrize(
    ("kind", "policy", "option", "value", "message"),
    [
        ("evader", "poisson", "tol", 1e-13, r"^evader\.tol: must be at least 1e-12"),
        ("evader", "poisson", "lead", 11.0, r"^evader\.lead: 11 s at the pursuers' speed 1 is"),
        ("evader", "poisson", "lookahead", 10**7, r"^evader\.lookahead: must be at most the"),
        ("pursuers", "voronoi", "circle_sides", 10**6, r"^pursuers\.circle_sides: must be <= 40"),
        ("pursuers", "pure-pursuit-geodesic", "geodesic_cells", 10**5,
         r"^pursuers\.geodesic_cells: a geodesic grid of 100000\^2 cells needs about 9\.54e"),
    ],
)  # fmt: skip
def test_policy_options_are_bounded(square, kind, policy, option, value, message):
    part = "evader" if kind == "evader" else "pursuers"
    s = square.with_(**{part: dict(policy=policy, params={option: value})}, sim=dict(steps=1))
    validate_scenario(s)  # their types are right: the policy refuses the value when built
    with pytest.raises(EvadeError, match=message):
        simulate(s)


def test_actions_of_no_real_number_are_refused():
    pytest.importorskip("gymnasium")
    from evade.envs.core import check_action

    assert check_action([3, -0.5], (2,), "the evader").tolist() == [1.0, -0.5]
    for bad in ([10**400, 0], [1j, 0], ["1", "2"], [[1], [1, 2]], object()):
        with pytest.raises(EvadeError, match=r"^action of the evader: expected numbers of shape"):
            check_action(bad, (2,), "the evader")


def test_the_parallel_env_takes_a_dict_of_its_agents():
    pytest.importorskip("pettingzoo")
    from evade.envs import pursuit_evasion_v0

    env = pursuit_evasion_v0.parallel_env(scenario="two-in-clutter", max_cycles=3)
    env.reset(seed=0)
    with pytest.raises(EvadeError, match=r"^actions: expected a dict of agent name to action"):
        env.step([np.zeros(2)] * 3)
    with pytest.raises(EvadeError, match=r"^actions: unknown agent 'pursuer_9' \(the learned"):
        env.step({"pursuer_9": np.zeros(2)})
    with pytest.raises(EvadeError, match=r"^action of evader: expected numbers"):
        env.step({"evader": [10**400, 0]})


# -- the command line on a failed solve ---------------------------------------------------


def test_a_failed_solve_prints_one_line_exits_1_and_writes_nothing(tmp_path, monkeypatch, capsys):
    import evade.sim
    from evade.cli import main

    def fail(*args, **kwargs):
        raise SolverError("multigrid-CG did not reach tol=1e-08 in 100 iterations")

    monkeypatch.setattr(evade.sim, "simulate", fail)
    out = tmp_path / "new" / "run"
    assert main(["run", "open-square", "--steps", "2", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("evade: error: field solve failed: multigrid-CG did not reach tol")
    assert "field.cells" in err and "field.q" in err and "docs/bounds.md" in err
    assert not (tmp_path / "new").exists()


def test_a_failure_while_writing_removes_the_folders_it_made(tmp_path, monkeypatch, capsys):
    cli = importlib.import_module("evade.cli.main")  # evade.cli.main is also the function

    def fail(*args, **kwargs):
        raise SolverError("multigrid-CG broke down at iteration 1")

    monkeypatch.setattr(cli, "_write_run", fail)
    out = tmp_path / "a" / "b" / "run"
    assert (
        cli.main(["run", "open-square", "--steps", "2", "--frames", "2", "--out", str(out)]) == 1
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "check field.C, field.q, field.g and field.cells" in err
    assert list(tmp_path.iterdir()) == []


def test_the_exit_statuses_are_in_the_help(capsys):
    from evade.cli import main
    from evade.cli.main import EXIT_STATUS

    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 done; 1 a field solve failed (nothing written); 2 bad input" in text
    assert set(EXIT_STATUS) == {0, 1, 2, 130}
