"""The cut-cell finite-volume system of the field (docs/model.md §4): grid, geometry, rows.

A :class:`CutCellGrid` owns the Cartesian grid over a world and the static geometry of its
walls and obstacles (set up once); it cuts moving discs (pursuers, a target) out of it and
assembles the symmetric five-point system of the Robin problem.
"""

from __future__ import annotations

import functools

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..geometry import World
from .cutcell import CutGeometry, corners, interface_length
from .discs import Discs, min_distance
from .grid import MIN_RADIUS_CELLS, Grid, check_radii, check_resolved
from .stencil import Stencil
from .workspace import Workspace

__all__ = [
    "MIN_RADIUS_CELLS",
    "CutCellGrid",
    "Discs",
    "Workspace",
    "check_radii",
    "check_resolved",
    "min_distance",
]


class CutCellGrid(Grid):
    """Grid, static geometry and the moving-disc geometry shared by the fields, in 2-D or 3-D.

    The walls' level set is sampled at the nodes (:attr:`phi_nodes`) and the centres
    (:attr:`phi_centres`) in both dimensions; :attr:`static` is the planar walls' cut
    geometry (:class:`~.cutcell.CutGeometry`; None in 3-D, whose cut cells are assembled
    whole by :func:`~.cutcell3d.assemble_3d`). The disc geometry below (``geometry``,
    ``_centre_phi``, ``_assemble``) is the planar one.
    """

    def __init__(self, world: World, cells: int):
        if not isinstance(world, World):
            raise EvadeError(f"world: expected an evade.World, got {type(world).__name__}")
        super().__init__(world, cells)
        self.dim = world.dim
        self.phi_nodes = self.sample(world.signed_distance, "nodes")
        self.phi_centres = self.sample(world.signed_distance, "centres")
        from .dims import field_dimension  # (the dimensions' modules import this one)

        #: the discretization of this dimension (:mod:`.planar` or :mod:`.spatial`)
        self._dim = field_dimension(self.dim)
        self.static = self._dim.geometry(self)

    @functools.cached_property
    def _node_points(self) -> np.ndarray:
        return self.points("nodes")

    @functools.cached_property
    def _centre_points(self) -> np.ndarray:
        return self.points("centres")

    def _check_radius(self, radius, what: str) -> float:
        r = validate.number(radius, what, positive=True)
        return check_resolved(r, self.world.size, self.cells, what)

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
                sj, si = self.node_box(c, r)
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
                sj, si = self.node_box(c, float(r), margin=2)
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
