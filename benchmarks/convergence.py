"""Observed convergence orders of the evasion field against the closed forms of docs/model.md §3.

    python benchmarks/convergence.py

Prints the table docs/results.md quotes: max error over the cells whose centre lies in the free
region, on successively finer grids, and the slope of log(error) against log(h).
(`tests/test_field.py` asserts bounds on the same orders; both use the closed forms and
helpers of `evade.testing.convergence`.)
"""

import numpy as np

from evade import Circle, PoissonField, Rectangle, World
from evade.testing.convergence import (
    annulus_solution,
    disc_dirichlet_solution,
    disc_gradient,
    disc_solution,
    free_cell_error,
    measure_convergence,
    slab_solution,
)

C = Q = G = 1.0


def cases():
    disc = World(boundary=Circle((0.0, 0.0), 1.0))

    def disc_v(cells):
        f = PoissonField(disc, cells=cells)
        return f.h, free_cell_error(f, f.solve(), disc_solution(1.0, C, Q, G))

    annulus = annulus_solution(0.3, 1.0, C, Q, G)

    def annulus_v(cells):
        f = PoissonField(disc, cells=cells)
        return f.h, free_cell_error(f, f.solve([(0.0, 0.0)], 0.3), annulus)

    L, H, q = 1.0, 16.0, 4.0
    slab = World(
        boundary=Rectangle((-0.37, 0.0), (L + 0.41, H)),
        obstacles=[Rectangle((-1.0, -1.0), (0.0, H + 1)), Rectangle((L, -1.0), (L + 1, H + 1))],
    )

    def slab_v(cells):
        f = PoissonField(slab, cells=cells, q=q)
        exact = slab_solution(L, C, q, G)
        return f.h, free_cell_error(f, f.solve(), exact, lambda X, Y: np.abs(Y - H / 2) < 1.0)

    rng = np.random.default_rng(1)
    ang, rad = rng.uniform(0, 2 * np.pi, 50), np.sqrt(rng.uniform(0, 0.64, 50))
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])

    def disc_grad(cells):
        f = PoissonField(disc, cells=cells)
        return f.h, float(np.max(np.abs(f.solve().gradient(P) - disc_gradient(P, C))))

    def dirichlet(cells):
        f = PoissonField(disc, cells=cells, q=1e8, g=1e8)
        sol = f.solve(method="direct")
        return f.h, free_cell_error(f, sol, disc_dirichlet_solution(1.0, C, wall_value=1.0))

    fine = [16, 32, 64, 128, 256]
    return [
        ("disc, V", disc_v, fine),
        ("annulus (pursuer at the centre), V", annulus_v, fine),
        ("slab with walls off the grid lines, V", slab_v, [128, 256, 512]),
        ("disc, ∇V at interior points", disc_grad, fine),
        ("disc, q = 1e8 (Dirichlet limit), V", dirichlet, fine),
    ]


def main() -> None:
    print("| case | grids (cells) | max error | observed order |\n|---|---|---|---|")
    for name, fn, grids in cases():
        print(measure_convergence(fn, grids).table_row(name))


if __name__ == "__main__":
    main()
