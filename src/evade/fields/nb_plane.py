"""Compiled kernels of the planar field that are not solver code (Numba, cached on disk):
the extension of V past the free cells, the windowed sampling of V and ∇V, the masked
arg-max and the equilibrium's parabola offsets, the warm start's time extrapolation and
repair, and the solved field's arrays in one pass. Imported only when Numba is there.

Each has a NumPy twin in :mod:`evade.fields`, the path taken without Numba.
:func:`nb_argmax_where`, :func:`nb_extrapolate` and :func:`_lowest` work on arrays of any
shape and are used in 3-D too.
"""

import numpy as np

from ..solver.nb_common import _jit


@_jit
def _extend_cell(E, known, j, i):
    """One unknown cell of a layer of the extension: the mean over its known face
    neighbours of the linear extrapolation through the next cell beyond (``2·v1 − v2``),
    or of the neighbour's value where that one is unknown; left as it is without a known
    neighbour."""
    ny, nx = E.shape
    acc = 0.0
    cnt = 0
    for d in range(4):
        dj = 1 if d == 2 else (-1 if d == 3 else 0)
        di = 1 if d == 0 else (-1 if d == 1 else 0)
        j1, i1 = j + dj, i + di
        if j1 < 0 or j1 >= ny or i1 < 0 or i1 >= nx or not known[j1, i1]:
            continue
        v1 = E[j1, i1]
        j2, i2 = j1 + dj, i1 + di
        if 0 <= j2 < ny and 0 <= i2 < nx and known[j2, i2]:
            acc += 2.0 * v1 - E[j2, i2]
        else:
            acc += v1
        cnt += 1
    if cnt > 0:
        E[j, i] = acc / cnt


@_jit
def nb_extend(V, layers):
    """Fill NaN cells next to known ones, layer by layer (as :func:`.fields.solution.extend`)."""
    return _extend_until(V, layers, np.ones(V.shape, dtype=np.bool_))


@_jit
def _lowest(W):
    """The smallest known (not NaN) value of ``W``; inf when there is none."""
    lo = np.inf
    for v in W.ravel():
        if not np.isnan(v) and v < lo:
            lo = v
    return lo


@_jit
def nb_window_sample_at(V, active, use_active, h, x0, y0, P, window, layers, out):
    """:func:`nb_window_sample` at the points ``P`` (n, 2) of a grid with origin
    ``(x0, y0)``: the bilinear cell and weights found as ``fields.solution._locate`` does."""
    ny, nx = V.shape
    n = P.shape[0]
    i0 = np.empty(n, dtype=np.int64)
    j0 = np.empty(n, dtype=np.int64)
    tx = np.empty(n)
    ty = np.empty(n)
    for k in range(n):
        fx = min(max((P[k, 0] - x0) / h - 0.5, 0.0), nx - 1.0)
        fy = min(max((P[k, 1] - y0) / h - 0.5, 0.0), ny - 1.0)
        i0[k] = min(int(np.floor(fx)), max(nx - 2, 0))
        j0[k] = min(int(np.floor(fy)), max(ny - 2, 0))
        tx[k] = fx - i0[k]
        ty[k] = fy - j0[k]
    nb_window_sample(V, active, use_active, h, i0, j0, tx, ty, window, layers, out)


@_jit
def nb_window_sample(V, active, use_active, h, i0, j0, tx, ty, window, layers, out):
    """Bilinear samples of the extended V and of its central-difference gradient at points.

    The compiled twin of :func:`evade.fields.solution.window_samples`: for point ``k`` the
    cells within ``window`` of ``(j0[k], i0[k])`` are extended by ``layers`` (as
    :func:`nb_extend`) and ``out[k] = (V, ∂V/∂x, ∂V/∂y)`` interpolated there, the
    differences taken as ``numpy.gradient`` takes them (one-sided at the window's edge).
    ``active`` marks known cells when ``use_active``, else NaN in ``V`` does.
    """
    ny, nx = V.shape
    for k in range(i0.size):
        ja, jb = max(j0[k] - window, 0), min(j0[k] + window + 2, ny)
        ia, ib = max(i0[k] - window, 0), min(i0[k] + window + 2, nx)
        W = np.empty((jb - ja, ib - ia))
        for j in range(ja, jb):
            for i in range(ia, ib):
                ok = active[j, i] if use_active else True
                W[j - ja, i - ia] = V[j, i] if ok else np.nan
        E = nb_extend(W, layers)
        m, n = E.shape
        lo = _lowest(W)
        for j in range(m):
            for i in range(n):
                if not np.isfinite(E[j, i]):
                    E[j, i] = lo
        jj, ii = j0[k] - ja, i0[k] - ia
        acc = np.zeros(3)
        for dj in range(2):
            for di in range(2):
                j = min(jj + dj, m - 1)
                i = min(ii + di, n - 1)
                w = (tx[k] if di else 1.0 - tx[k]) * (ty[k] if dj else 1.0 - ty[k])
                if n == 1:
                    gx = 0.0
                elif i == 0:
                    gx = (E[j, 1] - E[j, 0]) / h
                elif i == n - 1:
                    gx = (E[j, n - 1] - E[j, n - 2]) / h
                else:
                    gx = (E[j, i + 1] - E[j, i - 1]) / (2.0 * h)
                if m == 1:
                    gy = 0.0
                elif j == 0:
                    gy = (E[1, i] - E[0, i]) / h
                elif j == m - 1:
                    gy = (E[m - 1, i] - E[m - 2, i]) / h
                else:
                    gy = (E[j + 1, i] - E[j - 1, i]) / (2.0 * h)
                acc[0] += w * E[j, i]
                acc[1] += w * gx
                acc[2] += w * gy
        out[k, 0] = acc[0]
        out[k, 1] = acc[1]
        out[k, 2] = acc[2]


@_jit
def nb_argmax_where(V, mask):
    """The flat index of the largest ``V`` where ``mask`` (the first on ties; −1: none)."""
    fv = V.ravel()
    fm = mask.ravel()
    best = -1
    bv = -np.inf
    for k in range(fv.size):
        if fm[k] and (best < 0 or fv[k] > bv):
            best = k
            bv = fv[k]
    return best


@_jit
def nb_extrapolate(V, prior, out):
    """``out ← 2·V − prior`` where both are known (not NaN), ``V`` where only it is, else 0."""
    fv, fp, fo = V.ravel(), prior.ravel(), out.ravel()
    for k in range(fv.size):
        v = fv[k]
        if np.isnan(v):
            fo[k] = 0.0
        elif np.isnan(fp[k]):
            fo[k] = v
        else:
            fo[k] = 2.0 * v - fp[k]


@_jit
def _extend_until(V, layers, need):
    """Fill NaN cells next to known ones, layer by layer (``layers`` at most, as
    :func:`.fields.solution.extend`), stopping after the layer that makes every ``need``
    cell known: a cell's value is set once, at the first layer that reaches it, so the cells
    asked for have the values the full ``layers`` would give them (others may stay NaN).
    :func:`nb_extend` asks for every cell."""
    E = V.copy()
    ny, nx = E.shape
    known = np.empty((ny, nx), dtype=np.bool_)
    for _ in range(layers):
        missing = 0
        wanted = 0
        for j in range(ny):
            for i in range(nx):
                known[j, i] = not np.isnan(E[j, i])
                if not known[j, i]:
                    missing += 1
                    if need[j, i]:
                        wanted += 1
        if missing == 0 or wanted == 0:
            break
        for j in range(ny):
            for i in range(nx):
                if known[j, i]:
                    continue
                _extend_cell(E, known, j, i)
    return E


@_jit
def nb_fill_uncovered(x, V, now, before, boxes, margin):
    """Cells active ``now`` but not ``before`` (the ones a moving disc uncovered), in windows
    ``margin`` cells around each box ``(j0, j1, i0, i1)``, get ``V`` extended by ``margin``
    layers over the window (:func:`nb_extend`; still unknown: the window's smallest value).

    The extension of :func:`_extend_until` (the same values: each layer sets the unknown
    cells from the cells known before it, neighbours in the same order), done on the layer's
    front only: a layer can set only the unknown cells with a known face neighbour, which
    are the first layer's cells next to the cells known from the start and, after it, the
    unknown neighbours of the cells the layer before set. A cell's value reads only cells
    known before its layer, so the order within a layer does not matter.
    """
    ny, nx = x.shape
    for k in range(boxes.shape[0]):
        ja, jb = max(boxes[k, 0] - margin, 0), min(boxes[k, 1] + margin, ny)
        ia, ib = max(boxes[k, 2] - margin, 0), min(boxes[k, 3] + margin, nx)
        found = False
        for j in range(ja, jb):
            for i in range(ia, ib):
                if now[j, i] and not before[j, i]:
                    found = True
                    break
            if found:
                break
        if not found:
            continue
        m, n = jb - ja, ib - ia
        E = np.empty((m, n))
        known = np.empty((m, n), dtype=np.bool_)
        need = np.empty((m, n), dtype=np.bool_)
        queued = np.zeros((m, n), dtype=np.bool_)  # in a front already
        front = np.empty(m * n, dtype=np.int64)  # the cells of this layer (flat in the window)
        after = np.empty(m * n, dtype=np.int64)  # the next layer's
        fill = np.empty(m * n, dtype=np.int64)  # the cells to fill
        lo = np.inf  # the window's smallest known value (as _lowest)
        wanted = 0  # cells to fill still unknown
        nfill = 0
        for a in range(m):
            for c in range(n):
                v = V[ja + a, ia + c]
                E[a, c] = v
                kn = not np.isnan(v)
                known[a, c] = kn
                if kn and v < lo:
                    lo = v
                nd = now[ja + a, ia + c] and not before[ja + a, ia + c]
                need[a, c] = nd
                if nd:
                    fill[nfill] = a * n + c
                    nfill += 1
                    if not kn:
                        wanted += 1
        nf = 0
        if wanted > 0:
            for a in range(m):
                for c in range(n):
                    if known[a, c]:
                        continue
                    if (
                        (c + 1 < n and known[a, c + 1])
                        or (c > 0 and known[a, c - 1])
                        or (a + 1 < m and known[a + 1, c])
                        or (a > 0 and known[a - 1, c])
                    ):
                        front[nf] = a * n + c
                        queued[a, c] = True
                        nf += 1
        for _ in range(margin):
            if wanted == 0 or nf == 0:
                break
            for t in range(nf):
                a, c = front[t] // n, front[t] % n
                _extend_cell(E, known, a, c)
            # the cells set in this layer are known from the next one on
            for t in range(nf):
                a, c = front[t] // n, front[t] % n
                known[a, c] = True
                if need[a, c]:
                    wanted -= 1
            nn = 0
            for t in range(nf):
                a, c = front[t] // n, front[t] % n
                for d in range(4):
                    a1 = a + (1 if d == 2 else (-1 if d == 3 else 0))
                    c1 = c + (1 if d == 0 else (-1 if d == 1 else 0))
                    if 0 <= a1 < m and 0 <= c1 < n and not known[a1, c1] and not queued[a1, c1]:
                        queued[a1, c1] = True
                        after[nn] = a1 * n + c1
                        nn += 1
            front, after = after, front
            nf = nn
        for t in range(nfill):
            a, c = fill[t] // n, fill[t] % n
            e = E[a, c]
            x[ja + a, ia + c] = e if np.isfinite(e) else lo


@_jit
def nb_equilibrium(V, mask):
    """The largest ``V`` where ``mask``: ``(flat index, dx, dy)`` with the offsets (in cells)
    of the vertices of the parabolas through it and its neighbours in x and y (neighbours off
    the mask count as −inf; 0 at the grid's edge). Index −1 when the mask is empty."""
    ny, nx = V.shape
    k = nb_argmax_where(V, mask)
    if k < 0:
        return -1, 0.0, 0.0
    j, i = k // nx, k % nx
    c = V[j, i]
    d = np.zeros(2)
    for axis in range(2):
        n = nx if axis == 0 else ny
        m = i if axis == 0 else j
        if m == 0 or m == n - 1:
            continue
        if axis == 0:
            lo = V[j, i - 1] if mask[j, i - 1] else -np.inf
            hi = V[j, i + 1] if mask[j, i + 1] else -np.inf
        else:
            lo = V[j - 1, i] if mask[j - 1, i] else -np.inf
            hi = V[j + 1, i] if mask[j + 1, i] else -np.inf
        d[axis] = _parabola_offset(lo, c, hi)
    return k, d[0], d[1]


@_jit
def _parabola_offset(lo, mid, hi):
    """:func:`evade.core.numeric.parabola_offset`, compiled."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return 0.0
    den = lo - 2.0 * mid + hi
    if not den < 0:
        return 0.0
    return min(max(0.5 * (lo - hi) / den, -0.5), 0.5)


@_jit
def nb_solution_arrays(V, area, phi_c, inv_h2, Vout, active, frac, free):
    """One pass for a solved field's arrays: ``Vout`` (V, NaN without free area), ``active``
    (free area > 0), ``frac`` (area / h², float32) and ``free`` (active with a free centre)."""
    fv, fa, fp = V.ravel(), area.ravel(), phi_c.ravel()
    fo, fact, ff, ffree = Vout.ravel(), active.ravel(), frac.ravel(), free.ravel()
    for k in range(fv.size):
        on = fa[k] > 0.0
        fact[k] = on
        fo[k] = fv[k] if on else np.nan
        ff[k] = fa[k] * inv_h2
        ffree[k] = on and fp[k] < 0.0


@_jit
def nb_look(x, candidates, active, h, x0, y0, P, window, layers, out):
    """What the accuracy rule looks at in an iterate ``x``, in one call:
    :func:`nb_equilibrium` over the ``candidates`` (returned) and
    :func:`nb_window_sample_at` of ``x`` (known where ``active``) at the points ``P`` into
    ``out``."""
    k, dx, dy = nb_equilibrium(x, candidates)
    nb_window_sample_at(x, active, True, h, x0, y0, P, window, layers, out)
    return k, dx, dy
