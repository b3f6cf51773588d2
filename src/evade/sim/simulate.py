"""``simulate``: a scenario run to the end, a thin loop over the stepping :class:`Engine`."""

from __future__ import annotations

from collections.abc import Callable

from .config import Scenario
from .engine import Engine
from .result import Result

__all__ = ["simulate"]


def simulate(
    scenario: Scenario,
    *,
    stop_on_capture: bool = True,
    progress: Callable[[int, int], object] | None = None,
) -> Result:
    """Run ``scenario`` for ``scenario.sim.steps`` steps of ``scenario.sim.dt``.

    Parameters
    ----------
    scenario : Scenario
    stop_on_capture : bool, default True
        Stop at the step in which the evader is caught.
    progress : callable(step, total), optional
        Called after every step (for a progress display).

    Returns
    -------
    Result

    Notes
    -----
    The same as ``Engine(scenario).reset()`` followed by ``step()`` until ``done``; see
    :class:`~evade.sim.Engine` for the kinematics, the capture test and the seeding (every
    random choice flows from ``scenario.sim.seed``).

    Examples
    --------
    >>> from evade import load_scenario, simulate
    >>> r = simulate(load_scenario("open-square").with_(sim=dict(steps=20)))
    >>> r.evader.shape, bool(r.dm[0] > 0)
    ((21, 2), True)
    """
    engine = Engine(scenario, stop_on_capture=stop_on_capture)
    engine.reset()
    while not engine.done:
        engine.step()
        if progress is not None:
            progress(engine.step_count, engine.max_steps)
    return engine.result()
