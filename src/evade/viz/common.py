"""The figure helpers every picture uses: a new figure, an atomic save, titles, snapshots,
and the frames and file of an animated GIF."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = [
    "canvas_frame", "close_figure", "new_figure", "run_title", "save_figure", "snapshot_indices",
    "write_gif",
]  # fmt: skip


def new_figure(figsize, *, agg: bool = False):
    """A new Figure: a pyplot one in an interactive pyplot session, else a bare Agg one."""
    import matplotlib

    if not agg and "matplotlib.pyplot" in sys.modules and matplotlib.is_interactive():
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout="constrained")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, dpi: int = 110) -> None:
    """Save ``fig`` to ``path`` (format from its suffix) atomically; nothing if it is None."""
    if path is None:
        return
    from ..core.files import atomic_path

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)


def close_figure(fig) -> None:
    """Release ``fig``: pyplot keeps the figures it made (an interactive session), the bare
    Agg ones :func:`new_figure` makes otherwise need nothing."""
    import matplotlib

    if "matplotlib.pyplot" in sys.modules and matplotlib.is_interactive():
        import matplotlib.pyplot as plt

        plt.close(fig)


def run_title(result) -> str:
    """The pictures' title: scenario, evader policy, pursuer count and policy."""
    s = result.scenario
    n = np.asarray(result.pursuers).shape[1]
    return f"{s.name}: {s.evader.policy} evader vs {n} {s.pursuers.policy}"


def snapshot_indices(n_states: int, snapshots: int) -> list[int]:
    """At most ``snapshots`` state indices, evenly spread from the first to the last."""
    snapshots = max(1, int(snapshots))
    idx = np.unique(np.round(np.linspace(0, n_states - 1, min(snapshots, n_states))).astype(int))
    return [int(k) for k in idx]


def canvas_frame(canvas):
    """The canvas as drawn now, as a 128-colour Pillow image (one frame of a GIF)."""
    from PIL import Image

    rgba = np.asarray(canvas.buffer_rgba())
    img = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    return img.quantize(colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)


def write_gif(images, path, fps: float) -> None:
    """Write the frames ``images`` to ``path`` atomically as a looping GIF at ``fps``, the
    last frame held for a second."""
    from ..core.files import atomic_path

    frame_ms = max(20, round(1000.0 / fps))
    durations = [frame_ms] * len(images)
    durations[-1] = max(frame_ms, 1000)
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=durations,
            loop=0,
            optimize=False,
        )
