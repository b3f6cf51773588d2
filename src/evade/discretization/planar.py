"""The planar (2-D) discretization of the field: the static system, the rebuild and the box
updates (docs/model.md §4), moved from the planar field.

``grid`` is the field: a :class:`~.assembly.CutCellGrid` carrying the boundary values
``C q g pursuer_q pursuer_g`` and ``use_numba``.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import EvadeError
from .cutcell import CutGeometry, corners, edge_fraction, interface_length, polygon_measures
from .discs import Discs
from .subcell import face_caps
from .workspace import Workspace

__all__ = [
    "CELLS",
    "HARMONIC_CELLS",
    "RESTORES",
    "Boxes",
    "box_cells",
    "geometry",
    "harmonic",
    "rebuild",
    "static",
    "update",
]

#: the default cells along the longest side of a Poisson and of a harmonic field
CELLS = 128
HARMONIC_CELLS = 128
#: the box updates put the static values back (so a field keeps a pristine static copy)
RESTORES = True


def geometry(grid) -> CutGeometry:
    """The walls' and obstacles' cut geometry (marching squares at the nodes), set up once."""
    # the faces a wall thinner than a cell cuts off stay shut (docs/model.md §4)
    geo = CutGeometry.from_nodes(grid.phi_nodes, grid.h, caps=face_caps(grid))
    if not np.any(geo.area > 0):
        raise EvadeError("world: the free space is empty on this grid")
    return geo


def static(grid) -> Workspace:
    """The walls' and obstacles' system (no discs), the workspace the boxes are restored from."""
    st, b, area, phi_c = rebuild(grid, [])
    return Workspace(area, None, None, phi_c, st, b)


def rebuild(grid, groups: list[Discs]):
    """The system rebuilt from scratch over the whole grid (the incremental path's check).

    ``grid`` is the field (a :class:`~evade.discretization.assembly.CutCellGrid` with the
    boundary values ``C q g pursuer_q pursuer_g``); returns ``(stencil, rhs, area, phi_c)``.
    """
    geo, _, shares = grid.geometry(groups)
    phi_c = grid._centre_phi(groups)
    ell_p = shares.get("pursuers", np.zeros(grid.shape))
    ell_w = grid._robin_lengths(geo.ell - ell_p, grid.q, phi_c)
    ell_p = grid._robin_lengths(ell_p, grid.pursuer_q, phi_c)
    robin = grid.q * ell_w + grid.pursuer_q * ell_p
    source = grid.C * geo.area + grid.g * ell_w + grid.pursuer_g * ell_p
    st, b = grid._assemble(geo, robin, source)
    return st, b, geo.area, phi_c


def harmonic(grid, pursuers: Discs | None, target: Discs, Q: float):
    """The harmonic baseline's system (docs/model.md §5): ∇²V = 0 with V = 1 on the walls and
    the pursuers' discs and V = 0 on the target disc, as the stiff Robin limit of ``Q``.
    Returns ``(stencil, rhs, area, phi_c)``."""
    groups = ([] if pursuers is None else [pursuers]) + [target]
    geo, _, shares = grid.geometry(groups)
    phi_c = grid._centre_phi(groups)
    ell = grid._robin_lengths(geo.ell, Q, phi_c)
    ell_t = grid._robin_lengths(shares[target.name], Q, phi_c)
    st, b = grid._assemble(geo, Q * ell, Q * (ell - ell_t))
    return st, b, geo.area, phi_c


def update(grid, ws: Workspace, stat: Workspace, groups: list[Discs]) -> list[tuple[slice, ...]]:
    """The workspace ``ws`` updated in place for these discs: the boxes of the last call put
    back to the static values (``stat``) and the discs' boxes recomputed (``ws.boxes``).
    Returns the cell boxes that changed (those of the last call, then the new ones).

    Walls and obstacles were set up once; only the cells in boxes around the discs of the
    last call and of this one change.
    """
    old = ws.boxes
    _update(grid, ws, stat, groups)
    return old + ws.boxes


def _update(grid, ws: Workspace, stat: Workspace, groups: list[Discs]) -> None:
    if grid.use_numba:
        _update_compiled(grid, ws, stat, groups)
    else:
        for cj, ci in ws.boxes:
            for name in ("area", "phi_c", "diag", "b", "active"):
                getattr(ws, name)[cj, ci] = getattr(stat, name)[cj, ci]
            fx = slice(ci.start, ci.stop + 1)
            fy = slice(cj.start, cj.stop + 1)
            ws.wx[cj, fx] = stat.wx[cj, fx]
            ws.wy[fy, ci] = stat.wy[fy, ci]
        ws.boxes = []
        if groups:
            grp = groups[0]
            for c, r in zip(grp.centres, grp.radii, strict=True):
                _update_box(grid, ws, grp, c, float(r))


def _update_compiled(grid, ws: Workspace, stat: Workspace, groups: list[Discs]) -> None:
    """The workspace's boxes restored and the discs' boxes recomputed, in a few compiled
    calls (:mod:`~evade.discretization.boxkernel`); the same as the NumPy path."""
    from .boxkernel import disc_node_boxes, restore_boxes, update_boxes

    if ws.boxes:
        restore_boxes(
            box_cells(ws.boxes), stat.area, stat.phi_c, stat.diag, stat.b, stat.active, stat.wx,
            stat.wy, ws.area, ws.phi_c, ws.diag, ws.b, ws.active, ws.wx, ws.wy,
        )  # fmt: skip
    ws.boxes = []
    if not groups:
        return
    grp = groups[0]
    nodes = np.empty((len(grp.centres), 4), dtype=np.int64)
    k = disc_node_boxes(grp.centres, grp.radii, grid.origin[0], grid.origin[1], grid.h,
                        grid.nx, grid.ny, 2, nodes)  # fmt: skip
    if k:
        nodes = nodes[:k]
        # the boxes, with their cells kept for the next restore and warm start (the node
        # boxes less their last node)
        ws.boxes = Boxes(
            [(slice(j0, j1 - 1), slice(i0, i1 - 1)) for j0, j1, i0, i1 in nodes.tolist()],
            nodes - np.array([0, 1, 0, 1]),
        )
        update_boxes(
            nodes, grid.phi_nodes, grid.phi_centres, grid.static.ell,
            *_caps(grid), grid.origin[0], grid.origin[1], grid.h, grp.centres, grp.radii, grid.q,
            grid.pursuer_q, grid.C, grid.g, grid.pursuer_g, ws.area, ws.phi_c, ws.wx, ws.wy,
            ws.active, ws.diag, ws.b,
        )  # fmt: skip


class Boxes(list):
    """A list of cell boxes (slice pairs) that carries them as an int array of
    ``(j0, j1, i0, i1)`` rows too (``cells``), made where they were found; a copy made with
    ``list(...)`` is a plain list again."""

    def __init__(self, boxes, cells: np.ndarray):
        super().__init__(boxes)
        self.cells = cells


def box_cells(boxes: list) -> np.ndarray:
    """The cell boxes as an int array of ``(j0, j1, i0, i1)`` rows: the one a
    :class:`Boxes` carries, else made from the slices."""
    if isinstance(boxes, Boxes):
        return boxes.cells
    return np.array([(cj.start, cj.stop, ci.start, ci.stop) for cj, ci in boxes])


def _caps(grid) -> tuple[np.ndarray, np.ndarray]:
    """The static face caps ``(cap_x, cap_y)`` for the compiled kernels (ones if none)."""
    caps = grid.static.caps
    if caps is None:
        caps = getattr(grid, "_unit_caps", None)
        if caps is None:
            caps = grid._unit_caps = (np.ones(grid.static.ay.shape), np.ones(grid.static.ax.shape))
    return caps[1], caps[0]


def _update_box(grid, ws: Workspace, grp: Discs, centre, radius: float) -> None:
    """The cells in the box round the disc at ``centre`` (of radius ``radius``)
    recomputed with every disc of ``grp`` counted (NumPy: the reference; with Numba every
    box is done by :func:`_update_compiled` instead)."""
    nj, ni = grid.node_box(centre, radius, margin=2)
    cj = slice(nj.start, nj.stop - 1)
    ci = slice(ni.start, ni.stop - 1)
    if cj.start >= cj.stop or ci.start >= ci.stop:
        return
    h = grid.h
    # every disc counts inside the box, so overlapping boxes agree
    X, Y = np.meshgrid(grid.xn[ni], grid.yn[nj])
    dphi = grp.phi_grid(X, Y)
    phi = np.maximum(grid.phi_nodes[nj, ni], dphi)
    m, n = phi.shape[0] - 1, phi.shape[1] - 1
    jj, ii = np.divmod(np.arange(m * n), n)
    area, perim = polygon_measures(corners(phi, jj, ii), h)
    ax = edge_fraction(phi[:-1, :], phi[1:, :])
    ay = edge_fraction(phi[:, :-1], phi[:, 1:])
    if grid.static.caps is not None:  # a disc never reopens a face a thin wall shut
        ay = np.minimum(ay, grid.static.caps[0][nj, ci])
        ax = np.minimum(ax, grid.static.caps[1][cj, ni])
    if ni.start == 0:
        ax[:, 0] = 0.0
    if ni.stop == grid.nx + 1:
        ax[:, -1] = 0.0
    if nj.start == 0:
        ay[0, :] = 0.0
    if nj.stop == grid.ny + 1:
        ay[-1, :] = 0.0
    area = area.reshape(m, n)
    fsum = ax[:, :-1] + ax[:, 1:] + ay[:-1, :] + ay[1:, :]
    ell = np.maximum(perim.reshape(m, n) - h * fsum, 0.0)
    # split ℓ between walls and discs by their own interface lengths
    own_w = grid.static.ell[cj, ci]
    own_d = interface_length(corners(dphi, jj, ii), h).reshape(m, n)
    tot = own_w + own_d
    with np.errstate(divide="ignore", invalid="ignore"):
        fd = np.where(tot > 0, own_d / tot, 0.0)
    XC, YC = np.meshgrid(grid.xc[ci], grid.yc[cj])
    phi_c = np.maximum(grid.phi_centres[cj, ci], grp.phi_grid(XC, YC))
    ell_p = grid._robin_lengths(ell * fd, grid.pursuer_q, phi_c)
    ell_w = grid._robin_lengths(ell * (1.0 - fd), grid.q, phi_c)
    active = area > 0.0
    ws.area[cj, ci] = area
    ws.phi_c[cj, ci] = phi_c
    ws.wx[cj, ni] = ax
    ws.wy[nj, ci] = ay
    ws.active[cj, ci] = active
    ws.diag[cj, ci] = np.where(active, fsum + grid.q * ell_w + grid.pursuer_q * ell_p, 1.0)
    src = grid.C * area + grid.g * ell_w + grid.pursuer_g * ell_p
    ws.b[cj, ci] = np.where(active, src, 0.0)
    ws.boxes.append((cj, ci))
