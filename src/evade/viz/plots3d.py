"""Pictures of 3-D runs: trajectories on matplotlib's 3-D axes with the obstacles
drawn as surfaces, the field on three orthogonal slices through the evader with N marked
(the 3-D counterpart of the paper's Fig. 10), and an animated GIF with a turning view."""

from __future__ import annotations

import numpy as np

from ..geometry import Box, Cylinder, Sphere
from .common import canvas_frame, new_figure, run_title, save_figure, snapshot_indices, write_gif

__all__ = ["animate_3d", "draw_world_3d", "plot_field_slices", "plot_trajectory_3d"]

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
    for the balls the evader solved for there (the run's record, :attr:`~evade.Result.discs`;
    the pursuers' own balls where it recorded none); the equilibrium N is marked where a
    slice passes near it."""
    from ..fields import PoissonField

    s = result.scenario
    k = len(result.evader) - 1 if step is None else int(step)
    x = np.asarray(result.evader[k], dtype=float)
    P = np.asarray(result.pursuers[k], dtype=float).reshape(-1, 3)
    radius = s.pursuers.radius
    recorded = getattr(result, "discs", None)
    if recorded is not None and np.all(np.isfinite(recorded[0][k])):
        P, radius = recorded[0][k], recorded[1][k]
    field = PoissonField.from_config(s.world, s.field)
    sol = field.solve(P, radius)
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


# ---------------------------------------------------------------------------------------------
# animation

EQUILIBRIUM_COLOR = "gold"
VIEW_ELEVATION = 24.0  # degrees above the floor
VIEW_AZIMUTH = -60.0  # matplotlib's default azimuth, where the turn starts
TURN_RATE = 12.0  # degrees of azimuth per second of playback
BOX_ZOOM = 0.95  # the room's box, a little inside the axes so that no view clips it
TRAIL_FRAMES = 12  # a pursuer's trail spans the steps of this many frames


def _trails(P: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Every pursuer's positions ``lo..hi`` as one polyline, the pursuers split by NaN rows."""
    seg = P[lo : hi + 1].transpose(1, 0, 2)  # (L, n, 3)
    gap = np.full((seg.shape[0], 1, 3), np.nan)
    return np.concatenate([seg, gap], axis=1).reshape(-1, 3)


def _marker_size(ax, world, radius: float, dpi: float) -> float:
    """The diameter in points of a ball of ``radius`` at the room's centre, in the current view."""
    from mpl_toolkits.mplot3d import proj3d

    x0, y0, z0, x1, y1, z1 = world.bounds
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2])
    a = np.radians(ax.azim)
    side = c + radius * np.array([-np.sin(a), np.cos(a), 0.0])  # across the line of sight
    pts = [proj3d.proj_transform(*p, ax.get_proj())[:2] for p in (c, side)]
    px = ax.transData.transform(np.array(pts, dtype=float))
    r_px = float(np.linalg.norm(px[1] - px[0]))
    return float(np.clip(2.0 * r_px * 72.0 / dpi, 4.0, 30.0))


def _legend_handles(ax) -> list:
    """Legend entries for the labelled lines of ``ax`` with their markers at a common size
    (a pursuer's marker is as large as its ball, which would crowd the legend)."""
    from matplotlib.lines import Line2D

    handles = []
    for line in ax.get_lines():
        label = line.get_label()
        if label.startswith("_"):
            continue
        handles.append(
            Line2D(
                [], [], ls="none", marker=line.get_marker(), ms=min(line.get_markersize(), 9),
                color=line.get_color(), mec=line.get_mec(), alpha=line.get_alpha(), label=label,
            )
        )  # fmt: skip
    return handles


def animate_3d(result, path, frames: int = 120, *, fps: float = 15.0, dpi: int = 72):
    """Write an animated GIF of a 3-D run to ``path`` (Pillow) and return the figure.

    The 3-D counterpart of :func:`evade.viz.plots.animate`, which calls it for a result whose
    world has ``dim == 3``. At most ``frames`` frames, evenly spaced over the recorded steps
    (every step when the run is shorter; the last frame is held for a second), at ``fps``
    frames per second and ``dpi`` dots per inch. The room and the obstacles are drawn once
    (:func:`draw_world_3d`, light surfaces); the pursuers are markers as wide as a ball of
    their radius δ at the room's centre, with short trails; the evader has its whole path so
    far and a dotted plumb line to the floor; N(t) is a star where the result has an
    equilibrium, and a capture is a large star on the last frame. The view turns about the
    vertical axis (``TURN_RATE`` degrees per second of playback) so that depth reads.
    The artists are created once and updated per frame; the file is written under a
    temporary name and renamed into place, so an error leaves nothing behind.

    Parameters
    ----------
    result : Result
        A run in a 3-D world.
    path : str or Path
        Where the GIF goes.
    frames : int
        The most frames; a run of ``steps`` steps gives ``min(frames, steps + 1)``.
    fps : float
        Playback speed in frames per second (each frame lasts at least 20 ms).
    dpi : int
        Resolution of the frames: the figure is 6 x 6 inches.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, showing the last frame.

    Examples
    --------
    >>> from PIL import Image
    >>> from evade import load_scenario, simulate
    >>> from evade.scenarios import with_policies
    >>> r = simulate(with_policies(load_scenario("open-cube-3d"), evader="flee", steps=20))
    >>> fig = animate_3d(r, "cube.gif", frames=10)
    >>> with Image.open("cube.gif") as im:
    ...     im.n_frames, im.size
    (10, (432, 432))
    """
    s = result.scenario
    if s.world.dim != 3:
        raise ValueError(f"animate_3d: needs a 3-D world, got dim = {s.world.dim}")
    times = np.asarray(result.times, dtype=float)
    E = np.asarray(result.evader, dtype=float).reshape(-1, 3)
    P = np.asarray(result.pursuers, dtype=float).reshape(len(E), -1, 3)
    dm = np.asarray(result.dm, dtype=float)
    eq = result.equilibrium
    Q = None if eq is None else np.asarray(eq, dtype=float).reshape(-1, 3)
    has_q = Q is not None and bool(np.isfinite(Q).all(axis=1).any())
    idx = snapshot_indices(len(times), max(1, int(frames)))
    stride = (idx[-1] - idx[0]) / max(1, len(idx) - 1)
    trail = max(1, round(TRAIL_FRAMES * stride))  # steps

    fig = new_figure((6.0, 6.0), agg=True)
    fig.set_layout_engine("none")
    fig.set_dpi(dpi)
    ax = fig.add_axes((0.0, 0.04, 1.0, 0.88), projection="3d")
    draw_world_3d(ax, s.world, alpha=0.22)
    x0, y0, z0, x1, y1, z1 = s.world.bounds
    ax.set_box_aspect((x1 - x0, y1 - y0, z1 - z0), zoom=BOX_ZOOM)
    ax.view_init(elev=VIEW_ELEVATION, azim=VIEW_AZIMUTH)
    ax.tick_params(labelsize=6, pad=0)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.label.set_size(7)
        axis.labelpad = -4
    limits = (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())

    ms = _marker_size(ax, s.world, s.pursuers.radius, dpi)
    (p_trail,) = ax.plot([], [], [], color=PURSUER_COLOR, lw=0.8, alpha=0.6, gid="pursuer-trails")
    (p_dots,) = ax.plot(
        [], [], [], "o", ls="none", color=PURSUER_COLOR, mec="darkred", alpha=0.75, ms=ms,
        label=f"pursuers (δ = {s.pursuers.radius:g})", gid="pursuers",
    )  # fmt: skip
    (e_line,) = ax.plot([], [], [], color=EVADER_COLOR, lw=1.4, gid="evader-path")
    (e_drop,) = ax.plot(
        [], [], [], color=EVADER_COLOR, lw=0.7, ls=":", alpha=0.8, gid="evader-drop"
    )  # a plumb line to the floor
    (e_dot,) = ax.plot(
        [], [], [], "o", ls="none", color=EVADER_COLOR, mec="black", ms=6, label="evader",
        gid="evader",
    )  # fmt: skip
    (q_dot,) = ax.plot(
        [], [], [], "*", ls="none", color=EQUILIBRIUM_COLOR, mec="black", ms=11,
        label="equilibrium N(t)" if has_q else None, gid="equilibrium",
    )  # fmt: skip
    (cap,) = ax.plot(
        [], [], [], "*", ls="none", color=EQUILIBRIUM_COLOR, mec="red", ms=18,
        label="captured" if result.captured else None, gid="capture",
    )  # fmt: skip
    ax.set_xlim(*limits[0])  # empty artists must not move the room's limits
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    fig.legend(handles=_legend_handles(ax), loc="lower right", fontsize=7, frameon=False, ncol=2)
    fig.suptitle(run_title(result), fontsize=9, y=0.975)
    text = fig.text(
        0.02, 0.915, "", va="top", ha="left", fontsize=8, family="monospace",
        bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none"}, gid="clock",
    )  # fmt: skip

    images = []
    last = len(times) - 1
    turn = TURN_RATE / max(float(fps), 1e-9)  # degrees per frame
    canvas = fig.canvas
    for j, k in enumerate(idx):
        T = _trails(P, max(0, k - trail), k)
        p_trail.set_data_3d(T[:, 0], T[:, 1], T[:, 2])
        p_dots.set_data_3d(P[k, :, 0], P[k, :, 1], P[k, :, 2])
        e_line.set_data_3d(E[: k + 1, 0], E[: k + 1, 1], E[: k + 1, 2])
        e_dot.set_data_3d([E[k, 0]], [E[k, 1]], [E[k, 2]])
        e_drop.set_data_3d([E[k, 0], E[k, 0]], [E[k, 1], E[k, 1]], [E[k, 2], z0])
        if Q is not None and np.all(np.isfinite(Q[k])):
            q_dot.set_data_3d([Q[k, 0]], [Q[k, 1]], [Q[k, 2]])
        else:
            q_dot.set_data_3d([], [], [])
        captured_now = bool(result.captured) and k == last
        if captured_now:
            cap.set_data_3d([E[k, 0]], [E[k, 1]], [E[k, 2]])
        else:
            cap.set_data_3d([], [], [])
        status = "  CAPTURED" if captured_now else ""
        text.set_text(f"t = {times[k]:6.2f}   DM = {dm[k]:.3f}{status}")
        ax.view_init(elev=VIEW_ELEVATION, azim=VIEW_AZIMUTH + turn * j)
        canvas.draw()
        images.append(canvas_frame(canvas))

    write_gif(images, path, fps)
    return fig
