"""The (2d + 1)-point system stored as arrays, in any dimension d, and its sparse-matrix form.

Cells are indexed like NumPy arrays: ``[j, i]`` in 2-D (y, then x), ``[k, j, i]`` in 3-D. The
couplings across the faces normal to array axis ``a`` form ``faces[a]``, shaped like the
cells with one more entry along ``a`` (the first and last of them are the outer faces, zero
for a closed box). ``A x = diag·x − Σ_faces w·x_neighbour``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Stencil", "axis_slice", "stencil_components", "stencil_matrix"]


def axis_slice(ndim: int, axis: int, s: slice) -> tuple[slice, ...]:
    """The index ``[:, ..., s, ..., :]`` with ``s`` at ``axis``."""
    out = [slice(None)] * ndim
    out[axis] = s
    return tuple(out)


@dataclass(eq=False)
class Stencil:
    """One level of the system, plus which cells are in use (``active``, uint8).

    Examples
    --------
    >>> import numpy as np
    >>> st = Stencil.planar(np.full((2, 3), 4.0), np.ones((2, 4)), np.ones((3, 3)),
    ...                     np.ones((2, 3), np.uint8))
    >>> st.ndim, st.shape, st.wx.shape, st.faces[0] is st.wy
    (2, (2, 3), (2, 4), True)
    """

    diag: np.ndarray
    faces: tuple[np.ndarray, ...]
    active: np.ndarray

    def __post_init__(self):
        self.faces = tuple(self.faces)
        if len(self.faces) != self.diag.ndim:
            raise ValueError(f"a {self.diag.ndim}-D stencil needs {self.diag.ndim} face arrays")

    @classmethod
    def planar(cls, diag, wx, wy, active) -> Stencil:
        """A 2-D stencil from its x-face (``(ny, nx+1)``) and y-face (``(ny+1, nx)``) arrays."""
        return cls(diag, (wy, wx), active)

    @property
    def ndim(self) -> int:
        return self.diag.ndim

    @property
    def shape(self) -> tuple[int, ...]:
        return self.diag.shape

    @property
    def wx(self) -> np.ndarray:
        """Couplings across the faces normal to x (the last array axis)."""
        return self.faces[-1]

    @property
    def wy(self) -> np.ndarray:
        """Couplings across the faces normal to y."""
        return self.faces[-2]

    def face_sum(self) -> np.ndarray:
        """Σ of every cell's face couplings, the diagonal without the boundary terms."""
        d = self.ndim
        terms = []
        for a in reversed(range(d)):  # x first: the order the 2-D kernels add in
            w = self.faces[a]
            terms += [w[axis_slice(d, a, slice(None, -1))], w[axis_slice(d, a, slice(1, None))]]
        total = terms[0] + terms[1]
        for t in terms[2:]:
            total = total + t
        return total


def stencil_matrix(st: Stencil) -> sp.csr_matrix:
    """The stencil as a sparse matrix (C order of the cells), for reference solvers."""
    d, shape = st.ndim, st.shape
    N = math.prod(shape)
    diagonals, offsets = [st.diag.ravel()], [0]
    for a in reversed(range(d)):
        stride = math.prod(shape[a + 1 :])
        upper = np.zeros(shape)
        upper[axis_slice(d, a, slice(None, -1))] = st.faces[a][axis_slice(d, a, slice(1, -1))]
        off = -upper.ravel()[: N - stride]
        diagonals += [off, off]
        offsets += [stride, -stride]
    return sp.diags(diagonals, offsets, shape=(N, N), format="csr")


def stencil_components(st: Stencil) -> np.ndarray:
    """The connected components of the stencil's active cells through its open faces (an
    aperture > 0): a label 0, 1, … per cell in array order, −1 where a cell is inactive.

    Examples
    --------
    >>> import numpy as np
    >>> wx = np.ones((1, 5)); wx[0, 2] = 0.0  # the face between cells 1 and 2 shut
    >>> st = Stencil.planar(np.ones((1, 4)), wx, np.zeros((2, 4)), np.ones((1, 4), np.uint8))
    >>> stencil_components(st).tolist()
    [[0, 0, 1, 1]]
    """
    from scipy.sparse.csgraph import connected_components

    d, shape = st.ndim, st.shape
    N = math.prod(shape)
    idx = np.arange(N).reshape(shape)
    on = st.active > 0
    rows, cols = [], []
    for a in range(d):
        lo = axis_slice(d, a, slice(None, -1))
        hi = axis_slice(d, a, slice(1, None))
        inner = st.faces[a][axis_slice(d, a, slice(1, -1))] > 0.0
        link = inner & on[lo] & on[hi]
        rows.append(idx[lo][link])
        cols.append(idx[hi][link])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = sp.coo_matrix((np.ones(r.size), (r, c)), shape=(N, N)).tocsr()
    _, lab = connected_components(graph, directed=False)
    lab = lab.reshape(shape)
    out = np.full(shape, -1, dtype=np.int64)
    if np.any(on):
        _, dense = np.unique(lab[on], return_inverse=True)
        out[on] = dense.reshape(-1)
    return out
