"""A sweep's cluster: an existing scheduler reached, or a local cluster started, and its tasks waited for.

Every wait looks at a pending SIGINT or SIGTERM (:mod:`.interrupts`): a signal wakes it at once. Dask
(``dask``, ``distributed``) is imported where a cluster is reached or started: the sweep checks its
file and its output folder first, in a second, before Dask's imports.
"""

import contextlib
import logging
import os
import queue
import time
from concurrent.futures import CancelledError

from ..common import interrupts
from ..common.errors import Interrupted, SweepError

NO_WORKERS = 120.0  # s without any worker: the sweep stops, keeping its finished cells
POLL = 5.0          # s between looks at the cluster while no task finishes
CONNECT = 10.0      # s to reach an existing scheduler
FIRST_WORKER = 60.0  # s for an existing scheduler to have a worker


def finished(client, futures, stats):
    """Yield ``futures`` as they finish (cancelled ones included: a lost scheduler cancels them all).

    Stops when a signal is pending (:func:`~.interrupts.pending`; it wakes the wait at once), when
    the scheduler does not answer, or when the cluster has had no worker for :data:`NO_WORKERS` s.
    """
    finished = queue.SimpleQueue()  # filled by Dask's callback thread and by the signal handler
    for future in futures:
        future.add_done_callback(finished.put)
    left, alone = len(futures), None
    with interrupts.waking(lambda: finished.put(None)):
        while left and interrupts.pending() is None:
            try:
                future = finished.get(timeout=POLL)
            except queue.Empty:
                future = None
            else:
                if future is None:  # a signal: looked at above
                    continue
            if future is not None:
                left, alone = left - 1, None
                yield future
                continue
            try:
                workers = client.scheduler_info()["workers"]
            except (OSError, TimeoutError) as exc:
                stats["failures"].append(f"the scheduler is gone ({exc})")
                return
            alone = None if workers else (alone or time.monotonic())
            if alone is not None and time.monotonic() - alone > NO_WORKERS:
                stats["failures"].append(f"no worker in the cluster for {NO_WORKERS:g} s")
                return


def cluster_gone(exc):
    """Whether ``exc`` says the scheduler is gone (then no other future will finish)."""
    return isinstance(exc, (CancelledError, OSError, TimeoutError))


@contextlib.contextmanager
def connected(scheduler, client):
    """The given client, or one to the existing scheduler ``scheduler`` with a worker (closed at the end), or None.

    Raises :class:`SweepError` if the scheduler cannot be reached in :data:`CONNECT` s or has no
    worker within :data:`FIRST_WORKER` s. A pending signal ends the wait for a worker (the caller
    looks at it).
    """
    if client is not None or not scheduler:
        yield client
        return
    from distributed import Client

    try:
        with interrupts.kept_from_children():  # the client's threads leave SIGINT to the main thread
            client = Client(scheduler, timeout=CONNECT)
    except (OSError, TimeoutError) as exc:
        stop_if_interrupted()
        raise SweepError(f"--scheduler {scheduler}: cannot reach the scheduler ({exc})") from None
    try:
        deadline = time.monotonic() + FIRST_WORKER
        while not _workers(client, scheduler) and interrupts.pending() is None:
            if time.monotonic() > deadline:
                raise SweepError(f"--scheduler {scheduler}: no worker joined in {FIRST_WORKER:g} s")
            time.sleep(0.1)
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=5)


def stop_if_interrupted():
    """Raise :class:`Interrupted` if a signal is pending: the sweep has not begun, nothing is written."""
    signum = interrupts.pending()
    if signum is not None:
        raise Interrupted(f"interrupted by {interrupts.by(signum)} before the sweep began; nothing was written",
                          signum)


def _workers(client, scheduler):
    try:
        return len(client.scheduler_info()["workers"])
    except (OSError, TimeoutError) as exc:
        raise SweepError(f"--scheduler {scheduler}: the scheduler stopped answering ({exc})") from None


@contextlib.contextmanager
def cluster_client(workers, client):
    """``(client, workers)``: the given client (connected already), or a new local cluster of ``workers``."""
    if client is not None:
        yield client, max(1, len(client.scheduler_info()["workers"]))
        return
    from distributed import Client

    count = workers or os.cpu_count() or 1
    with interrupts.kept_from_children():  # Ctrl-C is this process's to act on, not the workers'
        cluster = local_cluster(count)
    with cluster, Client(cluster) as client:
        yield client, count


#: Dask settings of the local cluster. With one worker per core, every CPU second the cluster spends on
#: itself is taken from a worker. Measured on two busy workers (benchmarks/sweep.py shows the effect on a
#: sweep): Dask's defaults cost 0.17 core beside the tasks, these 0.03. Off: the workers' statistical
#: profiler (a stack sample of the task thread every 10 ms) and the dashboard (no one looks at it); less
#: often: the event-loop watchdog of every process (20 ms), the nannies' and workers' memory checks
#: (0.1 s), the system monitor (0.5 s).
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "2s"}


def local_cluster(workers):
    """A new local Dask cluster of ``workers`` single-threaded worker processes, as ``sweep`` starts it."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):  # the nannies hand this configuration to the workers
        # No dashboard; the scheduler's HTTP server (which it always starts) on a free port: on its default,
        # 8787, another cluster of the machine would make it warn. The workers' log lines left out (a worker
        # that loses the scheduler as the sweep stops logs tracebacks): what failed is in sweep.json.
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.CRITICAL)


@contextlib.contextmanager
def dask_quiet():
    """Dask's log lines of this process left out but CRITICAL ones, for the block: what failed is in the
    command's line and ``sweep.json`` (a lost scheduler, say, is otherwise a page of tracebacks)."""
    import distributed  # noqa: F401  (its loggers get their levels when it is imported)

    loggers = [logging.getLogger(name) for name in ["distributed", *logging.root.manager.loggerDict]
               if name == "distributed" or name.startswith("distributed.")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)
