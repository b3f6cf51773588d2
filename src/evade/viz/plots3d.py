"""Pictures of 3-D runs (issue 9): trajectories on matplotlib's 3-D axes with the obstacles
drawn as surfaces, and the field on three orthogonal slices through the evader with N
marked (the 3-D counterpart of the paper's Fig. 10)."""

from __future__ import annotations

import numpy as np

from ..geometry import Box, Cylinder, Sphere
from .common import new_figure, save_figure

__all__ = ["draw_world_3d", "plot_field_slices", "plot_trajectory_3d"]

EVADER_COLOR = "#1f5fbf"
PURSUER_COLOR = "#c0392b"
OBSTACLE_COLOR = "#7f8c8d"


def _box_faces(lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    c = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
         [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]
    )  # fmt: skip
    idx = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 3, 7, 4)]
    return [c[list(f)] for f in idx]


def draw_world_3d(ax, world, alpha: float = 0.35) -> None:
    """The room's edges and the obstacles as surfaces on the 3-D axes ``ax``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    b = world.boundary
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    if isinstance(b, Box):
        for f in _box_faces(b.lower, b.upper):
            ax.plot(*np.vstack([f, f[:1]]).T, color="black", lw=0.6)
    elif isinstance(b, Sphere):
        c, r = np.array(b.center), b.radius
        ax.plot_wireframe(
            c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
            c[2] + r * np.cos(v), color="black", lw=0.3, alpha=0.4,
        )  # fmt: skip
    for o in world.obstacles:
        if isinstance(o, Box):
            ax.add_collection3d(
                Poly3DCollection(_box_faces(o.lower, o.upper), color=OBSTACLE_COLOR, alpha=alpha)
            )
        elif isinstance(o, Sphere):
            c, r = np.array(o.center), o.radius
            ax.plot_surface(
                c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
                c[2] + r * np.cos(v), color=OBSTACLE_COLOR, alpha=alpha, linewidth=0,
            )  # fmt: skip
        elif isinstance(o, Cylinder):
            t, z = np.meshgrid(np.linspace(0, 2 * np.pi, 32), np.array(o.z))
            (cx, cy), r = o.center, o.radius
            ax.plot_surface(
                cx + r * np.cos(t), cy + r * np.sin(t), z, color=OBSTACLE_COLOR, alpha=alpha,
                linewidth=0,
            )  # fmt: skip
    x0, y0, z0, x1, y1, z1 = world.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z0, z1)
    ax.set_box_aspect((x1 - x0, y1 - y0, z1 - z0))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")


def plot_trajectory_3d(result, ax=None, path=None, title: str | None = None):
    """The room, the evader's path (start ○, end +) and the pursuers' paths (start ×), on 3-D
    axes; a capture is marked with a star."""
    s = result.scenario
    E = np.asarray(result.evader, dtype=float).reshape(-1, 3)
    P = np.asarray(result.pursuers, dtype=float).reshape(len(E), -1, 3)
    if ax is None:
        fig = new_figure((6.4, 6.0))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    draw_world_3d(ax, s.world)
    for i in range(P.shape[1]):
        ax.plot(*P[:, i].T, color=PURSUER_COLOR, lw=0.9, alpha=0.7,
                label="pursuer paths" if i == 0 else None)  # fmt: skip
    ax.scatter(*P[0].T, marker="x", color=PURSUER_COLOR, s=28, label="pursuer starts")
    ax.plot(*E.T, color=EVADER_COLOR, lw=1.7, label="evader path")
    ax.scatter(*E[0], marker="o", facecolors="white", edgecolors=EVADER_COLOR, s=40,
               label="evader start")  # fmt: skip
    ax.scatter(*E[-1], marker="+", color="black", s=80, label="evader end")
    if result.captured:
        ax.scatter(*E[-1], marker="*", color="gold", edgecolors="black", s=160, label="captured")
    ax.set_title(title or f"{s.name}: {s.evader.policy} against {s.pursuers.policy}", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    save_figure(fig, path)
    return fig


def plot_field_slices(result, path=None, step: int | None = None):
    """V on the three axis-aligned slices through the evader at ``step`` (default: the last),
    for the pursuers there; the equilibrium N is marked where a slice passes near it."""
    from ..fields import PoissonField

    s = result.scenario
    k = len(result.evader) - 1 if step is None else int(step)
    x = np.asarray(result.evader[k], dtype=float)
    P = np.asarray(result.pursuers[k], dtype=float).reshape(-1, 3)
    field = PoissonField.from_config(s.world, s.field)
    sol = field.solve(P, s.pursuers.radius)
    N = sol.equilibrium()
    V = sol.V
    ijk = [int(np.clip(np.floor((x[a] - field.origin[a]) / field.h), 0, n - 1))
           for a, n in enumerate((field.nx, field.ny, field.nz))]  # fmt: skip
    fig = new_figure((12.0, 4.2))
    axes = fig.subplots(1, 3)
    planes = (
        ("z", V[ijk[2], :, :], (field.xc, field.yc), ("x", "y"), (0, 1)),
        ("y", V[:, ijk[1], :], (field.xc, field.zc), ("x", "z"), (0, 2)),
        ("x", V[:, :, ijk[0]], (field.yc, field.zc), ("y", "z"), (1, 2)),
    )
    for ax, (name, sl, (u, w), (lu, lw), (a, b)) in zip(axes, planes, strict=True):
        h = field.h
        extent = (u[0] - h / 2, u[-1] + h / 2, w[0] - h / 2, w[-1] + h / 2)
        im = ax.imshow(sl, origin="lower", extent=extent, cmap="viridis", aspect="equal")
        ax.plot(x[a], x[b], "o", mfc="white", mec=EVADER_COLOR, ms=7)
        other = {"z": 2, "y": 1, "x": 0}[name]
        if abs(N[other] - x[other]) <= 2 * h:
            ax.plot(N[a], N[b], "*", color="gold", mec="black", ms=12)
        ax.set_title(f"{name} = {x[other]:.2f} (N at {name} = {N[other]:.2f})", fontsize=9)
        ax.set_xlabel(lu)
        ax.set_ylabel(lw)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(f"{s.name}: the field V at step {k}", fontsize=10)
    save_figure(fig, path)
    return fig
