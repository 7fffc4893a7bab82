"""Where sweep points run: a local process pool, or a Dask cluster through its executor.

Both are ``concurrent.futures.Executor``s, so ``armlaws.lab.sweep.run.run_sweep`` has one
code path. Dask is imported only when asked for.
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Integer, require
from armlaws.core.orphans import exit_with_parent

LOCAL = "local"


def worker_init(parent_pid: int) -> None:
    """Start of every local worker: end with the parent (``armlaws.core.orphans``), take the
    default action on SIGTERM and SIGHUP (a forked worker inherits the CLI's handlers, which
    turn them into a clean stop of the parent), and ignore SIGINT (Ctrl-C reaches the whole
    process group; the parent stops the workers itself)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent_pid)


# [processes] per CPU of this machine that --workers may start here (a process pool or a Dask
# LocalCluster): each imports Pinocchio (about 150 MB); asking for 100,000 got the sweep killed.
MAX_WORKERS_PER_CPU = 8
# [workers] for a remote Dask scheduler, where --workers only sets how many batches a sweep is cut into
MAX_REMOTE_WORKERS = 4096


def check_workers(workers, dask: str | None = None) -> int:
    """``--workers`` as an integer in [1, MAX_WORKERS_PER_CPU x CPUs] for local processes (the pool
    or ``dask="local"``), [1, MAX_REMOTE_WORKERS] for a remote scheduler; else one line."""
    most = MAX_REMOTE_WORKERS if dask not in (None, LOCAL) else MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    return require("workers", workers, Integer(lo=1, hi=most))


@contextmanager
def open_executor(workers: int | None = None, dask: str | None = None):
    """Yield an executor, and shut it (and a cluster it started) down after.

    Parameters
    ----------
    workers : int, optional
        Processes of the local pool, or workers of ``dask="local"``
        (default: the number of CPUs).
    dask : str, optional
        ``"tcp://HOST:PORT"`` of a running Dask scheduler, or ``"local"`` to
        start a ``dask.distributed.LocalCluster`` bound to 127.0.0.1 (one
        thread per worker process, no dashboard). None: the process pool.
    """
    n = check_workers(workers if workers is not None else (os.cpu_count() or 1), dask)
    if dask is None:
        # Workers end with this process however it ends (armlaws.core.orphans).
        pool = ProcessPoolExecutor(max_workers=n, initializer=worker_init, initargs=(os.getpid(),))
        try:
            yield pool
        except BaseException:  # interrupted, stopped, or failed: do not wait for running points
            _terminate(pool)
            raise
        pool.shutdown(wait=True)
        return
    try:
        from dask.distributed import Client, LocalCluster  # dask only for --dask
    except ImportError:
        raise ConfigError("--dask needs dask.distributed: pip install 'dask[distributed]'") from None
    if dask == LOCAL:
        cluster = LocalCluster(host="127.0.0.1", n_workers=n, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        if not dask.startswith(("tcp://", "tls://", "ws://", "wss://", "inproc://")):
            raise ConfigError(f"--dask {dask!r}: expected tcp://HOST:PORT or 'local'")
        cluster = None
        try:
            client = Client(dask, timeout="10s")
        except OSError as exc:
            raise ConfigError(f"--dask {dask!r}: cannot reach the scheduler ({exc})") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the workers now (their running points are lost; the
    records already written stay)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public API before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)
