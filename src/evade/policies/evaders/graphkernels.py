"""Compiled kernels of the Poisson evader's cell graph (Numba, cached on disk).

Imported only when Numba is installed; each has a NumPy twin in :mod:`.cellgraph` that the
tests compare it with, result for result. The planar kernels take ``(ny, nx)``; their 3-D
twins (``nb_basins3``, ``nb_exits3``, ``nb_geodesic3``, ``nb_farthest_visible3``) take
``(nz, ny, nx)``. What does not depend on the grid (following the uphill chains, rating the
ways out on the basin graph) is shared; the path search's heap is written out in each.
"""

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)

# itself, then the 8 neighbours (equal values: the larger index is the higher cell)
_DJ = np.array([0, -1, -1, -1, 0, 0, 1, 1, 1])
_DI = np.array([0, -1, 0, 1, -1, 1, -1, 0, 1])


@_jit
def _uphill_clamped(Vf, ny, nx, j, i):
    """The highest of itself and its 8 neighbours (indices clamped to the grid) in the order
    of ``(V, index)``; a blocked cell (−inf) is its own."""
    k = j * nx + i
    best = k
    bv = Vf[k]
    for m in range(1, 9):
        jj = min(max(j + _DJ[m], 0), ny - 1)
        ii = min(max(i + _DI[m], 0), nx - 1)
        q = jj * nx + ii
        if Vf[q] > bv or (Vf[q] == bv and q > best and bv > -np.inf):
            best = q
            bv = Vf[q]
    return best


@_jit
def _follow_up(up, roots):
    """``roots[k]``: the cell where the chain ``k, up[k], up[up[k]], …`` stops (any grid).

    Each chain is walked once up to a cell already done, then written back.
    """
    n = up.size
    for k in range(n):
        roots[k] = -1
    for k in range(n):
        r = k
        while roots[r] < 0 and up[r] != r:
            r = up[r]
        root = roots[r] if roots[r] >= 0 else r
        r = k
        while roots[r] < 0:
            roots[r] = root
            if up[r] == r:
                break
            r = up[r]


@_jit
def nb_basins(Vf, ny, nx, up, roots):
    """Steepest 8-neighbour ascent (``up``) and the maximum each cell climbs to (``roots``).

    Cells are ordered by ``(V, index)`` (ties to the larger index). Interior cells look at
    their neighbours without index clamping, edge cells with it.
    """
    for j in range(ny):
        if j == 0 or j == ny - 1 or nx < 3:
            for i in range(nx):
                up[j * nx + i] = _uphill_clamped(Vf, ny, nx, j, i)
            continue
        up[j * nx] = _uphill_clamped(Vf, ny, nx, j, 0)
        for i in range(1, nx - 1):
            k = j * nx + i
            best = k
            bv = Vf[k]
            for q in (
                k - nx - 1,
                k - nx,
                k - nx + 1,
                k - 1,
                k + 1,
                k + nx - 1,
                k + nx,
                k + nx + 1,
            ):
                if Vf[q] > bv or (Vf[q] == bv and q > best and bv > -np.inf):
                    best = q
                    bv = Vf[q]
            up[k] = best
        up[j * nx + nx - 1] = _uphill_clamped(Vf, ny, nx, j, nx - 1)
    _follow_up(up, roots)


_BLOCK = 32


@_jit
def _crossing_step(Vf, roots, step, rows, nx, cells, c):
    """Append the cells k of the edges (k, k + ``step``) between two free cells of different
    basins to ``cells[c:]``, in increasing k. Returns the new count.

    Along the ``rows`` (``step`` 1) the pairs across a row's end are no edges. Blocks of
    ``_BLOCK`` pairs without an edge are skipped after a branch-free (vectorised) count.
    """
    m = roots.size - step
    ra, rb = roots[:m], roots[step:]
    va, vb = Vf[:m], Vf[step:]
    for blk in range((m + _BLOCK - 1) // _BLOCK):
        k0 = blk * _BLOCK
        if k0 + _BLOCK <= m:
            hits = 0
            for t in range(_BLOCK):  # a fixed trip count, so that it vectorises
                k = k0 + t
                hits += (ra[k] != rb[k]) & (np.abs(va[k]) < np.inf) & (np.abs(vb[k]) < np.inf)
            if hits == 0:
                continue
        for k in range(k0, min(k0 + _BLOCK, m)):
            if (
                ra[k] != rb[k]
                and np.abs(va[k]) < np.inf
                and np.abs(vb[k]) < np.inf
                and not (rows and (k + 1) % nx == 0)
            ):
                cells[c] = k
                c += 1
    return c


@_jit
def _compact(r, cid, basin, nb):
    """Basin ``r``'s compact id in the sparse set (``cid``, ``basin[:nb]``), added if new.

    ``cid`` may hold anything where no id was set: an entry counts only when ``basin``
    points back at it. Returns (id, the new count).
    """
    k = cid[r]
    if 0 <= k < nb and basin[k] == r:
        return k, nb
    cid[r] = nb
    basin[nb] = r
    return nb, nb + 1


@_jit
def _rate_exits(Vf, roots, ca, cb, n, own, goal):
    """``nb_exits``'s work once the crossing edges are known (any grid of ``n`` cells).

    ``(ca[t], cb[t])`` are the face edges between two free cells of different basins, in
    the order of ``CellGraph._face_edges``. Returns ``(value, inner, outer)``.
    """
    c = ca.size
    # compact ids of the basins met (cid is left uninitialised: a sparse set)
    cid = np.empty(n, dtype=np.int64)
    basin = np.empty(min(n, 2 * c + 1), dtype=np.int64)
    nb = 0
    touches_own = False
    w = np.empty(c)
    cu = np.empty(c, dtype=np.int64)
    cv = np.empty(c, dtype=np.int64)
    for t in range(c):
        a = ca[t]
        b = cb[t]
        ra = roots[a]
        rb = roots[b]
        if ra == own or rb == own:
            touches_own = True
        cu[t], nb = _compact(ra, cid, basin, nb)
        cv[t], nb = _compact(rb, cid, basin, nb)
        w[t] = Vf[a] if Vf[a] < Vf[b] else Vf[b]
    if not touches_own:
        empty = np.empty(0, dtype=np.int64)
        return np.empty(0), empty, empty.copy()
    # the pass of each pair of neighbouring basins: its highest edge, the first on ties.
    # The edges are grouped by their lower basin id, in edge order (a counting sort), and
    # `slot` points each higher id at its pair's pass so far within the group
    start = np.zeros(nb + 1, dtype=np.int64)
    for t in range(c):
        start[min(cu[t], cv[t]) + 1] += 1
    for u in range(nb):
        start[u + 1] += start[u]
    fill = start[:-1].copy()
    order = np.empty(c, dtype=np.int64)
    for t in range(c):
        lo = min(cu[t], cv[t])
        order[fill[lo]] = t
        fill[lo] += 1
    slot = np.full(nb, -1, dtype=np.int64)
    pu = np.empty(c, dtype=np.int64)
    pv = np.empty(c, dtype=np.int64)
    pw = np.empty(c)
    npass = 0
    for lo in range(nb):
        first = npass
        for q in range(start[lo], start[lo + 1]):
            t = order[q]
            hi = max(cu[t], cv[t])
            p = slot[hi]
            if p < first:  # the first edge of this pair
                p = npass
                slot[hi] = p
                npass += 1
            elif w[t] <= pw[p]:
                continue
            pu[p] = lo
            pv[p] = hi
            pw[p] = w[t]
    # the basin graph as adjacency lists (CSR)
    deg = np.zeros(nb + 1, dtype=np.int64)
    for t in range(npass):
        deg[pu[t] + 1] += 1
        deg[pv[t] + 1] += 1
    for u in range(nb):
        deg[u + 1] += deg[u]
    fill = deg[:-1].copy()
    nbr = np.empty(2 * npass, dtype=np.int64)
    nbw = np.empty(2 * npass)
    for t in range(npass):
        u = pu[t]
        v = pv[t]
        nbr[fill[u]] = v
        nbw[fill[u]] = pw[t]
        fill[u] += 1
        nbr[fill[v]] = u
        nbw[fill[v]] = pw[t]
        fill[v] += 1
    # widest-path (bottleneck) search from `goal` that never enters `own`
    wide = np.full(nb, -np.inf)
    o = cid[own]
    g = -1
    if 0 <= goal < n and 0 <= cid[goal] < nb and basin[cid[goal]] == goal:
        g = cid[goal]
    if g >= 0:
        wide[g] = np.inf
        hv = np.empty(2 * npass + 1)  # a max-heap of (width, basin), stale entries skipped
        hn = np.empty(2 * npass + 1, dtype=np.int64)
        hv[0] = np.inf
        hn[0] = g
        size = 1
        while size > 0:
            bw = hv[0]
            u = hn[0]
            size -= 1
            if size > 0:  # the last entry sifts down from the top
                lv = hv[size]
                ln = hn[size]
                i = 0
                while True:
                    ch = 2 * i + 1
                    if ch >= size:
                        break
                    if ch + 1 < size and hv[ch + 1] > hv[ch]:
                        ch += 1
                    if hv[ch] <= lv:
                        break
                    hv[i] = hv[ch]
                    hn[i] = hn[ch]
                    i = ch
                hv[i] = lv
                hn[i] = ln
            if bw < wide[u]:
                continue
            for e in range(deg[u], deg[u + 1]):
                v = nbr[e]
                x = bw if bw < nbw[e] else nbw[e]
                if v != o and x > wide[v]:
                    wide[v] = x
                    i = size
                    size += 1
                    while i > 0:
                        par = (i - 1) // 2
                        if hv[par] >= x:
                            break
                        hv[i] = hv[par]
                        hn[i] = hn[par]
                        i = par
                    hv[i] = x
                    hn[i] = v
    # the edges of `own`, inside to outside: those with `a` in it, then those with `b`
    value = np.empty(c)
    inner = np.empty(c, dtype=np.int64)
    outer = np.empty(c, dtype=np.int64)
    r = 0
    for side in range(2):
        for t in range(c):
            a = ca[t]
            b = cb[t]
            v = cv[t]
            if side == 1:
                a, b = b, a
                v = cu[t]
            if roots[a] != own:
                continue
            x = wide[v]
            x = w[t] if w[t] < x else x
            if np.isfinite(x):
                value[r] = x
                inner[r] = a
                outer[r] = b
                r += 1
    return value[:r], inner[:r], outer[:r]


@_jit
def nb_exits(Vf, roots, ny, nx, own, goal):
    """The edges out of basin ``own``, rated by the widest route on to basin ``goal``.

    Same result as ``CellGraph.exits``: ``(value, inner, outer)`` in the order of the
    4-neighbour edges ``CellGraph._face_edges``, those with their first cell in ``own`` first.
    """
    n = ny * nx
    # the edges between two basins, both ends free, in the order of CellGraph._face_edges:
    # those along the rows (to k + 1), then those down the columns (to k + nx), each row by row
    cells = np.empty(ny * (nx - 1) + (ny - 1) * nx, dtype=np.int64)
    c_row = _crossing_step(Vf, roots, 1, True, nx, cells, 0)
    c = _crossing_step(Vf, roots, nx, False, nx, cells, c_row)
    ca = cells[:c]
    cb = ca + 1
    cb[c_row:] += nx - 1
    return _rate_exits(Vf, roots, ca, cb, n, own, goal)


_SQRT2 = np.sqrt(2.0)


@_jit
def _before(dist, u, v):
    """Heap order: shorter first, then the lower cell index."""
    return dist[u] < dist[v] or (dist[u] == dist[v] and u < v)


@_jit
def nb_geodesic(Vf, region, level, start, goal, ny, nx):
    """Shortest 8-neighbour path from ``start`` to ``goal`` over the allowed cells.

    A cell is allowed when it is in ``region`` with ``Vf ≥ level``, or is ``start`` or
    ``goal``; steps cost 1 and √2. Dijkstra from ``goal`` with a binary heap, stopped once
    ``start`` is settled; lengths add up step by step in floating point, as SciPy's do, and
    a distance only changes when strictly shorter. Ties go to the lower cell index, so the
    path is deterministic. Returns the cells from ``start`` to ``goal``, empty when there
    is no path.
    """
    n = ny * nx
    state = np.zeros(n, dtype=np.uint8)  # 0 unseen, 1 in the heap, 2 settled
    dist = np.empty(n)
    pred = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    heap = np.empty(n, dtype=np.int64)
    dist[goal] = 0.0
    pred[goal] = goal
    heap[0] = goal
    pos[goal] = 0
    state[goal] = 1
    size = 1
    found = False
    while size > 0:
        u = heap[0]
        state[u] = 2
        size -= 1
        if size > 0:
            last = heap[size]
            i = 0
            while True:
                ch = 2 * i + 1
                if ch >= size:
                    break
                if ch + 1 < size and _before(dist, heap[ch + 1], heap[ch]):
                    ch += 1
                if not _before(dist, heap[ch], last):
                    break
                heap[i] = heap[ch]
                pos[heap[i]] = i
                i = ch
            heap[i] = last
            pos[last] = i
        if u == start:
            found = True
            break
        j, i0 = divmod(u, nx)
        for dj in range(-1, 2):
            jj = j + dj
            if jj < 0 or jj >= ny:
                continue
            for di in range(-1, 2):
                ii = i0 + di
                if (dj == 0 and di == 0) or ii < 0 or ii >= nx:
                    continue
                v = jj * nx + ii
                sv = state[v]
                if sv == 2:
                    continue
                if sv == 0 and v != start and v != goal and not (region[v] and Vf[v] >= level):
                    continue
                nd = dist[u] + (_SQRT2 if dj != 0 and di != 0 else 1.0)
                if sv == 1 and nd >= dist[v]:
                    continue
                dist[v] = nd
                pred[v] = u
                if sv == 0:
                    state[v] = 1
                    i = size
                    size += 1
                else:
                    i = pos[v]
                while i > 0:  # sift up
                    par = (i - 1) // 2
                    if not _before(dist, v, heap[par]):
                        break
                    heap[i] = heap[par]
                    pos[heap[i]] = i
                    i = par
                heap[i] = v
                pos[v] = i
    if not found:
        return np.empty(0, dtype=np.int64)
    m = 1
    k = start
    while k != goal:
        k = pred[k]
        m += 1
    path = np.empty(m, dtype=np.int64)
    k = start
    for t in range(m):
        path[t] = k
        k = pred[k]
    return path


@_jit
def nb_farthest_visible(pts, x, allowed, ox, oy, h, ny, nx):
    """The last index k with the segment from ``x`` to ``pts[k]`` over ``allowed`` cells.

    Same sampling and rounding as ``CellGraph.farthest_visible``; 0 if none is in sight.
    """
    npts = pts.shape[0]
    d = 0.0
    for k in range(npts):
        dx = pts[k, 0] - x[0]
        dy = pts[k, 1] - x[1]
        r = np.sqrt(dx * dx + dy * dy)
        if r > d:
            d = r
    m = max(2, int(np.ceil(d / (0.5 * h))))
    for k in range(npts - 1, -1, -1):
        dx = pts[k, 0] - x[0]
        dy = pts[k, 1] - x[1]
        ok = True
        for s in range(1, m + 1):
            t = s / m
            px = x[0] + t * dx
            py = x[1] + t * dy
            i = min(max(int(np.floor((px - ox) / h)), 0), nx - 1)
            j = min(max(int(np.floor((py - oy) / h)), 0), ny - 1)
            if not allowed[j * nx + i]:
                ok = False
                break
        if ok:
            return k
    return 0


@_jit
def nb_ascent(up, start, n):
    """``start`` and up to ``n`` cells of steepest ascent after it."""
    chain = np.empty(n + 1, dtype=np.int64)
    chain[0] = start
    m = 1
    for _ in range(n):
        nxt = up[chain[m - 1]]
        if nxt == chain[m - 1]:
            break
        chain[m] = nxt
        m += 1
    return chain[:m]


# -- the 3-D twins: cells numbered (z·ny + y)·nx + x, 26 neighbours, 6 faces ----------------


@_jit
def _up_clamped3(Vf, nz, ny, nx, z, j, i, up):
    """``up`` of a cell on the grid's surface: its neighbours clamped to the grid."""
    k = (z * ny + j) * nx + i
    best = k
    bv = Vf[k]
    for dz in range(-1, 2):
        zz = min(max(z + dz, 0), nz - 1)
        for dy in range(-1, 2):
            jj = min(max(j + dy, 0), ny - 1)
            for dx in range(-1, 2):
                ii = min(max(i + dx, 0), nx - 1)
                q = (zz * ny + jj) * nx + ii
                vq = Vf[q]
                if vq > bv or (vq == bv and q > best and bv > -np.inf):
                    best = q
                    bv = vq
    up[k] = best


@_jit
def nb_basins3(Vf, nz, ny, nx, up, roots):
    """Steepest 26-neighbour ascent (``up``) and the maximum each cell climbs to (``roots``).

    The 3-D ``nb_basins``: cells ordered by ``(V, index)`` (ties to the larger index; a
    blocked cell, −inf, points to its highest neighbour, to itself when all are blocked),
    the neighbours of a cell on the grid's surface clamped to the grid. The order in which
    the neighbours are looked at does not matter (the largest in that order wins), so the
    inner cells run over a table of flat offsets.
    """
    plane = ny * nx
    off = np.empty(26, dtype=np.int64)
    m = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                if dz != 0 or dy != 0 or dx != 0:
                    off[m] = dz * plane + dy * nx + dx
                    m += 1
    for z in range(nz):
        for j in range(ny):
            if z == 0 or z == nz - 1 or j == 0 or j == ny - 1 or nx < 3:
                for i in range(nx):
                    _up_clamped3(Vf, nz, ny, nx, z, j, i, up)
                continue
            _up_clamped3(Vf, nz, ny, nx, z, j, 0, up)
            _up_clamped3(Vf, nz, ny, nx, z, j, nx - 1, up)
            base = (z * ny + j) * nx
            for i in range(1, nx - 1):
                k = base + i
                best = k
                bv = Vf[k]
                if bv == -np.inf:
                    for t in range(26):
                        q = k + off[t]
                        vq = Vf[q]
                        if vq > bv or (vq == bv and q > best and bv > -np.inf):
                            best = q
                            bv = vq
                else:
                    for t in range(26):
                        q = k + off[t]
                        vq = Vf[q]
                        if vq > bv or (vq == bv and q > best):
                            best = q
                            bv = vq
                up[k] = best
    _follow_up(up, roots)


@_jit
def _crossing_axis(Vf, roots, step, extent, cells, c):
    """Append the cells k of the edges (k, k + ``step``) between two free cells of different
    basins to ``cells[c:]``, in increasing k; returns the new count.

    ``step`` is the cell step along one array axis of ``extent`` cells: pairs from the
    axis' last slice, ``(k // step) % extent == extent − 1``, are no edges. Blocks of
    ``_BLOCK`` pairs without a crossing are skipped after a branch-free count.
    """
    m = roots.size - step
    ra, rb = roots[:m], roots[step:]
    va, vb = Vf[:m], Vf[step:]
    for blk in range((m + _BLOCK - 1) // _BLOCK):
        k0 = blk * _BLOCK
        if k0 + _BLOCK <= m:
            hits = 0
            for t in range(_BLOCK):
                k = k0 + t
                hits += (ra[k] != rb[k]) & (np.abs(va[k]) < np.inf) & (np.abs(vb[k]) < np.inf)
            if hits == 0:
                continue
        for k in range(k0, min(k0 + _BLOCK, m)):
            if (
                ra[k] != rb[k]
                and np.abs(va[k]) < np.inf
                and np.abs(vb[k]) < np.inf
                and (k // step) % extent != extent - 1
            ):
                cells[c] = k
                c += 1
    return c


@_jit
def nb_exits3(Vf, roots, nz, ny, nx, own, goal):
    """The 3-D ``nb_exits``: the 6-neighbour edges out of basin ``own``, rated by the widest
    route on to basin ``goal``; the same result as ``CellGraph.exits``."""
    n = nz * ny * nx
    # the crossing edges in the order of CellGraph._face_edges: the x steps (to k + 1),
    # then the y steps (to k + nx), then the z steps (to k + nx·ny), each in cell order
    cells = np.empty(nz * ny * (nx - 1) + nz * (ny - 1) * nx + (nz - 1) * ny * nx, np.int64)
    c1 = _crossing_axis(Vf, roots, 1, nx, cells, 0)
    c2 = _crossing_axis(Vf, roots, nx, ny, cells, c1)
    c = _crossing_axis(Vf, roots, nx * ny, nz, cells, c2)
    ca = cells[:c]
    cb = ca.copy()
    cb[:c1] += 1
    cb[c1:c2] += nx
    cb[c2:] += nx * ny
    return _rate_exits(Vf, roots, ca, cb, n, own, goal)


# step lengths by the number of axes a step moves along
_LENGTH3 = np.array([0.0, 1.0, np.sqrt(2.0), np.sqrt(3.0)])


@_jit
def nb_geodesic3(Vf, region, level, start, goal, nz, ny, nx):
    """The 3-D ``nb_geodesic``: the shortest 26-neighbour path from ``start`` to ``goal``.

    Steps cost 1, √2 and √3; allowed cells, the order of the search and the ties are as in
    ``nb_geodesic``. Returns the cells from ``start`` to ``goal``, empty when there is none.
    The heap is written out here as in ``nb_geodesic``: as called helpers it took a fifth
    (3-D, 30 cells) to a third (2-D, 128 cells) longer.
    """
    n = nz * ny * nx
    plane = ny * nx
    state = np.zeros(n, dtype=np.uint8)  # 0 unseen, 1 in the heap, 2 settled
    dist = np.empty(n)
    pred = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    heap = np.empty(n, dtype=np.int64)
    dist[goal] = 0.0
    pred[goal] = goal
    heap[0] = goal
    pos[goal] = 0
    state[goal] = 1
    size = 1
    found = False
    while size > 0:
        u = heap[0]
        state[u] = 2
        size -= 1
        if size > 0:
            last = heap[size]
            i = 0
            while True:
                ch = 2 * i + 1
                if ch >= size:
                    break
                if ch + 1 < size and _before(dist, heap[ch + 1], heap[ch]):
                    ch += 1
                if not _before(dist, heap[ch], last):
                    break
                heap[i] = heap[ch]
                pos[heap[i]] = i
                i = ch
            heap[i] = last
            pos[last] = i
        if u == start:
            found = True
            break
        z, r = divmod(u, plane)
        j, i0 = divmod(r, nx)
        for dz in range(-1, 2):
            zz = z + dz
            if zz < 0 or zz >= nz:
                continue
            for dj in range(-1, 2):
                jj = j + dj
                if jj < 0 or jj >= ny:
                    continue
                for di in range(-1, 2):
                    ii = i0 + di
                    moves = abs(dz) + abs(dj) + abs(di)
                    if moves == 0 or ii < 0 or ii >= nx:
                        continue
                    v = (zz * ny + jj) * nx + ii
                    sv = state[v]
                    if sv == 2:
                        continue
                    if sv == 0 and v != start and v != goal and not (region[v] and Vf[v] >= level):
                        continue
                    nd = dist[u] + _LENGTH3[moves]
                    if sv == 1 and nd >= dist[v]:
                        continue
                    dist[v] = nd
                    pred[v] = u
                    if sv == 0:
                        state[v] = 1
                        i = size
                        size += 1
                    else:
                        i = pos[v]
                    while i > 0:  # sift up
                        par = (i - 1) // 2
                        if not _before(dist, v, heap[par]):
                            break
                        heap[i] = heap[par]
                        pos[heap[i]] = i
                        i = par
                    heap[i] = v
                    pos[v] = i
    if not found:
        return np.empty(0, dtype=np.int64)
    m = 1
    k = start
    while k != goal:
        k = pred[k]
        m += 1
    path = np.empty(m, dtype=np.int64)
    k = start
    for t in range(m):
        path[t] = k
        k = pred[k]
    return path


@_jit
def nb_farthest_visible3(pts, x, allowed, origin, h, nz, ny, nx):
    """The 3-D ``nb_farthest_visible``: the last index k with the segment from ``x`` to
    ``pts[k]`` over ``allowed`` cells (``origin``: the grid's corner, x, y, z); the same
    sampling and rounding as ``CellGraph.farthest_visible``, 0 if none is in sight."""
    npts = pts.shape[0]
    d = 0.0
    for k in range(npts):
        dx = pts[k, 0] - x[0]
        dy = pts[k, 1] - x[1]
        dz = pts[k, 2] - x[2]
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        if r > d:
            d = r
    m = max(2, int(np.ceil(d / (0.5 * h))))
    for k in range(npts - 1, -1, -1):
        dx = pts[k, 0] - x[0]
        dy = pts[k, 1] - x[1]
        dz = pts[k, 2] - x[2]
        ok = True
        for s in range(1, m + 1):
            t = s / m
            i = min(max(int(np.floor((x[0] + t * dx - origin[0]) / h)), 0), nx - 1)
            j = min(max(int(np.floor((x[1] + t * dy - origin[1]) / h)), 0), ny - 1)
            kz = min(max(int(np.floor((x[2] + t * dz - origin[2]) / h)), 0), nz - 1)
            if not allowed[(kz * ny + j) * nx + i]:
                ok = False
                break
        if ok:
            return k
    return 0


@_jit
def nb_reach_discs(x, P, V, S, mode, pursuer_speed, reach, speed, cap, delta, gap):
    """The grown discs (:meth:`~.poisson_parts.DiscModel.grown`), compiled: centres (L, d)
    and radii (L,) of the pursuers' discs grown into the Apollonius regions (balls in 3-D)
    they reach first. ``mode`` 0 takes ``pursuer_speed`` for every pursuer, 1 the norm of
    its velocity ``V[i]``, 2 the part of ``V[i]`` toward the evader, 3 the given speed
    ``S[i]``; ``gap`` is the nearest a grown disc may come to the evader (2h). The same
    operations in the same order as the NumPy code, so the same numbers."""
    L, d = P.shape
    C = np.empty((L, d))
    R = np.empty(L)
    for i in range(L):
        D2 = 0.0
        for c in range(d):
            o = P[i, c] - x[c]
            D2 += o * o
        D = np.sqrt(D2)
        if not D > 1e-12:
            for c in range(d):
                C[i, c] = P[i, c]
            R[i] = 0.0 + delta
            continue
        if mode == 0:
            s = pursuer_speed
        elif mode == 1:
            s2 = 0.0
            for c in range(d):
                s2 += V[i, c] * V[i, c]
            s = np.sqrt(s2)
        elif mode == 2:
            toward = 0.0
            for c in range(d):
                toward += V[i, c] * ((P[i, c] - x[c]) / D)
            s = max(-toward, 0.0)
        else:
            s = S[i]
        k = reach * s / speed
        rho = cap
        if k < 1.0:
            rho = min(k * D / (1.0 - k * k), cap)
        near = max(delta, min(delta + k * D / (1.0 + k), D - gap))
        r = rho + delta
        R[i] = r
        for c in range(d):
            C[i, c] = P[i, c] + (r - near) * ((P[i, c] - x[c]) / D)
    return C, R
