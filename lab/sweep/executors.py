"""Where sweep points run: a local process pool, or a Dask cluster through its executor.

Both are ``concurrent.futures.Executor``s, so ``armlaws.lab.sweep.run.run_sweep`` has one
code path. Dask is imported only when asked for.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from armlaws.sim.errors import ConfigError
from armlaws.sim.fields import Integer, require

LOCAL = "local"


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
    n = require("workers", workers if workers is not None else (os.cpu_count() or 1), Integer(lo=1))
    if dask is None:
        with ProcessPoolExecutor(max_workers=n) as pool:
            yield pool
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
