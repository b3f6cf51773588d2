"""The semantic checks of a scenario: :func:`validate_scenario`.

Every problem raises :class:`~evade.EvadeError` with one line that starts with the offending
field, e.g. ``pursuers.radius: must be positive, got -0.3``.

Rules checked by :func:`validate_scenario` (also for scenarios built in Python):

* ``field.cells`` is an integer >= 4, ``sim.steps`` a positive integer, ``sim.seed`` an
  integer >= 0;
* ``field.C``, ``q`` (and ``pursuer_q`` when given), ``evader.speed``, ``pursuers.radius``,
  ``pursuers.capture_radius``, ``sim.dt`` and ``ring.radius`` are finite and positive;
  ``field.g`` and ``pursuer_g`` are finite and not negative (the paper takes g > 0; g = 0 is
  still a well-posed problem);
* ``pursuers.speed`` may be zero (pursuers that stand still: a static test case), never
  negative;
* there is at least one pursuer, given either by ``starts`` or by ``ring``, not both;
* every agent starts strictly inside the free space (inside the boundary, outside every
  obstacle, in a free cell of ``world.map``), and no pursuer starts within the capture
  radius of the evader;
* the field grid resolves the pursuer circles: ``pursuers.radius >= 1.5 h`` with
  ``h = world.size / field.cells``;
* the policies exist and their options are known and of the annotated type;
* ``[starts]``: ``mode`` is ``"ring"`` (needs ``pursuers.ring``) or ``"uniform"``;
  ``min_separation`` is positive and larger than ``pursuers.capture_radius``, ``clearance``
  (default ``pursuers.radius``) zero or positive, ``count`` (uniform only) a positive integer;
* ``[sweep]``: every key is one of :data:`~.sweep.SWEEPABLE`, every value a non-empty list of
  distinct valid values, and every combination of them is a valid scenario.
  ``pursuers.count`` needs a ring or ``[starts] mode = "uniform"``; ``pursuers.ring.radius`` a
  ring; ``starts.*`` a ``[starts]`` section.

The bounds on magnitudes (docs/bounds.md; the constants are in :mod:`.schema`), each refused
naming the field and the bound:

* every number is at most 1e12 in magnitude (:data:`~evade.core.validate.MAX_MAGNITUDE`);
* the room: ``world.size`` at least :data:`~.schema.MIN_ROOM`, within
  :data:`~.schema.MAX_ROOM_OFFSET` room sizes of the origin; no obstacle (nor the room, nor a
  map pixel) thinner than :data:`~.schema.MIN_FEATURE` times the room size;
* a step: ``speed × sim.dt`` of an agent that moves is at most the room size and at least
  :data:`~.schema.MIN_STEP` times it;
* the field: ``q · world.size >= MIN_WALL_ABSORPTION · cells²`` (the walls absorb enough for
  the solver to reach its tolerance), ``g / q <= MAX_WALL_VALUE · C · world.size²`` (and the
  same for ``pursuer_q``, ``pursuer_g``);
* a team has at most :data:`~.schema.MAX_PURSUERS` pursuers;
* memory: the estimated bytes of the field grid (:data:`~.schema.BYTES_PER_CELL` a cell) and of
  the run's record (per step and agent) within :func:`~evade.core.validate.memory_limit`,
  checked before anything is allocated;
* the evader starts outside every pursuer's disc (radius ``pursuers.radius``), and
  ``[starts] min_separation`` exceeds ``pursuers.radius`` too.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import check_memory, integer, number, point, sequence, show, string
from ..discretization import check_resolved
from ..discretization.assembly import MIN_RADIUS_CELLS
from ..geometry import World
from ..sim import Scenario, Starts
from .options import check_params
from .schema import (
    BYTES_PER_CELL,
    BYTES_PER_STEP,
    BYTES_PER_STEP_COORDINATE,
    EVADER_KEYS,
    MAX_PURSUERS,
    MAX_ROOM_OFFSET,
    MAX_WALL_VALUE,
    MIN_CELLS,
    MIN_FEATURE,
    MIN_ROOM,
    MIN_STEP,
    MIN_WALL_ABSORPTION,
    PURSUER_KEYS,
    STARTS_MODES,
)
from .shapes import shape_label
from .sweep import SWEEPABLE, apply_sweep, not_sweepable, sweep_points, sweep_value

__all__ = ["check_memory_bound", "check_rotation", "validate_scenario"]


def _where_is(world: World, at_point, where: str) -> None:
    """Raise unless ``at_point`` lies strictly inside the free space."""
    P = np.asarray([at_point], dtype=float)
    at = "(" + ", ".join(f"{float(v):g}" for v in at_point) + ")"
    # a map first: its cell says why a point is not free (the room is only its known part)
    grid = world.grid
    if grid is not None:
        i, j = (int(v[0]) for v in grid.cell_of(P))
        if i < 0:
            raise EvadeError(f"{where}: {at} is outside world.map")
        value = int(grid.cells[i, j])
        if value != 0:
            kind = {-1: "an unknown", 100: "an occupied"}.get(value, "a partly occupied")
            raise EvadeError(
                f"{where}: {at} is in {kind} cell of world.map (row {grid.shape[0] - 1 - i} "
                f"from the image's top, column {j}; value {value})"
            )
        if grid.signed_distance(P)[0] >= 0.0:
            raise EvadeError(f"{where}: {at} is on the edge of a blocked cell of world.map")
    if world.boundary.signed_distance(P)[0] >= 0.0:
        raise EvadeError(f"{where}: {at} is outside the boundary (or on the wall)")
    for k, obstacle in enumerate(world.obstacles):
        if obstacle.signed_distance(P)[0] <= 0.0:
            raise EvadeError(
                f"{where}: {at} is inside world.obstacles[{k}] ({shape_label(obstacle)})"
            )


def validate_scenario(scenario: Scenario) -> Scenario:
    """Check a scenario's values and geometry; return it unchanged or raise EvadeError.

    Used by :func:`~evade.load_scenario` and by the CLI for scenarios changed by flags; call it
    on scenarios built in Python before a long run. The rules are listed in this module's
    docstring.

    Examples
    --------
    >>> from evade import EvadeError, load_scenario, validate_scenario
    >>> s = load_scenario("open-square")
    >>> validate_scenario(s) is s
    True
    >>> try:
    ...     validate_scenario(s.with_(evader=dict(start=(20.0, 5.0))))
    ... except EvadeError as exc:
    ...     print(exc)
    evader.start: (20, 5) is outside the boundary (or on the wall)
    """
    s = scenario
    if not isinstance(s, Scenario):
        raise EvadeError(f"scenario: expected a Scenario, got {type(s).__name__}")
    string(s.name, "name")
    string(s.description, "description")
    if not isinstance(s.world, World):
        raise EvadeError(f"world: expected a World, got {type(s.world).__name__}")
    _check_room(s.world)

    f = s.field
    integer(f.cells, "field.cells", minimum=MIN_CELLS)
    for key in ("C", "q", "g", "pursuer_q", "pursuer_g"):
        value = getattr(f, key)
        if value is not None or key in ("C", "q", "g"):
            g_like = key.endswith("g")
            number(value, f"field.{key}", positive=not g_like, nonnegative=g_like)

    e = s.evader
    string(e.policy, "evader.policy")
    start = point(e.start, "evader.start", dim=s.world.dim)
    number(e.speed, "evader.speed", positive=True)
    if not isinstance(e.params, dict):
        raise EvadeError("evader: params must be a dict of policy options")
    check_params("evader", e.policy, e.params, EVADER_KEYS)

    p = s.pursuers
    string(p.policy, "pursuers.policy")
    number(p.speed, "pursuers.speed", nonnegative=True)
    radius = number(p.radius, "pursuers.radius", positive=True)
    capture = number(p.capture_radius, "pursuers.capture_radius", positive=True)
    if not isinstance(p.params, dict):
        raise EvadeError("pursuers: params must be a dict of policy options")
    check_params("pursuers", p.policy, p.params, PURSUER_KEYS)

    given = [k for k in ("starts", "ring", "shell") if getattr(p, k, None) is not None]
    if len(given) > 1:
        a, b = given[0], given[1]
        raise EvadeError(f"pursuers.{b}: give either pursuers.{a} or pursuers.{b}, not both")
    # the team's size first: the memory bound is checked before any position is computed
    if p.shell is not None:
        if s.world.dim != 3:
            raise EvadeError("pursuers.shell: a shell is for 3-D worlds; use pursuers.ring")
        count = integer(p.shell.count, "pursuers.shell.count", minimum=1)
        number(p.shell.radius, "pursuers.shell.radius", positive=True)
        check_rotation(p.shell.rotation, "pursuers.shell.rotation")
        where_count = "pursuers.shell.count"
    elif p.ring is not None:
        count = integer(p.ring.count, "pursuers.ring.count", minimum=1)
        number(p.ring.radius, "pursuers.ring.radius", positive=True)
        number(p.ring.phase, "pursuers.ring.phase")
        where_count = "pursuers.ring.count"
    elif p.starts is not None:
        starts = sequence(p.starts, "pursuers.starts")
        if not starts:
            raise EvadeError("pursuers.starts: needs at least one pursuer, got []")
        count, where_count = len(starts), "pursuers.starts"
    else:
        raise EvadeError(
            "pursuers: no pursuers; give pursuers.starts, pursuers.ring or pursuers.shell"
        )

    s_ = s.sim
    dt = number(s_.dt, "sim.dt", positive=True)
    integer(s_.steps, "sim.steps", minimum=1)
    integer(s_.seed, "sim.seed", minimum=0)
    st_count = getattr(s.starts, "count", None)
    if st_count is not None and is_count(st_count) and st_count > count:
        count, where_count = st_count, "starts.count"
    if count > MAX_PURSUERS:
        raise EvadeError(
            f"{where_count}: {show(count)} pursuers, more than the most a team may have "
            f"({MAX_PURSUERS}; docs/bounds.md)"
        )
    check_memory_bound(s, count)
    _check_field(s)
    _check_steps(s, dt)

    if p.shell is not None:
        labels = [f"pursuers.shell member {k}" for k in range(p.shell.count)]
        positions = p.shell.positions(start)
    elif p.ring is not None:
        labels = [f"pursuers.ring member {k}" for k in range(p.ring.count)]
        positions = p.ring.positions(start)
    else:
        positions = np.array(
            [point(q, f"pursuers.starts[{k}]", dim=s.world.dim) for k, q in enumerate(starts)]
        )
        labels = [f"pursuers.starts[{k}]" for k in range(len(starts))]

    _where_is(s.world, start, "evader.start")
    for label, q in zip(labels, positions, strict=True):
        _where_is(s.world, q, label)
        d = math.dist(q, start)
        if d <= capture:
            raise EvadeError(
                f"{label}: starts {d:.3g} from the evader, within "
                f"pursuers.capture_radius = {capture:g}"
            )
        if d <= radius:
            raise EvadeError(
                f"{label}: starts {d:.3g} from the evader, within pursuers.radius = "
                f"{radius:g} (the evader would start inside that pursuer's disc, where the "
                "field is not defined)"
            )

    if radius < MIN_RADIUS_CELLS * MIN_FEATURE * s.world.size:
        raise EvadeError(
            f"pursuers.radius: {radius:g} is too small for any field grid of the room (size "
            f"{s.world.size:g}); at least {MIN_RADIUS_CELLS * MIN_FEATURE:g} × world.size"
        )
    check_resolved(radius, s.world.size, f.cells, "pursuers.radius")
    if s.starts is not None:
        _validate_starts(s)
    if s.sweep:
        _validate_sweep(s)
    return s


def _validate_starts(s: Scenario) -> None:
    st = s.starts
    if not isinstance(st, Starts):
        raise EvadeError(f"starts: expected a Starts, got {type(st).__name__}")
    mode = string(st.mode, "starts.mode")
    if mode not in STARTS_MODES:
        raise EvadeError(
            f"starts.mode: unknown mode {show(mode)} (one of {', '.join(map(show, STARTS_MODES))})"
        )
    capture = float(s.pursuers.capture_radius)
    sep = number(st.min_separation, "starts.min_separation", positive=True)
    if st.clearance is not None:
        clearance = number(st.clearance, "starts.clearance", nonnegative=True)
        if clearance >= s.world.size / 2:
            raise EvadeError(
                f"starts.clearance: {clearance:g} leaves no room in a world of size "
                f"{s.world.size:g}"
            )
    if mode == "ring":
        if s.pursuers.ring is None and s.pursuers.shell is None:
            raise EvadeError(
                'starts.mode: "ring" needs pursuers.ring (or a pursuers.shell in 3-D)'
            )
        if st.count is not None:
            raise EvadeError(
                'starts.count: only for mode = "uniform" (a ring has pursuers.ring.count)'
            )
        return
    if st.count is not None:
        integer(st.count, "starts.count", minimum=1)
    if sep <= capture:
        raise EvadeError(
            f"starts.min_separation: {sep:g} must exceed pursuers.capture_radius = {capture:g}"
        )
    radius = float(s.pursuers.radius)
    if sep <= radius:
        raise EvadeError(
            f"starts.min_separation: {sep:g} must exceed pursuers.radius = {radius:g} (the "
            "evader must start outside every pursuer's disc)"
        )
    b, d = s.world.bounds, s.world.dim
    diagonal = math.hypot(*(b[d + a] - b[a] for a in range(d)))
    if sep >= diagonal:
        raise EvadeError(
            f"starts.min_separation: {sep:g} is more than the room's diagonal {diagonal:.3g}"
        )


def is_count(value) -> bool:
    """Whether ``value`` is a positive integer (a count already checked, or to be checked)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def check_rotation(q, where: str) -> tuple[float, float, float, float]:
    """A quaternion ``[w, x, y, z]`` of finite entries and a norm that can be divided by."""
    q = [number(v, f"{where}[{k}]") for k, v in enumerate(sequence(q, where))]
    if len(q) != 4 or not math.hypot(*q) >= 1e-6:
        raise EvadeError(
            f"{where}: expected a quaternion [w, x, y, z] of norm at least 1e-6, got {show(q)}"
        )
    return (q[0], q[1], q[2], q[3])


def _check_room(world: World) -> None:
    """The room's size, place and thinnest feature (docs/bounds.md)."""
    # a map world's room is the map's (known part) unless a boundary was given
    mapped = world.grid is not None and world.boundary == world.grid.free_rectangle
    where = "world.map" if mapped else "world.boundary"
    size = float(world.size)
    if not size >= MIN_ROOM:
        raise EvadeError(
            f"{where}: the room's size {size:g} is below the least room size {MIN_ROOM:g}"
        )
    far = max(abs(float(v)) for v in world.bounds)
    if far > MAX_ROOM_OFFSET * size:
        raise EvadeError(
            f"{where}: the room (size {size:g}) reaches {far:g} from the origin, more than "
            f"{MAX_ROOM_OFFSET:g} × its size; move it nearer the origin"
        )
    least = MIN_FEATURE * size
    parts = [(where, world.boundary)]
    parts += [(f"world.obstacles[{k}]", o) for k, o in enumerate(world.obstacles)]
    for label, shape in parts:
        thin = float(shape.inradius)
        if not thin >= least:
            raise EvadeError(
                f"{label}: {shape_label(shape)} is {thin:.3g} thick at its thinnest, below "
                f"{MIN_FEATURE:g} × world.size = {least:.3g}"
            )
    if world.grid is not None and not world.grid.resolution >= least:
        raise EvadeError(
            f"world.map.resolution: {world.grid.resolution:g} is below {MIN_FEATURE:g} × "
            f"world.size = {least:.3g}"
        )


def _grid_cells(world: World, cells: int) -> float:
    """The number of cells of the field grid of ``cells`` along the room's longer side."""
    b, d, size = world.bounds, world.dim, float(world.size)
    cells = float(min(cells, 10**30))  # an absurd count is refused all the same
    n = 1.0
    for a in range(d):
        n *= math.ceil(cells * (b[d + a] - b[a]) / size) + 2
    return n


def check_memory_bound(s: Scenario, count: int) -> None:
    """Raise unless the field grid and the run's record of ``count`` pursuers fit the
    memory bound (:func:`~evade.core.validate.check_memory`)."""
    cells = int(s.field.cells)
    d = s.world.dim
    grid = _grid_cells(s.world, cells)
    shape = " × ".join([_count(cells)] * d)
    check_memory(grid * BYTES_PER_CELL, "field.cells", f"a field grid of about {shape} cells")
    steps = int(s.sim.steps)
    per_step = BYTES_PER_STEP + BYTES_PER_STEP_COORDINATE * (min(count, 10**30) + 2.0) * d
    record = (min(steps, 10**30) + 1.0) * per_step
    check_memory(
        grid * BYTES_PER_CELL + record,
        "sim.steps",
        f"a run of {_count(steps)} steps with {_count(count)} pursuers on that grid",
    )


def _count(n: int) -> str:
    return show(n)


def _check_field(s: Scenario) -> None:
    """The field's coefficients against each other and the room (docs/bounds.md)."""
    f, size = s.field, float(s.world.size)
    cells = int(f.cells)
    least = MIN_WALL_ABSORPTION * cells * cells / size
    if float(f.q) < least:
        raise EvadeError(
            f"field.q: {float(f.q):g} is too small for field.cells = {cells} in a room of size "
            f"{size:g}: need q × world.size >= {MIN_WALL_ABSORPTION:g} × field.cells² "
            f"(q >= {least:.3g}), else the solver cannot reach its tolerance"
        )
    scale = float(f.C) * size * size
    pairs = [("field.g", "field.q", float(f.g), float(f.q))]
    if f.pursuer_g is not None or f.pursuer_q is not None:
        pg = float(f.g if f.pursuer_g is None else f.pursuer_g)
        pq = float(f.q if f.pursuer_q is None else f.pursuer_q)
        g_name = "field.g" if f.pursuer_g is None else "field.pursuer_g"
        q_name = "field.q" if f.pursuer_q is None else "field.pursuer_q"
        pairs.append((g_name, q_name, pg, pq))
    for g_name, q_name, g, q in pairs:
        if g > MAX_WALL_VALUE * scale * q:
            raise EvadeError(
                f"{g_name}: the wall value {g_name} / {q_name} = {g:g} / {q:g} is more than "
                f"{MAX_WALL_VALUE:g} × field.C × world.size² = {MAX_WALL_VALUE * scale:.3g}: "
                "∇V would be lost in round-off; lower it or raise field.C"
            )


def _check_steps(s: Scenario, dt: float) -> None:
    """Every moving agent's step ``speed × sim.dt`` against the room (docs/bounds.md)."""
    size = float(s.world.size)
    for who, speed in (("evader.speed", s.evader.speed), ("pursuers.speed", s.pursuers.speed)):
        v = float(speed)
        step = v * dt
        if v > 0 and step > size:
            raise EvadeError(
                f"{who}: a step of {who} × sim.dt = {v:g} × {dt:g} = {step:.3g} is longer than "
                f"the room (world.size = {size:g}); lower {who} or sim.dt"
            )
        if v > 0 and step < MIN_STEP * size:
            raise EvadeError(
                f"{who}: a step of {who} × sim.dt = {v:g} × {dt:g} = {step:.3g} is shorter than "
                f"{MIN_STEP:g} × world.size = {MIN_STEP * size:.3g}; raise {who} or sim.dt"
            )


def _validate_sweep(s: Scenario) -> None:
    sweep = s.sweep
    if not isinstance(sweep, tuple | list):
        raise EvadeError(f"sweep: expected pairs (path, values), got {type(sweep).__name__}")
    seen = set()
    for item in sweep:
        if not isinstance(item, tuple | list) or len(item) != 2:
            raise EvadeError(f"sweep: expected pairs (path, values), got {show(item)}")
        path, values = item
        path = string(path, "sweep")
        if path not in SWEEPABLE:
            raise not_sweepable(path)
        if path in seen:
            raise EvadeError(f"sweep.{path}: listed twice")
        seen.add(path)
        values = sequence(values, f"sweep.{path}")
        if not values:
            raise EvadeError(f"sweep.{path}: needs at least one value, got []")
        checked = [sweep_value(path, v, f"sweep.{path}[{k}]") for k, v in enumerate(values)]
        if len(set(checked)) != len(checked):
            raise EvadeError(f"sweep.{path}: a value is listed twice in {show(values)}")
    for combo in sweep_points(s):
        try:
            validate_scenario(apply_sweep(s, combo))
        except EvadeError as exc:
            at = ", ".join(f"{p} = {show(v)}" for p, v in combo)
            raise EvadeError(f"sweep ({at}): {exc}") from None
