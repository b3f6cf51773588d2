"""The harmonic baseline in a 3-D workspace: the name it had before the planar and the
spatial harmonic field became one class.

``HarmonicField(world, cells=n)`` on a 3-D world is a :class:`~evade.HarmonicField` like any
other (V = 1 on the walls, the obstacles and the pursuer balls, V = 0 on a small ball round
the target, each as the stiff Robin limit; the 3-D cut cells of
:mod:`evade.discretization.cutcell3d`). :data:`HarmonicField3D` is an alias.

Examples
--------
>>> from evade import Box, HarmonicField, World
>>> from evade.fields.harmonic3d import HarmonicField3D
>>> isinstance(HarmonicField(World(boundary=Box((0, 0, 0), (4, 4, 4))), cells=8), HarmonicField3D)
True
"""

from __future__ import annotations

from .harmonic import HarmonicField

__all__ = ["HarmonicField3D"]

#: the 3-D harmonic field is the one harmonic field (an alias)
HarmonicField3D = HarmonicField
