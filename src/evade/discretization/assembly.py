"""The cut-cell finite-volume system of the field (docs/model.md §4): grid, geometry, rows.

A :class:`CutCellGrid` owns the Cartesian grid over a world and the static geometry of its
walls and obstacles (set up once); it cuts moving discs (pursuers, a target) out of it and
assembles the symmetric five-point system of the Robin problem.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..geometry import World
from .cutcell import CutGeometry, corners, interface_length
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

# a disc must be at least this many cells in radius to be resolved by the grid
MIN_RADIUS_CELLS = 1.5


def check_resolved(radius: float, size: float, cells: int, what: str = "pursuers.radius"):
    """``radius`` if a grid of ``cells`` cells along ``size`` resolves it (at least
    :data:`MIN_RADIUS_CELLS` cells), else an :class:`~evade.EvadeError` naming ``what``.

    The one check of the grid against the discs: scenario validation and every field use it.

    Examples
    --------
    >>> check_resolved(0.3, 10.0, 50)
    0.3
    """
    h = size / cells
    if radius < MIN_RADIUS_CELLS * h * (1 - 1e-12):
        need = math.ceil(MIN_RADIUS_CELLS * size / radius)
        raise EvadeError(
            f"{what}: {radius:g} is too small for the field grid (h = world size {size:g} / "
            f"field.cells {cells} = {h:.3g}; need radius >= {MIN_RADIUS_CELLS:g}·h = "
            f"{MIN_RADIUS_CELLS * h:.3g}); use field.cells >= {need} or a larger radius"
        )
    return radius


def check_radii(radii, size: float, cells: int, what: str = "pursuers.radius") -> np.ndarray:
    """:func:`check_resolved` for an array of radii, one disc each: a copy of ``radii`` if
    every one is finite and resolved, else the :class:`~evade.EvadeError` of the first
    bad one, named ``what[k]``. One array test per call (the solver's hot path); the
    per-radius checks run only to name a bad one.
    """
    r = np.array(radii, dtype=float)
    if np.all(np.isfinite(r)) and np.all(r >= MIN_RADIUS_CELLS * (size / cells) * (1 - 1e-12)):
        return r
    for k, v in enumerate(r):
        name = f"{what}[{k}]"
        check_resolved(validate.number(float(v), name, positive=True), size, cells, name)
    return r


class Discs:
    """Moving discs of one boundary kind: centres (k, 2) and a radius, common or one per disc.

    ``radius`` is a number (every disc that size, as before per-disc radii existed) or an
    array of k radii. :attr:`radius` is then the largest, :attr:`radii` always the k radii
    and :attr:`uniform` says whether they are one common value.
    """

    def __init__(self, centres, radius, name: str):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        r = np.asarray(radius, dtype=float)
        self.uniform = r.ndim == 0
        if self.uniform:
            self.radius = float(r)
            self.radii = np.full(len(self.centres), self.radius)
        else:
            self.radii = r.reshape(-1).copy()
            if len(self.radii) != len(self.centres):
                raise EvadeError(f"{name}: {len(self.radii)} radii for {len(self.centres)} discs")
            self.radius = float(self.radii.max()) if len(self.radii) else 0.0
        self.name = name

    def phi(self, P: np.ndarray) -> np.ndarray:
        """Level set of the discs' outside: positive inside a disc, shape (n,)."""
        if len(self.centres) == 0:
            return np.full(len(P), -np.inf)
        d = np.hypot(
            P[:, None, 0] - self.centres[None, :, 0], P[:, None, 1] - self.centres[None, :, 1]
        )
        if self.uniform:
            return self.radius - d.min(axis=1)
        return (self.radii[None, :] - d).max(axis=1)

    def phi_grid(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """The same level set on coordinate arrays ``X``, ``Y`` (any shape, the result's)."""
        if self.uniform:
            return self.radius - min_distance(X, Y, self.centres)
        out = np.full(X.shape, -np.inf)
        for (cx, cy), r in zip(self.centres, self.radii, strict=True):
            out = np.maximum(out, r - np.hypot(X - cx, Y - cy))
        return out


@dataclass
class Workspace:
    """The arrays of one system, patched in place box by box (see ``PoissonField._system``)."""

    area: np.ndarray
    phi_c: np.ndarray
    diag: np.ndarray
    b: np.ndarray
    active: np.ndarray
    wx: np.ndarray
    wy: np.ndarray
    boxes: list = dataclasses.field(default_factory=list)

    def copy(self) -> Workspace:
        return Workspace(
            *(a.copy() for a in (self.area, self.phi_c, self.diag, self.b, self.active)),
            self.wx.copy(),
            self.wy.copy(),
        )


def min_distance(X: np.ndarray, Y: np.ndarray, centres: np.ndarray) -> np.ndarray:
    d = np.full(X.shape, np.inf)
    for cx, cy in centres:
        d = np.minimum(d, np.hypot(X - cx, Y - cy))
    return d


class CutCellGrid:
    """Grid, static geometry and the moving-disc geometry shared by both fields."""

    def __init__(self, world: World, cells: int):
        if not isinstance(world, World):
            raise EvadeError(f"world: expected an evade.World, got {type(world).__name__}")
        if world.dim != 2:
            raise EvadeError(f"world: this field is planar so far, got a {world.dim}-D world")
        cells = validate.integer(cells, "field.cells", minimum=4)
        self.world = world
        self.cells = int(cells)
        x0, y0, x1, y1 = world.bounds
        h = max(x1 - x0, y1 - y0) / self.cells
        self.h = h
        self.nx = max(1, math.ceil((x1 - x0) / h - 1e-9))
        self.ny = max(1, math.ceil((y1 - y0) / h - 1e-9))
        self.origin = (x0, y0)
        self.xn = x0 + h * np.arange(self.nx + 1)
        self.yn = y0 + h * np.arange(self.ny + 1)
        self.xc = x0 + h * (np.arange(self.nx) + 0.5)
        self.yc = y0 + h * (np.arange(self.ny) + 0.5)
        XN, YN = np.meshgrid(self.xn, self.yn)
        self._node_points = np.column_stack([XN.ravel(), YN.ravel()])
        self.phi_nodes = world.signed_distance(self._node_points).reshape(XN.shape)
        XC, YC = np.meshgrid(self.xc, self.yc)
        self._centre_points = np.column_stack([XC.ravel(), YC.ravel()])
        self.phi_centres = world.signed_distance(self._centre_points).reshape(XC.shape)
        self.static = CutGeometry.from_nodes(self.phi_nodes, h)
        if not np.any(self.static.area > 0):
            raise EvadeError("world: the free space is empty on this grid")

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): cells along y and x."""
        return (self.ny, self.nx)

    def _check_radius(self, radius, what: str) -> float:
        r = validate.number(radius, what, positive=True)
        return check_resolved(r, self.world.size, self.cells, what)

    def _node_box(self, centre, r: float, margin: int = 1) -> tuple[slice, slice]:
        """Node slices covering the disc plus ``margin`` nodes on every side."""
        x0, y0 = self.origin
        h = self.h
        i0 = max(0, math.floor((centre[0] - r - x0) / h) - margin)
        i1 = min(self.nx, math.ceil((centre[0] + r - x0) / h) + margin)
        j0 = max(0, math.floor((centre[1] - r - y0) / h) - margin)
        j1 = min(self.ny, math.ceil((centre[1] + r - y0) / h) + margin)
        return slice(j0, j1 + 1), slice(i0, i1 + 1)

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
