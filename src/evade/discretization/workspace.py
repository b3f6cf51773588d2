"""The arrays of one discretized system, patched in place box by box, in any dimension."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .stencil import Stencil

__all__ = ["Workspace"]


@dataclass(eq=False)
class Workspace:
    """The arrays of one system in any dimension, patched in place box by box (see
    :mod:`.planar` and :mod:`.spatial`).

    ``measure`` is the free fraction of each cell (area in 2-D, volume in 3-D), ``phi_c``
    the level set at the centres, ``st`` and ``b`` the rows; ``wall`` and ``own_wall`` (3-D
    only, else None) are the wall area per cell now and the walls' own (fixed); ``boxes``
    are the cells that hold a disc's rows now (slices in 2-D, ``(lo, hi)`` blocks in 3-D).
    """

    measure: np.ndarray
    wall: np.ndarray | None
    own_wall: np.ndarray | None
    phi_c: np.ndarray
    st: Stencil
    b: np.ndarray
    boxes: list = dataclasses.field(default_factory=list)

    @property
    def area(self) -> np.ndarray:
        """The free fraction of each cell (2-D name of :attr:`measure`)."""
        return self.measure

    @property
    def diag(self) -> np.ndarray:
        return self.st.diag

    @property
    def active(self) -> np.ndarray:
        return self.st.active

    @property
    def wx(self) -> np.ndarray:
        return self.st.wx

    @property
    def wy(self) -> np.ndarray:
        return self.st.wy

    def copy(self) -> Workspace:
        """A copy of every array (no boxes)."""
        st = Stencil(
            self.st.diag.copy(), tuple(w.copy() for w in self.st.faces), self.st.active.copy()
        )
        return Workspace(
            self.measure.copy(),
            None if self.wall is None else self.wall.copy(),
            None if self.own_wall is None else self.own_wall.copy(),
            self.phi_c.copy(),
            st,
            self.b.copy(),
        )
