"""No bad input escapes: seeded random mutations of every built-in scenario, of the map files,
of the policy options and of the environments' actions either run to a finite state or are
refused with an EvadeError that names a field; never another exception, a hang or a NaN.

``FUZZ_EXAMPLES`` sets the cases of each test (default 100; ``make fuzz`` runs 2000 of each).
The cases are derandomized: the same every run. Every run is tiny (at most
:data:`RUN_STEPS` steps, the field grid cut to the fewest cells that resolve the pursuers),
except that a mutated ``field.cells`` or ``sim.steps`` is validated as it is: a huge value
must be refused by the memory bound before anything is allocated. With ``FUZZ_REPORT`` set
to a file, each test appends a line of its counts (cases, refused, ran) to it.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evade.core.errors import EvadeError
from evade.core.validate import MAX_MAGNITUDE
from evade.policies import policy_names, policy_options
from evade.scenarios import (
    builtin_dir,
    builtin_scenarios,
    load_scenario,
    parse_toml,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
)
from evade.sim import simulate

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "100"))
RUN_STEPS = 3
# no run may take this long (a hang); the whole test is also bounded (pytest-timeout)
RUN_SECONDS = 30.0
TEST_TIMEOUT = 120 + 2 * EXAMPLES

FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

SCENARIOS = sorted(builtin_scenarios())
MAPS = ("depot", "tb3-arena")

# an EvadeError names a field first: a section of the scenario file, a map key, an action
FIELD = re.compile(
    r"^(world\.map(\.[^\s:]+)?:"  # a map's key as its YAML file spells it, garbled or not
    r"|(name|description|scenario|world|field|evader|pursuers|sim|starts|sweep|bogus|"
    r"action of [^:]+|actions|EVADE_MEMORY_LIMIT)\b[\w.\[\]]*( member \d+)?( \(|:))"
)
# the checks of one value by itself: they must name the mutated field
OWN_CHECKS = ("expected ", "must be finite", "in magnitude", "unknown key", "must be positive")

SPECIAL = [
    0, -1, 1, 2, 0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, 5e-324,
    MAX_MAGNITUDE, 2 * MAX_MAGNITUDE, 2**31, 2**63, 10**30, -(10**30), 10**400,
    "", "x", "1", [], [1], [1, 2], [1, 2, 3], [[1, 2]], {}, {"a": 1}, True, False, None,
]  # fmt: skip
WORDS = [
    "poisson", "flee", "straight", "voronoi", "pure-pursuit", "surround-block", "gradient",
    "equilibrium", "uniform", "ring", "geodesic", "scale", "raw", "maps/depot.yaml",
]  # fmt: skip
SCALES = [1e-300, 1e-12, 1e-3, -1.0, 0.5, 2.0, 1e3, 1e12, 1e300]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.integers(min_value=-(2**70), max_value=2**70),
)
values = st.one_of(
    st.sampled_from(SPECIAL),
    numbers,
    st.sampled_from(WORDS),
    st.text(max_size=4),
    st.lists(st.one_of(numbers, st.sampled_from(SPECIAL)), max_size=4),
    st.dictionaries(st.sampled_from(["a", "circle", "radius", "count"]), numbers, max_size=2),
)


# -- helpers --------------------------------------------------------------------------------


def _nodes(d, path=()):
    """Every (path, value) of a nested dict/list, the root excepted."""
    if path:
        yield path, d
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _nodes(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _nodes(v, (*path, i))


def _dotted(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _related(path) -> list[str]:
    """The names of the field at ``path`` and of the tables and lists above it."""
    name = _dotted(path)
    out = [name]
    while "." in name or "[" in name:
        name = name[: max(name.rfind("."), name.rfind("["))]
        out.append(name)
    return out


def _get(d, path):
    for p in path:
        d = d[p]
    return d


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _mutate(data, base: dict):
    """One mutation of a copy of ``base``: a node replaced, dropped, or a key added."""
    d = copy.deepcopy(base)
    nodes = list(_nodes(d))
    kind = data.draw(st.sampled_from(["replace", "replace", "replace", "drop", "add"]))
    if kind == "add":
        tables = [()] + [p for p, v in nodes if isinstance(v, dict)]
        path = data.draw(st.sampled_from(tables))
        _get(d, path)["bogus"] = data.draw(values)
        return d, "leaf", (*path, "bogus")
    path = data.draw(st.sampled_from([p for p, _ in nodes]))
    parent = _get(d, path[:-1])
    if kind == "drop":
        del parent[path[-1]]
        return d, kind, path
    old = parent[path[-1]]
    if _is_number(old) and data.draw(st.booleans()):
        new = old * data.draw(st.sampled_from(SCALES))
    else:
        new = data.draw(values)
    parent[path[-1]] = new
    # a table or list replaced has consequences elsewhere (a 3-D start in the default room)
    return d, "table" if isinstance(old, dict | list) else "leaf", path


def _small(scenario):
    """The scenario cut to a tiny run: few steps, the fewest cells that resolve the discs."""
    need = max(4, math.ceil(1.5 * scenario.world.size / scenario.pursuers.radius) + 1)
    cells = min(int(scenario.field.cells), need)
    return scenario.with_(field=dict(cells=cells), sim=dict(steps=min(scenario.sim.steps, 3)))


def _check_run(scenario, counts: Counter) -> None:
    """A tiny run of a validated scenario: finite positions and distances, in time."""
    t0 = time.perf_counter()
    try:
        r = simulate(scenario)
    except EvadeError as exc:  # a policy option refused when the policy is built
        _check_refusal(exc, None, counts)
        return
    assert time.perf_counter() - t0 < RUN_SECONDS, "a run took too long (a hang?)"
    for what in (r.evader, r.pursuers, r.dm, r.times):
        assert np.all(np.isfinite(what)), f"a non-finite state: {what}"
    assert r.steps <= RUN_STEPS
    counts["ran"] += 1


def _check_refusal(exc: EvadeError, path, counts: Counter, kind: str = "leaf") -> None:
    """One line that starts with a field; a value refused by itself (its type, sign or size)
    names the mutated field (``kind`` "leaf": a number, string... replaced, or a key added)."""
    msg = str(exc)
    assert "\n" not in msg, msg
    assert FIELD.match(msg), f"the message names no field: {msg}"
    if path is not None and kind == "leaf" and any(w in msg for w in OWN_CHECKS):
        names = _related(path)
        named = any(
            n and (msg.startswith(n) or f" {n}" in msg or f"{n}." in msg or f"{n}[" in msg)
            for n in names
        )
        assert named, f"the check of {_dotted(path)} names another field: {msg}"
    counts["refused"] += 1


def _report(test: str, counts: Counter) -> None:
    target = os.environ.get("FUZZ_REPORT")
    if target:
        with open(target, "a", encoding="utf-8") as fh:
            fh.write(json.dumps({"test": test, **counts}) + "\n")


def _try(d: dict, path, kind: str, counts: Counter, *, folder=None, name=None) -> None:
    """Validate a mutated scenario dict; run it (tiny) if it is valid."""
    counts["cases"] += 1
    try:
        s = scenario_from_dict(d, folder=folder)
    except EvadeError as exc:
        _check_refusal(exc, path, counts, kind)
        return
    mutated = _dotted(path) if path is not None else ""
    if mutated.startswith("field") and s.field.cells > (40 if s.world.dim == 3 else 160):
        counts["valid"] += 1  # a valid larger grid: its validation was the point
        return
    _check_run(_small(s), counts)


# -- the built-in scenarios ------------------------------------------------------------------


@pytest.mark.timeout(TEST_TIMEOUT)
@pytest.mark.parametrize("name", SCENARIOS)
def test_mutated_scenarios_run_or_are_refused(name):
    base = scenario_to_dict(load_scenario(name))
    folder = Path(str(builtin_dir()))
    counts = Counter()

    @FUZZ
    @given(st.data())
    def case(data):
        d, kind, path = _mutate(data, base)
        _try(d, path, kind, counts, folder=folder)

    case()
    _report(f"scenario {name}", counts)
    assert counts["cases"] >= 1


@pytest.mark.timeout(TEST_TIMEOUT)
def test_garbled_scenario_text_runs_or_is_refused():
    texts = [scenario_to_toml(load_scenario(n)) for n in SCENARIOS]
    counts = Counter()

    @FUZZ
    @given(st.data())
    def case(data):
        text = data.draw(st.sampled_from(texts))
        at = data.draw(st.integers(0, len(text)))
        how = data.draw(st.sampled_from(["cut", "replace", "insert"]))
        junk = data.draw(st.text(min_size=1, max_size=6))
        text = {
            "cut": text[:at],
            "replace": text[:at] + junk + text[at + len(junk) :],
            "insert": text[:at] + junk + text[at:],
        }[how]
        counts["cases"] += 1
        try:
            s = scenario_from_dict(parse_toml(text, "garbled.toml"), "garbled.toml")
        except EvadeError as exc:  # invalid TOML, or a (garbled) key named first
            msg = str(exc)
            assert "\n" not in msg and re.match(r"^(garbled\.toml|[^\s:]+)( \(|:)", msg), msg
            counts["refused"] += 1
            return
        _check_run(_small(s), counts)

    case()
    _report("scenario text", counts)


# -- maps -----------------------------------------------------------------------------------


def _pgm(pixels: np.ndarray) -> bytes:
    return b"P5\n%d %d\n255\n" % (pixels.shape[1], pixels.shape[0]) + pixels.tobytes()


def _image_mutation(data, raw: bytes, rows: int, cols: int) -> bytes:
    body = raw[raw.index(b"255\n") + 4 :]
    kind = data.draw(st.sampled_from(["cut", "magic", "size", "maxval", "flip", "fill"]))
    if kind == "cut":
        return raw[: data.draw(st.integers(0, len(raw) - 1))]
    if kind == "magic":
        magic = data.draw(st.sampled_from([b"P2", b"P4", b"P6", b"P7", b"XX", b""]))
        return magic + raw[2:]
    if kind == "size":
        dims = st.one_of(
            st.sampled_from([0, 1, rows, cols, 2 * cols, cols // 2, 20000, 4 * 10**9]),
            st.integers(-5, 10**6),
        )
        w, h = data.draw(dims), data.draw(dims)
        return b"P5\n%d %d\n255\n" % (w, h) + body
    if kind == "maxval":
        m = data.draw(st.sampled_from([b"0", b"1", b"256", b"65535", b"70000", b"-1", b"x"]))
        return b"P5\n%d %d\n" % (cols, rows) + m + b"\n" + body
    if kind == "flip":
        b = bytearray(raw)
        b[data.draw(st.integers(0, 24))] = data.draw(st.integers(0, 255))
        return bytes(b)
    byte = data.draw(st.sampled_from([b"\x00", b"\xfe", b"\xcd"]))
    return raw[: len(raw) - len(body)] + byte * len(body)


@pytest.mark.timeout(TEST_TIMEOUT)
@pytest.mark.parametrize("name", MAPS)
def test_mutated_maps_run_or_are_refused(name):
    import yaml
    from PIL import Image

    scenario = load_scenario(name)
    source = Path(scenario.world.grid.source)
    doc = yaml.safe_load(source.read_text(encoding="utf-8"))
    pixels = np.array(Image.open(source.parent / doc["image"]))
    raw = _pgm(pixels)
    base = scenario_to_dict(scenario)
    counts = Counter()

    @FUZZ
    @given(st.data())
    def case(data):
        m, image, text = dict(doc), raw, None
        kind = data.draw(st.sampled_from(["value", "drop", "add", "yaml text", "image"]))
        if kind == "value":
            m[data.draw(st.sampled_from(sorted(m)))] = data.draw(values)
        elif kind == "drop":
            del m[data.draw(st.sampled_from(sorted(m)))]
        elif kind == "add":
            m[data.draw(st.sampled_from(["bogus", "Image", "mode"]))] = data.draw(values)
        elif kind == "yaml text":
            full = yaml.safe_dump(m)
            text = full[: data.draw(st.integers(0, len(full)))] + data.draw(st.text(max_size=4))
        else:
            image = _image_mutation(data, raw, *pixels.shape)
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            (folder / str(doc["image"])).write_bytes(image)
            if text is None:
                text = yaml.safe_dump(m)
            (folder / "map.yaml").write_text(text, encoding="utf-8", errors="surrogatepass")
            d = copy.deepcopy(base)
            d["world"]["map"] = str(folder / "map.yaml")
            _try(d, None, kind, counts)

    case()
    _report(f"map {name}", counts)


# -- policy options -------------------------------------------------------------------------

POLICY_BASES = ("open-square", "round-room", "open-cube-3d")
OPTIONS = [
    (kind, policy, option)
    for kind in ("evader", "pursuer")
    for policy in policy_names(kind)
    for option in policy_options(kind, policy, "policy")
]


@pytest.mark.timeout(TEST_TIMEOUT)
def test_mutated_policy_options_run_or_are_refused():
    bases = {n: scenario_to_dict(load_scenario(n)) for n in POLICY_BASES}
    own = {
        "evader": ("policy", "start", "speed"),
        "pursuers": ("policy", "starts", "ring", "shell", "speed", "radius", "capture_radius"),
    }
    counts = Counter()

    @FUZZ
    @given(st.data())
    def case(data):
        d = copy.deepcopy(bases[data.draw(st.sampled_from(POLICY_BASES))])
        kind, policy, option = data.draw(st.sampled_from(OPTIONS))
        section = "evader" if kind == "evader" else "pursuers"
        d[section] = {k: v for k, v in d[section].items() if k in own[section]}
        d[section]["policy"] = policy
        default = policy_options(kind, policy, "policy")[option].default
        if _is_number(default) and data.draw(st.booleans()):
            value = default * data.draw(st.sampled_from(SCALES))
        else:
            value = data.draw(values)
        d[section][option] = value
        _try(d, (section, option), "leaf", counts)

    case()
    _report("policy options", counts)


# -- the environments' actions -------------------------------------------------------------

actions = st.one_of(
    values,
    st.lists(st.one_of(numbers, st.sampled_from(SPECIAL)), min_size=2, max_size=2),
    st.lists(st.floats(-2, 2), min_size=1, max_size=6).map(np.array),
    st.sampled_from([np.zeros((2, 2)), np.zeros(2, dtype=complex), np.array(["a", "b"])]),
)


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


@pytest.mark.timeout(TEST_TIMEOUT)
def test_bad_actions_are_refused_or_clipped():
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("pettingzoo")
    from evade.envs import pursuit_evasion_v0

    kw = dict(scenario="two-in-clutter", max_episode_steps=4)
    single = {i: gym.make(i, **kw) for i in ("evade/Evade-v0", "evade/Pursue-v0")}
    vector = gym.make_vec(
        "evade/Evade-v0", num_envs=2, vectorization_mode="vector_entry_point", **kw
    )
    parallel = pursuit_evasion_v0.parallel_env(scenario="two-in-clutter", max_cycles=4)
    counts = Counter()

    @FUZZ
    @given(st.data())
    def case(data):
        which = data.draw(st.sampled_from(["evade/Evade-v0", "evade/Pursue-v0", "vec", "pz"]))
        action = data.draw(actions)
        form = data.draw(st.sampled_from(["one", "all", "missing", "extra", "whole"]))
        agents = list(parallel.possible_agents)
        who = data.draw(st.sampled_from(agents))
        counts["cases"] += 1
        try:
            if which == "pz":
                parallel.reset(seed=0)
                acts = {a: np.zeros(2) for a in agents}
                if form == "one":
                    acts[who] = action
                elif form == "all":
                    acts = dict.fromkeys(agents, action)
                elif form == "missing":
                    acts = {agents[0]: action}
                elif form == "extra":
                    acts["nobody"] = action
                else:
                    acts = action
                obs, rew, *_ = parallel.step(acts)
                X, V = parallel._core.positions()
                assert _finite(list(obs.values()), list(rew.values()), X, V)
            elif which == "vec":
                vector.reset(seed=0)
                obs, rew, *_ = vector.step(action)
                assert _finite(obs, rew)
            else:
                env = single[which]
                env.reset(seed=0)
                obs, rew, *_ = env.step(action)
                X, V = env.unwrapped.core.positions()
                assert _finite(obs, rew, X, V)
            counts["ran"] += 1
        except EvadeError as exc:
            msg = str(exc)
            assert "\n" not in msg and FIELD.match(msg), msg
            counts["refused"] += 1

    case()
    _report("env actions", counts)
