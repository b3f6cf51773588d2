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
"""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import integer, number, point, sequence, show, string
from ..discretization import check_resolved
from ..geometry import World
from ..sim import Scenario, Starts
from .options import check_params
from .schema import EVADER_KEYS, MIN_CELLS, PURSUER_KEYS, STARTS_MODES
from .shapes import shape_label
from .sweep import SWEEPABLE, apply_sweep, not_sweepable, sweep_points, sweep_value

__all__ = ["validate_scenario"]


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
    if p.shell is not None:
        if s.world.dim != 3:
            raise EvadeError("pursuers.shell: a shell is for 3-D worlds; use pursuers.ring")
        integer(p.shell.count, "pursuers.shell.count", minimum=1)
        number(p.shell.radius, "pursuers.shell.radius", positive=True)
        labels = [f"pursuers.shell member {k}" for k in range(p.shell.count)]
        positions = p.shell.positions(start)
    elif p.ring is not None:
        integer(p.ring.count, "pursuers.ring.count", minimum=1)
        number(p.ring.radius, "pursuers.ring.radius", positive=True)
        number(p.ring.phase, "pursuers.ring.phase")
        labels = [f"pursuers.ring member {k}" for k in range(p.ring.count)]
        positions = p.ring.positions(start)
    elif p.starts is not None:
        starts = sequence(p.starts, "pursuers.starts")
        if not starts:
            raise EvadeError("pursuers.starts: needs at least one pursuer, got []")
        positions = np.array(
            [point(q, f"pursuers.starts[{k}]", dim=s.world.dim) for k, q in enumerate(starts)]
        )
        labels = [f"pursuers.starts[{k}]" for k in range(len(starts))]
    else:
        raise EvadeError(
            "pursuers: no pursuers; give pursuers.starts, pursuers.ring or pursuers.shell"
        )

    s_ = s.sim
    number(s_.dt, "sim.dt", positive=True)
    integer(s_.steps, "sim.steps", minimum=1)
    integer(s_.seed, "sim.seed", minimum=0)

    _where_is(s.world, start, "evader.start")
    for label, q in zip(labels, positions, strict=True):
        _where_is(s.world, q, label)
        d = math.dist(q, start)
        if d <= capture:
            raise EvadeError(
                f"{label}: starts {d:.3g} from the evader, within "
                f"pursuers.capture_radius = {capture:g}"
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
    x0, y0, x1, y1 = s.world.bounds
    if sep >= math.hypot(x1 - x0, y1 - y0):
        raise EvadeError(
            f"starts.min_separation: {sep:g} is more than the room's diagonal "
            f"{math.hypot(x1 - x0, y1 - y0):.3g}"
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
