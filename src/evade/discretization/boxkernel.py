"""Compiled update of the system in a box around one pursuer disc.

Discs carry one radius each (``radii``, an array as long as ``centres``; a common radius is
that value repeated, which gives the same numbers as one scalar: ``max_k(r − d_k)`` equals
``r − min_k d_k`` exactly, rounding being monotone).

The same computation as ``planar._update_box`` (NumPy, the reference), done cell by cell
in one Numba kernel so that a control step costs microseconds per disc instead of a few dozen
NumPy calls. Lengths are ``sqrt(dx² + dy²)`` rather than ``hypot`` (three times cheaper; the
values differ from the NumPy path's in the last bit). Imported only when Numba is installed.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)

_CX = np.array([0.0, 1.0, 1.0, 0.0])
_CY = np.array([0.0, 0.0, 1.0, 1.0])


@_jit
def _edge_fraction(pa, pb):
    ina = pa <= 0.0
    inb = pb <= 0.0
    if ina and inb:
        if pa == 0.0 and pb == 0.0:
            return 0.0
        return 1.0
    if not ina and not inb:
        return 0.0
    neg = -pa if ina else -pb
    return neg / (abs(pa) + abs(pb))


@_jit
def _polygon(p, h, xs, ys):
    """Area and perimeter of the free part of a cell with corner values p[0..3] (``xs``,
    ``ys``: scratch arrays of 8)."""
    n_in = 0
    for c in range(4):
        if p[c] <= 0.0:
            n_in += 1
    if n_in == 4:
        return h * h, 4.0 * h
    if n_in == 0:
        return 0.0, 0.0
    m = 0
    for c in range(4):
        d = (c + 1) % 4
        ic = p[c] <= 0.0
        idd = p[d] <= 0.0
        if ic:
            xs[m] = _CX[c]
            ys[m] = _CY[c]
            m += 1
        if ic != idd:
            t = p[c] / (p[c] - p[d])
            xs[m] = _CX[c] + t * (_CX[d] - _CX[c])
            ys[m] = _CY[c] + t * (_CY[d] - _CY[c])
            m += 1
    a = 0.0
    per = 0.0
    for k in range(m):
        kn = (k + 1) % m
        a += xs[k] * ys[kn] - xs[kn] * ys[k]
        dx, dy = xs[kn] - xs[k], ys[kn] - ys[k]
        per += math.sqrt(dx * dx + dy * dy)
    return 0.5 * abs(a) * h * h, per * h


@_jit
def _interface(p, h, xs, ys):
    _, per = _polygon(p, h, xs, ys)
    fs = (
        _edge_fraction(p[0], p[1])
        + _edge_fraction(p[1], p[2])
        + _edge_fraction(p[3], p[2])
        + _edge_fraction(p[0], p[3])
    )
    return max(per - h * fs, 0.0)


@_jit
def _disc_phi(x, y, centres, radii):
    """The discs' level set at (x, y): ``max_k (radii[k] − |(x, y) − centres[k]|)``."""
    f = -np.inf
    for k in range(centres.shape[0]):
        dx, dy = x - centres[k, 0], y - centres[k, 1]
        f = max(f, radii[k] - math.sqrt(dx * dx + dy * dy))
    return f


@_jit
def update_box(
    nj0, nj1, ni0, ni1, phi_nodes, phi_centres, static_ell, cap_x, cap_y, x0, y0, h,
    centres, radii, q, pq, C, g, pg, area, phi_c, wx, wy, active, diag, b,
):  # fmt: skip
    """The cells of the node box ``[nj0, nj1) × [ni0, ni1)`` (and their faces) recomputed
    for the walls and the discs; every aperture is bounded by the static ``cap_x``,
    ``cap_y`` (a disc never reopens a face that a thin wall shut). One box on its own: the
    reference :func:`update_boxes` is tested against (it takes overlapping boxes together)."""
    ny, nx = area.shape
    _update_box_shared(
        nj0, nj1, ni0, ni1, phi_nodes, phi_centres, static_ell, cap_x, cap_y, x0, y0, h,
        centres, radii, q, pq, C, g, pg, area, phi_c, wx, wy, active, diag, b,
        np.empty((ny + 1, nx + 1)), np.empty((ny + 1, nx + 1)),
        np.zeros((ny + 1, nx + 1), dtype=np.bool_), np.zeros((ny, nx), dtype=np.bool_),
    )  # fmt: skip


@_jit
def _update_box_shared(
    nj0, nj1, ni0, ni1, phi_nodes, phi_centres, static_ell, cap_x, cap_y, x0, y0, h,
    centres, radii, q, pq, C, g, pg, area, phi_c, wx, wy, active, diag, b,
    node_phi, node_dph, node_done, cell_done,
):  # fmt: skip
    """:func:`update_box`, with the level sets of the nodes and the cells that an earlier
    box of the same update computed (``node_done``, ``cell_done``) taken as they are: a
    node's or cell's numbers depend on it and the discs alone (the highest disc at a point
    is among every box's discs, :func:`update_boxes`), so a box that overlaps another
    recomputes only what the other did not."""
    ny, nx = area.shape
    mj = nj1 - nj0  # nodes in the box along y
    mi = ni1 - ni0
    phi = np.empty((mj, mi))
    dph = np.empty((mj, mi))
    for a in range(mj):
        for c in range(mi):
            jn, i_n = nj0 + a, ni0 + c
            if node_done[jn, i_n]:
                dph[a, c] = node_dph[jn, i_n]
                phi[a, c] = node_phi[jn, i_n]
                continue
            dph[a, c] = _disc_phi(x0 + i_n * h, y0 + jn * h, centres, radii)
            phi[a, c] = max(phi_nodes[jn, i_n], dph[a, c])
            node_dph[jn, i_n] = dph[a, c]
            node_phi[jn, i_n] = phi[a, c]
            node_done[jn, i_n] = True
    # faces of the box cells
    for a in range(mj - 1):
        for c in range(mi):
            i = ni0 + c
            f = min(_edge_fraction(phi[a, c], phi[a + 1, c]), cap_x[nj0 + a, i])
            wx[nj0 + a, i] = 0.0 if (i == 0 or i == nx) else f
    for a in range(mj):
        for c in range(mi - 1):
            j = nj0 + a
            f = min(_edge_fraction(phi[a, c], phi[a, c + 1]), cap_y[j, ni0 + c])
            wy[j, ni0 + c] = 0.0 if (j == 0 or j == ny) else f
    p = np.empty(4)
    pd = np.empty(4)
    xs = np.empty(8)
    ys = np.empty(8)
    # the Robin lengths' lower bounds on the centre's depth, divided once
    lim_p = -0.5 / pq
    lim_q = -0.5 / q
    for a in range(mj - 1):
        for c in range(mi - 1):
            j = nj0 + a
            i = ni0 + c
            if cell_done[j, i]:
                continue
            cell_done[j, i] = True
            p[0], p[1], p[2], p[3] = phi[a, c], phi[a, c + 1], phi[a + 1, c + 1], phi[a + 1, c]
            ar, per = _polygon(p, h, xs, ys)
            fs = wx[j, i] + wx[j, i + 1] + wy[j, i] + wy[j + 1, i]
            ell = max(per - h * fs, 0.0)
            pd[0], pd[1], pd[2], pd[3] = dph[a, c], dph[a, c + 1], dph[a + 1, c + 1], dph[a + 1, c]
            own_d = _interface(pd, h, xs, ys) if ell > 0.0 else 0.0
            tot = static_ell[j, i] + own_d
            fd = own_d / tot if tot > 0.0 else 0.0
            pc = max(
                phi_centres[j, i],
                _disc_phi(x0 + (i + 0.5) * h, y0 + (j + 0.5) * h, centres, radii),
            )
            if ell > 0.0:
                dd = -pc
                ell_p = ell * fd / (1.0 + pq * max(dd, lim_p))
                ell_w = ell * (1.0 - fd) / (1.0 + q * max(dd, lim_q))
            else:  # no interface: both lengths are +0 (the divisors are at least 1/2)
                ell_p = 0.0
                ell_w = 0.0
            area[j, i] = ar
            phi_c[j, i] = pc
            if ar > 0.0:
                active[j, i] = 1
                diag[j, i] = fs + q * ell_w + pq * ell_p
                b[j, i] = C * ar + g * ell_w + pg * ell_p
            else:
                active[j, i] = 0
                diag[j, i] = 1.0
                b[j, i] = 0.0


@_jit
def restore_boxes(boxes, s_area, s_phi, s_diag, s_b, s_act, s_wx, s_wy, area, phi_c, diag, b,
                  active, wx, wy):  # fmt: skip
    """Put the cells of every box ``(j0, j1, i0, i1)`` (and their faces) back to the static
    values (walls and obstacles only)."""
    for k in range(boxes.shape[0]):
        j0, j1, i0, i1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
        for j in range(j0, j1):
            for i in range(i0, i1):
                area[j, i] = s_area[j, i]
                phi_c[j, i] = s_phi[j, i]
                diag[j, i] = s_diag[j, i]
                b[j, i] = s_b[j, i]
                active[j, i] = s_act[j, i]
            for i in range(i0, i1 + 1):
                wx[j, i] = s_wx[j, i]
        for j in range(j0, j1 + 1):
            for i in range(i0, i1):
                wy[j, i] = s_wy[j, i]


@_jit
def update_boxes(
    nodes, phi_nodes, phi_centres, static_ell, cap_x, cap_y, x0, y0, h, centres, radii,
    q, pq, C, g, pg, area, phi_c, wx, wy, active, diag, b,
):  # fmt: skip
    """:func:`update_box` for every node box ``(j0, j1, i0, i1)`` of ``nodes``, in order.

    Each box sees only the discs that can be the highest of the level set ``r_c − d_c`` at
    some point of it (a disc whose highest value over the box, at its nearest point, is
    below another disc's lowest, at that one's farthest point, is never the highest), so the
    level set, and hence the result, is that of all discs. So the nodes and cells where
    boxes overlap are computed once, by the first box that holds them, and the later boxes
    take them as they are (the same numbers).
    """
    m = centres.shape[0]
    near = np.empty((m, 2))
    near_r = np.empty(m)
    ny, nx = area.shape
    node_phi = np.empty((ny + 1, nx + 1))
    node_dph = np.empty((ny + 1, nx + 1))
    node_done = np.zeros((ny + 1, nx + 1), dtype=np.bool_)
    cell_done = np.zeros((ny, nx), dtype=np.bool_)
    for k in range(nodes.shape[0]):
        xa, xb = x0 + nodes[k, 2] * h, x0 + (nodes[k, 3] - 1) * h
        ya, yb = y0 + nodes[k, 0] * h, y0 + (nodes[k, 1] - 1) * h
        low = np.inf  # min over discs of (farthest distance − radius)
        for c in range(m):
            cx, cy = centres[c, 0], centres[c, 1]
            fx = max(abs(cx - xa), abs(cx - xb))
            fy = max(abs(cy - ya), abs(cy - yb))
            low = min(low, math.sqrt(fx * fx + fy * fy) - radii[c])
        slack = 1e-12 * (abs(low) + h) + 1e-300
        n = 0
        for c in range(m):
            cx, cy = centres[c, 0], centres[c, 1]
            dx = max(xa - cx, 0.0, cx - xb)
            dy = max(ya - cy, 0.0, cy - yb)
            if math.sqrt(dx * dx + dy * dy) - radii[c] <= low + slack:
                near[n, 0] = cx
                near[n, 1] = cy
                near_r[n] = radii[c]
                n += 1
        _update_box_shared(
            nodes[k, 0], nodes[k, 1], nodes[k, 2], nodes[k, 3], phi_nodes, phi_centres,
            static_ell, cap_x, cap_y, x0, y0, h, near[:n], near_r[:n], q, pq, C, g, pg, area,
            phi_c, wx, wy, active, diag, b, node_phi, node_dph, node_done, cell_done,
        )  # fmt: skip


@_jit
def disc_node_boxes(centres, radii, x0, y0, h, nx, ny, margin, out):
    """The node box ``(j0, j1, i0, i1)`` of each disc, as
    :meth:`~evade.discretization.grid.Grid.node_box` gives it (the disc plus ``margin``
    nodes, clipped to the grid of ``nx`` × ``ny`` cells), in ``out`` for those with two
    nodes or more along each axis, in order; returns how many."""
    n = 0
    for k in range(centres.shape[0]):
        cx, cy, r = centres[k, 0], centres[k, 1], radii[k]
        i0 = max(0, math.floor((cx - r - x0) / h) - margin)
        i1 = min(nx, math.ceil((cx + r - x0) / h) + margin) + 1
        j0 = max(0, math.floor((cy - r - y0) / h) - margin)
        j1 = min(ny, math.ceil((cy + r - y0) / h) + margin) + 1
        if j1 - j0 >= 2 and i1 - i0 >= 2:
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = j0, j1, i0, i1
            n += 1
    return n
