"""Pictures of a run: trajectories, DM(t), the evasion field, and an animated GIF.

matplotlib is imported inside each function, so ``import evade`` stays light. Figures are
built on the Agg canvas (no window, no pyplot state) unless pyplot is already imported in an
interactive session, in which case they are ordinary pyplot figures. Nothing is written
except to the explicit ``path`` argument, and that file is written under a temporary name
and renamed into place.

Every function returns the :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .common import canvas_frame, new_figure, save_figure, write_gif
from .common import run_title as _title
from .common import snapshot_indices as _snapshot_indices

__all__ = ["animate", "plot_dm", "plot_field", "plot_trajectories", "plot_trajectory"]

EVADER_COLOR = "tab:blue"
PURSUER_COLOR = "tab:red"
OBSTACLE_COLOR = "0.6"
WALL_COLOR = "black"
EQUILIBRIUM_COLOR = "gold"


# ---------------------------------------------------------------------------------------------
# helpers


def _outline_orientation(P: np.ndarray) -> float:
    return 0.5 * float(np.sum(P[:-1, 0] * P[1:, 1] - P[1:, 0] * P[:-1, 1]))


def _draw_world(ax, world, *, obstacle_alpha: float = 1.0) -> None:
    """Walls (with the outside of a non-rectangular room shaded), filled obstacles, limits."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    x0, y0, x1, y1 = world.bounds
    pad = 0.02 * world.size
    X0, Y0, X1, Y1 = x0 - pad, y0 - pad, x1 + pad, y1 + pad
    wall = np.asarray(world.boundary.outline(), dtype=float)
    if not np.allclose(wall[0], wall[-1]):
        wall = np.vstack([wall, wall[:1]])
    # shade the frame between the padded box and the wall (corners of a round room, etc.)
    outer = np.array([[X0, Y0], [X1, Y0], [X1, Y1], [X0, Y1], [X0, Y0]])
    inner = wall if _outline_orientation(wall) < 0 else wall[::-1]  # opposite winding: a hole
    verts = np.vstack([outer, inner])
    codes = np.full(len(verts), MplPath.LINETO)
    codes[0] = codes[len(outer)] = MplPath.MOVETO
    codes[len(outer) - 1] = codes[-1] = MplPath.CLOSEPOLY
    ax.add_patch(
        PathPatch(
            MplPath(verts, codes),
            facecolor=OBSTACLE_COLOR,
            edgecolor="none",
            zorder=2.4,
            alpha=obstacle_alpha,
        )
    )
    if getattr(world, "grid", None) is not None:
        _draw_grid(ax, world.grid, alpha=obstacle_alpha)
    for ob in world.obstacles:
        P = np.asarray(ob.outline(), dtype=float)
        ax.fill(
            P[:, 0],
            P[:, 1],
            facecolor=OBSTACLE_COLOR,
            edgecolor="0.3",
            lw=0.8,
            zorder=2.4,
            alpha=obstacle_alpha,
        )
    ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=2.0, zorder=2.5)
    ax.set_xlim(X0, X1)
    ax.set_ylim(Y0, Y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)


def _draw_grid(ax, grid, *, alpha: float = 1.0) -> None:
    """An occupancy grid's blocked cells as an image: occupied dark, unknown (and partly
    occupied) in the obstacle colour, free cells transparent."""
    from matplotlib.colors import to_rgba

    cells = np.asarray(grid.cells)
    rgba = np.zeros((*cells.shape, 4))
    rgba[cells != 0] = to_rgba(OBSTACLE_COLOR, alpha)
    rgba[cells == 100] = to_rgba("0.25", alpha)
    x0, y0, x1, y1 = grid.bounds
    ax.imshow(
        rgba,
        origin="lower",  # row 0 of the grid is its smallest y
        extent=(x0, x1, y0, y1),
        interpolation="nearest",
        zorder=2.4,
    )


def _pursuer_discs(ax, points, radius, **kw):
    from matplotlib.patches import Circle as MplCircle

    style = {"facecolor": PURSUER_COLOR, "edgecolor": "darkred", "alpha": 0.55, "zorder": 4}
    style.update(kw)
    discs = []
    for p in np.asarray(points, dtype=float).reshape(-1, 2):
        c = MplCircle(tuple(p), radius, **style)
        ax.add_patch(c)
        discs.append(c)
    return discs


def _arrays(result):
    E = np.asarray(result.evader, dtype=float).reshape(-1, 2)
    P = np.asarray(result.pursuers, dtype=float)
    P = P.reshape(len(E), -1, 2)
    return np.asarray(result.times, dtype=float), E, P


# ---------------------------------------------------------------------------------------------
# trajectory


def plot_trajectory(result, ax=None, path=None, title: str | None = None):
    """The room, the evader's path (start ○, end +), pursuers' paths (start ×, end disc δ).

    A capture is marked with a star at the evader's final position.
    """
    s = result.scenario
    if s.world.dim == 3:
        from .plots3d import plot_trajectory_3d

        return plot_trajectory_3d(result, ax=ax, path=path, title=title)
    _, E, P = _arrays(result)
    if ax is None:
        fig = new_figure((6.0, 6.6))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    _draw_world(ax, s.world)
    for i in range(P.shape[1]):
        ax.plot(
            P[:, i, 0],
            P[:, i, 1],
            color=PURSUER_COLOR,
            lw=0.9,
            alpha=0.6,
            zorder=3,
            label="pursuer paths" if i == 0 else None,
        )
    ax.scatter(
        P[0, :, 0],
        P[0, :, 1],
        marker="x",
        color=PURSUER_COLOR,
        s=28,
        zorder=4,
        label="pursuer starts",
    )
    _pursuer_discs(ax, P[-1], s.pursuers.radius)
    ax.plot(E[:, 0], E[:, 1], color=EVADER_COLOR, lw=1.7, zorder=5, label="evader path")
    ax.plot(
        *E[0], "o", mfc="white", mec=EVADER_COLOR, mew=1.5, ms=7, zorder=6, label="evader start"
    )
    ax.plot(*E[-1], "+", color="black", ms=12, mew=2, zorder=6, label="evader end")
    if result.captured:
        t = result.capture_time
        ax.plot(
            *E[-1],
            "*",
            color=EQUILIBRIUM_COLOR,
            mec="black",
            ms=16,
            zorder=7,
            label=f"captured at t = {t:.2f}" if t is not None else "captured",
        )
    ax.set_title(title or _title(result), fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=3, fontsize=7, frameon=False)
    save_figure(fig, path)
    return fig


def plot_trajectories(results: Mapping, path=None):
    """Side-by-side :func:`plot_trajectory` panels for a dict ``{label: Result}``."""
    if not results:
        raise ValueError("plot_trajectories: no results to plot")
    n = len(results)
    fig = new_figure((min(5.0 * n, 20.0), 6.4))
    if next(iter(results.values())).scenario.world.dim == 3:
        axes = [fig.add_subplot(1, n, k + 1, projection="3d") for k in range(n)]
    else:
        axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (label, result) in zip(axes, results.items(), strict=True):
        plot_trajectory(result, ax=ax, title=str(label))
    first = next(iter(results.values())).scenario
    fig.suptitle(f"{first.name}: trajectories", fontsize=10)
    save_figure(fig, path)
    return fig


# ---------------------------------------------------------------------------------------------
# DM(t)


def _label(result) -> str:
    return str(result.scenario.evader.policy)


def plot_dm(results, path=None, *, layout: str = "overlay", title: str | None = None):
    """DM(t) = min_i |x − xp_i| for one Result or a dict ``{label: Result}``.

    ``layout="overlay"`` draws every curve on one axes; ``"side-by-side"`` gives each result
    its own panel with a shared y axis. The capture radius is a dashed line; a capture is
    marked ×.
    """
    if not isinstance(results, Mapping):
        results = {_label(results): results}
    if not results:
        raise ValueError("plot_dm: no results to plot")
    if layout not in ("overlay", "side-by-side"):
        raise ValueError(f"plot_dm: layout must be 'overlay' or 'side-by-side', got {layout!r}")
    items = list(results.items())
    n = len(items)
    side = layout == "side-by-side" and n > 1
    fig = new_figure((min(4.2 * n, 16.0), 3.6) if side else (7.0, 3.8))
    axes = list(fig.subplots(1, n, sharey=True, squeeze=False)[0]) if side else [fig.add_subplot()]
    colors = [f"C{k % 10}" for k in range(n)]
    ymax = 0.0
    for k, (label, r) in enumerate(items):
        ax = axes[k] if side else axes[0]
        t = np.asarray(r.times, dtype=float)
        dm = np.asarray(r.dm, dtype=float)
        ymax = max(ymax, float(np.nanmax(dm)) if dm.size else 0.0)
        ax.plot(t, dm, color=colors[k], lw=1.4, label=str(label))
        if r.captured and len(t):
            ax.plot(t[-1], dm[-1], "x", color=colors[k], ms=9, mew=2)
        if side:
            ax.set_title(str(label), fontsize=9)
    for j, ax in enumerate(axes):
        radii = (
            sorted({float(r.scenario.pursuers.capture_radius) for _, r in items})
            if not side
            else [float(items[j][1].scenario.pursuers.capture_radius)]
        )
        for cr in radii:
            ax.axhline(cr, ls="--", color="black", lw=0.9, label=f"capture radius {cr:g}")
        ax.set_xlabel("t", fontsize=8)
        ax.set_ylim(0.0, 1.05 * max(ymax, *radii) + 1e-9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if not side or j == 0:
            ax.legend(fontsize=7, loc="best")
    axes[0].set_ylabel("DM(t)  (nearest pursuer distance)", fontsize=8)
    if title is None:
        first = items[0][1].scenario
        title = f"DM(t): {first.name}" if side or n > 1 else f"DM(t): {_title(items[0][1])}"
    fig.suptitle(title, fontsize=9)
    save_figure(fig, path)
    return fig


# ---------------------------------------------------------------------------------------------
# the evasion field


def _stream_grid(sol, world, n: int = 100):
    """∇V resampled on an ``n``-point grid over the room, zero outside the free region.

    streamplot's cost grows on coarse data grids, so it always gets this fixed grid; zero
    velocity ends a streamline, which keeps them out of obstacles and pursuer discs.
    """
    x0, y0, x1, y1 = world.bounds
    h = max(x1 - x0, y1 - y0) / n
    sx = np.linspace(x0 + h / 2, x1 - h / 2, max(2, round((x1 - x0) / h)))
    sy = np.linspace(y0 + h / 2, y1 - h / 2, max(2, round((y1 - y0) / h)))
    XX, YY = np.meshgrid(sx, sy)
    pts = np.column_stack([XX.ravel(), YY.ravel()])
    G = sol.gradient(pts)
    ok = sol.inside(pts) & np.isfinite(G).all(axis=1)
    G[~ok] = 0.0
    return sx, sy, G[:, 0].reshape(XX.shape), G[:, 1].reshape(XX.shape)


def _recorded_discs(result, idx):
    """The discs the run recorded at the steps ``idx`` (:attr:`~evade.Result.discs`), or None
    where it recorded none there, or where they are the pursuers' own at every step."""
    got = getattr(result, "discs", None)
    if got is None:
        return None
    C, R = got
    if not all(np.all(np.isfinite(C[k])) and np.all(np.isfinite(R[k])) for k in idx):
        return None
    delta = float(result.scenario.pursuers.radius)
    own = all(np.array_equal(C[k], result.pursuers[k]) and np.all(R[k] == delta) for k in idx)
    return None if own else [(C[k], R[k]) for k in idx]


def _evader_discs(scenario, states, velocities, seen=None):
    """The discs the scenario's evader solves for in each state, rebuilt from its options
    (an evader with ``discs_for``, the Poisson evader and its presets), or None where they
    are the pursuers' own (another evader, or no option that moves or grows them). ``seen``:
    per state, each pursuer's fastest speed up to it (the ``"seen"`` speed model), or
    None."""
    from ..policies import State, make_evader
    from ..sim.engine import policy_context

    ctx = policy_context(scenario, "evader", np.random.default_rng(0))
    try:
        evader = make_evader(scenario.evader.policy, ctx, scenario.evader.params)
    except Exception:  # an evader that cannot be built here draws no discs of its own
        return None
    model = getattr(evader, "disc_model", None)
    if model is None or model.plain or not hasattr(evader, "discs_for"):
        return None
    out = []
    for k, ((e, P), V) in enumerate(zip(states, velocities, strict=True)):
        st = State(
            t=0.0, step=0, evader=e, evader_velocity=np.zeros(2), pursuers=P, pursuer_velocities=V
        )
        out.append(evader.discs_for(st, seen=None if seen is None else seen[k]))
    return out


def plot_field(source, snapshots: int = 4, path=None, *, steps: Sequence[int] | None = None):
    """The paper's Fig. 10: the evasion field at a few moments of a run.

    ``source`` is a Result (``snapshots`` evenly spaced steps, or the given ``steps``), or a
    pair ``(scenario, states)`` with ``states`` a sequence of ``(evader_xy, pursuers_xy)``.
    Each panel re-solves the Poisson field for the pursuers of that moment and shows V
    (colour, NaN masked), streamlines of ∇V, the obstacles, the pursuers as discs of radius δ,
    the evader as + with its path so far, and the field's equilibrium as a star.

    The field is the one the scenario's evader acts on: where its discs are not the
    pursuers' own (the Poisson evader and its presets with ``reach`` or ``lead``), the discs
    the run recorded (:attr:`~evade.Result.discs`; their outlines dashed), or, for a Result
    read back from files and for the ``(scenario, states)`` form, the discs its options
    make of the pursuers
    (:meth:`~evade.policies.evaders.poisson.PoissonEvader.discs_for`), with the pursuers'
    velocities of that moment from the Result's positions (zero for the ``(scenario,
    states)`` form); for any other evader the plain discs of radius δ.
    """
    from ..core.errors import EvadeError, SolverError
    from ..fields import PoissonField
    from ..sim import Scenario

    if isinstance(source, tuple) and len(source) == 2 and isinstance(source[0], Scenario):
        scenario, raw = source
        states = [
            (np.asarray(e, float).reshape(2), np.asarray(p, float).reshape(-1, 2)) for e, p in raw
        ]
        labels = [f"state {k}" for k in range(len(states))]
        trails = [None] * len(states)
        velocities = [np.zeros_like(p) for _, p in states]
        seen = None
        recorded = None
    else:
        scenario = source.scenario
        times, E, P = _arrays(source)
        idx = list(steps) if steps is not None else _snapshot_indices(len(times), snapshots)
        states = [(E[k], P[k]) for k in idx]
        labels = [f"t = {times[k]:.2f}  (step {k})" for k in idx]
        trails = [E[: k + 1] for k in idx]
        dt = float(scenario.sim.dt)
        # the state's velocities are the last step's displacements over dt, as the engine's
        velocities = [(P[k] - P[k - 1]) / dt if k > 0 else np.zeros_like(P[k]) for k in idx]
        # and each pursuer's fastest speed up to the state ("seen" speeds)
        fastest = np.zeros(P.shape[:2])
        if len(P) > 1:
            fastest[1:] = np.maximum.accumulate(
                np.linalg.norm(np.diff(P, axis=0), axis=2) / dt, axis=0
            )
        seen = [fastest[k] for k in idx]
        recorded = _recorded_discs(source, idx)
    if not states:
        raise ValueError("plot_field: no states to plot")

    radius = scenario.pursuers.radius
    field = PoissonField.from_config(scenario.world, scenario.field)
    discs = recorded if recorded is not None else _evader_discs(scenario, states, velocities, seen)
    sols = []
    for k, (_, pursuers) in enumerate(states):
        centres, radii = (pursuers, radius) if discs is None else discs[k]
        try:
            sols.append(field.solve(pursuers=centres, radius=radii))
        except (EvadeError, SolverError) as exc:
            sols.append(exc)
    finite = [s.grid.V[np.isfinite(s.grid.V)] for s in sols if not isinstance(s, Exception)]
    finite = [v for v in finite if v.size]
    vmin = min(float(v.min()) for v in finite) if finite else 0.0
    vmax = max(float(v.max()) for v in finite) if finite else 1.0

    n = len(states)
    ncols = n if n <= 2 else (2 if n == 4 else 3)
    nrows = math.ceil(n / ncols)
    fig = new_figure((4.0 * ncols + 1.0, 4.1 * nrows + 0.4))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    import matplotlib

    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="white")
    image = None
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.set_visible(False)
            continue
        (evader, pursuers), sol = states[k], sols[k]
        if isinstance(sol, Exception):
            ax.text(
                0.5,
                0.5,
                f"no field:\n{sol}",
                ha="center",
                va="center",
                wrap=True,
                fontsize=7,
                transform=ax.transAxes,
            )
        else:
            g = sol.grid
            image = ax.imshow(
                np.ma.masked_invalid(g.V),
                origin="lower",
                extent=g.extent,
                cmap=cmap,
                vmin=vmin,
                vmax=vmax,
                interpolation="nearest",
                zorder=1,
            )
            sx, sy, U, W = _stream_grid(sol, scenario.world)
            if np.count_nonzero(U) + np.count_nonzero(W) > 4:
                ax.streamplot(
                    sx,
                    sy,
                    U,
                    W,
                    density=0.8,
                    color="white",
                    linewidth=0.55,
                    arrowsize=0.6,
                    zorder=2,
                )
            eq = sol.equilibrium()
            ax.plot(
                *eq,
                "*",
                color=EQUILIBRIUM_COLOR,
                mec="black",
                ms=13,
                zorder=7,
                label="equilibrium",
            )
        _draw_world(ax, scenario.world)
        if discs is not None:
            from matplotlib.patches import Circle as MplCircle

            centres, radii = discs[k]
            for c, r in zip(centres, np.broadcast_to(radii, len(centres)), strict=True):
                ax.add_patch(
                    MplCircle(c, float(r), fill=False, ls="--", lw=0.9, ec=PURSUER_COLOR, zorder=4)
                )
        _pursuer_discs(
            ax,
            pursuers,
            radius,
            facecolor="white",
            edgecolor=PURSUER_COLOR,
            alpha=1.0,
            lw=1.5,
            zorder=5,
        )
        if trails[k] is not None and len(trails[k]) > 1:
            ax.plot(trails[k][:, 0], trails[k][:, 1], color="black", lw=0.8, alpha=0.6, zorder=5)
        ax.plot(*evader, "+", color="black", ms=12, mew=2.2, zorder=6)
        ax.set_title(labels[k], fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.7, label="V")
    grown = "" if discs is None else ", dashed: the discs the evader solves for"
    fig.suptitle(
        f"{scenario.name}: Poisson evasion field (+ evader, ○ pursuers δ = {radius:g}{grown}, "
        "★ equilibrium)",
        fontsize=9,
    )
    save_figure(fig, path)
    return fig


# ---------------------------------------------------------------------------------------------
# animation


def animate(result, path, frames: int = 120, *, fps: float = 15.0, dpi: int = 72):
    """Write an animated GIF of the run to ``path`` (Pillow) and return the figure.

    At most ``frames`` frames, evenly spaced over the recorded steps (the last one is held
    for a second), 5.4 × 5.7 inches at ``dpi`` dots per inch. The artists are created once
    and updated per frame. A 3-D run (world ``dim == 3``) goes to
    :func:`evade.viz.plots3d.animate_3d`, with the same arguments.
    """
    if result.scenario.world.dim == 3:
        from .plots3d import animate_3d

        return animate_3d(result, path, frames, fps=fps, dpi=dpi)

    s = result.scenario
    times, E, P = _arrays(result)
    eq = result.equilibrium
    Q = None if eq is None else np.asarray(eq, dtype=float).reshape(-1, 2)
    n_frames = max(1, int(frames))
    idx = _snapshot_indices(len(times), n_frames)

    fig = new_figure((5.4, 5.7), agg=True)
    fig.set_dpi(dpi)
    ax = fig.add_subplot()
    _draw_world(ax, s.world)
    p_lines = [
        ax.plot([], [], color=PURSUER_COLOR, lw=0.8, alpha=0.5, zorder=3)[0]
        for _ in range(P.shape[1])
    ]
    discs = _pursuer_discs(ax, P[0], s.pursuers.radius)
    (e_line,) = ax.plot([], [], color=EVADER_COLOR, lw=1.5, zorder=5)
    (e_dot,) = ax.plot([], [], "+", color="black", ms=12, mew=2.2, zorder=6)
    (q_dot,) = ax.plot([], [], "*", color=EQUILIBRIUM_COLOR, mec="black", ms=11, zorder=6)
    (cap,) = ax.plot([], [], "*", color=EQUILIBRIUM_COLOR, mec="red", ms=18, zorder=7)
    text = ax.text(
        0.02,
        0.98,
        "",
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontsize=8,
        zorder=8,
        bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none"},
    )
    ax.set_title(_title(result), fontsize=9)
    dm = np.asarray(result.dm, dtype=float)

    dynamic = [*p_lines, *discs, e_line, e_dot, q_dot, cap, text]
    for a in dynamic:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()  # the static parts, once; every frame then blits the moving artists on them
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)

    images = []
    last = len(times) - 1
    for k in idx:
        for i, line in enumerate(p_lines):
            line.set_data(P[: k + 1, i, 0], P[: k + 1, i, 1])
            discs[i].set_center((P[k, i, 0], P[k, i, 1]))
        e_line.set_data(E[: k + 1, 0], E[: k + 1, 1])
        e_dot.set_data([E[k, 0]], [E[k, 1]])
        if Q is not None and np.all(np.isfinite(Q[k])):
            q_dot.set_data([Q[k, 0]], [Q[k, 1]])
        else:
            q_dot.set_data([], [])
        captured_now = bool(result.captured) and k == last
        cap.set_data(([E[k, 0]], [E[k, 1]]) if captured_now else ([], []))
        status = "  CAPTURED" if captured_now else ""
        text.set_text(f"t = {times[k]:6.2f}   DM = {dm[k]:.3f}{status}")
        canvas.restore_region(background)
        for a in dynamic:
            ax.draw_artist(a)
        images.append(canvas_frame(canvas))
    for a in dynamic:
        a.set_animated(False)  # the returned figure shows the last frame when drawn

    write_gif(images, path, fps)
    return fig
