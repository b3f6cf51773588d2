"""An agent's observation vector, built from the world and everybody's positions and
velocities: the one builder that both the RL environments (:mod:`evade.envs`) and the learned
policies (:mod:`evade.policies.learned`) call, so that a policy trained in an environment sees
at run time the very numbers it was trained on.

The observation of an agent (float32, every entry in [-1, 1] or [0, 1]):

1. its position, ``2(x − lo)/(hi − lo) − 1`` over the room's bounding box (d values);
2. its velocity over its top speed (d);
3. the others, each as its position relative to the agent over the room's diagonal and its
   velocity relative to the agent's over twice the fastest top speed (2d each): for the
   evader the pursuers sorted by distance; for a pursuer the evader first, then its team
   mates sorted by distance (ties in index order);
4. ``n_rays`` range readings along fixed directions over the room's diagonal
   (:class:`~evade.geometry.rays.RayCaster`);
5. with field features: for the evader the unit ∇V at its position and the unit direction
   to the field's equilibrium N; for a pursuer the unit direction to N and the unit ∇V at
   the evader (the way the field would send it). Zero where undefined. The field is the
   evader's Poisson field for the pursuers where they are, solved at every step,
   warm-started, stopped by the accuracy rule (:class:`FieldObservation`).

Examples
--------
>>> import numpy as np
>>> from evade import World
>>> from evade.policies.observation import Observer
>>> obs = Observer.from_parts(World(), evader_speed=1.0, pursuer_speed=1.0, team_size=2)
>>> X = np.array([[5.0, 5.0], [1.0, 5.0], [5.0, 9.0]])  # the evader first, then the team
>>> o = obs.observe_one(X, np.zeros((3, 2)))
>>> o.shape, o.dtype, obs.spec("pursuer").obs_size
((3, 20), dtype('float32'), 20)
>>> o[0, :2].tolist()  # the evader at the room's centre
[0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import validate
from ..core.compiled import HAVE_NUMBA, kernels
from ..core.errors import EvadeError
from ..fields import Accuracy, PoissonField
from ..geometry.rays import RayCaster, ray_directions

__all__ = [
    "ROLES",
    "FieldObservation",
    "ObservationSpec",
    "Observer",
    "default_rays",
    "field_features",
]

#: whose observation a network reads: the evader's (row 0) or each pursuer's (rows 1 …)
ROLES = ("evader", "pursuer")


def default_rays(dim: int) -> int:
    """The range readings per agent by default: 8 in the plane, 14 in space."""
    return 8 if int(dim) == 2 else 14


@dataclass(frozen=True)
class ObservationSpec:
    """What an observation is made of: whose it is, for which team and world, and its size.

    Parameters
    ----------
    role : {"evader", "pursuer"}
        The evader's observation, or one pursuer's.
    team_size : int
        L, the pursuers in the game.
    dim : int
        The world's dimension d (2 or 3).
    n_rays : int
        Range readings per agent.
    field_features : bool, default False
        Whether the 2d field features end the vector.

    Examples
    --------
    >>> s = ObservationSpec("pursuer", team_size=4, dim=2, n_rays=8)
    >>> s.obs_size, s.action_size  # 2d own, 2d for each of the 4 others, 8 rays; a velocity
    (28, 2)
    """

    role: str
    team_size: int
    dim: int
    n_rays: int
    field_features: bool = False

    def __post_init__(self):
        if self.role not in ROLES:
            raise EvadeError(f"role: expected 'evader' or 'pursuer', got {self.role!r}")
        object.__setattr__(self, "team_size", validate.integer(self.team_size, "team_size",
                                                                minimum=1))  # fmt: skip
        dim = validate.integer(self.dim, "dim", minimum=2)
        if dim not in (2, 3):
            raise EvadeError(f"dim: expected 2 or 3, got {dim}")
        object.__setattr__(self, "dim", dim)
        object.__setattr__(self, "n_rays", validate.integer(self.n_rays, "n_rays", minimum=0))
        object.__setattr__(self, "field_features", bool(self.field_features))

    @property
    def obs_size(self) -> int:
        """Values in one observation."""
        d = self.dim
        return 2 * d + self.team_size * 2 * d + self.n_rays + (2 * d if self.field_features else 0)

    @property
    def action_size(self) -> int:
        """Values in one action: a velocity, d."""
        return self.dim

    def describe(self) -> str:
        """``"the evader's observation with 3 pursuers in 2-D, 8 rays (size 28)"``, say."""
        who = "the evader's" if self.role == "evader" else "a pursuer's"
        field = ", field features" if self.field_features else ""
        mates = f"{self.team_size} pursuer{'s' if self.team_size != 1 else ''}"
        return (
            f"{who} observation with {mates} in {self.dim}-D, {self.n_rays} rays{field} "
            f"(size {self.obs_size})"
        )


class Observer:
    """Builds every agent's observation (module notes) for a batch of episodes.

    Parameters
    ----------
    scenario : Scenario
        Its world, speeds and team size are used (:meth:`from_parts` takes them alone).
    n_rays : int, optional
        Range readings per agent (default 8 in the plane, 14 in space).
    use_numba : bool, optional
        Use the compiled kernels (default: where Numba is installed); the same values.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario
    >>> obs = Observer(load_scenario("ring-of-eight"))
    >>> obs.team_size, obs.n_rays, obs.size  # own 4, the 8 others 32, the rays 8
    (8, 8, 44)
    """

    def __init__(self, scenario, n_rays: int | None = None, use_numba=None):
        self._setup(scenario.world, scenario.evader.speed, scenario.pursuers.speed,
                    scenario.pursuers.count, n_rays, use_numba)  # fmt: skip

    @classmethod
    def from_parts(
        cls,
        world,
        evader_speed: float,
        pursuer_speed: float,
        team_size: int,
        n_rays: int | None = None,
        use_numba=None,
    ) -> Observer:
        """The observer of a game in ``world`` with these speeds and team size (what a
        :class:`~evade.PolicyContext` carries), without a scenario."""
        obs = cls.__new__(cls)
        obs._setup(world, evader_speed, pursuer_speed, team_size, n_rays, use_numba)
        return obs

    @classmethod
    def for_context(cls, ctx, n_rays: int | None = None, use_numba=None) -> Observer:
        """The observer of the game a policy's :class:`~evade.PolicyContext` describes."""
        return cls.from_parts(ctx.world, ctx.evader_speed, ctx.pursuer_speed, ctx.team_size,
                              n_rays, use_numba)  # fmt: skip

    def _setup(self, w, evader_speed, pursuer_speed, team_size, n_rays, use_numba) -> None:
        self.use_numba = HAVE_NUMBA if use_numba is None else bool(use_numba) and HAVE_NUMBA
        d = self.dim = w.dim
        L = self.team_size = int(team_size)
        k = default_rays(d)
        if n_rays is not None:
            k = validate.integer(n_rays, "n_rays", minimum=0)
        self.n_rays = k
        b = np.asarray(w.bounds, dtype=float)
        self.lo, self.hi = b[:d], b[d:]
        self.diag = float(np.linalg.norm(self.hi - self.lo))
        self.speeds = np.array([evader_speed] + [pursuer_speed] * L)
        self.vmax = float(self.speeds.max())
        self.rays = RayCaster(w, ray_directions(d, k), self.diag) if k else None
        #: values before the field features: own position and velocity, the others, rays
        self.size = 2 * d + L * 2 * d + k

    def spec(self, role: str, field_features: bool = False) -> ObservationSpec:
        """The :class:`ObservationSpec` of ``role``'s observation from this observer."""
        return ObservationSpec(role, self.team_size, self.dim, self.n_rays, field_features)

    def low(self, field_features: bool) -> np.ndarray:
        """The lower bounds of one observation (ranges are not negative)."""
        low = np.full(self.size + (2 * self.dim if field_features else 0), -1.0, np.float32)
        c = 2 * self.dim * (1 + self.team_size)
        low[c : c + self.n_rays] = 0.0
        return low

    def observe_one(self, X: np.ndarray, V: np.ndarray, F: np.ndarray | None = None):
        """Every agent's observation (L + 1, n) float32 in one episode: positions and
        velocities (L + 1, d), the evader in row 0, field features (L + 1, 2d) or None."""
        X = np.asarray(X, dtype=float)
        V = np.asarray(V, dtype=float)
        return self(X[None], V[None], None if F is None else np.asarray(F)[None])[0]

    def __call__(self, X: np.ndarray, V: np.ndarray, F: np.ndarray | None = None) -> np.ndarray:
        """Observations (B, L + 1, n) float32 of positions and velocities (B, L + 1, d) and
        field features (B, L + 1, 2d) or None."""
        B, n, d = X.shape
        extra = 0 if F is None else F.shape[2]
        packed = self.rays.packed if self.rays is not None and self.use_numba else None
        if packed is not None:  # one compiled call: the values, the readings, the clip
            out = np.empty((B, n, self.size + extra), dtype=np.float32)
            k = kernels("evade.policies.obskernel")
            k.observe_full(X, V, self.lo, self.hi, self.speeds, self.diag, self.vmax, *packed,
                           out)  # fmt: skip
            if F is not None:
                out[..., self.size :] = np.clip(F, -1.0, 1.0)
            return out
        out = np.empty((B, n, self.size + extra))
        c = 2 * d * n
        if self.use_numba:
            k = kernels("evade.policies.obskernel")
            k.observe(X, V, self.lo, self.hi, self.speeds, self.diag, self.vmax, out)
        else:
            self._others(X, V, out)
        if self.rays is not None:
            out[..., c : c + self.n_rays] = (self.rays(X.reshape(-1, d)) / self.diag).reshape(
                B, n, self.n_rays
            )
            c += self.n_rays
        if F is not None:
            out[..., c:] = F
        np.clip(out, -1.0, 1.0, out=out)
        return out.astype(np.float32)

    def _others(self, X: np.ndarray, V: np.ndarray, out: np.ndarray) -> None:
        """Own position and velocity and the others' (NumPy; the compiled kernel's reference)."""
        B, n, d = X.shape
        out[..., :d] = 2.0 * (X - self.lo) / (self.hi - self.lo) - 1.0
        out[..., d : 2 * d] = V / self.speeds[:, None]
        # the others, in each agent's order: the evader sees the pursuers by distance; a
        # pursuer sees the evader, then its mates by distance
        R = X[:, None, :, :] - X[:, :, None, :]  # R[b, i, j] = X[b, j] − X[b, i]
        dist = np.einsum("bijk,bijk->bij", R, R)
        ii = np.arange(n)
        dist[:, ii, ii] = np.inf
        dist[:, 1:, 0] = -1.0  # the evader first for every pursuer
        order = np.argsort(dist, axis=2, kind="stable")[:, :, : n - 1]
        bb = np.arange(B)[:, None, None]
        RP = R[bb, ii[None, :, None], order] / self.diag
        RV = (V[bb, order] - V[:, :, None, :]) / (2.0 * self.vmax)
        others = np.concatenate([RP, RV], axis=3).reshape(B, n, -1)
        out[..., 2 * d : 2 * d + others.shape[2]] = others


class FieldObservation:
    """The field features of one episode, step after step: the evader's Poisson field for the
    pursuers where they are, solved warm-started from the last step's solution.

    Parameters
    ----------
    world : World
    field : FieldConfig
        The scenario's ``field`` section.
    radius : float
        The pursuers' disc radius.
    """

    def __init__(self, world, field, radius: float):
        self.field = PoissonField.from_config(world, field)
        self.radius = float(radius)
        self.accuracy = Accuracy()
        #: the last solution (None before the first call of an episode)
        self.solution = None

    def reset(self) -> None:
        """A new episode: the next solve starts cold."""
        self.solution = None

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """The field features (L + 1, 2d) of agents at ``X`` (L + 1, d), the evader first."""
        self.solution = self.field.solve(
            pursuers=X[1:], radius=self.radius, x0=self.solution, tol=1e-8,
            accuracy=self.accuracy, points=X[:1],
        )  # fmt: skip
        return field_features(self.solution, X)


def field_features(sol, X: np.ndarray) -> np.ndarray:
    """The field features (module notes, item 5) of agents at ``X`` (L + 1, d), from the
    solution ``sol`` for the pursuers there: (L + 1, 2d)."""
    d = X.shape[1]
    x, P = X[0], X[1:]
    N = np.asarray(sol.equilibrium(), dtype=float).reshape(d)
    g = np.zeros(d)
    if bool(sol.inside(x[None, :])[0]):
        g = _unit(np.asarray(sol.gradient(x[None, :]), dtype=float).reshape(d))
    F = np.zeros((len(X), 2 * d))
    F[0, :d] = g
    F[0, d:] = _unit(N - x)
    F[1:, :d] = [_unit(N - p) for p in P]
    F[1:, d:] = g
    return F


def _unit(v: np.ndarray) -> np.ndarray:
    n = math.sqrt(float(v @ v))
    return v / n if n > 1e-12 else np.zeros_like(v)
