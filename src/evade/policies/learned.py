"""Learned policies: a network trained in the environments, run in NumPy from a checkpoint.

``learned`` (an evader) and ``learned`` (a pursuer team) read a checkpoint
(:mod:`evade.policies.checkpoint`: arrays only, no PyTorch needed) and act on the very
observation the environments give (:mod:`evade.policies.observation`): the evader on its own,
the team with one shared network, each pursuer on its own observation. The action is the
policy's mean, clipped (or squashed) into [-1, 1]^d and scaled by the agent's top speed, as the
environments map an action to a velocity.

The option ``checkpoint`` is a file (``.npz``; a relative path is read from the current
folder) or the name of a checkpoint shipped with evade (:func:`shipped_checkpoints`, files
``NAME.npz`` of the ``checkpoints`` folder beside this module). A checkpoint trained for
another team size, world dimension or role is refused with one line naming both.

Examples
--------
>>> import numpy as np
>>> from evade import load_scenario, simulate
>>> from evade.policies.checkpoint import export_checkpoint, random_layers
>>> from evade.policies.observation import Observer
>>> s = load_scenario("ring-of-eight").with_(sim=dict(steps=20))
>>> spec = Observer(s).spec("pursuer")  # what each pursuer of this scenario observes
>>> probes = np.zeros((1, spec.obs_size), np.float32)
>>> _ = export_checkpoint("team.npz", random_layers([spec.obs_size, 32, 2], seed=3), spec,
...                       probes=probes, metadata=dict(trainer="none", seed=3, steps=0,
...                                                    env_id="evade/Pursue-v0"))
>>> r = simulate(s.with_(pursuers=dict(policy="learned", params={"checkpoint": "team.npz"})))
>>> r.pursuers.shape  # 21 states of the 8 pursuers
(21, 8, 2)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import EvadeError
from ..core.numeric import cap_speed
from .base import PolicyBase, PolicyContext, State
from .checkpoint import Checkpoint, load_checkpoint
from .observation import FieldObservation, Observer

__all__ = [
    "SHIPPED_DIR",
    "LearnedEvader",
    "LearnedOptions",
    "LearnedPursuers",
    "resolve_checkpoint",
    "shipped_checkpoints",
]

#: the checkpoints shipped with evade: ``NAME.npz`` here is the checkpoint ``NAME``
SHIPPED_DIR = Path(__file__).resolve().parent / "checkpoints"


def shipped_checkpoints() -> list[str]:
    """The names of the shipped checkpoints, sorted (none when the folder is empty).

    Examples
    --------
    >>> isinstance(shipped_checkpoints(), list)
    True
    """
    if not SHIPPED_DIR.is_dir():
        return []
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.npz") if p.is_file())


def _is_file(p: Path) -> bool:
    try:
        return p.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte: not a file
        return False


def _looks_like_path(value: str) -> bool:
    return "/" in value or "\\" in value or value.endswith(".npz") or value.startswith(".")


def resolve_checkpoint(value, where: str = "checkpoint") -> Path:
    """The file a ``checkpoint`` option names: a shipped name, else a path.

    A value without a folder separator or an ``.npz`` suffix is a shipped name when one is
    shipped under it, else a file when one exists there; anything else names a file. An
    unknown name is one line listing the shipped ones.

    Examples
    --------
    >>> try:
    ...     resolve_checkpoint("no-such-net", "pursuers.checkpoint")
    ... except Exception as e:
    ...     print(str(e).split(" (")[0])
    pursuers.checkpoint: unknown checkpoint 'no-such-net'
    """
    if not isinstance(value, str | Path) or not str(value):
        raise EvadeError(f"{where}: expected a checkpoint file or a shipped name, got {value!r}")
    text = str(value)
    if isinstance(value, Path) or _looks_like_path(text):
        return Path(text).expanduser()
    shipped = SHIPPED_DIR / f"{text}.npz"
    if _is_file(shipped):
        return shipped
    if _is_file(Path(text)):
        return Path(text)
    names = ", ".join(shipped_checkpoints()) or "none yet"
    raise EvadeError(f"{where}: unknown checkpoint {text!r} (shipped: {names}; or give a "
                     "path to an .npz file)")  # fmt: skip


@dataclass(frozen=True)
class LearnedOptions:
    """The options of the learned policies, checked (:meth:`check`) when a policy is made.

    Parameters
    ----------
    checkpoint : str
        A checkpoint file or a shipped name (required).

    Examples
    --------
    >>> LearnedOptions(checkpoint="team.npz").checkpoint
    'team.npz'
    """

    checkpoint: str | None = None

    def __post_init__(self):
        if isinstance(self.checkpoint, Path):
            object.__setattr__(self, "checkpoint", str(self.checkpoint))

    def check(self, ctx: PolicyContext, role: str) -> Checkpoint:
        """The checkpoint, loaded and checked against the game of ``ctx`` for ``role``
        (``"evader"`` or ``"pursuer"``); errors name ``evader.checkpoint`` or
        ``pursuers.checkpoint``."""
        where = "evader.checkpoint" if role == "evader" else "pursuers.checkpoint"
        if self.checkpoint is None:
            names = ", ".join(shipped_checkpoints()) or "none yet"
            raise EvadeError(f"{where}: the learned policy needs a checkpoint (a .npz file or a "
                             f"shipped name; shipped: {names})")  # fmt: skip
        path = resolve_checkpoint(self.checkpoint, where)
        try:
            ck = load_checkpoint(path)
        except EvadeError as exc:
            raise EvadeError(f"{where}: {exc}") from None
        spec = ck.spec
        if spec.role != role:
            raise EvadeError(f"{where}: {path} was trained as {_role(spec.role)}, not as "
                             f"{_role(role)}")  # fmt: skip
        here = Observer.for_context(ctx, spec.n_rays).spec(role, spec.field_features)
        if here != spec:
            raise EvadeError(
                f"{where}: {path} was trained for {_game(spec)}; this scenario has {_game(here)}"
            )
        return ck


def _role(role: str) -> str:
    return "the evader" if role == "evader" else "a pursuer"


def _game(spec) -> str:
    L = spec.team_size
    return (f"{L} pursuer{'s' if L != 1 else ''} in {spec.dim}-D "
            f"(observation size {spec.obs_size})")  # fmt: skip


class _Learned(PolicyBase):
    """What both learned policies share: the checkpoint, the observer, the field features."""

    #: the options, in one validated, frozen dataclass (the registry reads them from here)
    Options = LearnedOptions
    #: whose observation the network reads
    ROLE = "evader"
    #: the checkpoint is read when the policy is built (a tournament builds it when planned)
    loads_files = True
    #: no network without a checkpoint: ``all`` in a tournament names the learned presets
    requires_options = ("checkpoint",)

    def __init__(self, ctx: PolicyContext, *, checkpoint: str | None = None):
        self.ctx = ctx
        self.options = LearnedOptions(checkpoint=checkpoint)
        self.checkpoint = self.options.check(ctx, self.ROLE)
        spec = self.checkpoint.spec
        self.observer = Observer.for_context(ctx, spec.n_rays)
        self.fields = None
        if spec.field_features:
            self.fields = FieldObservation(ctx.world, ctx.field, ctx.pursuer_radius)
        self.last_observation = None

    @classmethod
    def example_options(cls, world):
        """None: a learned policy has no example without a checkpoint trained for the game
        (:func:`evade.testing.check_all_policies` checks it only when given one)."""
        return None

    @classmethod
    def example_game(cls, options) -> tuple[int, int] | None:
        """The checkpoint's game, ``(team size, dimension)``; None without a readable one (the
        checker's ``build`` rule then says what is wrong with it)."""
        value = dict(options or {}).get("checkpoint")
        if value is None:
            return None
        try:
            spec = load_checkpoint(resolve_checkpoint(value)).spec
        except EvadeError:
            return None
        return int(spec.team_size), int(spec.dim)

    def info(self) -> dict:
        """``observation``: the last observations (L + 1, n) of every agent; with field
        features, the field's ``equilibrium``."""
        out = {"observation": self.last_observation}
        if self.fields is not None and self.fields.solution is not None:
            out["equilibrium"] = np.asarray(self.fields.solution.equilibrium(), dtype=float)
        return out

    def _observe(self, state: State) -> np.ndarray:
        d = self.ctx.world.dim
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        X = np.empty((len(P) + 1, d))
        X[0] = state.evader
        X[1:] = P
        V = np.empty_like(X)
        V[0] = state.evader_velocity
        V[1:] = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        F = None if self.fields is None else self.fields(X)
        obs = self.observer.observe_one(X, V, F)
        self.last_observation = obs
        return obs


class LearnedEvader(_Learned):
    """An evader trained in ``evade/Evade-v0`` (or as the ``evader`` of the PettingZoo game),
    run in NumPy from its checkpoint (module notes).

    Parameters
    ----------
    ctx : PolicyContext
    checkpoint : str
        A checkpoint file trained as the evader, or a shipped name (required).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario, simulate
    >>> from evade.policies.checkpoint import export_checkpoint, random_layers
    >>> from evade.policies.observation import Observer
    >>> s = load_scenario("two-in-clutter").with_(sim=dict(steps=10))
    >>> spec = Observer(s).spec("evader")
    >>> _ = export_checkpoint("evader.npz", random_layers([spec.obs_size, 8, 2]), spec,
    ...                       probes=np.zeros((1, spec.obs_size), np.float32),
    ...                       metadata=dict(trainer="none", seed=0, steps=0, env_id="none"))
    >>> r = simulate(s.with_(evader=dict(policy="learned", params={"checkpoint": "evader.npz"})))
    >>> bool(np.all(np.linalg.norm(np.diff(r.evader, axis=0), axis=1) <= 0.05 + 1e-9))
    True
    """

    ROLE = "evader"

    def act(self, state: State) -> np.ndarray:
        obs = self._observe(state)
        # the network's action, each entry in [-1, 1], at most the top speed long (as the
        # simulator caps a velocity an environment's action gives)
        return cap_speed(self.checkpoint.act(obs[0]) * self.ctx.speed, self.ctx.speed)


class LearnedPursuers(_Learned):
    """A pursuer team trained in ``evade/Pursue-v0`` (or as the pursuers of the PettingZoo
    game) with one shared network: every pursuer acts on its own observation (module notes).

    Parameters
    ----------
    ctx : PolicyContext
    checkpoint : str
        A checkpoint file trained as a pursuer, or a shipped name (required).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario, simulate
    >>> from evade.policies.checkpoint import export_checkpoint, random_layers
    >>> from evade.policies.observation import Observer
    >>> s = load_scenario("two-in-clutter").with_(sim=dict(steps=10))
    >>> spec = Observer(s).spec("pursuer")
    >>> _ = export_checkpoint("pair.npz", random_layers([spec.obs_size, 8, 2]), spec,
    ...                       probes=np.zeros((1, spec.obs_size), np.float32),
    ...                       metadata=dict(trainer="none", seed=0, steps=0, env_id="none"))
    >>> r = simulate(s.with_(pursuers=dict(policy="learned", params={"checkpoint": "pair.npz"})))
    >>> r.pursuers.shape
    (11, 2, 2)
    """

    ROLE = "pursuer"

    def act(self, state: State) -> np.ndarray:
        obs = self._observe(state)
        return cap_speed(self.checkpoint.act(obs[1:]) * self.ctx.speed, self.ctx.speed)
