"""Cut-cell geometry on a Cartesian grid (docs/model.md §4).

The free region is ``φ < 0`` for a level set φ sampled at the grid nodes and taken as linear
along each cell edge. For every cell we need its free area ``a``, the open fraction ``α`` of
each face and the length ``ℓ`` of the boundary inside it. The free part of a cell is the
polygon that marching squares traces through its corners and edge crossings; then
``ℓ = perimeter − h·Σ α_f``: whatever of the polygon's outline is not an open face is wall.
A face lying exactly on the zero level (a wall on a grid line) counts as closed, so its length
goes to ``ℓ``, which is what the finite-volume balance needs.

Arrays are indexed ``[j, i]`` with ``j`` along y and ``i`` along x. Nodes are ``(ny+1, nx+1)``,
cells ``(ny, nx)``, x-faces (vertical, at ``x = x0 + i h``) ``(ny, nx+1)`` and y-faces
(horizontal) ``(ny+1, nx)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# corner order around a cell: SW, SE, NE, NW (counter-clockwise)
_CX = np.array([0.0, 1.0, 1.0, 0.0])
_CY = np.array([0.0, 0.0, 1.0, 1.0])


def edge_fraction(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Fraction of the segment from a to b where the linear interpolant of φ is ≤ 0.

    A segment with φ = 0 at both ends lies on the boundary and counts as closed (0).
    """
    pa = np.asarray(pa, dtype=float)
    pb = np.asarray(pb, dtype=float)
    ina = pa <= 0.0
    inb = pb <= 0.0
    frac = np.where(ina & inb, 1.0, 0.0)
    frac = np.where((pa == 0.0) & (pb == 0.0), 0.0, frac)
    mixed = ina != inb
    with np.errstate(divide="ignore", invalid="ignore"):
        neg = np.where(ina, -pa, -pb)
        t = neg / (np.abs(pa) + np.abs(pb))
    return np.where(mixed, np.nan_to_num(t), frac)


def polygon_measures(P: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Free area and free-polygon perimeter of cells with corner values ``P`` (m, 4).

    Corners are in the order SW, SE, NE, NW.
    """
    P = np.asarray(P, dtype=float)
    m = P.shape[0]
    area = np.zeros(m)
    perim = np.zeros(m)
    inside = P <= 0.0
    n_in = inside.sum(axis=1)
    full = n_in == 4
    area[full] = h * h
    perim[full] = 4.0 * h
    mixed = (n_in > 0) & ~full
    if not np.any(mixed):
        return area, perim
    Q = P[mixed]
    ins = inside[mixed]
    k = Q.shape[0]
    X = np.full((k, 8), np.nan)
    Y = np.full((k, 8), np.nan)
    for c in range(4):
        d = (c + 1) % 4
        X[:, 2 * c] = np.where(ins[:, c], _CX[c], np.nan)
        Y[:, 2 * c] = np.where(ins[:, c], _CY[c], np.nan)
        cross = ins[:, c] != ins[:, d]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(cross, Q[:, c] / (Q[:, c] - Q[:, d]), 0.0)
        X[:, 2 * c + 1] = np.where(cross, _CX[c] + t * (_CX[d] - _CX[c]), np.nan)
        Y[:, 2 * c + 1] = np.where(cross, _CY[c] + t * (_CY[d] - _CY[c]), np.nan)
    valid = ~np.isnan(X)
    order = np.argsort(~valid, axis=1, kind="stable")  # valid vertices first, in order
    Xc = np.take_along_axis(X, order, axis=1)
    Yc = np.take_along_axis(Y, order, axis=1)
    count = valid.sum(axis=1)
    idx = np.arange(8)[None, :]
    nxt = (idx + 1) % np.maximum(count, 1)[:, None]
    Xn = np.take_along_axis(Xc, nxt, axis=1)
    Yn = np.take_along_axis(Yc, nxt, axis=1)
    use = idx < count[:, None]
    cross_term = np.where(use, Xc * Yn - Xn * Yc, 0.0)
    seg = np.where(use, np.hypot(Xn - Xc, Yn - Yc), 0.0)
    area[mixed] = 0.5 * np.abs(cross_term.sum(axis=1)) * h * h
    perim[mixed] = seg.sum(axis=1) * h
    return area, perim


def corners(phi_nodes: np.ndarray, jj: np.ndarray, ii: np.ndarray) -> np.ndarray:
    """Corner values (m, 4) of the cells ``(jj, ii)``, ordered SW, SE, NE, NW."""
    return np.column_stack(
        [
            phi_nodes[jj, ii],
            phi_nodes[jj, ii + 1],
            phi_nodes[jj + 1, ii + 1],
            phi_nodes[jj + 1, ii],
        ]
    )


@dataclass
class CutGeometry:
    """Cut-cell measures of one level set on a grid of spacing ``h``."""

    area: np.ndarray  # (ny, nx), absolute free area
    ax: np.ndarray  # (ny, nx+1), open fraction of vertical faces (outer faces closed)
    ay: np.ndarray  # (ny+1, nx), open fraction of horizontal faces
    ell: np.ndarray  # (ny, nx), boundary length inside each cell
    h: float
    # static caps of the faces, (ay-shaped, ax-shaped): every aperture is min(α, cap), so a
    # face a wall inside a cell cuts off (cap 0, :mod:`.subcell`) stays shut; None: no caps
    caps: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_nodes(cls, phi: np.ndarray, h: float, caps=None) -> CutGeometry:
        """The measures of node values ``phi``; ``caps`` (``(cap_y, cap_x)``, shaped like
        ``ay`` and ``ax``) bound the apertures, and what a cap takes off a face is wall
        (``ℓ = perimeter − h·Σ α`` counts it) in the cells on both sides."""
        ny, nx = phi.shape[0] - 1, phi.shape[1] - 1
        ax = edge_fraction(phi[:-1, :], phi[1:, :])
        ay = edge_fraction(phi[:, :-1], phi[:, 1:])
        if caps is not None:
            ay = np.minimum(ay, caps[0])
            ax = np.minimum(ax, caps[1])
        _close_outer(ax, ay)
        jj, ii = np.divmod(np.arange(nx * ny), nx)
        area, perim = polygon_measures(corners(phi, jj, ii), h)
        area = area.reshape(ny, nx)
        perim = perim.reshape(ny, nx)
        geo = cls(area=area, ax=ax, ay=ay, ell=np.zeros_like(area), h=h, caps=caps)
        geo.ell = np.maximum(perim - h * geo.face_sum(), 0.0)
        return geo

    def face_sum(self) -> np.ndarray:
        """Σ_f α_f per cell."""
        return self.ax[:, :-1] + self.ax[:, 1:] + self.ay[:-1, :] + self.ay[1:, :]

    def copy(self) -> CutGeometry:
        return CutGeometry(
            self.area.copy(), self.ax.copy(), self.ay.copy(), self.ell.copy(), self.h, self.caps
        )

    def update(self, phi: np.ndarray, jj: np.ndarray, ii: np.ndarray) -> np.ndarray:
        """Recompute the cells ``(jj, ii)`` (and their faces) from node values ``phi``.

        Returns the polygon perimeter of those cells.
        """
        h = self.h
        P = corners(phi, jj, ii)
        area, perim = polygon_measures(P, h)
        self.area[jj, ii] = area
        # the four faces of each cell, computed from its own corners (shared faces agree)
        self.ay[jj, ii] = edge_fraction(P[:, 0], P[:, 1])
        self.ax[jj, ii + 1] = edge_fraction(P[:, 1], P[:, 2])
        self.ay[jj + 1, ii] = edge_fraction(P[:, 3], P[:, 2])
        self.ax[jj, ii] = edge_fraction(P[:, 0], P[:, 3])
        if self.caps is not None:
            cy, cx = self.caps
            self.ay[jj, ii] = np.minimum(self.ay[jj, ii], cy[jj, ii])
            self.ax[jj, ii + 1] = np.minimum(self.ax[jj, ii + 1], cx[jj, ii + 1])
            self.ay[jj + 1, ii] = np.minimum(self.ay[jj + 1, ii], cy[jj + 1, ii])
            self.ax[jj, ii] = np.minimum(self.ax[jj, ii], cx[jj, ii])
        _close_outer(self.ax, self.ay)
        fsum = self.ax[jj, ii] + self.ax[jj, ii + 1] + self.ay[jj, ii] + self.ay[jj + 1, ii]
        self.ell[jj, ii] = np.maximum(perim - h * fsum, 0.0)
        return perim


def interface_length(P: np.ndarray, h: float) -> np.ndarray:
    """Length of the zero level inside cells with corners ``P`` (m, 4), ignoring the grid."""
    _, perim = polygon_measures(P, h)
    fsum = (
        edge_fraction(P[:, 0], P[:, 1])
        + edge_fraction(P[:, 1], P[:, 2])
        + edge_fraction(P[:, 3], P[:, 2])
        + edge_fraction(P[:, 0], P[:, 3])
    )
    return np.maximum(perim - h * fsum, 0.0)


def _close_outer(ax: np.ndarray, ay: np.ndarray) -> None:
    # faces on the grid's rim lead nowhere: they are wall
    ax[:, 0] = 0.0
    ax[:, -1] = 0.0
    ay[0, :] = 0.0
    ay[-1, :] = 0.0
