"""Design-space sweeps on Dask distributed: plan, compute, store as they finish, resume, write results.

:func:`run_sweep` runs a checked :class:`~.sweep_file.Sweep` on a local cluster (one single-threaded
worker process per core by default) or on an existing scheduler. Cells are grouped into tasks by
their design inputs, so cells that share a design (a plant-delay axis) share one solve, and tasks
are sized so that scheduling costs little. Each finished task is written at once, atomically, as
one file in ``cells/``; an interrupted sweep (Ctrl-C, a worker or the scheduler gone) keeps them,
and the same command computes only the cells still missing. A second sweep into the same folder is
refused at once: a sweep holds the lock ``<out>.lock`` beside it (as ``run`` and ``reproduce`` do,
:func:`~.result_set.locked`). An existing scheduler (``--scheduler``) is reached, and has a worker,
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
  sweep has parts), the swept keys, then the mode's figures (:mod:`.cells`, SI units);
* ``sweep.json``: the sweep itself, its digest, versions, timing, the designs solved, ``complete``
  and the missing cells;
* plots chosen from the axes (:mod:`.sweep_plots`).

The parts: :mod:`.tasks` groups the cells into tasks, :mod:`.store` keeps the finished
ones, :mod:`.cluster` reaches or starts the cluster and waits for its tasks, the cells run on
it through :class:`.engine.Dask`, and :mod:`.outputs` writes the tables and ``sweep.json`` (and
checks a sweep's folder). One :class:`SweepRun` carries a run's settings and figures through them.
"""

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from threadpoolctl import threadpool_info
from tqdm import tqdm

from ..common import interrupts
from ..common.errors import ParameterError, SweepError
from ..common.exits import EXIT_INCOMPLETE
from ..core.lqg import design_key
from ..fmi.build import default_dir, ensure_built
from ..fmi.system import ensure_family
from ..reports.result_set import locked
from . import cluster, engine, paper_cells
from .cells import compute_task
from .cluster import stop_if_interrupted
from .outputs import SUMMARY, check_sweep, finish, write_summary  # noqa: F401  (check_sweep: for ``check``)
from .store import CELLS, CellStore, read_json
from .sweep_file import load_sweep
from .tasks import plan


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


@dataclass
class SweepRun:
    """One run of a sweep into a folder: what it computes, where, and its figures so far.

    Attributes
    ----------
    sweep : Sweep
    out_dir : Path
    scheduler, workers, client, progress, fmu_dir, plots
        As :func:`run_sweep` takes them.
    digest : str                 the sweep's digest (:meth:`~.sweep_file.Sweep.digest`)
    cells : list of Cell         every cell of the sweep
    done : dict                  cell index -> (figures, seconds) of every finished cell
    stats : dict                 this run's counts, failures and seconds (``sweep.json``)
    started : float              when this run began (s since the epoch)
    spent : float                wall seconds of the earlier runs into the folder
    shared : paper_cells.Shared  a paper sweep's seeds, samples and FMUs (None in the other modes)
    """

    sweep: object
    out_dir: Path
    scheduler: str = None
    workers: int = None
    client: object = None
    progress: bool = False
    fmu_dir: str = None
    plots: bool = True
    digest: str = ""
    cells: list = field(default_factory=list)
    done: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    started: float = 0.0
    spent: float = 0.0
    shared: object = None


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
    with interrupts.deferred() as deferral, cluster.connected(scheduler, client) as client:
        stop_if_interrupted()
        with locked(out_dir, "sweep"):  # one sweep at a time in a folder, from the first look to the last file
            run = SweepRun(sweep, Path(out_dir), scheduler, workers, client, progress, fmu_dir, plots)
            summary = _run_locked(run, restart)
    return SweepReport(Path(out_dir), summary, deferral.signum is not None, deferral.signum)


def _run_locked(run, restart):
    out_dir = run.out_dir
    run.digest = run.sweep.digest()
    store = CellStore(out_dir / CELLS, run.digest)
    previous = read_json(out_dir / SUMMARY)
    if restart:
        store.clear()
    elif previous is not None and previous.get("digest") != run.digest:
        raise SweepError(f"{out_dir} holds the results of another sweep ({previous.get('file', '?')}, "
                         f"{previous.get('done', 0)} cells done); give --restart to discard them, or another --out")
    run.done = store.load()
    run.cells = run.sweep.cells()
    missing = [c for c in run.cells if c.index not in run.done]
    out_dir.mkdir(parents=True, exist_ok=True)
    run.started = time.time()
    run.spent = (previous or {}).get("timing", {}).get("wall_seconds_total", 0.0) if not restart else 0.0
    run.stats = {"computed": 0, "designs_solved": 0, "tasks": 0, "workers": 0, "scheduler": run.scheduler or "local",
                 "failures": [], "compute_wall_seconds": 0.0, "cell_seconds": 0.0}
    write_summary(run, running=True)
    if run.sweep.mode == "cosim" and missing and interrupts.pending() is None:
        fmu_dir = Path(run.fmu_dir).resolve() if run.fmu_dir else default_dir()
        ensure_built(fmu_dir, progress=run.progress)  # once, here: the workers find them built
        run.fmu_dir = fmu_dir
    if run.sweep.mode == "paper" and missing and interrupts.pending() is None:
        fmus = ensure_family("python", run.fmu_dir, run.progress)  # once, here, as for cosim
        run.shared = paper_cells.shared_for(run.sweep, run.cells, fmus, threadpool_info())
    run.fmu_dir = run.fmu_dir and str(run.fmu_dir)
    try:
        if missing and interrupts.pending() is None:
            _compute(run, missing, store)
    except Exception:
        if interrupts.pending() is None:
            raise
        # The signal that stops the sweep reached the workers too (SIGTERM to the process group): the
        # cluster's failure is part of the interruption.
    finally:
        if interrupts.pending() is not None:
            run.stats["failures"].append(f"interrupted by {interrupts.by(interrupts.pending())}")
        summary = finish(run)
    return summary


def _compute(run, missing, store):
    """Submit the tasks of the ``missing`` cells to the cluster; store each as it finishes."""
    sweep, stats = run.sweep, run.stats
    with cluster.cluster_client(run.workers, run.client) as (cl, count):
        if interrupts.pending() is not None:  # while the cluster started: no task is handed out
            return
        stats["workers"] = count
        tasks = plan(missing, sweep.mode, count, cell_design_key(sweep, {}))
        stats["tasks"] = len(tasks)
        bar = tqdm(total=len(run.cells), initial=len(run.done), unit="cell", desc="sweep", file=sys.stderr,
                   disable=not (run.progress and sys.stderr.isatty()), dynamic_ncols=True)
        submitted = time.perf_counter()
        executor = engine.Dask(cl)
        futures = {executor.submit(compute_task, sweep.base, sweep.mode, sweep.seeds, task, run.fmu_dir,
                                   run.shared): task for task in tasks}
        try:
            for future in cluster.finished(cl, futures, stats):
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, scheduler or task: keep the rest
                    if cluster.cluster_gone(exc):
                        why = getattr(exc, "reason", None) or f"{type(exc).__name__}: {_first_line(str(exc))}"
                        stats["failures"].append(f"the scheduler is gone ({why})")
                        break
                    task = futures[future]
                    stats["failures"].append(f"cells {task[0].index}..{task[-1].index}: "
                                             f"{type(exc).__name__}: {_first_line(str(exc))}".strip())
                    continue
                _store(run, store, result, submitted)
                bar.update(len(result.rows))
        finally:
            bar.close()
            executor.close()


def _store(run, store, result, submitted):
    """Keep a finished task's rows: on disk, in ``run.done`` and in the counts."""
    store.write(result.rows)
    for index, figures, seconds in result.rows:
        run.done[index] = (figures, seconds)
    stats = run.stats
    stats["computed"] += len(result.rows)
    stats["designs_solved"] += result.designs_solved
    stats["compute_wall_seconds"] = time.perf_counter() - submitted
    stats["cell_seconds"] += sum(r[2] for r in result.rows)


def cell_design_key(sweep, cache):
    """``cell -> design key`` of ``sweep``'s cells (:func:`~.lqg.design_key`; ``cache`` as
    :func:`~.sweep_file.cell_scenario` takes it)."""
    return lambda cell: design_key(sweep.scenario(cell, cache))


def command(args):
    """The ``sweep`` command: load, check, run, report; the exit code."""
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ParameterError(f"--workers sizes the local cluster; with --scheduler {args.scheduler} the cluster "
                             f"has its own workers")
    sweep = load_sweep(args.sweep, allow_large=args.yes)
    out = Path(args.out) if args.out else Path("results") / Path(args.sweep).stem
    with cluster.dask_quiet():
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


def _first_line(text):
    """The first line of an error's message (Dask's for a lost scheduler has several)."""
    return text.splitlines()[0] if text else text
