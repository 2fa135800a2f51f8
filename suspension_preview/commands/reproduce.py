"""Reproduce the paper's Tables 1-4 and Figure 2 beside the published values, in two readings.

The paper's peaks come from one 10 s random realization, so a single run of ours cannot match them
number for number. For every cell this gives: the peak of one co-simulated 10 s run (FMUs and master),
the median and the 90 % band of the 10 s peak over many seeds (the core's batched simulator, which the
co-simulation equals to rounding), and the steady-state RMS; each paper value is marked as inside or
outside the band. Every row of a given seed shares its road and noise samples (common random numbers).
A 90 % band leaves out 10 % of the realizations by construction: about one paper value in ten is outside
by luck alone, and the report sets its count of misses beside that.

Figure 2's bump is the same in every run, so its passive peaks are exact; its controlled peaks are
judged against their band over ``min(FIGURE2_SEEDS, seeds)`` noise seeds, with the percentiles at which
the paper's value and the co-simulated run sit. The delay-ignoring designs of Tables 3-4 (designed for
0 s, Tp in :data:`IGNORING_PREVIEWS`) are searched for the smallest whole-sample plant delay that makes
them unstable (:func:`~.margin.delay_margin`, 0 to 1 s).

Two readings of the paper (:class:`Reading`) are computed side by side:

* **as printed**: the paper's conventions as the method states them (rho4 = 1e-4; a Tp = 0 row keeps
  the look-ahead sensor, which then reads w1(k) itself);
* **calibrated**: the Tp = 0 rows are the delay-aware LQG without a look-ahead sensor
  (``controller.lookahead = false``), and rho4 is the effective weight :data:`CALIBRATED_FORCE_WEIGHT`.
  It contradicts the printed rho4; see that constant for where its value comes from.

Every cell is one of the shipped sweep ``scenarios/sweeps/paper_reproduction.toml`` (:data:`SWEEP_FILE`,
``mode = "paper"``), where each reading is its values of ``controller.weights.control_force`` and
``controller.lookahead``: :func:`reproduce` computes the cells its tables need through the sweep's cell
type (:func:`~.cells.compute_task`) on the cell engine (:mod:`.engine`), keeps their rows in a
:class:`~.store.MemoryStore`, and :mod:`.reproduce_tables` reads them into ``tables.json``.
"""

import json
import os
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from threadpoolctl import threadpool_info

from ..common import interrupts
from ..common.errors import CosimError, Interrupted, ParameterError, WorkerError
from ..common.memory import check_batch
from ..common.progress import bar as progress_bar
from ..core.scenario import PARAMETERS, Scenario, paper_bump
from ..fmi.system import ensure_family
from ..reports import paper_report, result_set
from ..sweeps.cells import compute_task
from ..sweeps.paper_cells import (BAND, DRAWN, FIGURE2_SEEDS, NOISE_SEED0, ROAD_SEED0,  # noqa: F401
                                  cells_executor, shared_for, start_worker, stop_if_interrupted)
from ..sweeps.store import MemoryStore
from ..sweeps.sweep_file import sweep_from_dict
from .catalog import scenarios_dir
from .reproduce_tables import TABLES, fill, reference, roles

MANIFEST = "manifest.json"
#: What a reproduction's result set holds (:mod:`.result_set`); ``manifest.json`` names the run id and
#: every other file's SHA-256.
OUTPUTS = ("tables.json", "report.md", "figure2.png", "performance_index.png", "rms_against_delay.png", MANIFEST)

#: The effective force weight rho4 (1/N^2) of the calibrated reading: 17.6 times the printed 1e-4.
#:
#: Provenance: fitted to the relative performance index of Tables 1 and 2 (the only fitted
#: numbers), with the Tp = 0 reference rows designed without a look-ahead sensor. Over the 19
#: cells below 100 % a scan of rho4 gives the RMS offset from the paper 2.3 points at 1.4e-3,
#: 1.1 at 1.6e-3, 0.53 at 1.76e-3, 0.56 at 1.8e-3, 0.89 at 1.9e-3 and 1.8 at 2.1e-3 (largest
#: offsets 3.7, 2.3, 1.3, 1.0, 1.6, 2.7); Table 1 alone is within 0.8 points at 1.76e-3. It
#: contradicts the paper's text ("rho4 = 1e-4"), and no unit reading of the weights gives the
#: factor, so it is an effective weight of the authors' computation, not a recovered convention.
#: The quantities that were not fitted (the force peaks of Tables 1-3, the bump test's peaks)
#: are its test. ``reproduce --rho4`` overrides it.
CALIBRATED_FORCE_WEIGHT = 1.76e-3


def paper_values():
    """The paper's numbers (SI units), transcribed once in ``data/paper_tables.json``."""
    return json.loads(resources.files("suspension_preview").joinpath("data/paper_tables.json").read_text())


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's conventions: its scenarios are those of the shipped sweep's ``<name>-*``
    parts (``tests/test_paper_sweep.py`` holds them to it).

    Attributes
    ----------
    name : str                    key in ``tables.json`` (``as_printed``, ``calibrated``)
    label : str                   as the report names it
    control_force_weight : float  rho4 (1/N^2) of every design
    lookahead_at_zero_preview : bool
        Whether a Tp = 0 row keeps the look-ahead sensor (reading w1(k)); False: the LQG without it.
    """

    name: str
    label: str
    control_force_weight: float
    lookahead_at_zero_preview: bool

    def scenario(self, row, preview=None):
        """The scenario of a paper table's ``row`` (its preview replaced by ``preview`` if given)."""
        preview = row["preview"] if preview is None else preview
        design_delay = row["delay"] if row["design"] == "delay-aware" else 0.0
        return Scenario().replace({"controller.delay": design_delay, "controller.preview": preview,
                                   "plant.delay": row["delay"], "controller.lookahead": self._lookahead(preview),
                                   "controller.weights.control_force": self.control_force_weight})

    def ignoring(self, preview):
        """The delay-ignoring design of Tables 3-4 (designed for no delay) at ``preview`` (s), on its own
        delay: the plant's delay is what :func:`~.margin.delay_margin` varies."""
        return Scenario().replace({"controller.delay": 0.0, "controller.preview": preview,
                                   "controller.lookahead": self._lookahead(preview),
                                   "controller.weights.control_force": self.control_force_weight})

    def bump(self):
        """The bump test of Figure 2 (:func:`~.scenario.paper_bump`) with this reading's weight."""
        sc = paper_bump()
        return sc.replace({"controller.weights.control_force": self.control_force_weight,
                           "controller.lookahead": self._lookahead(sc.controller.preview)})

    def _lookahead(self, preview):
        return preview > 0.0 or self.lookahead_at_zero_preview


def readings(control_force_weight=CALIBRATED_FORCE_WEIGHT):
    """The two readings, as printed and calibrated (with ``control_force_weight`` as its rho4)."""
    printed = paper_values()["simulation_conditions"]["rho"][3]
    rho4 = PARAMETERS["controller.weights.control_force"]  # --rho4 keeps its rule and unit
    weight = rho4.rule.check("--rho4", control_force_weight, rho4.unit)
    return (Reading("as_printed", "as printed", printed, True),
            Reading("calibrated", "calibrated", weight, False))


def check_jobs(jobs):
    """``jobs`` if it is a whole number >= 1, else a :class:`ParameterError` naming ``--jobs``."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError(f"--jobs must be an integer >= 1, got {jobs!r}")
    return jobs


def default_jobs():
    """Worker processes by default: the CPUs this process may run on, at most 2 (each cell's BLAS then
    uses one thread)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(2, cpus))


#: The reproduction's sweep, shipped in ``scenarios/sweeps/``: the paper's rows in both readings.
SWEEP_FILE = "paper_reproduction.toml"
#: The previews of Tables 3-4 whose delay-ignoring designs (designed for 0 s) the sweep's
#: ``<reading>-first_unstable`` parts search.
IGNORING_PREVIEWS = (0.1, 0.3)


def paper_sweep(seeds=None, control_force_weight=CALIBRATED_FORCE_WEIGHT):
    """The shipped sweep :data:`SWEEP_FILE` with ``control_force_weight`` as the rho4 (1/N^2) of its
    ``calibrated-*`` parts, and ``seeds`` runs per band (default: the file's; ``reproduce --seeds`` has no
    bound but the memory, :func:`~.memory.check_batch`)."""
    path = scenarios_dir() / "sweeps" / SWEEP_FILE
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for part in data["part"]:
        if part["name"].startswith("calibrated-"):
            part["axes"]["controller.weights.control_force"] = [control_force_weight]
    sweep = sweep_from_dict(data, source=str(path), base_dir=path.parent, name=path.stem)
    return sweep if seeds is None else replace(sweep, seeds=seeds)


def reproduce(out_dir="results/paper", seeds=1000, rows=None, fmu_dir=None, progress=False,
              control_force_weight=CALIBRATED_FORCE_WEIGHT, jobs=1):
    """Compute the cells of the paper sweep (:func:`paper_sweep`) that the tables and Figure 2 need, in both
    readings; :func:`.reproduce_tables.fill` reads their stored rows into the tables and
    :func:`.paper_report.write` writes ``tables.json``, ``report.md`` and the plots.

    Parameters
    ----------
    out_dir : path
    seeds : int
        Realizations for the median and band of each peak.
    rows : dict, optional
        Table name -> indices of the paper's rows to compute (default: every row of every table).
    fmu_dir : path, optional
        Where the FMUs are built (default: ``fmu`` in the per-user cache folder, :func:`~.fmi.build.cache_dir`).
    control_force_weight : float
        rho4 (1/N^2) of the calibrated reading (default :data:`CALIBRATED_FORCE_WEIGHT`).
    jobs : int
        Worker processes that compute the cells (1: all in this process). The results are the same
        for any number.

    Returns
    -------
    dict, the content of ``tables.json``: ``passive`` (shared by both readings), ``figure2`` (the paper's
    values, ``seeds``) and, under ``readings``, per reading its tables, ``figure2`` (peaks of the
    co-simulated run, ``peak_median``, ``peak_band``, ``inside_band``, ``paper_percentile`` and
    ``run_percentile`` in %), ``delay_ignoring_stability`` (per preview: ``searched_to`` and
    ``first_unstable`` in s, null when none, and the same in samples), ``in_band`` counts and ``claims``.
    """
    out_dir = Path(out_dir)
    jobs = check_jobs(jobs)
    chosen_readings = readings(control_force_weight)
    paper = paper_values()
    sweep = paper_sweep(seeds, control_force_weight)
    chosen = _chosen(sweep, rows, chosen_readings, paper)
    _check_memory(sweep, chosen["order"], seeds, jobs)
    shared = shared_for(sweep, chosen["order"], ensure_family("python", fmu_dir, progress), threadpool_info())
    tables, store = _empty_tables(seeds, chosen_readings), MemoryStore()
    stopped_by = None  # the signal that stopped a worker's co-simulation
    with interrupts.deferred() as deferral, result_set.staged(out_dir, OUTPUTS) as stage:
        try:
            _run_cells(sweep, chosen["order"], shared, jobs, store, progress)
        except (CosimError, WorkerError) as exc:
            # Keep every row computed so far; say the tables are incomplete and why.
            interrupted = getattr(exc, "interrupted", False)
            tables["complete"] = False
            tables["reason"] = f"interrupted by {interrupts.by(exc.signum)}" if interrupted else str(exc)
            stopped_by = exc.signum if interrupted else None
        fill(tables, sweep, chosen, store.load(), paper, chosen_readings, stage.path)
        for reading in tables["readings"].values():
            reading["in_band"] = paper_report.in_band_counts(reading, tables["passive"])
            reading["claims"] = paper_report.claims({**reading, "passive": tables["passive"]})
        paper_report.write(stage.path, tables, paper)
        stage.seal(MANIFEST)
    signum = deferral.signum if deferral.signum is not None else stopped_by
    if signum is not None:
        raise Interrupted(f"interrupted by {interrupts.by(signum)}; the rows computed so far are in {out_dir}", signum)
    return json.loads((out_dir / "tables.json").read_text())


def _check_memory(sweep, cells, seeds, jobs):
    """:func:`~.memory.check_batch` of ``seeds`` runs of the largest of the ``cells`` that draw samples, in
    ``jobs`` processes."""
    drawn = [sweep.scenario(c) for c in cells if c.compute in DRAWN]
    largest = max(drawn, key=lambda sc: sc.controller.delay_steps + sc.controller.preview_steps)
    check_batch("--seeds", seeds, largest.steps, 5 + largest.controller.delay_steps + largest.controller.preview_steps,
                processes=jobs)


def _empty_tables(seeds, chosen_readings):
    """``tables.json`` before any row: complete, no rows, per reading its settings."""
    return {"complete": True, "reason": "", "seeds": seeds, "band_percentiles": list(BAND), "passive": None,
            "figure2": None,
            "readings": {r.name: {"label": r.label, "control_force_weight": r.control_force_weight,
                                  "lookahead_at_zero_preview": r.lookahead_at_zero_preview,
                                  **{t: [] for t in TABLES}, "figure2": None, "delay_ignoring_stability": None}
                         for r in chosen_readings}}


def _chosen(sweep, rows, chosen_readings, paper):
    """The sweep's cells by role (:func:`.reproduce_tables.roles`), the rows asked for (``work``: reading,
    table, index) and the cells they need (``order``), in the order the report takes them."""
    cells = roles(sweep, [r.name for r in chosen_readings], paper)
    picked = {t: (range(len(paper[t])) if rows is None else rows.get(t, [])) for t in TABLES}
    work = [(r, t, i) for r in chosen_readings for t in TABLES for i in picked[t]]
    order = list(cells[("passive",)])
    for reading, table, index in work:
        order.append(cells[reading.name, table][index])
        if "performance_index_percent" in paper[table][index]:
            order.append(reference(cells[reading.name, table]))
    order += cells[("passive_bump",)]
    for r in chosen_readings:
        order += cells[r.name, "bump"] + cells[r.name, "bump_seeds"] + cells[r.name, "first_unstable"]
    return {"cells": cells, "work": work, "order": list({c.index: c for c in order}.values())}


def _run_cells(sweep, cells, shared, jobs, store, progress):
    """Compute ``cells`` on the engine (:func:`~.paper_cells.cells_executor`), each a task of one cell of
    :func:`~.cells.compute_task`, and store their rows in ``store`` in order. Cells of the same scenario
    and ``compute`` (a row of two tables) are computed once.

    A deferred SIGINT or SIGTERM stops it at the first cell that is not done yet (and inside a
    co-simulation at its next step).
    """
    firsts = {}
    for cell in cells:
        firsts.setdefault((cell.compute, sweep.scenario(cell)), cell)
    bar = progress_bar(len(cells), "reproduce") if progress else None
    executor = cells_executor(shared, jobs)
    try:
        futures = {c.index: executor.submit(compute_task, sweep.base, sweep.mode, sweep.seeds, [c], None, shared)
                   for c in firsts.values()}
        for cell in cells:
            result = _take(executor, futures[firsts[cell.compute, sweep.scenario(cell)].index])
            store.write([(cell.index, figures, seconds) for _, figures, seconds in result.rows])
            if bar is not None:
                bar.update(1)
    finally:
        executor.close()
        start_worker(None, False)  # this process keeps no samples of the cells
        if bar is not None:
            bar.close()


def _take(executor, future):
    """The result of a cell; after a deferred SIGINT or SIGTERM, only if it is done already."""
    if not future.done():
        stop_if_interrupted()
    while not executor.wait(future, 0.1):
        stop_if_interrupted()
    return executor.result(future)
