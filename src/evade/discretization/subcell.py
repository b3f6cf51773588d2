"""Faces that a wall thinner than a cell cuts off (docs/model.md §4, "Walls thinner than a
cell"), found once per grid on a finer lattice of the exact level set.

The cut-cell measures see the walls only through the level set at the grid's nodes, so an
obstacle that lies strictly between two node lines (a 10 cm wall on a 16 cm grid, a
two-pixel wall of a map) is invisible: the cells on its two sides would be joined. Here
every cell that the world's boundary can meet (``|φ(centre)| < h·√d/2``, φ being a distance)
is sampled on a sub-lattice of ``S`` steps per cell, finer than the thinnest wall, and its
free sub-nodes (``φ < 0``) are labelled by axis connectivity inside the cell. The cell's
unknown stands for one piece of it, the **representative**: the piece of the sub-node
nearest the centre when that is free, else the largest. A face stays as the node model has
it when some sub-node on it is free and in the representative piece of both cells that
share it; else it is **capped** (closed, cap 0). Every other face has cap 1, so that the
system of a world without such walls does not change by a bit (``min(α, 1.0) == α``).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import ndimage

from .cutcell import edge_fraction
from .cutcell3d import _face_apertures

__all__ = ["MAX_STEPS", "face_caps", "has_caps", "sub_steps"]

#: the most sub-steps per cell side, per dimension (the lattice's cost is S^d per cell)
MAX_STEPS = {2: 16, 3: 8}

_CHUNK = 1 << 18  # points per call of the level set


def sub_steps(world, h: float) -> int:
    """Sub-steps per cell side: the fewest that make the sub-spacing ``h/S`` shorter than
    the thinnest wall (twice the smallest inradius, or one map pixel), at least 2 and at
    most :data:`MAX_STEPS` (a warning says when that is not fine enough)."""
    d = world.dim
    sizes = [2.0 * o.inradius for o in (world.boundary, *world.obstacles)]
    if world.grid is not None:
        sizes.append(world.grid.resolution)
    w = min(sizes)
    need = math.floor(h / w) + 1 if w > 0 else MAX_STEPS[d]
    steps = min(max(need, 2), MAX_STEPS[d])
    if steps < need:
        warnings.warn(
            f"field.cells: walls thinner than {h / steps:.3g} (the sub-cell lattice's spacing "
            f"at {steps} steps per cell) may still join the cells on their two sides",
            stacklevel=3,
        )
    return steps


def face_caps(grid) -> tuple[np.ndarray, ...]:
    """The static caps of the faces of ``grid`` (a :class:`~.grid.Grid` with ``world``,
    ``phi_nodes`` and ``phi_centres``): one array per array axis, shaped like that axis's
    faces (``(wy, wx)`` in 2-D, ``(fz, fy, fx)`` in 3-D), 0.0 where a wall inside a cell
    cuts the face off (the node model has it open), else 1.0. Computed once and kept on
    ``grid``.

    Examples
    --------
    >>> from evade import Rectangle, World
    >>> from evade.discretization.assembly import CutCellGrid
    >>> room = World(boundary=Rectangle((0, 0), (10, 10)),
    ...              obstacles=[Rectangle((5.02, 0), (5.12, 10))])
    >>> caps = face_caps(CutCellGrid(room, cells=64))
    >>> int((caps[1] == 0).sum()), int((caps[0] == 0).sum())  # x-faces, y-faces
    (64, 0)
    """
    caps = getattr(grid, "_face_caps", None)
    if caps is None:
        caps = _compute(grid)
        grid._face_caps = caps
    return caps


def has_caps(grid) -> bool:
    """Whether any face of ``grid`` is shut by a wall thinner than a cell (a cap below 1)."""
    got = getattr(grid, "_has_caps", None)
    if got is None:
        got = grid._has_caps = bool(any(np.any(c < 1.0) for c in face_caps(grid)))
    return got


def _plane_apertures(phi: np.ndarray, axis: int) -> np.ndarray:
    if axis == 1:  # x-faces: the vertical edges
        return edge_fraction(phi[:-1, :], phi[1:, :])
    return edge_fraction(phi[:, :-1], phi[:, 1:])


# the node model's face apertures per dimension (marching squares' edges, Kuhn's faces)
_APERTURES = {2: _plane_apertures, 3: _face_apertures}


def _node_open(phi: np.ndarray, axis: int) -> np.ndarray:
    """Whether the node model opens each face across ``axis`` (its aperture > 0)."""
    return _APERTURES[phi.ndim](phi, axis) > 0.0


def _compute(grid) -> tuple[np.ndarray, ...]:
    world, h = grid.world, float(grid.h)
    phi_n = np.asarray(grid.phi_nodes)
    d = phi_n.ndim
    shape = tuple(n - 1 for n in phi_n.shape)
    caps = []
    for a in range(d):
        fs = list(shape)
        fs[a] += 1
        caps.append(np.ones(fs))
    flagged = np.argwhere(np.abs(np.asarray(grid.phi_centres)) < 0.5 * h * math.sqrt(d))
    if len(flagged) == 0:
        return tuple(caps)
    S = sub_steps(world, h)
    inR = _representative(world, grid, flagged, S, d)
    m = len(flagged)
    pos = np.full(shape, -1, dtype=np.int64)
    pos[tuple(flagged.T)] = np.arange(m)
    for a in range(d):
        fshape = caps[a].shape
        lo = inR.take(0, axis=1 + a).reshape(m, -1)
        hi = inR.take(S, axis=1 + a).reshape(m, -1)
        up = flagged.copy()
        up[:, a] += 1
        keys = np.concatenate(
            [np.ravel_multi_index(flagged.T, fshape), np.ravel_multi_index(up.T, fshape)]
        )
        masks = np.concatenate([lo, hi])
        order = np.argsort(keys, kind="stable")
        uniq, start = np.unique(keys[order], return_index=True)
        # a face between two sampled cells: free in both representatives; between a sampled
        # cell and a whole free one: free in the sampled one's
        joined = np.logical_and.reduceat(masks[order], start, axis=0).any(axis=1)
        shut = uniq[~joined]
        shut = shut[_node_open(phi_n, a).reshape(-1)[shut]]
        faces = np.stack(np.unravel_index(shut, fshape), axis=1)
        inner = (faces[:, a] > 0) & (faces[:, a] < fshape[a] - 1)
        faces, shut = faces[inner], shut[inner]
        if len(shut):
            near = _joined_nearby(world, grid, faces, a, S, lambda c: _rep(c, pos, inR, grid, S))
            caps[a].reshape(-1)[shut[~near]] = 0.0
    return tuple(caps)


def _rep(cell, pos, inR, grid, S) -> np.ndarray:
    """The representative sub-nodes of ``cell`` (all or none for a cell not sampled)."""
    k = pos[tuple(cell)]
    if k >= 0:
        return inR[k]
    free = grid.phi_centres[tuple(cell)] < 0.0
    return np.full((S + 1,) * len(cell), bool(free))


def _joined_nearby(world, grid, faces, axis: int, S: int, rep) -> np.ndarray:
    """For each face (array index, across ``axis``) whose two cells' representatives do not
    meet on it, whether the two representatives are joined in the free space of the cells
    round them (one cell further on every side): the tip of a sharp corner splits a cell
    but not the space round it, and such a face stays as the node model has it; a wall
    across the whole patch shuts it."""
    d = len(grid.shape)
    h = float(grid.h)
    dims = [3 * S + 1] * d
    dims[axis] = 4 * S + 1
    org = np.array(grid.origin, dtype=float)[::-1]
    top = org + h * np.array(grid.shape, dtype=float)
    axes = [np.arange(n) / S for n in dims]
    offs = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    e = np.zeros(d, dtype=np.int64)
    e[axis] = 1
    structure = np.zeros((3,) * (d + 1), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(d, 1)  # no link from patch to patch
    here = (slice(None), *(slice(S, 2 * S + 1) for _ in range(d)))
    there = list(here)
    there[1 + axis] = slice(2 * S, 3 * S + 1)
    out = np.zeros(len(faces), dtype=bool)
    step = max(1, _CHUNK // len(offs))
    for f0 in range(0, len(faces), step):
        fs = faces[f0 : f0 + step]
        lo = fs - e  # the lower cells; the upper ones are the faces' own indices
        P = (org + h * ((lo - 1)[:, None, :] + offs[None, :, :])).reshape(-1, d)
        inside = np.all((P >= org - 1e-12 * h) & (P <= top + 1e-12 * h), axis=1)
        free = (world.signed_distance(P[:, ::-1]) < 0.0) & inside
        labels, _ = ndimage.label(free.reshape((len(fs), *dims)), structure)
        mine = np.stack([rep(c) for c in lo])
        theirs = np.stack([rep(c) for c in fs])
        a = np.where(mine, labels[here], 0).reshape(len(fs), -1)
        b = np.where(theirs, labels[tuple(there)], 0).reshape(len(fs), -1)
        for k in range(len(fs)):
            u, v = a[k], b[k]
            out[f0 + k] = bool(np.intersect1d(u[u > 0], v[v > 0]).size)
    return out


def _representative(world, grid, cells: np.ndarray, S: int, d: int) -> np.ndarray:
    """For each cell of ``cells`` (m, d) (array order), a boolean (S+1)^d lattice: the free
    sub-nodes of the cell's representative piece."""
    h = float(grid.h)
    org = np.array(grid.origin, dtype=float)[::-1]  # array order
    t = np.arange(S + 1) / S
    offs = np.stack(np.meshgrid(*([t] * d), indexing="ij"), axis=-1).reshape(-1, d)
    per = offs.shape[0]
    m = len(cells)
    phi = np.empty((m, per))
    step = max(1, _CHUNK // per)
    for c0 in range(0, m, step):
        c = cells[c0 : c0 + step].astype(float)
        P = org + h * (c[:, None, :] + offs[None, :, :])  # array order
        phi[c0 : c0 + step] = world.signed_distance(P.reshape(-1, d)[:, ::-1]).reshape(len(c), per)
    free = (phi < 0.0).reshape((m,) + (S + 1,) * d)
    structure = np.zeros((3,) * (d + 1), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(d, 1)  # no link from cell to cell
    labels, _ = ndimage.label(free, structure=structure)
    flat = labels.reshape(m, per)
    mid = np.ravel_multi_index((S // 2,) * d, (S + 1,) * d)
    rep = flat[:, mid].copy()
    counts = np.bincount(flat.ravel())
    counts[0] = 0
    biggest = flat[np.arange(m), np.argmax(counts[flat], axis=1)]
    rep = np.where(rep > 0, rep, biggest)
    return ((flat == rep[:, None]) & (flat > 0)).reshape(free.shape)
