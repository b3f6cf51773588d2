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
"""

from __future__ import annotations

__all__ = [
    "EVADER_KEYS",
    "FIELD_KEYS",
    "MIN_CELLS",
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
