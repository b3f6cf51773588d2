"""Checkpoints of learned policies: a multilayer perceptron as data, read and run in NumPy.

A checkpoint is an ``.npz`` archive of plain arrays (no pickled object is ever loaded:
``np.load(..., allow_pickle=False)``), so a file from a stranger cannot run anything. Its
entries (format version 1):

``format``, ``version``
    ``"evade.mlp"`` and 1.
``weight_0`` … ``weight_{n-1}``, ``bias_0`` … ``bias_{n-1}``
    The layers, ``y = W x + b`` (``W`` of shape (out, in), as a PyTorch ``nn.Linear``'s),
    float32 or float64; the first takes the observation, the last gives the action's d values.
``activation``
    Between the layers: ``"tanh"``, ``"relu"``, ``"elu"`` or ``"identity"``.
``output``
    How the last layer's output (the policy's mean action) becomes an action in [-1, 1]^d:
    ``"clip"`` (clipped, as the environments clip an action) or ``"tanh"`` (squashed).
``obs_mean``, ``obs_std``, ``obs_clip`` (optional, together)
    Input normalization, ``clip((obs − mean)/std, −clip, clip)`` before the first layer
    (Stable-Baselines3's ``VecNormalize``: ``std = sqrt(var + eps)``).
``role``, ``team_size``, ``dim``, ``n_rays``, ``field_features``, ``obs_size``, ``action_size``
    The observation it was trained on (:class:`~evade.policies.observation.ObservationSpec`).
``trainer``, ``seed``, ``steps``, ``env_id``, ``extra``
    Metadata: what trained it, its seed and steps, the environment id, and further
    key-value pairs as JSON text (``"{}"`` for none).
``probe_inputs``, ``probe_outputs``
    Observations (P, obs_size) and the trainer's own outputs for them (P, d), the mean
    action before the ``output`` map: on every load the NumPy forward must reproduce them.

Examples
--------
>>> import numpy as np
>>> from evade.policies.checkpoint import export_checkpoint, load_checkpoint, random_layers
>>> from evade.policies.observation import ObservationSpec
>>> spec = ObservationSpec("pursuer", team_size=2, dim=2, n_rays=8)
>>> layers = random_layers([spec.obs_size, 16, spec.action_size], seed=0)
>>> probes = np.random.default_rng(1).uniform(-1, 1, (4, spec.obs_size)).astype(np.float32)
>>> ck = export_checkpoint("team.npz", layers, spec, probes=probes,
...                        metadata=dict(trainer="example", seed=0, steps=0, env_id="none"))
>>> load_checkpoint("team.npz").spec == spec, ck.act(probes).shape
(True, (4, 2))
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..core.errors import EvadeError
from .observation import ObservationSpec

__all__ = [
    "ACTIVATIONS",
    "FORMAT",
    "MAX_BYTES",
    "OUTPUTS",
    "PROBE_RTOL",
    "Checkpoint",
    "export_checkpoint",
    "load_checkpoint",
    "random_layers",
]

FORMAT = "evade.mlp"
VERSION = 1
#: the activations between layers, and the maps of the last layer's output into [-1, 1]
ACTIVATIONS = ("tanh", "relu", "elu", "identity")
OUTPUTS = ("clip", "tanh")
#: the relative tolerance of the probe check (on the scale of the largest probe output,
#: at least 1: an output near zero carries the rounding of the float32 sums behind it)
PROBE_RTOL = 1e-5
#: the largest archive read, and the most its entries may expand to
MAX_BYTES = 64 * 2**20

_SPEC_INTS = ("team_size", "dim", "n_rays", "obs_size", "action_size")
_META_KEYS = ("trainer", "seed", "steps", "env_id", "extra")
_FIXED = {"format", "version", "activation", "output", "role", "field_features", "probe_inputs",
          "probe_outputs", *_SPEC_INTS, *_META_KEYS}  # fmt: skip
_NORM = ("obs_mean", "obs_std", "obs_clip")


def _act(name: str):
    if name == "tanh":
        return np.tanh
    if name == "relu":
        return lambda x: np.maximum(x, 0.0)
    if name == "elu":
        return lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))
    return lambda x: x


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A loaded checkpoint: the network, what it observes, what trained it.

    Built by :func:`load_checkpoint` (every field checked); the arrays are read-only.

    Attributes
    ----------
    source : str
        The file it was read from (for messages).
    layers : tuple of (ndarray, ndarray)
        ``(W, b)`` per layer, ``W`` of shape (out, in).
    activation, output : str
    spec : ObservationSpec
    metadata : Mapping
        ``trainer``, ``seed``, ``steps``, ``env_id`` and the ``extra`` pairs.
    obs_mean, obs_std : ndarray or None
    obs_clip : float
    probe_inputs, probe_outputs : ndarray
    """

    source: str
    layers: tuple
    activation: str
    output: str
    spec: ObservationSpec
    metadata: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    obs_mean: np.ndarray | None = None
    obs_std: np.ndarray | None = None
    obs_clip: float = math.inf
    probe_inputs: np.ndarray | None = None
    probe_outputs: np.ndarray | None = None

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """The network's output for observations (..., obs_size): the mean action (..., d),
        before the ``output`` map; computed in float64."""
        x = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is not None:
            x = np.clip((x - self.obs_mean) / self.obs_std, -self.obs_clip, self.obs_clip)
        act = _act(self.activation)
        last = len(self.layers) - 1
        for i, (W, b) in enumerate(self.layers):
            x = x @ W.T.astype(np.float64) + b.astype(np.float64)
            if i < last:
                x = act(x)
        return x

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action in [-1, 1]^d: the mean, clipped or squashed."""
        m = self.mean(obs)
        return np.tanh(m) if self.output == "tanh" else np.clip(m, -1.0, 1.0)

    def check_probes(self, rtol: float = PROBE_RTOL) -> float:
        """The largest probe error over its tolerance (at most 1); raises
        :class:`~evade.EvadeError` naming the file where the forward misses the trainer's
        outputs."""
        ref = np.asarray(self.probe_outputs, dtype=np.float64)
        got = self.mean(self.probe_inputs)
        scale = max(1.0, float(np.max(np.abs(ref), initial=0.0)))
        tol = rtol * np.maximum(np.abs(ref), scale)
        ratio = float(np.max(np.abs(got - ref) / tol, initial=0.0))
        if not ratio <= 1.0:
            k = np.unravel_index(int(np.nanargmax(np.abs(got - ref) / tol)), ref.shape)
            raise EvadeError(
                f"checkpoint {self.source}: the NumPy forward misses the stored probe outputs "
                f"(probe {k[0]}, output {k[1]}: {got[k]:.7g} vs {ref[k]:.7g}; relative "
                f"tolerance {rtol:g}): the weights or the activation do not match the trainer's"
            )
        return ratio


def random_layers(sizes, seed: int = 0, dtype=np.float32) -> list[tuple[np.ndarray, ...]]:
    """Layers ``(W, b)`` of an MLP with these sizes (input, hidden …, output), drawn as
    PyTorch initializes ``nn.Linear`` (uniform in ±1/√in): for tests and examples."""
    rng = np.random.default_rng(seed)
    out = []
    for n_in, n_out in itertools.pairwise(sizes):
        a = 1.0 / math.sqrt(n_in)
        out.append(
            (rng.uniform(-a, a, (n_out, n_in)).astype(dtype),
             rng.uniform(-a, a, n_out).astype(dtype))
        )  # fmt: skip
    return out


def export_checkpoint(
    path,
    layers,
    spec: ObservationSpec,
    *,
    activation: str = "tanh",
    output: str = "clip",
    metadata=None,
    probes=None,
    probe_outputs=None,
    obs_mean=None,
    obs_std=None,
    obs_clip: float | None = None,
) -> Checkpoint:
    """Write a checkpoint (module notes) and load it back, checked.

    Parameters
    ----------
    path : str or path
        The ``.npz`` file (written whole or not at all).
    layers : sequence of (W, b)
        ``W`` of shape (out, in) (``nn.Linear.weight``), ``b`` of shape (out,).
    spec : ObservationSpec
        The observation the network was trained on.
    activation : {"tanh", "relu", "elu", "identity"}, default "tanh"
    output : {"clip", "tanh"}, default "clip"
    metadata : mapping, optional
        ``trainer`` (str), ``seed`` (int), ``steps`` (int), ``env_id`` (str) (each required),
        and any further pairs of JSON values.
    probes : array (P, obs_size)
        Observations to hold the NumPy forward to (required; at least one).
    probe_outputs : array (P, d), optional
        The trainer's own outputs for ``probes`` (its mean action). Without it the NumPy
        forward's are stored, and the load checks only that the file reads back the same.
    obs_mean, obs_std, obs_clip : optional
        Input normalization (all three, or none).

    Returns
    -------
    Checkpoint
    """
    meta = dict(metadata or {})
    missing = [k for k in ("trainer", "seed", "steps", "env_id") if k not in meta]
    if missing:
        raise EvadeError(f"export_checkpoint: metadata needs {', '.join(missing)}")
    extra = {k: v for k, v in meta.items() if k not in _META_KEYS}
    entries: dict[str, np.ndarray] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "activation": np.array(str(activation)),
        "output": np.array(str(output)),
        "role": np.array(spec.role),
        "field_features": np.array(bool(spec.field_features)),
        "team_size": np.array(spec.team_size),
        "dim": np.array(spec.dim),
        "n_rays": np.array(spec.n_rays),
        "obs_size": np.array(spec.obs_size),
        "action_size": np.array(spec.action_size),
        "trainer": np.array(str(meta["trainer"])),
        "seed": np.array(int(meta["seed"])),
        "steps": np.array(int(meta["steps"])),
        "env_id": np.array(str(meta["env_id"])),
        "extra": np.array(json.dumps(extra, sort_keys=True)),
    }
    for i, (W, b) in enumerate(layers):
        entries[f"weight_{i}"] = np.asarray(W)
        entries[f"bias_{i}"] = np.asarray(b)
    norm = [obs_mean, obs_std, obs_clip]
    if any(v is not None for v in norm):
        if any(v is None for v in norm):
            raise EvadeError("export_checkpoint: give obs_mean, obs_std and obs_clip together")
        entries.update(obs_mean=np.asarray(obs_mean), obs_std=np.asarray(obs_std),
                       obs_clip=np.array(float(obs_clip)))  # fmt: skip
    if probes is None:
        raise EvadeError("export_checkpoint: probes (observations to check the forward on) needed")
    entries["probe_inputs"] = np.asarray(probes)
    if probe_outputs is None:  # this forward's own: the load checks the file reads back
        draft = _build(entries | {"probe_outputs": np.zeros(1)}, str(path), probes=False)
        probe_outputs = draft.mean(entries["probe_inputs"])
    entries["probe_outputs"] = np.asarray(probe_outputs)
    _build(entries, str(path))  # refuse to write what would not load
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **entries)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return load_checkpoint(path)


_CACHE: dict[tuple, Checkpoint] = {}


def load_checkpoint(path) -> Checkpoint:
    """Read and check a checkpoint file (module notes); the NumPy forward is held to its probes.

    A missing, truncated, corrupt or foreign file, one holding pickled data, or one whose
    entries disagree raises :class:`~evade.EvadeError` with one line naming the file and
    what is wrong. A file read before and unchanged since (size and modification time) is
    not read again.
    """
    p = Path(path).expanduser()
    name = str(path)
    try:
        st = p.stat()
        is_file = p.is_file()
        key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    except FileNotFoundError:
        raise EvadeError(f"checkpoint {name}: no such file") from None
    except (OSError, ValueError) as exc:  # no access, a name too long, a NUL byte...
        what = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise EvadeError(f"checkpoint {name}: cannot read it ({what})") from None
    if not is_file:
        raise EvadeError(f"checkpoint {name}: not a file")
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    if st.st_size > MAX_BYTES:
        raise EvadeError(f"checkpoint {name}: {st.st_size} bytes, more than a checkpoint's "
                         f"{MAX_BYTES}")  # fmt: skip
    ck = _build(_read(p, name), name)
    if len(_CACHE) > 32:
        _CACHE.clear()
    _CACHE[key] = ck
    return ck


def _read(p: Path, name: str) -> dict[str, np.ndarray]:
    """Every entry of the archive as an array, nothing unpickled."""
    try:
        with open(p, "rb") as f:
            head = f.read(8)
    except OSError as exc:
        raise EvadeError(f"checkpoint {name}: cannot read it ({exc.strerror})") from None
    if head[:1] == b"\x80" or head[:6] == b"\x93NUMPY":
        what = "pickled data" if head[:1] == b"\x80" else "one .npy array"
        raise EvadeError(f"checkpoint {name}: holds {what}, not an .npz archive of arrays "
                         "(a checkpoint is never unpickled)")  # fmt: skip
    if head[:4] != b"PK\x03\x04":
        raise EvadeError(f"checkpoint {name}: not an .npz archive (it does not start as a zip)")
    try:
        with zipfile.ZipFile(p) as z:
            infos = z.infolist()
        total = sum(i.file_size for i in infos)
        if total > MAX_BYTES:
            raise EvadeError(f"checkpoint {name}: its entries expand to {total} bytes, more "
                             f"than a checkpoint's {MAX_BYTES}")  # fmt: skip
        bad = [i.filename for i in infos if not i.filename.endswith(".npy")]
        if bad:
            raise EvadeError(f"checkpoint {name}: not an evade checkpoint (it holds {bad[0]!r}, "
                             "not an array)")  # fmt: skip
        out = {}
        with np.load(p, allow_pickle=False) as z:
            for k in z.files:
                try:
                    out[k] = z[k]
                except ValueError as exc:
                    if "allow_pickle" in str(exc) or "pickle" in str(exc).lower():
                        raise EvadeError(
                            f"checkpoint {name}: entry {k!r} holds pickled objects, which are "
                            "never loaded (a checkpoint is plain arrays)"
                        ) from None
                    raise
    except EvadeError:
        raise
    except Exception as exc:  # zipfile.BadZipFile, EOFError, a bad CRC, a bad .npy header...
        what = " ".join(str(exc).split()) or type(exc).__name__
        raise EvadeError(f"checkpoint {name}: truncated or corrupt ({what})") from None
    return out


def _build(e: dict[str, np.ndarray], name: str, probes: bool = True) -> Checkpoint:
    """A :class:`Checkpoint` of checked entries (``probes``: hold the forward to them)."""

    def fail(what: str):
        return EvadeError(f"checkpoint {name}: {what}")

    if "format" not in e:
        shown = ", ".join(sorted(e)[:6]) or "none"
        raise fail(f"not an evade checkpoint (no 'format' entry; it holds {shown})")
    fmt = _text(e, "format", fail)
    if fmt != FORMAT:
        raise fail(f"not an evade checkpoint (format {fmt!r}, expected {FORMAT!r})")
    version = _integer(e, "version", fail)
    if version != VERSION:
        raise fail(f"format version {version}; this evade reads version {VERSION}")
    n = sum(1 for k in e if k.startswith("weight_"))
    layer_keys = {f"{w}_{i}" for i in range(n) for w in ("weight", "bias")}
    known = _FIXED | layer_keys | set(_NORM)
    for k in sorted(e):
        if k not in known:
            raise fail(f"unknown entry {k!r}")
    for k in sorted(_FIXED | layer_keys):
        if k not in e:
            raise fail(f"missing entry {k!r}")
    activation = _text(e, "activation", fail)
    if activation not in ACTIVATIONS:
        raise fail(f"activation {activation!r} unknown (known: {', '.join(ACTIVATIONS)})")
    output = _text(e, "output", fail)
    if output not in OUTPUTS:
        raise fail(f"output {output!r} unknown (known: {', '.join(OUTPUTS)})")
    role = _text(e, "role", fail)
    ints = {k: _integer(e, k, fail) for k in _SPEC_INTS}
    ff = e["field_features"]
    if ff.shape != () or ff.dtype != np.bool_:
        raise fail("entry 'field_features' must be one boolean")
    try:
        spec = ObservationSpec(role, ints["team_size"], ints["dim"], ints["n_rays"], bool(ff))
    except EvadeError as exc:
        raise fail(f"observation spec: {exc}") from None
    if spec.obs_size != ints["obs_size"] or spec.action_size != ints["action_size"]:
        raise fail(
            f"obs_size {ints['obs_size']} and action_size {ints['action_size']} disagree with "
            f"{spec.describe()} (action size {spec.action_size})"
        )
    if n == 0:
        raise fail("no layers (entries weight_0, bias_0, ...)")
    layers, width = [], spec.obs_size
    for i in range(n):
        W = _floats(e, f"weight_{i}", fail, 2)
        b = _floats(e, f"bias_{i}", fail, 1)
        if W.shape[1] != width or b.shape != (W.shape[0],):
            raise fail(f"layer {i}: weight {W.shape} and bias {b.shape} do not take {width} "
                       "inputs to the bias's outputs")  # fmt: skip
        layers.append((W, b))
        width = W.shape[0]
    if width != spec.action_size:
        raise fail(f"the last layer gives {width} values, the action has {spec.action_size}")
    norm = [k for k in _NORM if k in e]
    mean = std = None
    clip = math.inf
    if norm:
        if len(norm) != 3:
            raise fail("obs_mean, obs_std and obs_clip go together")
        mean = _floats(e, "obs_mean", fail, 1)
        std = _floats(e, "obs_std", fail, 1)
        if mean.shape != (spec.obs_size,) or std.shape != (spec.obs_size,):
            raise fail(f"obs_mean and obs_std must have the observation's {spec.obs_size} values")
        if not np.all(std > 0):
            raise fail("obs_std must be positive")
        c = e["obs_clip"]
        if c.shape != () or c.dtype.kind != "f" or not float(c) > 0:
            raise fail("obs_clip must be one positive number (inf: no clip)")
        clip = float(c)
    meta = {k: _text(e, k, fail) for k in ("trainer", "env_id")}
    meta.update(seed=_integer(e, "seed", fail), steps=_integer(e, "steps", fail))
    try:
        extra = json.loads(_text(e, "extra", fail))
    except ValueError:
        raise fail("entry 'extra' is not JSON text") from None
    if not isinstance(extra, dict):
        raise fail("entry 'extra' must be a JSON object")
    meta.update({k: v for k, v in extra.items() if k not in meta})
    P = _floats(e, "probe_inputs", fail, 2)
    if P.shape[0] < 1 or P.shape[1] != spec.obs_size:
        raise fail(f"probe_inputs {P.shape}: expected (P >= 1, {spec.obs_size})")
    Y = e["probe_outputs"]
    if probes:
        Y = _floats(e, "probe_outputs", fail, 2)
        if Y.shape != (P.shape[0], spec.action_size):
            raise fail(f"probe_outputs {Y.shape}: expected {(P.shape[0], spec.action_size)}")
    ck = Checkpoint(name, tuple(layers), activation, output, spec, MappingProxyType(meta),
                    mean, std, clip, P, Y)  # fmt: skip
    if probes:
        ck.check_probes()
    return ck


def _text(e, k: str, fail) -> str:
    a = e[k]
    if a.shape != () or a.dtype.kind != "U":
        raise fail(f"entry {k!r} must be one string")
    return str(a)


def _integer(e, k: str, fail) -> int:
    a = e[k]
    if a.shape != () or a.dtype.kind not in "iu":
        raise fail(f"entry {k!r} must be one integer")
    return int(a)


def _floats(e, k: str, fail, ndim: int) -> np.ndarray:
    a = e[k]
    if a.dtype not in (np.float32, np.float64) or a.ndim != ndim:
        raise fail(f"entry {k!r} must be a float32 or float64 array of {ndim} dimension(s), "
                   f"got {a.dtype} {a.shape}")  # fmt: skip
    if not np.all(np.isfinite(a)):
        raise fail(f"entry {k!r} has a non-finite value")
    a = a.copy()
    a.flags.writeable = False
    return a
