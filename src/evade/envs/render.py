"""Frames of an environment's current state (:class:`~evade.viz.frames.FrameRenderer`) and
the ``"human"`` window."""

from __future__ import annotations

import numpy as np

from ..viz.frames import FrameRenderer
from .core import EnvCore

__all__ = ["Renderer"]


class Renderer:
    """Draws :class:`EnvCore`'s current state: the room once, the agents every frame."""

    def __init__(self, core: EnvCore, width: int = 480):
        self.core = core
        self.frames = FrameRenderer(core.scenario.world, width)

    def frame(self) -> np.ndarray:
        X, _ = self.core.positions()
        s = self.core.scenario
        return self.frames.frame(
            X[0], X[1:], pursuer_radius=float(s.pursuers.radius),
            capture_radius=float(s.pursuers.capture_radius),
            equilibrium=self.core.equilibrium(),
        )  # fmt: skip

    @staticmethod
    def show(img: np.ndarray, window, fps: float):
        """Show ``img`` in a matplotlib window (made on the first call; returned); nothing
        with a non-interactive backend (a test, a server)."""
        import matplotlib
        from matplotlib.backends import BackendFilter, backend_registry

        backend = matplotlib.get_backend().lower()
        if backend in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE):
            return window
        import matplotlib.pyplot as plt

        if window is None:
            fig, ax = plt.subplots()
            ax.set_axis_off()
            window = (fig, ax.imshow(img))
            plt.show(block=False)
        else:
            window[1].set_data(img)
        window[0].canvas.draw_idle()
        plt.pause(1.0 / max(fps, 1.0))
        return window

    @staticmethod
    def close_window(window) -> None:
        import matplotlib.pyplot as plt

        plt.close(window[0])
