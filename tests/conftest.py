"""Fixtures shared by the test files: a policy's context and a state, built for one ``act``."""

from __future__ import annotations

import numpy as np
import pytest

from evade import FieldConfig, PolicyContext, State, World

_CELLS = object()  # ``field`` not given: ``FieldConfig(cells=cells)``


def pytest_configure(config):
    """Keep the Numba kernel cache correct, and on a parallel run (pytest-xdist) warm.

    When evade's kernel modules changed since the last run, the cache is cleared (Numba
    would load a kernel compiled against another module's old kernels; ``tests/warmup.py``)
    and, on a parallel run, the kernels are compiled once, in the controller before the
    workers start, into the cache they all read (``NUMBA_CACHE_DIR``, set by the Makefile).
    Nothing happens while the kernel modules are unchanged.
    """
    if hasattr(config, "workerinput"):
        return
    from evade.core.compiled import HAVE_NUMBA

    if not HAVE_NUMBA or getattr(config, "cache", None) is None:
        return
    import warmup  # tests/warmup.py (the tests folder is on sys.path: rootdir conftest)

    digest = warmup.source_digest()
    if config.cache.get("evade/numba-warm-up", None) == digest:
        return
    warmup.clear_cache()
    if getattr(config.option, "numprocesses", None):
        seconds = warmup.warm_up()
        print(f"evade: Numba kernels compiled for the workers in {seconds:.0f} s")
    config.cache.set("evade/numba-warm-up", digest)


def _make_ctx(
    world=None,
    *,
    speed=1.0,
    dt=0.05,
    seed=0,
    rng=None,
    cells=64,
    field=_CELLS,
    pursuer_radius=0.3,
    capture_radius=0.15,
    evader_speed=None,
    pursuer_speed=None,
    team_size=1,
) -> PolicyContext:
    return PolicyContext(
        world=World() if world is None else world,
        speed=speed,
        dt=dt,
        rng=np.random.default_rng(seed) if rng is None else rng,
        field=FieldConfig(cells=cells) if field is _CELLS else field,
        pursuer_radius=pursuer_radius,
        capture_radius=capture_radius,
        evader_speed=speed if evader_speed is None else evader_speed,
        pursuer_speed=speed if pursuer_speed is None else pursuer_speed,
        team_size=team_size,
    )


def _make_state(evader, pursuers, velocities=None, *, evader_velocity=None, t=0.0, step=0):
    x = np.asarray(evader, dtype=float)
    P = np.asarray(pursuers, dtype=float).reshape(-1, x.size)
    V = np.zeros_like(P) if velocities is None else np.asarray(velocities, float)
    return State(
        t=t,
        step=step,
        evader=x,
        evader_velocity=np.zeros_like(x)
        if evader_velocity is None
        else np.asarray(evader_velocity, dtype=float),
        pursuers=P,
        pursuer_velocities=V.reshape(P.shape),
    )


@pytest.fixture(scope="session")
def make_ctx():
    """``make_ctx(world=None, *, speed=1.0, dt=0.05, seed=0, rng=None, cells=64, field=...,
    pursuer_radius=0.3, capture_radius=0.15, evader_speed=speed, pursuer_speed=speed,
    team_size=1)``: a :class:`~evade.PolicyContext` (the room ``World()`` when ``world`` is
    None, ``FieldConfig(cells=cells)`` unless ``field`` is given, a fresh generator of
    ``seed`` unless ``rng`` is). Session-scoped and without state, so Hypothesis tests may
    use it too."""
    return _make_ctx


@pytest.fixture(scope="session")
def make_state():
    """``make_state(evader, pursuers, velocities=None, *, evader_velocity=None, t=0.0,
    step=0)``: a :class:`~evade.State` (pursuers as rows of the evader's dimension, the
    velocities zero unless given)."""
    return _make_state
