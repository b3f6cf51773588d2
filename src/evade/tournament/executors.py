"""Running episodes: in this process, in a pool of worker processes, or on a Dask cluster."""

from __future__ import annotations

import contextlib
import os

from ..core.errors import EvadeError, SolverError
from ..fields import FieldConfig
from ..policies import policy_names
from ..sim import PursuersConfig, Scenario, SimConfig, simulate
from .episode import label, run_chunk, run_episode

__all__ = ["cpu_count", "run_dask", "run_pool", "run_serial"]

# resubmissions of a Dask task lost with its worker (on top of Dask's own rescheduling)
_DASK_RETRIES = 3


def _warm() -> None:
    """Load the compiled kernels and policies once in a worker (a two-step tiny run)."""
    global _WARM
    if _WARM:
        return
    s = Scenario(
        field=FieldConfig(cells=24),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 1.0), (8.0, 8.0)), radius=0.7
        ),
        sim=SimConfig(steps=2),
    )
    with contextlib.suppress(Exception):
        simulate(s.with_(evader={"policy": "poisson"}))
    for name in policy_names("pursuer"):
        with contextlib.suppress(Exception):  # (a team that needs a file of its own fails)
            simulate(s.with_(evader={"policy": "flee"}, pursuers={"policy": name}))
    _WARM = True


_WARM = False


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _warm()


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children():
    """Child processes started in this block use one thread each (no oversubscription)."""
    old = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_serial(episodes, on_row, workers) -> None:
    """Run the episodes one after another in this process, passing each row to ``on_row``."""
    for ep in episodes:
        on_row(run_episode(ep))


def run_pool(episodes, on_row, workers: int, chunksize: int = 1) -> None:
    """Run the episodes in a pool of ``workers`` processes (``forkserver``, each warmed once),
    ``chunksize`` episodes per task; ``on_row`` gets each row in this process."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    chunks = iter([episodes[i : i + chunksize] for i in range(0, len(episodes), chunksize)])
    others = set(mp.active_children())  # this process's children that are not the pool's
    with _single_threaded_children():
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        try:
            pending = set()

            def fill():
                while len(pending) < 2 * workers:
                    chunk = next(chunks, None)
                    if chunk is None:
                        return
                    pending.add(pool.submit(run_chunk, chunk))

            fill()
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        rows = fut.result()
                    except BrokenProcessPool:
                        raise EvadeError(
                            "a worker process died (out of memory? a script that calls "
                            'evade.tournament needs the `if __name__ == "__main__":` guard, '
                            "since workers import the main module); finished episodes are "
                            "saved, run again to resume"
                        ) from None
                    for row in rows:
                        on_row(row)
                fill()
        except BaseException:
            _terminate(pool, others)
            raise
        pool.shutdown(wait=True)


def _terminate(pool, others) -> None:
    """Shut the pool down now: cancel its queued work and end its worker processes (the
    children of this process that are not in ``others``)."""
    import multiprocessing as mp

    procs = [p for p in mp.active_children() if p not in others]
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=5)


def run_dask(episodes, on_row, workers: int, address: str) -> None:
    """Run the episodes on a Dask ``LocalCluster`` of ``workers`` processes (``address`` is
    ``"local"``) or on the cluster at ``address``; ``on_row`` gets each row in this process."""
    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise EvadeError(
            "--dask: needs Dask distributed (the optional extra: pip install 'evade[dask]')"
        ) from None
    cluster = None
    with _single_threaded_children():
        if address == "local":
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        else:
            try:
                client = Client(address, timeout="20s")
            except OSError as exc:
                raise EvadeError(
                    f"--dask: cannot reach the scheduler at {address}: {exc}"
                ) from None
    futures = []
    try:
        with contextlib.suppress(Exception):
            client.run(_warm)
        futures = client.map(run_episode, episodes, pure=False)
        episode_of = dict(zip(futures, episodes, strict=True))
        tries: dict[tuple[str, ...], int] = {}
        queue = as_completed(futures)
        for fut in queue:
            ep = episode_of.pop(fut)
            try:
                row = fut.result()
            except (EvadeError, SolverError, KeyboardInterrupt):
                raise  # the episode's own error: the same wherever it runs
            except Exception as exc:
                # lost with its worker (killed, KilledWorker, a result gone before gathered):
                # run it again, a bounded number of times
                tries[ep.key] = tries.get(ep.key, 0) + 1
                if tries[ep.key] > _DASK_RETRIES:
                    raise EvadeError(
                        f"--dask: episode {label(ep)} failed {_DASK_RETRIES + 1} times: "
                        f"{type(exc).__name__}: {exc}"
                    ) from None
                again = client.submit(run_episode, ep, pure=False)
                episode_of[again] = ep
                futures.append(again)
                queue.add(again)
                continue
            on_row(row)
            fut.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def cpu_count() -> int:
    """The number of cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
