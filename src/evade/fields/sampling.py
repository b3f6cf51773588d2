"""Sampling a solved field: the NumPy references and the samplers per dimension.

A solved field is sampled (values, gradients), searched for its equilibrium N and watched by
the accuracy rule in a way that depends on its dimension: :data:`PLANE` (bilinear, from
windows of cells or the whole extended grid) and :data:`SPACE` (trilinear, straight from the
cells when it can, else from a block). A solution chooses one by its field's dimension.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.numeric import parabola_offset
from ..discretization.planar import box_cells

__all__ = [
    "EXTENSION_LAYERS",
    "LOCAL_POINTS",
    "PLANE",
    "QUICK_POINTS",
    "SPACE",
    "WARM_LAYERS",
    "WINDOW",
    "equilibrium_of",
    "extend",
    "extend_nd",
    "extrapolated",
    "sampler",
    "window_samples",
]

# layers of cells outside the free region that get extrapolated values (for interpolation)
EXTENSION_LAYERS = 3
# value/gradient at a few points work on windows of cells around them, this many cells wider
# on every side (more than the 2·layers + 2 cells the extension and the central differences
# reach, so the window's numbers are the whole grid's)
WINDOW = 10
# up to this many points, a planar solution samples windows around each
LOCAL_POINTS = 16
# up to this many points, a spatial solution samples straight from the cells when it can
QUICK_POINTS = 64
# layers of extrapolation that fill the cells a moving disc or ball uncovers, for a warm start
WARM_LAYERS = 8
_NO_MASK = np.zeros((1, 1), dtype=bool)


def _locate(o, P: np.ndarray):
    fx = np.clip((P[:, 0] - o.origin[0]) / o.h - 0.5, 0.0, o.nx - 1.0)
    fy = np.clip((P[:, 1] - o.origin[1]) / o.h - 0.5, 0.0, o.ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(int), max(o.nx - 2, 0))
    j0 = np.minimum(np.floor(fy).astype(int), max(o.ny - 2, 0))
    return i0, j0, fx - i0, fy - j0


def window_samples(
    o, V, active, P: np.ndarray, which: tuple[int, ...], use_numba: bool = HAVE_NUMBA
) -> list[np.ndarray]:
    """Bilinear samples of the extended V (0), ∂V/∂x (1) and ∂V/∂y (2) at the points ``P``,
    each from a window of ±``WINDOW`` cells around it (the same numbers as the whole-grid
    extension gives, at O(1) cost per point).

    ``V`` holds the cell values of grid ``o``; with ``active`` given, cells where it is False
    count as unknown (else ``V`` is NaN there already).
    """
    if use_numba:
        from .nb_plane import nb_window_sample_at

        res = np.empty((len(P), 3))
        use = active is not None
        act = active if use else _NO_MASK
        x0, y0 = o.origin
        nb_window_sample_at(
            V, act, use, float(o.h), float(x0), float(y0), np.ascontiguousarray(P, dtype=float),
            WINDOW, EXTENSION_LAYERS, res,
        )  # fmt: skip
        return [res[:, w] for w in which]
    i0, j0, tx, ty = _locate(o, P)
    out = [np.empty(len(P)) for _ in which]
    W = WINDOW
    for k in range(len(P)):
        ja, jb = max(j0[k] - W, 0), min(j0[k] + W + 2, o.ny)
        ia, ib = max(i0[k] - W, 0), min(i0[k] + W + 2, o.nx)
        Vw = V[ja:jb, ia:ib]
        if active is not None:
            Vw = np.where(active[ja:jb, ia:ib], Vw, np.nan)
        E = extend(Vw, EXTENSION_LAYERS)
        fields = [E]
        if 1 in which or 2 in which:
            gy, gx = np.gradient(E, o.h) if min(E.shape) > 1 else (E * 0, E * 0)
            fields += [gx, gy]
        jj, ii = np.array([j0[k] - ja]), np.array([i0[k] - ia])
        for n, w in enumerate(which):
            out[n][k] = _bilinear(fields[w], jj, ii, tx[k : k + 1], ty[k : k + 1], o)[0]
    return out


def equilibrium_of(
    o, V: np.ndarray, mask: np.ndarray, use_numba: bool = HAVE_NUMBA
) -> tuple[int, np.ndarray]:
    """The best cell of ``V`` among the ``mask`` cells (its flat index) and N there, refined
    by a parabola through its neighbours in x and in y (cells off the mask count as −inf)."""
    if use_numba:
        from .nb_plane import nb_equilibrium

        k, dx, dy = nb_equilibrium(V, mask)
        j, i = divmod(max(int(k), 0), V.shape[1])
        return int(k), np.array([o.xc[i] + dx * o.h, o.yc[j] + dy * o.h])
    k = int(np.argmax(np.where(mask, V, -np.inf)))
    ny, nx = V.shape
    j, i = divmod(max(k, 0), nx)
    win = V[max(j - 1, 0) : j + 2, max(i - 1, 0) : i + 2]
    Vm = np.where(mask[max(j - 1, 0) : j + 2, max(i - 1, 0) : i + 2], win, -np.inf)
    jj, ii = j - max(j - 1, 0), i - max(i - 1, 0)
    dx = _vertex(Vm, jj, ii, axis=1) if 0 < i < nx - 1 else 0.0
    dy = _vertex(Vm, jj, ii, axis=0) if 0 < j < ny - 1 else 0.0
    return k, np.array([o.xc[i] + dx * o.h, o.yc[j] + dy * o.h])


def _bilinear(F, j0, i0, tx, ty, o) -> np.ndarray:
    j1 = np.minimum(j0 + 1, F.shape[0] - 1)
    i1 = np.minimum(i0 + 1, F.shape[1] - 1)
    return (
        F[j0, i0] * (1 - tx) * (1 - ty)
        + F[j0, i1] * tx * (1 - ty)
        + F[j1, i0] * (1 - tx) * ty
        + F[j1, i1] * tx * ty
    )


def _vertex(Vm: np.ndarray, j: int, i: int, axis: int) -> float:
    """The parabola vertex's offset (in cells) from cell (j, i) along ``axis``."""
    n = Vm.shape[axis]
    k = i if axis == 1 else j
    if k == 0 or k == n - 1:
        return 0.0
    if axis == 1:
        return parabola_offset(Vm[j, i - 1], Vm[j, i], Vm[j, i + 1])
    return parabola_offset(Vm[j - 1, i], Vm[j, i], Vm[j + 1, i])


def extend(V: np.ndarray, layers: int, use_numba: bool = HAVE_NUMBA) -> np.ndarray:
    """Fill NaN cells near the data by linear extrapolation (constant where only one layer).

    Each missing cell next to known ones takes the mean, over its known neighbours n1, of
    2·V(n1) − V(n2) (n2 the next cell the same way) or of V(n1) where n2 is unknown.
    """
    if use_numba:
        from .nb_plane import nb_extend

        E = nb_extend(np.ascontiguousarray(V, dtype=float), layers)
        if not np.isfinite(E).all():
            E[~np.isfinite(E)] = np.nanmin(V)
        return E
    return extend_nd(V, layers)


def extend_nd(V: np.ndarray, layers: int) -> np.ndarray:
    """:func:`extend` in any dimension (the NumPy reference, also the 3-D field's).

    Each missing cell next to known ones takes the mean over its known axis neighbours n1
    (the last axis first, + then −) of ``2·V(n1) − V(n2)`` or ``V(n1)`` where n2 is unknown;
    cells still unknown at the end get the smallest value of ``V``.
    """
    E = np.array(V, dtype=float)
    for _ in range(layers):
        known = np.isfinite(E)
        if known.all():
            break
        P = np.pad(E, 2, constant_values=np.nan)
        acc = np.zeros_like(E)
        cnt = np.zeros_like(E)
        core = [slice(2, 2 + n) for n in E.shape]
        for a in reversed(range(E.ndim)):
            for step in (1, -1):
                sl1, sl2 = list(core), list(core)
                sl1[a] = slice(2 + step, 2 + step + E.shape[a])
                sl2[a] = slice(2 + 2 * step, 2 + 2 * step + E.shape[a])
                v1, v2 = P[tuple(sl1)], P[tuple(sl2)]
                lin = np.where(np.isfinite(v2), 2 * v1 - v2, v1)
                ok = np.isfinite(v1)
                acc += np.where(ok, lin, 0.0)
                cnt += ok
        new = ~known & (cnt > 0)
        E[new] = acc[new] / cnt[new]
    if not np.isfinite(E).all():
        E[~np.isfinite(E)] = np.nanmin(V)
    return E


def _window(o, P: np.ndarray, margin: int):
    """The block of cells (slices per array axis) around the points ``P`` (n, 3), ``margin``
    cells wider on every side, or None when it would be most of the grid."""
    f = (P - np.array(o.origin)) / o.h - 0.5
    n = np.array([o.nx, o.ny, o.nz])
    lo = np.maximum(np.floor(f.min(axis=0)).astype(int) - margin, 0)
    hi = np.minimum(np.floor(f.max(axis=0)).astype(int) + 2 + margin, n)
    if np.prod(hi - lo) * 2 > np.prod(n):
        return None
    return tuple(slice(int(lo[a]), int(hi[a])) for a in (2, 1, 0))


def _trilinear(o, F: np.ndarray, P: np.ndarray, at=(0, 0, 0)) -> np.ndarray:
    """Trilinear interpolation in the cell values ``F``, a block of the grid whose first
    cell is ``at`` (k, j, i); the block must hold every point's eight cells."""
    n = np.array([o.nx, o.ny, o.nz])
    f = np.clip((P - np.array(o.origin)) / o.h - 0.5, 0.0, n - 1.0)
    i0 = np.minimum(np.floor(f).astype(int), np.maximum(n - 2, 0))
    t = f - i0
    out = np.zeros(len(P))
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                w = (
                    (t[:, 0] if dx else 1 - t[:, 0])
                    * (t[:, 1] if dy else 1 - t[:, 1])
                    * (t[:, 2] if dz else 1 - t[:, 2])
                )
                i = np.minimum(i0[:, 0] + dx, o.nx - 1) - at[2]
                j = np.minimum(i0[:, 1] + dy, o.ny - 1) - at[1]
                k = np.minimum(i0[:, 2] + dz, o.nz - 1) - at[0]
                out += w * F[k, j, i]
    return out


def _extended3(o, V: np.ndarray, window=None):
    """``(E, ∂x, ∂y, ∂z)``: ``V`` (NaN off the free cells) extended a few layers, and its
    central differences, on ``window`` (slices) or the whole grid."""
    W = V if window is None else V[window]
    if o.use_numba:
        from .nb_space import nb_extend3

        E = nb_extend3(np.ascontiguousarray(W), EXTENSION_LAYERS)
        if np.isnan(E).any():
            E[np.isnan(E)] = np.nanmin(W)
    else:
        E = extend_nd(W, EXTENSION_LAYERS)
    gz, gy, gx = (
        np.gradient(E, o.h, axis=a) if E.shape[a] >= 2 else np.zeros_like(E) for a in range(3)
    )
    return E, gx, gy, gz


def _equilibrium3(o, V: np.ndarray, candidates: np.ndarray):
    """``(cell, N)``: the highest candidate cell and N refined by a parabola per axis."""
    if o.use_numba:
        from .nb_plane import nb_argmax_where

        flat = int(nb_argmax_where(V, candidates))
    else:
        flat = int(np.argmax(np.where(candidates, V, -np.inf)))
    # an empty mask (balls over every free cell) gives −1: the first cell, as in the plane
    k, j, i = np.unravel_index(max(flat, 0), V.shape)
    Vm = _Masked(V, candidates)
    p = np.array([o.xc[i], o.yc[j], o.zc[k]])
    idx = [k, j, i]
    for axis, comp in ((2, 0), (1, 1), (0, 2)):  # array axis → coordinate
        m = idx[axis]
        if 0 < m < Vm.shape[axis] - 1:
            lo, hi = list(idx), list(idx)
            lo[axis] -= 1
            hi[axis] += 1
            p[comp] += o.h * parabola_offset(Vm[tuple(lo)], Vm[tuple(idx)], Vm[tuple(hi)])
    return flat, p


def _quick_samples(o, V: np.ndarray, active: np.ndarray, P: np.ndarray):
    """``(V, ∇V)`` at a few points straight from the cells (compiled) when every point
    is well inside the free cells (no extension needed), else None."""
    if not o.use_numba or len(P) > QUICK_POINTS:
        return None
    from .nb_space import nb_sample3

    val, grad, ok = np.empty(len(P)), np.empty((len(P), 3)), np.empty(len(P), dtype=bool)
    nb_sample3(V, active, np.array(o.origin), o.h, np.ascontiguousarray(P, dtype=float),
               val, grad, ok)  # fmt: skip
    return (val, grad) if ok.all() else None


def extrapolated(V: np.ndarray, prior: np.ndarray, use_numba: bool) -> np.ndarray:
    """``2·V − prior`` where both are known (not NaN), ``V`` where only it is, else 0."""
    if use_numba:
        from .nb_plane import nb_extrapolate

        out = np.empty_like(V)
        nb_extrapolate(V, prior, out)
        return out
    known = np.isfinite(V)
    return np.where(known & np.isfinite(prior), 2.0 * V - prior, np.where(known, V, 0.0))


def _in_time(field, prev) -> np.ndarray:
    """The previous V extrapolated in time where :attr:`extrapolate` is on and ``prev`` was
    itself warm-started, else the previous V (0 off its free cells)."""
    if field.extrapolate and prev.prior is not None:
        return extrapolated(prev.V, prev.prior, field.use_numba)
    return np.where(prev.active, prev.V, 0.0)


class _Masked:
    """``V`` read as −inf off ``mask`` (for the few neighbours N's refinement looks at)."""

    def __init__(self, V, mask):
        self.V, self.mask, self.shape = V, mask, V.shape

    def __getitem__(self, idx):
        return float(self.V[idx]) if self.mask[idx] else -np.inf


class _Look:
    """What the accuracy rule looks at in a 3-D iterate: N's cell, N, ∇V at the points."""

    def __init__(self, field, active, free, points):
        self.field = field
        self.active = active
        self.candidates = free if np.any(free) else active
        self.points = points
        self.window = None if points is None or len(points) == 0 else _window(
            field, points, WINDOW
        )  # fmt: skip

    def __call__(self, x: np.ndarray):
        o = self.field
        k, N = _equilibrium3(o, x, self.candidates)
        if self.points is None or len(self.points) == 0:
            return k, N, None
        quick = _quick_samples(o, x, self.active, self.points)
        if quick is not None:
            return k, N, quick[1]
        w = self.window
        V = np.where(self.active, x, np.nan) if w is None else np.where(
            self.active[w], x[w], np.nan
        )  # fmt: skip
        _, gx, gy, gz = _extended3(o, V)
        at = (0, 0, 0) if w is None else (w[0].start, w[1].start, w[2].start)
        return k, N, np.column_stack([_trilinear(o, F, self.points, at) for F in (gx, gy, gz)])


class _PlaneLook:
    """What the accuracy rule looks at in a planar iterate: N's cell, N, ∇V at the points."""

    def __init__(self, grid, active, candidates, points):
        self.grid, self.active, self.candidates, self.points = grid, active, candidates, points
        # compiled: N's cell and the samples in one call (equilibrium_of and window_samples)
        self._compiled = bool(HAVE_NUMBA and len(points) > 0)
        if self._compiled:
            self._P = np.ascontiguousarray(points, dtype=float)
            self._at = (float(grid.h), float(grid.origin[0]), float(grid.origin[1]))

    def __call__(self, x: np.ndarray):
        if self._compiled:
            from .nb_plane import nb_look

            o = self.grid
            res = np.empty((len(self._P), 3))
            k, dx, dy = nb_look(x, self.candidates, self.active, *self._at, self._P, WINDOW,
                                EXTENSION_LAYERS, res)  # fmt: skip
            j, i = divmod(max(int(k), 0), x.shape[1])
            return int(k), np.array([o.xc[i] + dx * o.h, o.yc[j] + dy * o.h]), res[:, 1:].copy()
        k, N = equilibrium_of(self.grid, x, self.candidates)
        if len(self.points) == 0:
            return k, N, None
        gx, gy = window_samples(self.grid, x, self.active, self.points, (1, 2))
        return k, N, np.column_stack([gx, gy])


class _Plane:
    """How a planar solution is sampled: bilinear, from windows of ±``WINDOW`` cells around
    a few points or from the whole extended grid; N from :func:`equilibrium_of`."""

    dim = 2
    #: a solution keeps each cell's free fraction (its grid's ``area_fraction``)
    fractions = True

    def extended(self, sol, window=None):
        """``(E, ∂x, ∂y)`` of the whole grid (made once per solution)."""
        if sol._full is None:
            E = extend(sol.V, EXTENSION_LAYERS)
            gy, gx = np.gradient(E, sol.field.h)
            sol._full = (E, gx, gy)
        return sol._full

    def sample(self, sol, P: np.ndarray, which: tuple[int, ...]) -> list[np.ndarray]:
        """Bilinear samples of the extended V (0), ∂V/∂x (1) and ∂V/∂y (2) at points.

        A few points (the controller's case) are served from small windows around them, so
        a step costs O(1) instead of a pass over the grid; the result is the same.
        """
        o = sol.field
        if sol._full is not None or len(P) > LOCAL_POINTS:
            i0, j0, tx, ty = _locate(o, P)
            F = self.extended(sol)
            return [_bilinear(F[w], j0, i0, tx, ty, o) for w in which]
        return window_samples(o, sol.V, None, P, which)

    def value(self, sol, P: np.ndarray) -> np.ndarray:
        return self.sample(sol, P, (0,))[0]

    def gradient(self, sol, P: np.ndarray) -> np.ndarray:
        gx, gy = self.sample(sol, P, (1, 2))
        return np.column_stack([gx, gy])

    def equilibrium(self, sol, candidates: np.ndarray) -> np.ndarray:
        return equilibrium_of(sol.field, sol.V, candidates)[1]

    def look(self, grid, active, candidates, points):
        return _PlaneLook(grid, active, candidates, points)

    def warm_start(self, field, prev, active: np.ndarray, boxes, changed, serial) -> np.ndarray:
        """The previous V extrapolated in time, with the cells a disc has just uncovered
        (only the ``boxes`` round the discs now can hold any) filled by extrapolation in
        space from the cells within ``WARM_LAYERS`` of them, and 0 in any cell left unknown
        (a large disc can uncover cells farther than that from every cell free before).
        ``changed`` and ``serial`` are not needed in the plane."""
        if field.use_numba:
            x = self._fill(field, prev, active, boxes, _in_time(field, prev))
        else:
            with warnings.catch_warnings():
                # NumPy's extension warns of a window with no known value (NaN there)
                warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)
                x = self._fill(field, prev, active, boxes, _in_time(field, prev))
        if not np.isfinite(x).all():
            x[~np.isfinite(x)] = 0.0
        return x

    def _fill(self, field, prev, active, boxes, x):
        m = WARM_LAYERS
        if field.use_numba:
            from .nb_plane import nb_fill_uncovered

            if boxes:
                nb_fill_uncovered(x, prev.V, active, prev.active, box_cells(boxes), m)
            return x
        for cj, ci in boxes:
            wj = slice(max(cj.start - m, 0), min(cj.stop + m, field.ny))
            wi = slice(max(ci.start - m, 0), min(ci.stop + m, field.nx))
            new = active[wj, wi] & ~prev.active[wj, wi]
            if np.any(new):
                E = extend(prev.V[wj, wi], m)
                x[wj, wi] = np.where(new, E, x[wj, wi])
        return x


class _Space:
    """How a spatial solution is sampled: trilinear, straight from the cells (compiled) for up
    to ``QUICK_POINTS`` points well inside, else from a block around them or the whole
    extended grid; N by the best cell and a parabola per axis."""

    dim = 3
    #: a solution keeps its masks only (its grid's ``area_fraction`` is 1 where a cell has
    #: free volume, else 0): the fractions of a 3-D grid cost a pass over it per solve
    fractions = False

    def extended(self, sol, window=None):
        """``(E, ∂x, ∂y, ∂z)`` on ``window`` or the whole grid (made once per solution)."""
        if window is not None:
            return _extended3(sol.field, sol.V, window)
        if sol._full is None:
            sol._full = _extended3(sol.field, sol.V)
        return sol._full

    def sample(self, sol, P: np.ndarray, which) -> list[np.ndarray]:
        o = sol.field
        quick = _quick_samples(o, sol.V, sol.active, P)
        if quick is not None:
            return [quick[0]] if which == (0,) else [quick[1][:, a] for a in range(3)]
        w = None if sol._full is not None else _window(o, P, WINDOW)
        arrays = self.extended(sol, w)
        at = (0, 0, 0) if w is None else (w[0].start, w[1].start, w[2].start)
        return [_trilinear(o, arrays[k], P, at) for k in which]

    def value(self, sol, P: np.ndarray) -> np.ndarray:
        return self.sample(sol, P, (0,))[0]

    def gradient(self, sol, P: np.ndarray) -> np.ndarray:
        return np.column_stack(self.sample(sol, P, (1, 2, 3)))

    def equilibrium(self, sol, candidates: np.ndarray) -> np.ndarray:
        return _equilibrium3(sol.field, sol.V, candidates)[1]

    def look(self, grid, active, free, points):
        return _Look(grid, active, free, points)

    def warm_start(self, field, prev, active: np.ndarray, boxes, changed, serial) -> np.ndarray:
        """The previous V extrapolated in time, the cells a ball has just uncovered filled by
        extrapolation in space and those it has just covered set to 0 (only the blocks
        ``changed`` since the last solve can hold either; the compiled fill stops extending
        as soon as it has reached every uncovered cell, which gives them the same values).
        From a solution other than the field's last (``serial``, the field's solves so far),
        every cell is repaired. ``boxes`` are not needed in space."""
        if prev.serial != serial:
            # not the last solution: the blocks changed since are not known, repair all
            return np.where(active, prev.extended_values(), 0.0)
        x = _in_time(field, prev)
        m = WARM_LAYERS
        blocks = [tuple((s.start, s.stop) for s in b) for b in changed]
        if field.use_numba:
            from .nb_space import nb_fill_uncovered3

            if blocks:
                arr = np.array([[v for lohi in b for v in lohi] for b in blocks])
                nb_fill_uncovered3(x, prev.V, active, prev.active, arr, m)
            return x
        for (k0, k1), (j0, j1), (i0, i1) in blocks:
            blk = (slice(k0, k1), slice(j0, j1), slice(i0, i1))
            now, before = active[blk], prev.active[blk]
            x[blk] = np.where(now, x[blk], 0.0)
            new = now & ~before
            if np.any(new):
                w = (slice(max(k0 - m, 0), k1 + m), slice(max(j0 - m, 0), j1 + m),
                     slice(max(i0 - m, 0), i1 + m))  # fmt: skip
                E = extend_nd(prev.V[w], m)
                inner = tuple(
                    slice(b.start - a.start, b.stop - a.start) for a, b in zip(w, blk, strict=True)
                )
                x[blk] = np.where(new, E[inner], x[blk])
        return x


#: the planar sampler (d = 2)
PLANE = _Plane()
#: the spatial sampler (d = 3)
SPACE = _Space()
_SAMPLERS = {2: PLANE, 3: SPACE}


def sampler(d: int):
    """The sampler of a ``d``-dimensional solution (:data:`PLANE` or :data:`SPACE`).

    Examples
    --------
    >>> from evade.fields.sampling import sampler
    >>> sampler(2).dim, sampler(3).dim
    (2, 3)
    """
    return _SAMPLERS[d]
