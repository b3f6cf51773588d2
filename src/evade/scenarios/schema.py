"""The layout of a scenario file: its sections and the keys each takes.

The file format mirrors the dataclasses of :mod:`evade.sim.config` (and
:class:`~evade.FieldConfig`)::

    name = "ring-of-eight"
    description = "..."
    [world]
    boundary = { rectangle = [[0, 0], [10, 10]] }  # or circle = {..}, polygon = [..]
    # or map = "depot.yaml": a ROS map_server / nav2 map, relative to the scenario file
    obstacles = [{ circle = { center = [3, 3], radius = 1 } }, { rectangle = [[6, 1], [7, 4]] }]
    [field]
    cells = 128          # C, q, g, and the optional pursuer_q, pursuer_g
    [evader]
    policy = "poisson"   # start, speed; any other key is an option of the policy
    [pursuers]
    policy = "surround-block"
    ring = { count = 8, radius = 2.0 }   # or starts = [[2, 2], [8, 8]]
    [sim]
    dt = 0.05            # steps, seed
    [starts]             # optional: how a tournament draws the starts from its seed
    mode = "uniform"     # or "ring" (pursuers.ring with a random phase)
    min_separation = 2.0 # uniform: least evader-pursuer distance; clearance, count optional
    [sweep]              # optional: a tournament runs every combination of these values
    "pursuers.count" = [2, 4, 8]
    "pursuers.speed" = [0.8, 1.0]

Missing sections and keys take the dataclass defaults.

Besides the type and sign of every value, the magnitudes are bounded (docs/bounds.md): the
constants below, checked by :func:`~evade.validate_scenario`.
"""

from __future__ import annotations

__all__ = [
    "BYTES_PER_CELL",
    "BYTES_PER_STEP",
    "BYTES_PER_STEP_COORDINATE",
    "EVADER_KEYS",
    "FIELD_KEYS",
    "MAX_PURSUERS",
    "MAX_ROOM_OFFSET",
    "MAX_WALL_VALUE",
    "MIN_CELLS",
    "MIN_FEATURE",
    "MIN_ROOM",
    "MIN_STEP",
    "MIN_WALL_ABSORPTION",
    "PURSUER_KEYS",
    "RING_KEYS",
    "SHAPE_KINDS",
    "SHELL_KEYS",
    "SIM_KEYS",
    "STARTS_KEYS",
    "STARTS_MODES",
    "TOP_KEYS",
    "WORLD_KEYS",
]

#: Fewest grid cells along the room's longer side.
MIN_CELLS = 4

# -- the bounds on magnitudes (docs/bounds.md) ------------------------------------------------

#: The least room size (``world.size``, the longer side of its bounding box).
MIN_ROOM = 1e-6
#: The room lies within this many room sizes of the origin (a move must change a coordinate).
MAX_ROOM_OFFSET = 1e6
#: The thinnest obstacle (or room, or map pixel) over the room size: moves are checked for walls
#: at about half that spacing.
MIN_FEATURE = 1e-5
#: The shortest step (``speed × sim.dt`` of an agent that moves) over the room size; the longest
#: is the room size itself.
MIN_STEP = 1e-9
#: ``q · world.size`` must be at least this times ``field.cells²``: with less absorbing walls
#: the discrete system is too near singular for the solver's tolerance in double precision
#: (its condition grows as ``cells² / (q · size)``).
MIN_WALL_ABSORPTION = 1e-7
#: The wall value ``g / q`` may be at most this times ``C · world.size²`` (the source's scale of
#: V): beyond it V's variation, and ∇V with it, is lost in round-off next to the constant.
MAX_WALL_VALUE = 1e5
#: The most pursuers of a team (``pursuers.ring.count``, ``shell.count``, ``starts``,
#: ``[starts] count``): the team policies cost at least the square of the team's size a step
#: (the Voronoi partition of 1000 pursuers takes about a second a step).
MAX_PURSUERS = 1000
#: Estimated bytes per cell of the field grid (the system, its multigrid hierarchy, the
#: solution and the evader's cell graph: about 400 measured in 2-D, 260 in 3-D).
BYTES_PER_CELL = 512
#: Estimated bytes per step of a run's record, and per step and coordinate of every agent and
#: of N (the engine keeps a few small arrays a step, then one array of each).
BYTES_PER_STEP = 512
BYTES_PER_STEP_COORDINATE = 16

#: The top-level keys (and sections) of a scenario file.
TOP_KEYS = (
    "name",
    "description",
    "world",
    "field",
    "evader",
    "pursuers",
    "sim",
    "starts",
    "sweep",
)
WORLD_KEYS = ("boundary", "obstacles", "map")
FIELD_KEYS = ("cells", "C", "q", "g", "pursuer_q", "pursuer_g")
#: The keys of ``[evader]`` that are not options of its policy.
EVADER_KEYS = ("policy", "start", "speed")
#: The keys of ``[pursuers]`` that are not options of its policy.
PURSUER_KEYS = ("policy", "starts", "ring", "shell", "speed", "radius", "capture_radius")
RING_KEYS = ("count", "radius", "phase")
SHELL_KEYS = ("count", "radius", "rotation")
SIM_KEYS = ("dt", "steps", "seed")
#: The one key of a shape table.
SHAPE_KINDS = ("circle", "rectangle", "polygon", "box", "sphere", "cylinder")
STARTS_KEYS = ("mode", "min_separation", "clearance", "count")
STARTS_MODES = ("ring", "uniform")
