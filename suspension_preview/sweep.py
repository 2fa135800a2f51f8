"""Design-space sweeps on Dask distributed: plan, compute, store as they finish, resume, write results.

:func:`run_sweep` runs a checked :class:`~.sweep_file.Sweep` on a local cluster (one single-threaded
worker process per core by default) or on an existing scheduler. Cells are grouped into tasks by
their design inputs, so cells that share a design (a plant-delay axis) share one solve, and tasks
are sized so that scheduling costs little. Each finished task is written at once, atomically, as
one file in ``cells/``; an interrupted sweep (Ctrl-C, a worker or the scheduler gone) keeps them,
and the same command computes only the cells still missing. A second sweep into the same folder is
refused at once: a sweep holds the lock ``<out>.lock`` beside it (as ``run`` and ``reproduce`` do,
:func:`~.resultset.locked`). An existing scheduler (``--scheduler``) is reached, and has a worker,
before anything is written: one that cannot be reached leaves no trace.

SIGINT and SIGTERM are deferred for the whole sweep (:func:`~.interrupts.deferred`): Dask's calls
are never interrupted half-way. The sweep looks at them whenever it waits for a task (at once:
the signal wakes the wait), and when a cluster has started or a scheduler answered (those calls
take their few seconds, at most the 10 s connection timeout); then it hands out no more tasks,
cancels those under way, closes the cluster and writes what is done. The worker processes of the
local cluster are started with SIGINT blocked (:func:`~.interrupts.kept_from_children`): Ctrl-C
at a terminal reaches the whole process group, and the sweep, not its workers, acts on it. The
output folder holds:

* ``results.parquet`` and ``results.csv``: one row per finished cell, ``cell``, ``part`` (when the
  sweep has parts), the swept keys, then the mode's figures (:mod:`.sweep_cells`, SI units);
* ``sweep.json``: the sweep itself, its digest, versions, timing, the designs solved, ``complete``
  and the missing cells;
* plots chosen from the axes (:mod:`.sweep_plots`).
"""

import contextlib
import json
import math
import os
import platform
import queue
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from . import engine, interrupts
from .errors import Interrupted, SweepError
from .exits import EXIT_INCOMPLETE
from .lqg import design_key
from .results import json_ready, write_json
from .scenario import flatten
from .sweep_cells import columns, compute_task

#: Largest task by mode (cells): small enough that an interruption loses little.
MAX_TASK = {"analytic": 64, "montecarlo": 8, "cosim": 1, "margin": 8}
TASKS_PER_WORKER = 4  # at least this many tasks per worker, for balance
CELLS = "cells"
NO_WORKERS = 120.0  # s without any worker: the sweep stops, keeping its finished cells
POLL = 5.0          # s between looks at the cluster while no task finishes
CONNECT = 10.0      # s to reach an existing scheduler
FIRST_WORKER = 60.0  # s for an existing scheduler to have a worker


@dataclass
class SweepReport:
    """What a sweep did: its folder, ``sweep.json``'s content, and whether a signal interrupted it.

    ``signum`` is that signal (SIGINT, SIGTERM), or None. A signal that arrives after the last cell
    still leaves every cell done, with ``interrupted`` true.
    """

    out_dir: Path
    summary: dict
    interrupted: bool = False
    signum: int = None

    @property
    def complete(self):
        return self.summary["complete"]


def plan(cells, mode, workers, design_key):
    """Group ``cells`` into tasks of whole design groups, so that a design is solved once.

    ``design_key(cell)`` names the design a cell needs. Small groups are packed together into tasks
    of about ``len(cells) / (TASKS_PER_WORKER * workers)`` cells; a group is split only when it is
    larger than :data:`MAX_TASK` of ``mode`` (so that an interruption loses little), or when there
    are fewer groups than workers (so that every worker has some of it). The last ``workers`` tasks,
    when they are pieces of a split group, are split once more in halves: the workers then finish
    within half a task of each other.
    """
    workers = max(workers, 1)
    size = max(1, min(MAX_TASK[mode], math.ceil(len(cells) / (TASKS_PER_WORKER * workers))))
    groups = {}
    for cell in cells:
        groups.setdefault(design_key(cell), []).append(cell)
    split = MAX_TASK[mode] if len(groups) >= workers else max(1, min(MAX_TASK[mode], math.ceil(len(cells) / workers)))
    tasks, current, pieces = [], [], set()  # pieces: ids of the tasks that hold part of a group
    for group in groups.values():
        if len(group) >= size:
            chunks = [group[i:i + split] for i in range(0, len(group), split)]
            if len(chunks) > 1:
                pieces.update(id(chunk) for chunk in chunks)
            tasks += chunks
            continue
        if len(current) + len(group) > size:
            tasks.append(current)
            current = []
        current = current + group
    if current:
        tasks.append(current)
    if len(tasks) <= workers:
        return tasks
    out = tasks[:-workers]
    for task in tasks[-workers:]:
        half = (len(task) + 1) // 2
        out += [task[:half], task[half:]] if id(task) in pieces and len(task) > 1 else [task]
    return out


class CellStore:
    """Finished cells, one JSON file per finished task in ``folder``, each written atomically."""

    def __init__(self, folder, digest):
        self.folder = Path(folder)
        self.digest = digest

    def load(self):
        """Cell index -> (figures, seconds) of every stored cell.

        Raises :class:`SweepError` for a file of another sweep or one that cannot be read.
        """
        done = {}
        if not self.folder.is_dir():
            return done
        for path in sorted(self.folder.glob("*.json")):
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise SweepError(f"{path}: cannot read the stored cells ({exc}); give --restart to start "
                                 f"over") from None
            if data.get("digest") != self.digest:
                raise SweepError(f"{path} holds cells of another sweep; give --restart to discard them")
            for index, figures, seconds in data["cells"]:
                done[index] = (figures, seconds)
        return done

    def write(self, rows):
        """Store the ``(index, figures, seconds)`` rows of one finished task."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{min(r[0] for r in rows):09d}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"digest": self.digest, "cells": rows}))
        os.replace(tmp, path)

    def clear(self):
        if self.folder.is_dir():
            for path in self.folder.iterdir():
                path.unlink()


def run_sweep(sweep, out_dir, scheduler=None, workers=None, client=None, restart=False, progress=False,
              fmu_dir=None, plots=True):
    """Compute the missing cells of ``sweep`` and write its results into ``out_dir``.

    Parameters
    ----------
    sweep : Sweep
    out_dir : path
    scheduler : str, optional   address of an existing Dask scheduler (``tcp://host:port``)
    workers : int, optional     worker processes of the local cluster (default: one per core)
    client : distributed.Client, optional   an existing client to use instead (left open)
    restart : bool              discard the cells stored in ``out_dir`` (needed when they are another sweep's)
    progress : bool             a progress bar on a terminal
    fmu_dir : path, optional    where the FMUs are built (cosim; default ``fmu`` in the per-user cache folder)
    plots : bool                draw the figures

    Returns
    -------
    SweepReport

    Raises
    ------
    SweepError
        If ``out_dir`` holds another sweep and ``restart`` is false, or the scheduler cannot be reached
        or has no worker (then nothing is written).
    OutputBusyError
        If another sweep is writing into ``out_dir`` (it holds the lock ``<out>.lock`` beside it).
    Interrupted
        If SIGINT or SIGTERM came before the sweep began (while reaching the scheduler): nothing is written.
    """
    from .resultset import locked

    with interrupts.deferred() as deferral, _scheduler(scheduler, client) as client:
        _stop_if_interrupted()
        with locked(out_dir, "sweep"):  # one sweep at a time in a folder, from the first look to the last file
            summary = _run_locked(sweep, Path(out_dir), scheduler, workers, client, restart, progress, fmu_dir,
                                  plots)
    return SweepReport(Path(out_dir), summary, deferral.signum is not None, deferral.signum)


def _run_locked(sweep, out_dir, scheduler, workers, client, restart, progress, fmu_dir, plots):
    digest = sweep.digest()
    store = CellStore(out_dir / CELLS, digest)
    previous = _read_json(out_dir / "sweep.json")
    if restart:
        store.clear()
    elif previous is not None and previous.get("digest") != digest:
        raise SweepError(f"{out_dir} holds the results of another sweep ({previous.get('file', '?')}, "
                         f"{previous.get('done', 0)} cells done); give --restart to discard them, or another --out")
    done = store.load()
    cells = sweep.cells()
    missing = [c for c in cells if c.index not in done]
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    spent = (previous or {}).get("timing", {}).get("wall_seconds_total", 0.0) if not restart else 0.0
    stats = {"computed": 0, "designs_solved": 0, "tasks": 0, "workers": 0, "scheduler": scheduler or "local",
             "failures": [], "compute_wall_seconds": 0.0, "cell_seconds": 0.0}
    _write_summary(out_dir, sweep, done, cells, digest, stats, started, spent, running=True)
    if sweep.mode == "cosim" and missing and interrupts.pending() is None:
        from .fmi.build import default_dir, ensure_built

        fmu_dir = Path(fmu_dir).resolve() if fmu_dir else default_dir()
        ensure_built(fmu_dir, progress=progress)  # once, here: the workers find them built
    try:
        if missing and interrupts.pending() is None:
            _compute(sweep, missing, store, done, stats, len(cells), workers, client, progress,
                     fmu_dir and str(fmu_dir))
    except Exception:
        if interrupts.pending() is None:
            raise
        # The signal that stops the sweep reached the workers too (SIGTERM to the process group): the
        # cluster's failure is part of the interruption.
    finally:
        if interrupts.pending() is not None:
            stats["failures"].append(f"interrupted by {interrupts.by(interrupts.pending())}")
        summary = _finish(out_dir, sweep, done, cells, digest, stats, started, spent, plots)
    return summary


def _compute(sweep, missing, store, done, stats, total, workers, client, progress, fmu_dir):
    from tqdm import tqdm

    cache = {}
    with _cluster(workers, client) as (cl, count):
        if interrupts.pending() is not None:  # while the cluster started: no task is handed out
            return
        stats["workers"] = count
        design_key = _design_key(sweep, cache)
        tasks = plan(missing, sweep.mode, count, design_key)
        stats["tasks"] = len(tasks)
        bar = tqdm(total=total, initial=len(done), unit="cell", desc="sweep", file=sys.stderr,
                   disable=not (progress and sys.stderr.isatty()), dynamic_ncols=True)
        submitted = time.perf_counter()
        executor = engine.Dask(cl)
        futures = {executor.submit(compute_task, sweep.base, sweep.mode, sweep.seeds, task, fmu_dir): task
                   for task in tasks}
        try:
            for future in _finished(cl, futures, stats):
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, scheduler or task: keep the rest
                    if _cluster_gone(exc):
                        why = getattr(exc, "reason", None) or f"{type(exc).__name__}: {_first_line(str(exc))}"
                        stats["failures"].append(f"the scheduler is gone ({why})")
                        break
                    task = futures[future]
                    stats["failures"].append(f"cells {task[0].index}..{task[-1].index}: "
                                             f"{type(exc).__name__}: {_first_line(str(exc))}".strip())
                    continue
                store.write(result.rows)
                for index, figures, seconds in result.rows:
                    done[index] = (figures, seconds)
                stats["computed"] += len(result.rows)
                stats["designs_solved"] += result.designs_solved
                stats["compute_wall_seconds"] = time.perf_counter() - submitted
                stats["cell_seconds"] += sum(r[2] for r in result.rows)
                bar.update(len(result.rows))
        finally:
            bar.close()
            executor.close()


def _finished(client, futures, stats):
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


def _cluster_gone(exc):
    """Whether ``exc`` says the scheduler is gone (then no other future will finish)."""
    from concurrent.futures import CancelledError

    return isinstance(exc, (CancelledError, OSError, TimeoutError))


def _design_key(sweep, cache):
    return lambda cell: design_key(sweep.scenario(cell, cache))


@contextlib.contextmanager
def _scheduler(scheduler, client):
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
        _stop_if_interrupted()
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


def _stop_if_interrupted():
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
def _cluster(workers, client):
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
    import logging

    from distributed import LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):  # the nannies hand this configuration to the workers
        # No dashboard; the scheduler's HTTP server (which it always starts) on a free port: on its default,
        # 8787, another cluster of the machine would make it warn. The workers' log lines left out (a worker
        # that loses the scheduler as the sweep stops logs tracebacks): what failed is in sweep.json.
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.CRITICAL)


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: cannot read it ({exc}); give --restart to start the sweep over") from None


def _ranges(indices):
    """``[[first, last], ...]`` of sorted integers."""
    out = []
    for i in indices:
        if out and out[-1][1] == i - 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _versions():
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("suspension-preview", "numpy", "scipy", "dask", "distributed", "pyarrow", "fmpy", "pythonfmu"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    from . import __version__

    out["suspension-preview"] = out["suspension-preview"] or __version__
    return out


def _write_summary(out_dir, sweep, done, cells, digest, stats, started, spent, running=False):
    missing = [c.index for c in cells if c.index not in done]
    wall = time.time() - started
    summary = {
        "file": sweep.source,
        "digest": digest,
        "complete": not missing,
        "running": running,
        "reason": "; ".join(stats["failures"]) if missing else "",
        "cells": len(cells),
        "done": len(done),
        "missing": len(missing),
        "missing_cells": _ranges(missing),
        "computed_this_run": stats["computed"],
        "designs_solved_this_run": stats["designs_solved"],
        "engine": {k: stats[k] for k in ("scheduler", "workers", "tasks")},
        "timing": {"wall_seconds": wall, "wall_seconds_total": spent + wall,
                   "compute_wall_seconds": stats["compute_wall_seconds"],
                   "cell_seconds_this_run": stats["cell_seconds"],
                   "cell_seconds_total": sum(s for _, s in done.values()),
                   "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started))},
        "versions": _versions(),
        "columns": {c.name: c.unit for c in columns(sweep.mode)},
        "sweep": sweep.definition(),
    }
    write_json(Path(out_dir) / "sweep.json", summary)
    return json_ready(summary)


def _finish(out_dir, sweep, done, cells, digest, stats, started, spent, plots):
    from . import sweep_plots

    table = result_table(sweep, cells, done)
    write_results(out_dir, table)
    summary = _write_summary(out_dir, sweep, done, cells, digest, stats, started, spent)
    if plots:
        summary["plots"] = sweep_plots.plot(out_dir, sweep, table)
        write_json(Path(out_dir) / "sweep.json", summary)
    return summary


def result_table(sweep, cells, done):
    """Column name -> (type, values) of the finished cells, in cell order."""
    from .scenario import PARAMETERS

    base = flatten(sweep.base)
    rows = [c for c in cells if c.index in done]
    table = {"cell": (int, [c.index for c in rows])}
    if sweep.named_parts:
        table["part"] = (str, [c.part for c in rows])
    for key in sweep.keys:
        table[key] = (PARAMETERS[key].type, [c.values.get(key, base[key]) for c in rows])
    for col in columns(sweep.mode):
        table[col.name] = (col.type, [done[c.index][0].get(col.name) for c in rows])
    return table


def write_results(out_dir, table):
    """``results.parquet`` (pyarrow) and ``results.csv`` of a :func:`result_table`, each written atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds = {float: pa.float64(), int: pa.int64(), bool: pa.bool_(), str: pa.string()}
    arrays = {}
    for name, (kind, values) in table.items():
        if kind is float:
            values = [math.nan if v is None else float(v) for v in values]
        arrays[name] = pa.array(values, type=kinds[kind])
    out_dir = Path(out_dir)
    tmp = out_dir / "results.parquet.tmp"
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, out_dir / "results.parquet")
    tmp = out_dir / "results.csv.tmp"
    with open(tmp, "w", newline="") as f:
        f.write(",".join(table) + "\n")
        for i in range(len(table["cell"][1])):
            f.write(",".join(_csv(kind, values[i]) for kind, values in table.values()) + "\n")
    os.replace(tmp, out_dir / "results.csv")


def _csv(kind, value):
    if value is None:
        return ""
    if kind is bool:
        return "true" if value else "false"
    if kind is float:
        return repr(float(value))
    if kind is str:
        return '"' + str(value).replace('"', '""') + '"' if any(ch in str(value) for ch in ',"\n') else str(value)
    return str(value)


#: The files a sweep writes at the top of its folder, beside ``cells/`` and the plots.
SUMMARY, RESULTS = "sweep.json", ("results.parquet", "results.csv")
_PLOTS = ("heatmap.png", "curves.png")  # how the name of a sweep's plot ends (sweep_plots)


def check_sweep(folder):
    """Problems with the sweep in ``folder`` (an empty list: consistent), and its ``sweep.json`` (None if unread).

    A sweep's folder is not sealed as a run's (its cells are stored as they finish, so that it
    can be resumed). It is consistent when ``sweep.json`` can be read and says no sweep is under
    way, every file in ``cells/`` holds cells of the sweep that ``sweep.json`` names (its digest),
    they are as many as ``sweep.json`` counts done, ``results.parquet`` and ``results.csv`` hold
    one row for each of them in cell order, every plot ``sweep.json`` lists is there, and there
    is no other file. An incomplete sweep (cells missing) can be consistent.
    """
    from .resultset import lock_owner

    folder = Path(folder)
    try:
        summary = json.loads((folder / SUMMARY).read_text())
    except (OSError, ValueError) as exc:
        return [f"{SUMMARY} cannot be read as JSON ({getattr(exc, 'strerror', None) or exc})"], None
    needed = ("digest", "cells", "done", "complete", "running")
    if not isinstance(summary, dict) or any(key not in summary for key in needed):
        return [f"{SUMMARY} is not a sweep's summary (it needs {', '.join(needed)})"], None
    if summary["running"]:
        owner = lock_owner(folder)
        if owner is not None:
            return [f"a sweep is writing into it now (process {owner}); check it when that sweep has ended"], summary
    problems = [f"{SUMMARY} says a sweep is under way, but none is: it was stopped before it finished (killed?); "
                f"the same sweep command resumes it"] if summary["running"] else []
    done = _stored_cells(folder / CELLS, summary["digest"], problems)
    if not summary["running"] and len(done) != summary["done"]:
        problems.append(f"{CELLS}/ holds {len(done)} cells, {SUMMARY} says {summary['done']} are done")
    outside = sorted(i for i in done if not 0 <= i < summary["cells"])
    if outside:
        problems.append(f"{CELLS}/ holds cell {outside[0]}, beyond the {summary['cells']} cells of the sweep")
    for name in RESULTS if not summary["running"] else ():
        rows = _result_cells(folder / name)
        if rows is None:
            problems.append(f"{name} is missing")
        elif isinstance(rows, str):
            problems.append(f"{name} cannot be read ({rows})")
        elif rows != sorted(done):
            problems.append(f"{name} holds {len(rows)} rows, not one for each of the {len(done)} cells stored in "
                            f"{CELLS}/ in order")
    plots = summary.get("plots") or []
    for name in plots:
        if not (folder / name).is_file():
            problems.append(f"{name} is listed in {SUMMARY} but missing")
    known = {SUMMARY, CELLS, *RESULTS, *plots}
    for path in sorted(folder.iterdir()):
        if path.name not in known and not (path.is_file() and path.name.endswith(_PLOTS)):
            problems.append(f"{path.name} is not a file a sweep writes")
    return problems, summary


def _stored_cells(folder, digest, problems):
    """The cell indices stored in ``folder`` (a sweep's ``cells/``); what is wrong there goes to ``problems``."""
    done = set()
    if not folder.is_dir():
        if folder.exists():
            problems.append(f"{CELLS} is a file, not the folder of stored cells")
        return done
    for path in sorted(folder.iterdir()):
        name = f"{CELLS}/{path.name}"
        if path.suffix == ".tmp":
            problems.append(f"{name} is a partial file left by a sweep stopped while storing cells (the next "
                            f"sweep into this folder replaces it)")
            continue
        if path.suffix != ".json" or not path.is_file():
            problems.append(f"{name} is not a file a sweep writes")
            continue
        try:
            data = json.loads(path.read_text())
            indices = [int(row[0]) for row in data["cells"]]
        except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
            problems.append(f"{name} cannot be read as stored cells ({getattr(exc, 'strerror', None) or exc})")
            continue
        if data.get("digest") != digest:
            problems.append(f"{name} holds cells of another sweep (its digest is not that of {SUMMARY})")
            continue
        done.update(indices)
    return done


def _result_cells(path):
    """The ``cell`` column of ``results.parquet`` or ``results.csv``; None if missing, a reason if unreadable."""
    import csv

    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        return None
    try:
        if path.suffix == ".parquet":
            return [int(c) for c in pq.read_table(path, columns=["cell"]).column("cell").to_pylist()]
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or rows[0][:1] != ["cell"]:
            return "no cell column"
        return [int(row[0]) for row in rows[1:]]
    except (OSError, ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        return str(getattr(exc, "strerror", None) or exc).splitlines()[0]


def command(args):
    """The ``sweep`` command: load, check, run, report; the exit code."""
    from .sweep_file import load_sweep

    from .errors import ParameterError

    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ParameterError(f"--workers sizes the local cluster; with --scheduler {args.scheduler} the cluster "
                             f"has its own workers")
    sweep = load_sweep(args.sweep, allow_large=args.yes)
    out = Path(args.out) if args.out else Path("results") / Path(args.sweep).stem
    with _dask_quiet():
        report = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, restart=args.restart,
                           progress=True, fmu_dir=args.fmu_dir, plots=not args.no_plots)
    s = report.summary
    if not report.complete:
        print(f"suspension-preview sweep: incomplete: {s['done']} of {s['cells']} cells done, {s['missing']} "
              f"missing ({s['reason'] or 'stopped'}); results so far in {out}, sweep.json says complete: false; "
              f"the same command computes the missing cells", file=sys.stderr)
        return interrupts.exit_code(report.signum) if report.interrupted else EXIT_INCOMPLETE
    if report.interrupted:  # the signal came after the last cell: every cell is done
        print(f"suspension-preview sweep: interrupted after the last cell; all {s['cells']} cells are in {out}",
              file=sys.stderr)
        return interrupts.exit_code(report.signum)
    print(f"{s['cells']} cells ({s['computed_this_run']} computed now, {s['designs_solved_this_run']} designs "
          f"solved) in {s['timing']['wall_seconds']:.1f} s; results in {out}")
    return 0


@contextlib.contextmanager
def _dask_quiet():
    """Dask's log lines of this process left out but CRITICAL ones, for the block: what failed is in the
    command's line and ``sweep.json`` (a lost scheduler, say, is otherwise a page of tracebacks)."""
    import logging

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


def _first_line(text):
    """The first line of an error's message (Dask's for a lost scheduler has several)."""
    return text.splitlines()[0] if text else text
