"""The episodes of a vector environment split over worker processes.

:class:`WorkerBatch` is a :class:`~evade.envs.batch.BatchCore` whose episodes live in
``workers`` processes, each with a :class:`BatchCore` of a contiguous slice of them, stepped
in parallel: the Python work of every episode-step (the scripted policies, the observations)
holds one interpreter's GIL, so threads cannot share it out, processes can. The parent sends
each worker its slice of the actions, the episodes to start again and their seeds (drawn by
the parent, as the in-process environment draws them), and joins the replies; every episode's
numbers are those of the in-process batch (tested).

The processes are started with ``multiprocessing``'s ``"spawn"`` method, whatever the
platform's default: a fork of a process that runs threads (the batch's own thread pool,
Numba's or BLAS's, a training framework's) can leave a lock held forever in the child, and
spawn starts the same way on Linux, macOS and Windows. As with any spawned process, a script
that makes such an environment at import must guard it with ``if __name__ == "__main__":``.
Messages go through pipes, pickled: a step's actions and observations are tens of kilobytes
at most, and a round trip (a few tenths of a millisecond, mostly the processes' wake-ups,
which shared memory would need as well) is small against the tens of milliseconds a batch
of Poisson evaders' steps takes. Where a batch's step is that cheap (no field solved), the
workers cost more than they give.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import signal
import traceback
import weakref
from multiprocessing.connection import wait

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from .batch import BatchCore
from .core import Game

__all__ = ["WorkerBatch", "check_workers"]

#: the start method of the worker processes (module notes)
START_METHOD = "spawn"

#: the methods of a worker's BatchCore the parent calls
_METHODS = frozenset({"start", "advance", "restart", "positions"})


def check_workers(workers, num_envs: int) -> int:
    """``workers`` as an int in [1, ``num_envs``], else one clear error naming it."""
    w = validate.integer(workers, "workers", minimum=1)
    if w > num_envs:
        raise EvadeError(
            f"workers: at most one worker process per episode ({num_envs} episodes), got {w}"
        )
    return w


def _pack(exc: BaseException):
    """An exception as it can cross the pipe: itself pickled (where it can be) and its type,
    message and traceback as text."""
    try:
        blob = pickle.dumps(exc)
        pickle.loads(blob)
    except Exception:
        blob = None
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return blob, type(exc).__qualname__, str(exc), tb


def _unpack(payload, where: str) -> BaseException:
    """The worker's exception, the same type and message, with a note of where it came from."""
    blob, name, message, tb = payload
    exc = None
    if blob is not None:
        try:
            exc = pickle.loads(blob)
        except Exception:
            exc = None
    if not isinstance(exc, BaseException):
        exc = RuntimeError(f"{name}: {message}")
    exc.add_note(f"raised in {where}; its traceback:\n{tb}")
    return exc


def _serve(conn, spec: dict) -> None:
    """A worker's loop: build the batch of its episodes, then answer the parent's calls until
    it says ``close`` or goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        core = BatchCore(**spec)
    except Exception as exc:
        conn.send(("error", _pack(exc)))
        conn.close()
        return
    conn.send(("ok", None))
    try:
        while True:
            try:
                method, args = conn.recv()
            except (EOFError, OSError):  # the parent is gone
                break
            if method == "close":
                break
            try:
                if method not in _METHODS:
                    raise EvadeError(f"workers: unknown call {method!r}")
                reply = ("ok", getattr(core, method)(*args))
            except Exception as exc:
                reply = ("error", _pack(exc))
            conn.send(reply)
    finally:
        core.close()
        conn.close()
    # done: skip the interpreter's teardown (a second with Numba's modules loaded); nothing
    # of the worker's is left to flush or save
    os._exit(0)


def _stop(procs, conns) -> None:
    """Ask every worker to stop, then end those that do not (also at garbage collection)."""
    for conn in conns:
        with contextlib.suppress(OSError, ValueError):  # it is gone already
            conn.send(("close", None))
    for p in procs:
        p.join(timeout=5.0)
        if p.is_alive():
            p.terminate()
            p.join(timeout=1.0)
    for conn in conns:
        conn.close()


class WorkerBatch(Game):
    """``size`` episodes of :class:`~evade.envs.batch.BatchCore`'s game, split over
    ``workers`` processes (module notes): the same calls (:meth:`start`, :meth:`advance`,
    :meth:`positions`, :meth:`close`) and the same numbers.

    Parameters
    ----------
    scenario, learned, size, max_steps, n_rays, field_features, rewards
        As :class:`~evade.envs.batch.BatchCore`'s.
    workers : int
        Processes, in [1, ``size``]; worker i has episodes ``bounds[i]`` to
        ``bounds[i + 1] - 1``, the slices as even as they can be.
    threads : int, optional
        Each worker's threads (:class:`~evade.sim.batch.BatchEngine`); None: the machine's
        cores shared out over the workers, where a scripted policy solves a field.

    Raises
    ------
    EvadeError
        Bad arguments (those of the workers' batches come back from them with their own
        type and message), and a worker that died.

    Examples
    --------
    >>> from evade import load_scenario
    >>> from evade.envs.workers import WorkerBatch
    >>> s = load_scenario("open-square").with_(evader=dict(policy="flee"))
    >>> wb = WorkerBatch(s, ["pursuer_0", "pursuer_1", "pursuer_2", "pursuer_3"], 3, workers=2)
    >>> wb.bounds.tolist()
    [0, 1, 3]
    >>> O, info = wb.start([0, 1, 2])
    >>> O.shape[0], info["step"].tolist()
    (3, [0, 0, 0])
    >>> wb.close()
    """

    def __init__(
        self,
        scenario,
        learned,
        size: int,
        *,
        workers: int,
        max_steps: int | None = None,
        n_rays: int | None = None,
        field_features: bool = False,
        rewards=None,
        threads: int | None = None,
    ):
        super().__init__(scenario, learned, max_steps, n_rays, field_features, rewards)
        self.size = validate.integer(size, "num_envs", minimum=1)
        self.workers = w = check_workers(workers, self.size)
        if threads is not None:
            threads = validate.integer(threads, "threads", minimum=1)
        cores = max(1, (os.cpu_count() or 1) // w)
        self.bounds = np.array([self.size * i // w for i in range(w + 1)])
        ctx = multiprocessing.get_context(START_METHOD)
        self._procs, self._conns = [], []
        self._closed = self._started = False
        self._finalizer = weakref.finalize(self, _stop, self._procs, self._conns)
        try:
            for i in range(w):
                spec = dict(
                    scenario=scenario, learned=self.learned, size=self._n(i),
                    max_steps=self.max_steps, n_rays=self.n_rays,
                    field_features=self.field_features, rewards=self.rewards, threads=threads,
                    cores=cores,
                )  # fmt: skip
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_serve, args=(child, spec), name=f"evade-worker-{i}")
                p.daemon = True
                self._conns.append(parent)
                try:
                    p.start()  # the spec pickled
                finally:
                    child.close()
                self._procs.append(p)
            self._gather()  # each worker's "built", or its error
        except BaseException:
            self.close()
            raise
        self._started = True

    def _n(self, i: int) -> int:
        return int(self.bounds[i + 1] - self.bounds[i])

    def _where(self, i: int) -> str:
        a, b = int(self.bounds[i]), int(self.bounds[i + 1]) - 1
        return f"worker process {i} (pid {self._procs[i].pid}, episodes {a} to {b})"

    def _recv(self, i: int):
        conn, proc = self._conns[i], self._procs[i]
        while True:
            ready = wait([conn, proc.sentinel])
            if conn in ready:
                try:
                    return conn.recv()
                except (EOFError, OSError):
                    break
            elif not conn.poll():
                break
        proc.join(timeout=1.0)
        self.close()
        hint = ""
        if not self._started:
            hint = (
                " while starting (its error is on stderr; a script that makes the environment "
                "at import must do so under `if __name__ == '__main__':`)"
            )
        raise EvadeError(
            f"workers: {self._where(i)} died{hint} (exit code {proc.exitcode}); "
            "the vector environment is closed"
        )

    def _gather(self, calls=None) -> list:
        """Send worker i ``calls[i]`` (method, args), if given, then wait for every reply;
        the first worker's error is raised once all have answered (they stay in step)."""
        if self._closed:
            raise EvadeError("workers: the vector environment is closed")
        try:
            if calls is not None:
                for i, call in enumerate(calls):
                    try:
                        self._conns[i].send(call)
                    except (BrokenPipeError, ConnectionResetError):
                        self._recv(i)  # it died: the clear error
            replies = [self._recv(i) for i in range(self.workers)]
        except EvadeError:
            raise
        except BaseException:  # interrupted: replies may be left in the pipes
            self.close()
            raise
        for i, (status, value) in enumerate(replies):
            if status == "error":
                raise _unpack(value, self._where(i))
        return [value for _, value in replies]

    def _split(self, x):
        return [x[self.bounds[i] : self.bounds[i + 1]] for i in range(self.workers)]

    @staticmethod
    def _join(parts) -> dict:
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def start(self, seeds) -> tuple[np.ndarray, dict]:
        """As :meth:`BatchCore.start <evade.envs.batch.BatchCore.start>`."""
        seeds = [int(s) for s in seeds]
        out = self._gather([("start", (part,)) for part in self._split(seeds)])
        return np.concatenate([o for o, _ in out]), self._join([i for _, i in out])

    def advance(self, resets, actions: np.ndarray, active: np.ndarray):
        """As :meth:`BatchCore.advance <evade.envs.batch.BatchCore.advance>`."""
        A, act = self._split(np.asarray(actions)), self._split(np.asarray(active, dtype=bool))
        starts = self._by_worker(resets)
        out = self._gather([("advance", (starts[i], A[i], act[i])) for i in range(self.workers)])
        obs, rew, term, trunc = (np.concatenate([o[j] for o in out]) for j in range(4))
        return obs, rew, term, trunc, self._join([o[4] for o in out])

    def _by_worker(self, resets) -> list[list]:
        """``(index, seed)`` pairs split by the worker holding each episode, local indices."""
        starts = [[] for _ in range(self.workers)]
        for k, sd in resets:
            i = int(np.searchsorted(self.bounds, k, side="right")) - 1
            starts[i].append((int(k) - int(self.bounds[i]), int(sd)))
        return starts

    def restart(self, resets) -> tuple[np.ndarray, dict]:
        """As :meth:`BatchCore.restart <evade.envs.batch.BatchCore.restart>` (the workers
        hold contiguous slices, so their replies joined keep the order of ``resets``)."""
        out = self._gather([("restart", (part,)) for part in self._by_worker(resets)])
        return np.concatenate([o for o, _ in out]), self._join([i for _, i in out])

    def positions(self) -> np.ndarray:
        """As :meth:`BatchCore.positions <evade.envs.batch.BatchCore.positions>`."""
        return np.concatenate(self._gather([("positions", ())] * self.workers))

    @property
    def pids(self) -> list[int]:
        """The worker processes' ids."""
        return [p.pid for p in self._procs]

    def close(self) -> None:
        """Stop the worker processes (idempotent)."""
        if not self._closed:
            self._closed = True
            self._finalizer()
