"""The simulator: fixed-step kinematics of one evader and a pursuer team.

Every step both policies act on the same :class:`~evade.State`; each velocity is capped at
the agent's maximum speed and each move is kept in the free space (cut at the first wall it
meets, then slid along the wall). Capture is ``DM ≤ capture_radius`` (paper eq. 12), looked
for also inside each step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core.errors import EvadeError
from ..geometry import World
from ..policies import PolicyContext, State, make_evader, make_pursuers
from .config import Scenario

__all__ = ["Result", "simulate"]

# moves stay this far (times the room size) inside the free space
_MARGIN = 1e-7
# bisection steps when a move is cut at a wall
_BISECT = 48


@dataclass(frozen=True)
class Result:
    """One simulated run.

    Attributes
    ----------
    scenario : Scenario
    times : ndarray (T+1,)
        ``k·dt`` for the recorded steps (``T = steps``, fewer when the run stopped at capture).
    evader : ndarray (T+1, 2)
    pursuers : ndarray (T+1, L, 2)
    dm : ndarray (T+1,)
        DM(t) = minᵢ |x − x_pᵢ| (paper eq. 12) at the recorded times.
    equilibrium : ndarray (T+1, 2)
        The evader's field equilibrium N(t) computed from the positions at ``times``; NaN
        where the evader has no field.
    captured : bool
    capture_time : float or None
        The first moment DM reached the capture radius, interpolated within the step.
    min_distance : float
        The smallest DM over the run, closest approaches within steps included.
    """

    scenario: Scenario
    times: np.ndarray
    evader: np.ndarray
    pursuers: np.ndarray
    dm: np.ndarray
    equilibrium: np.ndarray
    captured: bool
    capture_time: float | None
    min_distance: float

    @property
    def distances(self) -> np.ndarray:
        """Dᵢ(t) = |x − x_pᵢ| (paper eq. 11), shape (T+1, L)."""
        return np.linalg.norm(self.pursuers - self.evader[:, None, :], axis=2)

    @property
    def steps(self) -> int:
        """Steps actually run."""
        return len(self.times) - 1

    @property
    def dt(self) -> float:
        return float(self.scenario.sim.dt)

    def metrics(self) -> dict:
        """Summary numbers of the run, as plain Python values (JSON-ready)."""
        s = self.scenario
        return {
            "scenario": s.name,
            "evader": s.evader.policy,
            "pursuers": s.pursuers.policy,
            "pursuer_count": int(self.pursuers.shape[1]),
            "seed": int(s.sim.seed),
            "dt": self.dt,
            "steps": self.steps,
            "duration": float(self.times[-1]),
            "captured": bool(self.captured),
            "capture_time": None if self.capture_time is None else float(self.capture_time),
            "min_distance": float(self.min_distance),
            "mean_distance": float(np.mean(self.dm)),
            "final_distance": float(self.dm[-1]),
        }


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
    Every random choice flows from ``scenario.sim.seed``: one ``np.random.default_rng(seed)``
    spawns independent streams for the evader and for the pursuer team.

    A move from ``x`` by ``d = v·dt`` (``|v|`` capped at the agent's speed) is sampled at a
    spacing under ``world.feature_size / 2``; at the first sample outside the free space the
    move is cut, by bisection, just inside the wall, and what is left of ``d`` is slid along
    the wall (its component along ``world.normal`` removed) and cut again. Capture is
    detected on the linear relative motion over each step: the first ``τ ∈ [0, dt]`` with
    ``|r₀ + τ(r₁ − r₀)/dt| = ε``.
    """
    sim = scenario.sim
    world = scenario.world
    dt = float(sim.dt)
    steps = int(sim.steps)
    if not (math.isfinite(dt) and dt > 0):
        raise EvadeError(f"sim.dt: must be a positive number, got {sim.dt!r}")
    if steps < 0:
        raise EvadeError(f"sim.steps: must be a non-negative integer, got {sim.steps!r}")
    ev_cfg, pu_cfg = scenario.evader, scenario.pursuers
    eps = float(pu_cfg.capture_radius)

    x = _start(world, ev_cfg.start, "evader.start")
    P0 = np.asarray(scenario.pursuer_starts, dtype=float).reshape(-1, 2)
    L = len(P0)
    if L == 0:
        raise EvadeError("pursuers: the team is empty; give `starts` or a `ring`")
    P = np.array([_start(world, p, f"pursuers.starts[{i}]") for i, p in enumerate(P0)])

    root = np.random.default_rng(sim.seed)
    ev_rng, pu_rng = root.spawn(2)
    common = dict(
        world=world,
        dt=dt,
        field=scenario.field,
        pursuer_radius=float(pu_cfg.radius),
        capture_radius=eps,
        evader_speed=float(ev_cfg.speed),
        pursuer_speed=float(pu_cfg.speed),
        team_size=L,
    )
    evader = make_evader(
        ev_cfg.policy,
        PolicyContext(speed=float(ev_cfg.speed), rng=ev_rng, **common),
        dict(ev_cfg.params),
    )
    team = make_pursuers(
        pu_cfg.policy,
        PolicyContext(speed=float(pu_cfg.speed), rng=pu_rng, **common),
        dict(pu_cfg.params),
    )

    times = np.arange(steps + 1) * dt
    X = np.full((steps + 1, 2), np.nan)
    XP = np.full((steps + 1, L, 2), np.nan)
    N = np.full((steps + 1, 2), np.nan)
    X[0], XP[0] = x, P
    xv = np.zeros(2)
    Pv = np.zeros((L, 2))
    mover = _Mover(world)

    d0 = float(np.min(np.linalg.norm(P - x, axis=1)))
    min_dm = d0
    captured = d0 <= eps
    capture_time = 0.0 if captured else None
    last = 0
    if not (captured and stop_on_capture):
        for k in range(steps):
            state = _state(times[k], k, x, xv, P, Pv)
            ve = _velocities(evader.act(state), (2,), "evader", ev_cfg.policy)
            vp = _velocities(team.act(state), (L, 2), "pursuers", pu_cfg.policy)
            N[k] = _equilibrium(evader)
            ve = _cap(ve[None, :], ev_cfg.speed)[0]
            vp = _cap(vp, pu_cfg.speed)
            moved = mover.move(np.vstack([x, P]), np.vstack([ve, vp]) * dt)
            x1, P1 = moved[0], moved[1:]

            tau, closest = _closest_approach(x - P, x1 - P1, eps)
            min_dm = min(min_dm, closest)
            if tau is not None and not captured:
                captured = True
                capture_time = float(times[k] + tau * dt)

            xv, Pv = (x1 - x) / dt, (P1 - P) / dt
            x, P = x1, P1
            X[k + 1], XP[k + 1] = x, P
            last = k + 1
            if progress is not None:
                progress(k + 1, steps)
            if captured and stop_on_capture:
                break

    if hasattr(evader, "equilibrium"):
        # N at the last recorded time: one more look at the final positions
        evader.act(_state(times[last], last, x, xv, P, Pv))
        N[last] = _equilibrium(evader)

    n = last + 1
    X, XP, N = X[:n], XP[:n], N[:n]
    dm = np.min(np.linalg.norm(XP - X[:, None, :], axis=2), axis=1)
    return Result(
        scenario=scenario,
        times=times[:n],
        evader=X,
        pursuers=XP,
        dm=dm,
        equilibrium=N,
        captured=bool(captured),
        capture_time=capture_time,
        min_distance=float(min(min_dm, float(np.min(dm)))),
    )


def _state(t, step: int, x, xv, P, Pv) -> State:
    """A snapshot for the policies (copies: a policy may keep it)."""
    return State(
        t=float(t),
        step=int(step),
        evader=x.copy(),
        evader_velocity=xv.copy(),
        pursuers=P.copy(),
        pursuer_velocities=Pv.copy(),
    )


def _start(world: World, p, where: str) -> np.ndarray:
    x = np.asarray(p, dtype=float).reshape(2)
    if not np.all(np.isfinite(x)):
        raise EvadeError(f"{where}: coordinates must be finite, got {p!r}")
    if not bool(world.contains(x)[0]):
        raise EvadeError(
            f"{where}: ({x[0]:g}, {x[1]:g}) is inside an obstacle or outside the room"
        )
    return x


def _velocities(v, shape: tuple[int, ...], who: str, name: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float).reshape(shape)
    except (TypeError, ValueError):
        raise EvadeError(
            f"{who}.policy: {name!r} returned {np.shape(v)}, expected shape {shape}"
        ) from None
    if not np.all(np.isfinite(a)):
        raise EvadeError(f"{who}.policy: {name!r} returned a non-finite velocity")
    return a


def _equilibrium(policy) -> np.ndarray:
    e = getattr(policy, "equilibrium", None)
    if e is None:
        return np.full(2, np.nan)
    return np.asarray(e, dtype=float).reshape(2)


def _cap(V: np.ndarray, vmax: float) -> np.ndarray:
    n = np.linalg.norm(V, axis=1, keepdims=True)
    scale = np.divide(vmax, n, out=np.ones_like(n), where=n > vmax)
    return V * scale


def _closest_approach(r0: np.ndarray, r1: np.ndarray, eps: float) -> tuple[float | None, float]:
    """Capture on the linear relative motion ``r(τ) = r0 + τ (r1 − r0)``, τ ∈ [0, 1].

    Returns the first τ with ``min_i |r_i(τ)| ≤ eps`` (None if none) and the smallest
    ``|r_i(τ)|`` over the step.
    """
    D = r1 - r0
    a = np.einsum("ij,ij->i", D, D)
    b = np.einsum("ij,ij->i", r0, D)
    c = np.einsum("ij,ij->i", r0, r0)
    ts = np.clip(np.divide(-b, a, out=np.zeros_like(a), where=a > 0), 0.0, 1.0)
    closest = np.sqrt(np.maximum(c + 2 * b * ts + a * ts**2, 0.0))
    hit = closest <= eps
    if not np.any(hit):
        return None, float(np.min(closest))
    taus = []
    for i in np.flatnonzero(hit):
        ci = c[i] - eps**2
        if ci <= 0.0:
            taus.append(0.0)
            continue
        disc = max(b[i] ** 2 - a[i] * ci, 0.0)
        taus.append(float(np.clip((-b[i] - math.sqrt(disc)) / a[i], 0.0, 1.0)))
    return min(taus), float(np.min(closest))


class _Mover:
    """Moves that never leave the free space: cut at the first wall, slide along it."""

    def __init__(self, world: World):
        self.world = world
        self.spacing = 0.45 * float(world.feature_size)
        self.margin = _MARGIN * float(world.size)

    def phi(self, X: np.ndarray) -> np.ndarray:
        return self.world.signed_distance(X)

    def move(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Move every row of ``X`` by the row of ``D``; returns the new positions."""
        X = np.array(X, dtype=float)
        out = X + D
        lengths = np.linalg.norm(D, axis=1)
        m = np.maximum(1, np.ceil(lengths / self.spacing).astype(int))
        # fast path: one batched look at all samples of all moves
        mmax = int(m.max())
        t = np.arange(1, mmax + 1) / mmax  # common samples (at least as fine as each m)
        S = X[:, None, :] + t[None, :, None] * D[:, None, :]
        bad = (self.phi(S.reshape(-1, 2)).reshape(len(X), mmax) > -self.margin).any(axis=1)
        bad |= self.phi(X) > -self.margin
        for i in np.flatnonzero(bad):
            out[i] = self._move_one(X[i], D[i])
        return out

    def _move_one(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        if self.phi(x)[0] > -self.margin:
            x = self._push_in(x)
        x1, rest = self._advance(x, d)
        for _ in range(3):  # slide along the wall (a few times, for corners)
            if np.linalg.norm(rest) <= self.margin:
                break
            n = self.world.normal(x1)[0]
            rn = float(rest @ n)
            if rn > 0.0:
                rest = rest - rn * n
            if np.linalg.norm(rest) <= self.margin:
                break
            target = x1 + rest
            over = float(self.phi(target)[0]) + 2.0 * self.margin
            if 0.0 < over <= np.linalg.norm(rest):
                # a concave wall (a round room): bring the target back to the wall's level
                target = self._push_in(target)
            x1, rest = self._advance(x1, target - x1)
        return x1

    def _advance(self, x: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move from ``x`` by ``d`` up to the first wall; returns (end, displacement left)."""
        length = float(np.linalg.norm(d))
        if length <= 0.0:
            return x, np.zeros(2)
        m = max(1, math.ceil(length / self.spacing))
        t = np.arange(1, m + 1) / m
        bad = self.phi(x[None, :] + t[:, None] * d[None, :]) > -self.margin
        if not np.any(bad):
            return x + d, np.zeros(2)
        j = int(np.argmax(bad))
        lo = 0.0 if j == 0 else float(t[j - 1])
        hi = float(t[j])
        for _ in range(_BISECT):
            if (hi - lo) * length <= 0.05 * self.margin:
                break
            mid = 0.5 * (lo + hi)
            if self.phi(x + mid * d)[0] > -self.margin:
                hi = mid
            else:
                lo = mid
        end = x + lo * d
        if self.phi(end)[0] > -2.0 * self.margin:
            end = self._push_in(end)
        return end, (1.0 - lo) * d

    def _push_in(self, p: np.ndarray) -> np.ndarray:
        """Nudge ``p`` along the inward normal to ``φ = −2·margin`` (if that helps)."""
        p = np.array(p, dtype=float)
        for _ in range(3):
            f = float(self.phi(p)[0])
            if f <= -2.0 * self.margin:
                break
            q = p - (f + 2.5 * self.margin) * self.world.normal(p)[0]
            if float(self.phi(q)[0]) >= f:
                break
            p = q
        return p
