"""Fast frames for videos and RL environments: the world drawn once, the agents on top.

matplotlib draws the room, its walls and obstacles once (as the trajectory pictures do; in
3-D a view from above, the obstacles' footprints shaded); every frame then copies that
picture and paints the agents into it with NumPy, so a frame costs tens of microseconds.
"""

from __future__ import annotations

import numpy as np

from .common import new_figure

__all__ = ["FrameRenderer"]

EVADER_RGB = (31, 119, 180)
PURSUER_RGB = (214, 39, 40)
EQUILIBRIUM_RGB = (44, 160, 44)


class FrameRenderer:
    """H×W×3 uint8 frames of a world with its agents.

    Parameters
    ----------
    world : World
    width : int, default 480
        Pixels across; the height follows the room's aspect (from above in 3-D).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import World
    >>> fr = FrameRenderer(World(), width=200)
    >>> img = fr.frame(np.array([5.0, 5.0]), np.array([[2.0, 2.0]]), pursuer_radius=0.5)
    >>> img.shape, img.dtype
    ((200, 200, 3), dtype('uint8'))
    """

    def __init__(self, world, width: int = 480):
        self.world = world
        d = world.dim
        b = np.asarray(world.bounds, dtype=float)
        lo, hi = b[:2], b[d : d + 2]
        pad = 0.02 * float(np.max(hi - lo))
        self._lo = lo - pad
        self._span = (hi - lo) + 2 * pad
        self.width = int(width)
        self.height = max(16, round(self.width * self._span[1] / self._span[0]))
        self._scale = self.width / self._span[0]  # pixels per unit
        self._background = self._draw_background()

    def _draw_background(self) -> np.ndarray:
        dpi = 100.0
        fig = new_figure((self.width / dpi, self.height / dpi), agg=True)
        fig.set_layout_engine(None)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        if self.world.dim == 2:
            from .plots import _draw_world

            _draw_world(ax, self.world)
        else:
            _draw_top_view(ax, self.world)
        ax.set_xlim(self._lo[0], self._lo[0] + self._span[0])
        ax.set_ylim(self._lo[1], self._lo[1] + self._span[1])
        ax.set_aspect("auto")
        ax.set_axis_off()
        fig.set_dpi(dpi)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        img = np.ascontiguousarray(rgba[: self.height, : self.width, :3])
        if img.shape[:2] != (self.height, self.width):  # rounding of the canvas size
            full = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
            full[: img.shape[0], : img.shape[1]] = img
            img = full
        return img

    def _pixels(self, p) -> tuple[float, float]:
        """(column, row) of a point: row 0 at the top."""
        u = (float(p[0]) - self._lo[0]) * self._scale
        v = self.height - (float(p[1]) - self._lo[1]) * self._scale
        return u, v

    def _disc(self, img, p, radius: float, rgb, alpha: float) -> None:
        u, v = self._pixels(p)
        r = max(float(radius) * self._scale, 1.5)
        i0, i1 = max(int(v - r), 0), min(int(v + r) + 2, self.height)
        j0, j1 = max(int(u - r), 0), min(int(u + r) + 2, self.width)
        if i0 >= i1 or j0 >= j1:
            return
        yy, xx = np.mgrid[i0:i1, j0:j1]
        m = (xx + 0.5 - u) ** 2 + (yy + 0.5 - v) ** 2 <= r * r
        patch = img[i0:i1, j0:j1]
        patch[m] = (1.0 - alpha) * patch[m] + alpha * np.asarray(rgb, dtype=float)

    def frame(
        self,
        evader,
        pursuers,
        *,
        pursuer_radius: float = 0.0,
        capture_radius: float = 0.0,
        equilibrium=None,
    ) -> np.ndarray:
        """One frame: pursuer discs (radius δ, pale) and bodies, the evader, N if given."""
        img = self._background.copy()
        body = 0.012 * self._span[0]
        P = np.asarray(pursuers, dtype=float).reshape(-1, self.world.dim)
        for p in P:
            if pursuer_radius > 0:
                self._disc(img, p, pursuer_radius, PURSUER_RGB, 0.18)
        for p in P:
            self._disc(img, p, max(body, capture_radius), PURSUER_RGB, 1.0)
        if equilibrium is not None and np.all(np.isfinite(equilibrium)):
            self._disc(img, equilibrium, 0.7 * body, EQUILIBRIUM_RGB, 1.0)
        self._disc(img, evader, body, EVADER_RGB, 1.0)
        return img


def _draw_top_view(ax, world) -> None:
    """A 3-D world from above: the room's footprint and the obstacles' (shaded by overlap)."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Rectangle as RectPatch

    from .plots import OBSTACLE_COLOR, WALL_COLOR

    def patch(shape, **kw):
        name = type(shape).__name__
        if name == "Box":
            (x0, y0, _), (x1, y1, _) = shape.lower, shape.upper
            return RectPatch((x0, y0), x1 - x0, y1 - y0, **kw)
        if name == "Sphere":
            return CirclePatch(shape.center[:2], shape.radius, **kw)
        if name == "Cylinder":
            return CirclePatch(shape.center, shape.radius, **kw)
        b = shape.bounds
        return RectPatch((b[0], b[1]), b[3] - b[0], b[4] - b[1], **kw)

    ax.add_patch(patch(world.boundary, facecolor="white", edgecolor=WALL_COLOR, lw=2.0))
    for ob in world.obstacles:
        ax.add_patch(patch(ob, facecolor=OBSTACLE_COLOR, edgecolor="0.3", lw=0.8, alpha=0.55))
