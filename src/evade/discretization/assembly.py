"""The cut-cell finite-volume system of the field (docs/model.md §4): grid, geometry, rows.

A :class:`CutCellGrid` owns the Cartesian grid over a world and the static geometry of its
walls and obstacles (set up once); it cuts moving discs (pursuers, a target) out of it and
assembles the symmetric five-point system of the Robin problem.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..geometry import World
from .cutcell import CutGeometry, corners, interface_length
from .discs import Discs, min_distance
from .grid import MIN_RADIUS_CELLS, Grid, check_radii, check_resolved
from .stencil import Stencil

__all__ = [
    "MIN_RADIUS_CELLS",
    "CutCellGrid",
    "Discs",
    "Workspace",
    "check_radii",
    "check_resolved",
    "min_distance",
]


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


class CutCellGrid(Grid):
    """Grid, static geometry and the moving-disc geometry shared by both fields."""

    def __init__(self, world: World, cells: int):
        if not isinstance(world, World):
            raise EvadeError(f"world: expected an evade.World, got {type(world).__name__}")
        if world.dim != 2:
            raise EvadeError(f"world: this field is planar so far, got a {world.dim}-D world")
        super().__init__(world, cells)
        h = self.h
        self._node_points = self.points("nodes")
        self.phi_nodes = world.signed_distance(self._node_points).reshape(self.ny + 1, self.nx + 1)
        self._centre_points = self.points("centres")
        self.phi_centres = world.signed_distance(self._centre_points).reshape(self.shape)
        self.static = CutGeometry.from_nodes(self.phi_nodes, h)
        if not np.any(self.static.area > 0):
            raise EvadeError("world: the free space is empty on this grid")

    def _check_radius(self, radius, what: str) -> float:
        r = validate.number(radius, what, positive=True)
        return check_resolved(r, self.world.size, self.cells, what)

    def _node_box(self, centre, r: float, margin: int = 1) -> tuple[slice, slice]:
        """Node slices covering the disc plus ``margin`` nodes on every side."""
        return self.node_box(centre, r, margin)

    def geometry(self, groups: list[Discs]):
        """Cut geometry with the discs removed, and each disc group's share of ``ℓ``.

        Returns ``(geo, phi_nodes, shares)`` with ``shares[name]`` the (ny, nx) boundary length
        belonging to that group; the rest of ``geo.ell`` belongs to the walls.
        """
        phi = self.phi_nodes.copy()
        touched = np.zeros(phi.shape, dtype=bool)
        group_phi = []
        for grp in groups:
            gphi = np.full(phi.shape, -np.inf)
            for c, r in zip(grp.centres, grp.radii, strict=True):
                r = float(r)
                sj, si = self._node_box(c, r)
                if sj.start >= sj.stop or si.start >= si.stop:
                    continue
                sub = self._node_points.reshape(self.ny + 1, self.nx + 1, 2)[sj, si]
                d = np.hypot(sub[..., 0] - c[0], sub[..., 1] - c[1])
                gphi[sj, si] = np.maximum(gphi[sj, si], r - d)
                touched[sj, si] = True
            phi = np.maximum(phi, gphi)
            group_phi.append(gphi)
        geo = self.static.copy()
        shares: dict[str, np.ndarray] = {}
        # cells with a touched corner
        tc = touched[:-1, :-1] | touched[1:, :-1] | touched[:-1, 1:] | touched[1:, 1:]
        jj, ii = np.nonzero(tc)
        if len(jj) == 0:
            return geo, phi, {g.name: np.zeros(self.shape) for g in groups}
        geo.update(phi, jj, ii)
        # split ℓ between the walls and each disc group by their own interface lengths
        own = [self.static.ell[jj, ii]]
        for gphi in group_phi:
            P = corners(np.where(np.isfinite(gphi), gphi, -1e300), jj, ii)
            own.append(interface_length(P, self.h))
        total = np.sum(own, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = [np.where(total > 0, o / total, 0.0) for o in own]
        ell = geo.ell[jj, ii]
        for grp, f in zip(groups, frac[1:], strict=True):
            share = np.zeros(self.shape)
            share[jj, ii] = ell * f
            shares[grp.name] = share
        return geo, phi, shares

    def _centre_phi(self, groups: list[Discs]) -> np.ndarray:
        """Level set at the cell centres with the discs removed, shape (ny, nx)."""
        phi = self.phi_centres.copy()
        C = self._centre_points.reshape(self.ny, self.nx, 2)
        for grp in groups:
            for c, r in zip(grp.centres, grp.radii, strict=True):
                sj, si = self._node_box(c, float(r), margin=2)
                sj = slice(sj.start, sj.stop - 1)  # the cells inside the node box
                si = slice(si.start, si.stop - 1)
                sub = C[sj, si]
                # all of the group's discs, as the incremental update does
                phi[sj, si] = np.maximum(phi[sj, si], grp.phi_grid(sub[..., 0], sub[..., 1]))
        return phi

    def _robin_lengths(self, ell: np.ndarray, q: float, phi_c: np.ndarray) -> np.ndarray:
        """Boundary lengths corrected for the centre's offset from the wall.

        The Robin term wants V on the wall, but the unknown sits at the cell centre, a
        distance d = −φ(centre) inside. With V_Γ ≈ V_c + d ∂V/∂n and ∂V/∂n = g − qV_Γ the
        wall flux is ℓ (g − q V_c) / (1 + q d): the same symmetric system with ℓ scaled,
        second-order accurate instead of first. d is floored so that 1 + q d ≥ 1/2, which
        keeps the matrix positive definite when a centre lies outside the free region.
        """
        d = np.maximum(-phi_c, -0.5 / q)
        return ell / (1.0 + q * d)

    def _assemble(self, geo: CutGeometry, robin: np.ndarray, source: np.ndarray):
        """Stencil of ``Σ α (V_c − V_f) + robin·V_c`` and its right-hand side (ny, nx).

        Cells with no free area get identity rows (V = 0 there, never used).
        """
        active = geo.area > 0.0
        diag = np.where(active, geo.face_sum() + robin, 1.0)
        rhs = np.where(active, source, 0.0)
        return Stencil.planar(diag, geo.ax, geo.ay, active.astype(np.uint8)), rhs
