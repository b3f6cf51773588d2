"""The five-point system stored as arrays, and its sparse-matrix form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Stencil", "stencil_matrix"]


@dataclass
class Stencil:
    """One level of the five-point system, plus which cells are in use."""

    diag: np.ndarray
    wx: np.ndarray
    wy: np.ndarray
    active: np.ndarray  # (ny, nx) uint8

    @property
    def shape(self) -> tuple[int, int]:
        return self.diag.shape


def stencil_matrix(st: Stencil) -> sp.csr_matrix:
    """The stencil as a sparse matrix (row-major cell order), for reference solvers."""
    ny, nx = st.shape
    east = np.zeros((ny, nx))
    east[:, :-1] = st.wx[:, 1:-1]
    off_x = -east.ravel()[:-1]
    off_y = -st.wy[1:-1, :].ravel()
    N = nx * ny
    return sp.diags(
        [st.diag.ravel(), off_x, off_x, off_y, off_y],
        [0, 1, -1, nx, -nx],
        shape=(N, N),
        format="csr",
    )
