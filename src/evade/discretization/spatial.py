"""The spatial (3-D) discretization of the field: the static system, the rebuild and the
block updates (docs/model.md §4), moved from the spatial field.

``grid`` is the field: a :class:`~.grid.Grid` with ``phi_nodes``, ``phi_centres``, the
boundary values ``C q g pursuer_q pursuer_g`` and ``use_numba``.
"""

from __future__ import annotations

import numpy as np

from .cutcell3d import assemble_3d
from .discs import Balls, Discs
from .grid import sample_grid
from .subcell import face_caps, has_caps
from .workspace import Workspace

__all__ = [
    "BALL_MARGIN",
    "CELLS",
    "HARMONIC_CELLS",
    "RESTORES",
    "Block",
    "ball_block",
    "geometry",
    "harmonic",
    "rebuild",
    "static",
    "update",
]

#: the default cells along the longest side of a Poisson and of a harmonic field
CELLS = 32
HARMONIC_CELLS = 48
#: the block updates re-assemble from the walls' level set (no static copy to restore from)
RESTORES = False

Block = tuple[tuple[int, int], tuple[int, int], tuple[int, int]]  # (lo, hi) per array axis

# a ball's block reaches this many cells past its surface: a ball changes no node value
# there that a cut edge (at most √3 cells long) could see, so nothing outside moves
BALL_MARGIN = 2


def geometry(grid) -> None:
    """None: the spatial walls' cut cells are assembled whole (:func:`static`)."""
    return None


def static(grid) -> Workspace:
    """The walls' and obstacles' system (no balls) over the whole grid, the workspace the
    blocks are updated in."""
    st, b, geo = assemble_3d(grid.phi_nodes, grid.phi_centres, grid.h, grid.C, grid.q, grid.g,
                             caps=face_caps(grid))  # fmt: skip
    return Workspace(geo.volume, geo.area, geo.area.copy(), grid.phi_centres.copy(), st, b)


def rebuild(grid, groups: list[Balls]):
    """The whole system assembled at once (what the block updates must reproduce):
    ``(stencil, rhs, volume, phi_c)``."""
    phin, phic = grid.phi_nodes, grid.phi_centres
    caps = face_caps(grid)
    if not groups:
        st, b, geo = assemble_3d(phin, phic, grid.h, grid.C, grid.q, grid.g, caps=caps)
        return st, b, geo.volume, phic.copy()
    balls = groups[0]
    bn = sample_grid(balls.phi, grid.xn, grid.yn, grid.zn)
    bc = sample_grid(balls.phi, grid.xc, grid.yc, grid.zc)
    parts = ((phin, grid.q, grid.g), (bn, grid.pursuer_q, grid.pursuer_g))
    phic = np.maximum(phic, bc)
    st, b, geo = assemble_3d(np.maximum(phin, bn), phic, grid.h, grid.C,
                             grid.q, grid.g, parts=parts, caps=caps)  # fmt: skip
    return st, b, geo.volume, phic


def harmonic(grid, pursuers: Balls | None, target: Balls, Q: float):
    """The harmonic baseline's system (docs/model.md §5): ∇²V = 0 with V = 1 on the walls and
    the pursuers' balls and V = 0 on the target ball, as the stiff Robin limit of ``Q``.
    Returns ``(stencil, rhs, volume, phi_c)``."""
    walls = grid.phi_nodes
    parts = [(walls, Q, Q)]
    phin, phic = walls, grid.phi_centres
    for balls, value in ((pursuers, 1.0), (target, 0.0)):
        if balls is None:
            continue
        bn = grid.sample(balls.phi, "nodes")
        phin = np.maximum(phin, bn)
        phic = np.maximum(phic, grid.sample(balls.phi, "centres"))
        parts.append((bn, Q, Q * value))
    st, rhs, geo = assemble_3d(phin, phic, grid.h, 0.0, Q, Q, parts=parts, caps=face_caps(grid))
    return st, rhs, geo.volume, phic


def ball_block(grid, c: np.ndarray, r: float) -> Block:
    """The cells whose nodes a ball at ``c`` can move, with the margin (clipped)."""
    return grid.ball_block(c, r, BALL_MARGIN)


def update(grid, ws: Workspace, stat, groups: list[Balls]) -> list[tuple[slice, ...]]:
    """Bring the workspace to these balls: re-assemble the blocks around them, now and
    before (which restores the walls' rows where a ball has left). Returns the blocks
    re-assembled (one slice per array axis).

    ``stat`` is not used (the blocks are re-assembled from the walls' φ, not restored).
    """
    balls = groups[0] if groups else None
    new = [] if balls is None else [
        ball_block(grid, c, float(r)) for c, r in zip(balls.centres, balls.radii, strict=True)
    ]  # fmt: skip
    todo = _pair_blocks(ws.boxes, new)
    for block in todo:
        _assemble_block(grid, ws, block, balls, new)
    ws.boxes = new
    return [tuple(slice(lo, hi) for lo, hi in blk) for blk in todo]


def _assemble_block(grid, ws: Workspace, block: Block, balls, ball_blocks) -> None:
    """Re-assemble the cells of ``block`` for the walls and the balls near it: compiled
    (:mod:`~evade.discretization.boxkernel3d`) when the field's ``use_numba``, else
    :func:`~evade.discretization.cutcell3d.assemble_3d` on the block (the reference)."""
    (k0, k1), (j0, j1), (i0, i1) = block
    if k0 >= k1 or j0 >= j1 or i0 >= i1:
        return
    cells = (slice(k0, k1), slice(j0, j1), slice(i0, i1))
    nodes = (slice(k0, k1 + 1), slice(j0, j1 + 1), slice(i0, i1 + 1))
    pn, pc = grid.phi_nodes[nodes], grid.phi_centres[cells]
    near = []  # the balls whose blocks meet this one, as indices
    if balls is not None:
        near = [
            k for k, bb in enumerate(ball_blocks)
            if all(a0 < b1 and b0 < a1 for (a0, a1), (b0, b1) in zip(bb, block, strict=True))
        ]  # fmt: skip
    if grid.use_numba:
        from ..discretization.boxkernel3d import nb_assemble_block3

        st = ws.st
        nb_assemble_block3(
            np.array([k0, k1, j0, j1, i0, i1], dtype=np.int64),
            np.array(balls.centres[near] if near else [], dtype=float).reshape(-1, 3),
            np.array(balls.radii[near] if near else [], dtype=float), np.array(grid.origin),
            grid.h,
            grid.C, grid.q, grid.g, grid.pursuer_q, grid.pursuer_g,
            grid.phi_nodes, grid.phi_centres, ws.own_wall, *face_caps(grid), has_caps(grid),
            st.diag, *st.faces, st.active, ws.b, ws.measure, ws.wall, ws.phi_c,
        )  # fmt: skip
        return
    rim = ((k0 == 0, k1 == grid.nz), (j0 == 0, j1 == grid.ny), (i0 == 0, i1 == grid.nx))
    caps = tuple(
        c[tuple(nodes[a] if b == a else cells[b] for b in range(3))]
        for a, c in enumerate(face_caps(grid))
    )  # the block's faces
    if near:
        mine = Discs(balls.centres[near], balls.radii[near], "pursuers", dim=3)
        bn = sample_grid(mine.phi, grid.xn[i0 : i1 + 1], grid.yn[j0 : j1 + 1],
                          grid.zn[k0 : k1 + 1])  # fmt: skip
        bc = sample_grid(mine.phi, grid.xc[i0:i1], grid.yc[j0:j1], grid.zc[k0:k1])
        phic = np.maximum(pc, bc)
        st, b, geo = assemble_3d(
            np.maximum(pn, bn), phic, grid.h, grid.C, grid.q, grid.g,
            parts=((pn, grid.q, grid.g), (bn, grid.pursuer_q, grid.pursuer_g)),
            rim=rim, areas=(ws.own_wall[cells], None), caps=caps,
        )  # fmt: skip
    else:
        phic = pc
        st, b, geo = assemble_3d(pn, pc, grid.h, grid.C, grid.q, grid.g, rim=rim, caps=caps)
    ws.st.diag[cells] = st.diag
    ws.st.active[cells] = st.active
    ws.b[cells] = b
    ws.measure[cells] = geo.volume
    ws.wall[cells] = geo.area
    ws.phi_c[cells] = phic
    for a in range(3):
        faces = list(cells)
        faces[a] = nodes[a]
        ws.st.faces[a][tuple(faces)] = st.faces[a]


def _pair_blocks(old: list[Block], new: list[Block]) -> list[Block]:
    """The blocks to re-assemble: each ball's block now and before, as one block when the
    two overlap (a ball moves a little per step), else both; blocks are not merged across
    balls (a cluster's bounding block would hold far more cells than the balls' blocks)."""
    if len(old) != len(new):
        return list(old) + list(new)
    out = []
    for a, b in zip(old, new, strict=True):
        if all(a0 <= b1 and b0 <= a1 for (a0, a1), (b0, b1) in zip(a, b, strict=True)):
            out.append(
                tuple((min(a0, b0), max(a1, b1)) for (a0, a1), (b0, b1) in zip(a, b, strict=True))
            )
        else:
            out.extend((a, b))
    return out
