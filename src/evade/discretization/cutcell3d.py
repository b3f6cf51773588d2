"""Cut-cell geometry and the finite-volume system in 3-D (docs/model.md §4).

The free region is ``φ < 0`` for a level set sampled at the grid nodes. Every cubic cell is
split into the six tetrahedra of the Kuhn triangulation (all sharing the cell's main
diagonal), on which φ is taken linear; the free part of a tetrahedron is then a convex
polytope whose volume and whose piece of the zero level (a triangle or a planar
quadrilateral) have closed forms. A cell's free **volume** and **wall area** are the sums over
its six tetrahedra; a face's **aperture** is the free fraction of its two triangles (the
triangulation splits each face along the diagonal from its lowest corner to its highest, the
same for the two cells that share it). All measures are continuous in the node values, so
the system is continuous in the obstacles' and the balls' positions.

Arrays are indexed ``[k, j, i]`` (z, y, x). Nodes are ``(nz+1, ny+1, nx+1)``, cells
``(nz, ny, nx)``, the faces across axis a have one more entry along a.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .stencil import Stencil

__all__ = ["CutGeometry3D", "assemble_3d", "cut_geometry_3d"]

# the Kuhn tetrahedra of the unit cube, vertices as (x, y, z) offsets
_E = np.eye(3, dtype=int)
_TETS = [
    np.array([(0, 0, 0), _E[a], _E[a] + _E[b], (1, 1, 1)])
    for a, b, _ in itertools.permutations(range(3))
]


@dataclass(frozen=True)
class CutGeometry3D:
    """Free volume (nz, ny, nx), wall area inside each cell (nz, ny, nx) and the face
    apertures ``faces[a]`` across array axis ``a`` (z, y, x)."""

    volume: np.ndarray
    area: np.ndarray
    faces: tuple[np.ndarray, np.ndarray, np.ndarray]


def _det(a, b, c) -> np.ndarray:
    return np.einsum("ni,ni->n", a, np.cross(b, c))


def _tet_volume(p0, p1, p2, p3) -> np.ndarray:
    return np.abs(_det(p1 - p0, p2 - p0, p3 - p0)) / 6.0


def _tri_area(p0, p1, p2) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)


def _cross_point(X, F, a, b) -> np.ndarray:
    """Where φ, linear from vertex a to vertex b (rows of ``X`` (n, 4, 3), ``F`` (n, 4)),
    is zero."""
    fa, fb = F[:, a], F[:, b]
    t = fa / (fa - fb)
    return X[:, a] + t[:, None] * (X[:, b] - X[:, a])


def tet_measures(X: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Volume of ``{φ < 0}`` and area of ``{φ = 0}`` in tetrahedra ``X`` (n, 4, 3) with
    vertex values ``F`` (n, 4), φ linear on each."""
    n = F.shape[0]
    neg = F < 0.0
    order = np.argsort(~neg, axis=1, kind="stable")  # the negative vertices first
    X = np.take_along_axis(X, order[:, :, None], axis=1)
    F = np.take_along_axis(F, order, axis=1)
    k = neg.sum(axis=1)
    vol = np.zeros(n)
    area = np.zeros(n)
    full = _tet_volume(X[:, 0], X[:, 1], X[:, 2], X[:, 3])
    vol[k == 4] = full[k == 4]
    for count in (1, 2, 3):
        m = k == count
        if not np.any(m):
            continue
        Xm, Fm = X[m], F[m]
        if count == 1:  # a corner tetrahedron at the negative vertex
            q = [_cross_point(Xm, Fm, 0, b) for b in (1, 2, 3)]
            vol[m] = _tet_volume(Xm[:, 0], *q)
            area[m] = _tri_area(*q)
        elif count == 3:  # all but the corner at the positive vertex
            q = [_cross_point(Xm, Fm, 3, b) for b in (0, 1, 2)]
            vol[m] = full[m] - _tet_volume(Xm[:, 3], *q)
            area[m] = _tri_area(*q)
        else:  # a wedge: negative a, b; positive c, d; cut along a planar quadrilateral
            a, b = Xm[:, 0], Xm[:, 1]
            ac, ad = _cross_point(Xm, Fm, 0, 2), _cross_point(Xm, Fm, 0, 3)
            bc, bd = _cross_point(Xm, Fm, 1, 2), _cross_point(Xm, Fm, 1, 3)
            # a fan from vertex a over the faces that do not hold it
            vol[m] = _tet_volume(a, b, bc, bd) + _tet_volume(a, ac, bc, bd)
            vol[m] += _tet_volume(a, ac, bd, ad)
            area[m] = _tri_area(ac, bc, bd) + _tri_area(ac, bd, ad)
    return vol, area


def _triangle_fraction(F: np.ndarray) -> np.ndarray:
    """Free (``φ < 0``) fraction of triangles with vertex values ``F`` (n, 3), φ linear."""
    neg = F < 0.0
    k = neg.sum(axis=1)
    out = np.where(k == 3, 1.0, 0.0)
    order = np.argsort(~neg, axis=1, kind="stable")
    G = np.take_along_axis(F, order, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        one = (G[:, 0] / (G[:, 0] - G[:, 1])) * (G[:, 0] / (G[:, 0] - G[:, 2]))
        two = 1.0 - (G[:, 2] / (G[:, 2] - G[:, 0])) * (G[:, 2] / (G[:, 2] - G[:, 1]))
    out = np.where(k == 1, one, out)
    return np.where(k == 2, two, out)


def _face_apertures(phi: np.ndarray, axis: int) -> np.ndarray:
    """Apertures of the faces across array ``axis`` (0: z, 1: y, 2: x)."""
    # the face's corners in its own two axes (u, v), in array order
    others = [a for a in range(3) if a != axis]

    def corner(du, dv):
        sl = [slice(None)] * 3
        sl[others[0]] = slice(du, phi.shape[others[0]] - 1 + du)
        sl[others[1]] = slice(dv, phi.shape[others[1]] - 1 + dv)
        return phi[tuple(sl)].ravel()

    c00, c10, c01, c11 = corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1)
    inside = sum((c < 0.0).astype(np.int8) for c in (c00, c10, c01, c11))
    out = (inside == 4).astype(float)  # whole faces open, faces with no free corner shut
    cut = np.flatnonzero((inside > 0) & (inside < 4))
    t1 = _triangle_fraction(np.column_stack([c00[cut], c10[cut], c11[cut]]))
    t2 = _triangle_fraction(np.column_stack([c00[cut], c11[cut], c01[cut]]))
    out[cut] = 0.5 * (t1 + t2)
    shape = list(phi.shape)
    for a in others:
        shape[a] -= 1
    return out.reshape(shape)


def _rim_flags(rim) -> tuple[tuple[bool, bool], ...]:
    if isinstance(rim, bool):
        return ((rim, rim),) * 3
    return tuple((bool(lo), bool(hi)) for lo, hi in rim)


def cut_geometry_3d(phi: np.ndarray, h: float, rim=True, caps=None) -> CutGeometry3D:
    """The cut-cell measures of the node level set ``phi`` (nz+1, ny+1, nx+1), spacing h.

    ``rim`` says which outer faces of the array are the grid's edge, shut as wall: True (all
    six), or ``((lo, hi),) * 3`` per array axis (a block of a larger grid has open faces
    where it borders the rest). ``caps`` (one array per axis, shaped like the faces) bound
    the apertures (:mod:`.subcell`: 0 where a wall inside a cell cuts a face off); what a
    cap takes off a face is wall area of the cells on both sides.
    """
    phi = np.asarray(phi, dtype=float)
    nz, ny, nx = (n - 1 for n in phi.shape)
    ncell = nz * ny * nx

    def corner(dx, dy, dz):
        return phi[dz : dz + nz, dy : dy + ny, dx : dx + nx].ravel()

    inside = sum((corner(*c) < 0.0).astype(np.int8) for c in itertools.product((0, 1), repeat=3))
    # cells with all eight corners free are whole (volume 1, no wall); those with none have
    # nothing; only the cut ones need their tetrahedra (the same numbers, far fewer cells)
    vol = (inside == 8).astype(float)
    area = np.zeros(ncell)
    cut = np.flatnonzero((inside > 0) & (inside < 8))
    for tet in _TETS:
        F = np.column_stack([corner(dx, dy, dz)[cut] for dx, dy, dz in tet])
        X = np.broadcast_to(tet.astype(float), (cut.size, 4, 3))
        v, a = tet_measures(X, F)
        vol[cut] += v
        area[cut] += a
    faces = tuple(_face_apertures(phi, a) for a in range(3))
    if caps is not None:
        area = area.reshape(nz, ny, nx)
        for a, (f, cap) in enumerate(zip(faces, caps, strict=True)):
            if np.any(cap < 1.0):
                lost = f - np.minimum(f, cap)  # exactly 0 where the cap is 1
                np.minimum(f, cap, out=f)
                area += lost[(slice(None),) * a + (slice(None, -1),)]
                area += lost[(slice(None),) * a + (slice(1, None),)]
        area = area.ravel()
    for a, (f, (lo, hi)) in enumerate(zip(faces, _rim_flags(rim), strict=True)):
        if lo:  # the grid's rim is wall
            f[(slice(None),) * a + (0,)] = 0.0
        if hi:
            f[(slice(None),) * a + (-1,)] = 0.0
    shape = (nz, ny, nx)
    return CutGeometry3D(vol.reshape(shape) * h**3, area.reshape(shape) * h**2, faces)


def assemble_3d(
    phi_nodes: np.ndarray,
    phi_centres: np.ndarray,
    h: float,
    C: float,
    q: float,
    g: float,
    parts=(),
    *,
    rim=True,
    areas=None,
    caps=None,
):
    """The 7-point system of ∇²V = −C with ∂V/∂n + qV = g on the walls, and its geometry.

    The balance of cell c, divided by h: ``Σ_f α_f (V_c − V_f) + Σ q_p Ã_p/h V_c =
    C vol_c/h + Σ g_p Ã_p/h`` over the pieces p of the wall in the cell, with
    ``Ã = A/(1 + q_p d)`` the wall area scaled for the centre's distance ``d = −φ(centre)``
    (floored so that ``1 + q_p d ≥ 1/2``), as in 2-D. Without ``parts`` the whole wall has
    ``(q, g)``; else ``parts`` lists its pieces, ``(the free region's node level set of the
    piece alone, q_p, g_p)`` (the walls, the pursuer balls), and a cell's wall area is split
    between them in proportion to the area each piece's own zero level has in the cell.
    ``areas`` may give some pieces' own wall areas (a list with None for those to compute;
    the walls' is fixed, so the moving field passes it), ``rim`` is
    :func:`cut_geometry_3d`'s (a block of the grid assembled on its own), and so is
    ``caps`` (the static face caps of :func:`~.subcell.face_caps`), which bound the
    apertures of the whole level set and of the first part (the walls) alone.
    Returns ``(stencil, rhs, geometry)``; cells without free volume get identity rows.
    """
    geo = cut_geometry_3d(phi_nodes, h, rim, caps)
    d = -np.asarray(phi_centres, dtype=float)
    if parts:
        given = [None] * len(parts) if areas is None else list(areas)
        own = [
            cut_geometry_3d(p, h, rim, caps if k == 0 else None).area if a is None else a
            for k, ((p, _, _), a) in enumerate(zip(parts, given, strict=True))
        ]
        total = sum(own)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = [np.where(total > 0.0, a / total, 1.0 if k == 0 else 0.0) for k, a in
                    enumerate(own)]  # fmt: skip
        pieces = [(geo.area * f, qp, gp) for f, (_, qp, gp) in zip(frac, parts, strict=True)]
    else:
        pieces = [(geo.area, q, g)]
    robin = np.zeros_like(geo.volume)
    source = C * geo.volume / h
    for area, qp, gp in pieces:
        wall = area / (1.0 + qp * np.maximum(d, -0.5 / qp)) / h
        robin += qp * wall
        source += gp * wall
    active = geo.volume > 0.0
    face_sum = sum(
        f[(slice(None),) * a + (slice(None, -1),)] + f[(slice(None),) * a + (slice(1, None),)]
        for a, f in enumerate(geo.faces)
    )
    diag = np.where(active, face_sum + robin, 1.0)
    rhs = np.where(active, source, 0.0)
    faces = tuple(f.copy() for f in geo.faces)
    return Stencil(diag, faces, active.astype(np.uint8)), rhs, geo
