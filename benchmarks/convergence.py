"""Observed convergence orders of the evasion field against MODEL.md §3's closed forms.

    python benchmarks/convergence.py

Prints the table the README quotes: max error over the cells whose centre lies in the free
region, on successively finer grids, and the slope of log(error) against log(h).
(`tests/test_field.py` asserts bounds on the same orders.)
"""

import numpy as np

from evade import Circle, PoissonField, Rectangle, World

C = Q = G = 1.0


def max_error(field, sol, exact, band=None):
    X, Y = np.meshgrid(field.xc, field.yc)
    m = sol.active & sol.inside(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    if band is not None:
        m &= band(X, Y)
    return float(np.max(np.abs(sol.V - exact(X, Y))[m]))


def annulus_ab(r1, r2, q=Q):
    M = np.array([[-1 / r1 + q * np.log(r1), q], [1 / r2 + q * np.log(r2), q]])
    rhs = np.array([G - C * r1 / 2 + q * C * r1**2 / 4, G + C * r2 / 2 + q * C * r2**2 / 4])
    return np.linalg.solve(M, rhs)


def cases():
    disc = World(boundary=Circle((0.0, 0.0), 1.0))
    B = (G + C / 2) / Q + C / 4

    def disc_v(cells):
        f = PoissonField(disc, cells=cells)
        return f.h, max_error(f, f.solve(), lambda X, Y: -C * (X**2 + Y**2) / 4 + B)

    A, B2 = annulus_ab(0.3, 1.0)

    def annulus_v(cells):
        f = PoissonField(disc, cells=cells)
        sol = f.solve([(0.0, 0.0)], 0.3)
        r = lambda X, Y: np.maximum(np.hypot(X, Y), 1e-12)  # noqa: E731
        return f.h, max_error(
            f, sol, lambda X, Y: -C * r(X, Y) ** 2 / 4 + A * np.log(r(X, Y)) + B2
        )

    L, H, q = 1.0, 16.0, 4.0
    slab = World(
        boundary=Rectangle((-0.37, 0.0), (L + 0.41, H)),
        obstacles=[Rectangle((-1.0, -1.0), (0.0, H + 1)), Rectangle((L, -1.0), (L + 1, H + 1))],
    )

    def slab_v(cells):
        f = PoissonField(slab, cells=cells, q=q)
        exact = lambda X, Y: -C * X**2 / 2 + C * L * X / 2 + (G + C * L / 2) / q  # noqa: E731
        return f.h, max_error(f, f.solve(), exact, lambda X, Y: np.abs(Y - H / 2) < 1.0)

    rng = np.random.default_rng(1)
    ang, rad = rng.uniform(0, 2 * np.pi, 50), np.sqrt(rng.uniform(0, 0.64, 50))
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])

    def disc_grad(cells):
        f = PoissonField(disc, cells=cells)
        return f.h, float(np.max(np.abs(f.solve().gradient(P) + C * P / 2)))

    def dirichlet(cells):
        f = PoissonField(disc, cells=cells, q=1e8, g=1e8)
        sol = f.solve(method="direct")
        return f.h, max_error(f, sol, lambda X, Y: C * (1 - X**2 - Y**2) / 4 + 1)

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
        hs, errs = zip(*(fn(c) for c in grids), strict=True)
        order = np.polyfit(np.log(hs), np.log(errs), 1)[0]
        e = ", ".join(f"{x:.2e}" for x in errs)
        print(f"| {name} | {', '.join(map(str, grids))} | {e} | {order:.2f} |")


if __name__ == "__main__":
    main()
