"""Compile the Numba kernels once, ahead of a parallel run.

The kernels are compiled on first use and cached on disk (``cache=True``; the directory is
``NUMBA_CACHE_DIR`` when set). Workers of a parallel test run share that cache, but would still
each compile a kernel that they both need before either has cached it (the hot ones, at
the start). :func:`warm_up` runs a small workload
that calls the kernels, in two processes side by side (the planar kernels in one, the spatial
ones in the other, so each kernel is compiled once), and the workers that start afterwards
load every kernel from the cache.

    python tests/warmup.py            # every part, in parallel
    python tests/warmup.py plane      # one part

``tests/conftest.py`` runs it before a parallel run of the suite.

The workload is tiny: a few steps of every evader and pursuer team on the built-in scenarios
and maps, the 3-D scenarios, and the RL environments. A kernel it misses is compiled by the
first worker that needs it and cached for the others.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time

__all__ = ["PARTS", "clear_cache", "run_part", "source_digest", "warm_up"]


def _evaders() -> None:
    from evade.policies import policy_names
    from evade.scenarios import load_scenario
    from evade.sim import simulate

    s = load_scenario("ring-of-eight").with_(sim={"steps": 3})
    for evader in policy_names("evader"):
        if evader == "learned":
            continue  # needs a checkpoint trained for the scenario
        params = {"target": (9.0, 9.0)} if evader == "harmonic" else {}
        simulate(s.with_(evader={"policy": evader, "params": params}))


def _teams() -> None:
    from evade.policies import policy_names
    from evade.scenarios import load_scenario
    from evade.sim import simulate

    t = load_scenario("two-in-clutter").with_(sim={"steps": 3})
    for team in policy_names("pursuer"):
        if team == "learned":
            continue  # needs a checkpoint trained for the scenario
        simulate(t.with_(pursuers={"policy": team, "params": {}}))


def _maps() -> None:
    from evade.scenarios import load_scenario
    from evade.sim import simulate

    for name in ("depot", "tb3-arena", "round-room", "open-square"):
        simulate(load_scenario(name).with_(sim={"steps": 3}))


def _space() -> None:
    from evade.scenarios import load_scenario
    from evade.sim import simulate

    for name in ("cage-3d", "open-cube-3d"):
        simulate(load_scenario(name).with_(sim={"steps": 2}))


def _envs() -> None:
    try:
        import gymnasium  # noqa: F401
    except ImportError:  # the ``rl`` extra is not installed
        return
    import numpy as np

    from evade.envs import pursuit_evasion_v0
    from evade.scenarios import load_scenario

    s = load_scenario("ring-of-eight")
    for scripted in (None, {"evader": "poisson"}):
        env = pursuit_evasion_v0.parallel_env(scenario=s, scripted=scripted, max_cycles=5)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(3):
            if not env.agents:
                break
            env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})


#: name → the workloads of one process. The planar kernels and the spatial ones are separate
#: functions, so the two parts compile disjoint sets side by side, each kernel once.
PARTS = {"plane": (_evaders, _teams, _maps, _envs), "space": (_space,)}


def run_part(name: str) -> None:
    """Run one part of the workload in this process."""
    for work in PARTS[name]:
        work()


def _kernel_sources():
    """evade's modules that hold compiled kernels (those that use Numba), sorted."""
    import evade

    root = os.path.dirname(os.path.abspath(evade.__file__))
    for d, _, files in sorted(os.walk(root)):
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(d, f)
                with open(path, "rb") as fh:
                    text = fh.read()
                if b"numba" in text or b"_jit" in text:
                    yield path, text


def source_digest() -> str:
    """A digest of evade's kernel modules, the installed Numba and ``NUMBA_CACHE_DIR``: when
    it is unchanged since the last warm-up (and that directory still exists), the cache is
    warm and up to date."""
    h = hashlib.sha256()
    for path, text in _kernel_sources():
        h.update(os.path.basename(path).encode() + text)
    try:
        from importlib.metadata import version

        h.update(version("numba").encode())
    except Exception:  # numba not installed: nothing to compile, the digest still works
        pass
    cache = os.environ.get("NUMBA_CACHE_DIR", "")
    h.update(cache.encode() + str(os.path.isdir(cache)).encode())
    return h.hexdigest()


def clear_cache() -> int:
    """Remove evade's compiled kernels from Numba's cache; return how many files went.

    Numba checks a cached kernel against its own source file only: a kernel that calls a
    kernel of another module (``solver/nb_plane.py`` calls ``solver/nb_common.py``) would
    otherwise be loaded compiled against the callee's old code after the callee changed.
    The cache is ``NUMBA_CACHE_DIR`` when set, else the ``__pycache__`` folders beside
    evade's sources (Numba's default); only its ``.nbi`` and ``.nbc`` files are removed.
    """
    import evade

    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.dirname(os.path.abspath(evade.__file__))
    removed = 0
    for d, _, files in os.walk(root):
        for f in files:
            if f.endswith((".nbi", ".nbc")):
                os.remove(os.path.join(d, f))
                removed += 1
    return removed


def warm_up(processes: int | None = None) -> float:
    """Run every part, ``processes`` at a time (default: the CPU count); return the seconds.

    Each part runs in a fresh interpreter (``python tests/warmup.py PART``), so parts
    compile side by side; a part that fails is reported on stderr and does not stop the rest
    (the tests that use its kernels then report the failure themselves).
    """
    from concurrent.futures import ThreadPoolExecutor

    processes = processes or os.cpu_count() or 1
    t = time.perf_counter()

    def run(name: str) -> None:
        cmd = [sys.executable, os.path.abspath(__file__), name]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode:
            print(f"evade warm-up part {name!r} failed:\n{proc.stderr}", file=sys.stderr)

    with ThreadPoolExecutor(processes) as pool:
        list(pool.map(run, PARTS))
    return time.perf_counter() - t


if __name__ == "__main__":
    if len(sys.argv) > 1:
        for part in sys.argv[1:]:
            run_part(part)
    else:
        print(f"compiled in {warm_up():.1f} s")
