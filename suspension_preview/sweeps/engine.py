"""The cell engine: cells computed by one of three executors behind one interface.

A **cell** is a pure function of its inputs, ``fn(*args)`` (a scenario and what to compute of it) ->
its result row; it holds no state shared with other cells beyond what its process caches (designs,
drawn samples). ``reproduce`` and ``sweep`` submit their cells to an executor:

* :class:`InProcess`: each cell computed in this process when its result is first asked for
  (``reproduce --jobs 1``; a test or a debugger's choice);
* :class:`ProcessPool`: ``jobs`` worker processes of this machine, forked where the system can
  (``reproduce --jobs N``);
* :class:`Dask`: a Dask cluster, local (:func:`~.cluster.local_cluster`) or remote (``--scheduler``)
  (``sweep``).

Every executor has ``submit(fn, *args) -> future``, ``wait(future, timeout) -> bool`` (whether it
finished within ``timeout`` s; :class:`InProcess` computes it then), ``result(future)`` (its row, or
the cell's exception) and ``close()`` (cancels what has not started); a future has ``done()`` (and,
from a process pool or Dask, ``add_done_callback``). An ``initializer`` (with
``initargs``) runs once in every process that computes cells, before its first cell (in this
process for :class:`InProcess`): where a process sets up what its cells share. The same cells give
the same rows on every executor.
"""

import multiprocessing
import contextlib
from concurrent.futures import ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ..common.errors import WorkerError


class _Deferred:
    """The future of an :class:`InProcess` cell: computed by its first :meth:`result`."""

    def __init__(self, fn, args):
        self._call, self._done, self._value, self._error = (fn, args), False, None, None

    def done(self):
        return self._done

    def result(self, timeout=None):
        if not self._done:
            fn, args = self._call
            try:
                self._value = fn(*args)
            except Exception as exc:  # noqa: BLE001 - kept, and raised to every caller, as a pool's future does
                self._error = exc
            self._done = True
        if self._error is not None:
            raise self._error
        return self._value


class InProcess:
    """Cells computed in this process, each when its result is first asked for, in that order."""

    def __init__(self, initializer=None, initargs=()):
        if initializer is not None:
            initializer(*initargs)

    def submit(self, fn, *args):
        return _Deferred(fn, args)

    @staticmethod
    def wait(future, timeout):
        """Compute the cell now if it is not done (``timeout`` does not apply: it runs here); True."""
        future.result()
        return True

    @staticmethod
    def result(future):
        return future.result()

    def close(self):
        pass


class ProcessPool:
    """Cells computed by ``jobs`` worker processes (forked where the system can), in the order submitted.

    :meth:`result` raises :class:`~.errors.WorkerError` if a worker process ended before it returned
    its cell.
    """

    def __init__(self, jobs, initializer=None, initargs=()):
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context(method),
                                        initializer=initializer, initargs=initargs)

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    @staticmethod
    def wait(future, timeout):
        """Whether ``future`` finished within ``timeout`` s."""
        return bool(wait([future], timeout=timeout).done)

    @staticmethod
    def result(future):
        """``future.result()``, a lost worker process as a :class:`~.errors.WorkerError`."""
        try:
            return future.result()
        except BrokenProcessPool as exc:
            raise WorkerError(f"a worker process ended before it returned its cell ({exc})") from None

    def close(self):
        """Cancel what has not started and wait for the cells under way."""
        self.pool.shutdown(wait=True, cancel_futures=True)


class Dask:
    """Cells computed on the cluster of ``client`` (a :class:`distributed.Client`, local or remote; left open).

    Every cell is submitted with ``pure=False``: one computation per submission, never one shared
    by equal arguments. No ``initializer``: a worker's caches fill as its cells need them.
    """

    def __init__(self, client):
        self.client = client
        self.futures = []

    def submit(self, fn, *args):
        future = self.client.submit(fn, *args, pure=False)
        self.futures.append(future)
        return future

    @staticmethod
    def wait(future, timeout):
        """Whether ``future`` finished within ``timeout`` s."""
        import distributed

        try:
            distributed.wait([future], timeout=timeout)
        except TimeoutError:
            return False
        return True

    @staticmethod
    def result(future):
        return future.result()

    def close(self):
        """Cancel the cells not finished."""
        with contextlib.suppress(Exception):  # a scheduler that is gone has nothing left to cancel
            self.client.cancel(self.futures)
        self.futures = []
