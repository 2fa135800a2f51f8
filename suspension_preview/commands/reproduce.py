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
"""

import json
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info

from ..common import interrupts
from ..common.errors import CosimError, Interrupted, ParameterError, WorkerError
from ..common.memory import check_batch
from ..common.progress import bar as progress_bar
from ..core.scenario import PARAMETERS, Scenario, paper_bump
from ..core.signals import PERFORMANCE
from ..fmi.system import ensure_family
from ..reports import paper_report, plots, result_set
from .reproduce_cells import (BAND, FIGURE2_SEEDS, IGNORING_PREVIEWS, NOISE_SEED0, ROAD_SEED0,  # noqa: F401
                              Shared, bump, bump_seeds, cell_key, cells_executor, controlled, ignoring_margin,
                              in_worker, passive_car, peaks_band, start_worker, stop_if_interrupted)

TABLES = ("table1", "table2", "table3", "table4")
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
    """One reading of the paper's conventions.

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


def _inside(paper, ours):
    return {s: (ours["peak_band"][s][0] <= v <= ours["peak_band"][s][1]) for s, v in paper.items()
            if s in ours["peak_band"]}


def reproduce(out_dir="results/paper", seeds=1000, rows=None, fmu_dir=None, progress=False,
              control_force_weight=CALIBRATED_FORCE_WEIGHT, jobs=1):
    """Compute the tables and Figure 2 in both readings; :func:`.paper_report.write` writes ``tables.json``,
    ``report.md`` and the plots.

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
    chosen = {t: (range(len(paper[t])) if rows is None else rows.get(t, [])) for t in TABLES}
    work = [(r, t, i) for r in chosen_readings for t in TABLES for i in chosen[t]]
    scenarios = [r.scenario(paper[t][i]) for r, t, i in work] + [Scenario()]
    largest = max(scenarios, key=lambda sc: sc.controller.delay_steps + sc.controller.preview_steps)
    check_batch("--seeds", seeds, largest.steps, 5 + largest.controller.delay_steps + largest.controller.preview_steps,
                processes=jobs)
    fmus = ensure_family("python", fmu_dir, progress)
    shared = Shared(seeds, max(sc.controller.preview_steps for sc in scenarios), fmus, threadpool_info())
    tables = _empty_tables(seeds, chosen_readings)
    stopped_by = None  # the signal that stopped a worker's co-simulation
    with interrupts.deferred() as deferral, result_set.staged(out_dir, OUTPUTS) as stage:
        bar = progress_bar(len(work) + 2, "reproduce") if progress else None
        executor = cells_executor(shared, jobs)
        try:
            cells = (executor, {key: executor.submit(in_worker, *task)
                                for key, task in _tasks(work, paper, chosen_readings).items()})
            _compute(tables, work, paper, cells, stage.path, chosen_readings, bar)
        except (CosimError, WorkerError) as exc:
            # Keep every row computed so far; say the tables are incomplete and why.
            interrupted = getattr(exc, "interrupted", False)
            tables["complete"] = False
            tables["reason"] = f"interrupted by {interrupts.by(exc.signum)}" if interrupted else str(exc)
            stopped_by = exc.signum if interrupted else None
        finally:
            executor.close()
            start_worker(None, False)  # this process keeps no samples of the cells
            if bar is not None:
                bar.close()
        for reading in tables["readings"].values():
            reading["in_band"] = paper_report.in_band_counts(reading, tables["passive"])
            reading["claims"] = paper_report.claims({**reading, "passive": tables["passive"]})
        paper_report.write(stage.path, tables, paper)
        stage.seal(MANIFEST)
    signum = deferral.signum if deferral.signum is not None else stopped_by
    if signum is not None:
        raise Interrupted(f"interrupted by {interrupts.by(signum)}; the rows computed so far are in {out_dir}", signum)
    return json.loads((out_dir / "tables.json").read_text())


def _empty_tables(seeds, chosen_readings):
    """``tables.json`` before any row: complete, no rows, per reading its settings."""
    return {"complete": True, "reason": "", "seeds": seeds, "band_percentiles": list(BAND), "passive": None,
            "figure2": None,
            "readings": {r.name: {"label": r.label, "control_force_weight": r.control_force_weight,
                                  "lookahead_at_zero_preview": r.lookahead_at_zero_preview,
                                  **{t: [] for t in TABLES}, "figure2": None, "delay_ignoring_stability": None}
                         for r in chosen_readings}}


_PASSIVE, _BUMP, _BUMP_SEEDS, _MARGIN = "passive", "bump", "bump_seeds", "margin"  # keys of the cells that are not
# a controller on a plant


def _tasks(work, paper, chosen_readings):
    """Every cell the rows need, in the order they ask for them: key -> (function, arguments)."""
    tasks = {_PASSIVE: (passive_car, Scenario())}
    for reading, table, index in work:
        row = paper[table][index]
        needed = [reading.scenario(row)]
        if "performance_index_percent" in row:
            needed.append(reading.scenario(row, preview=0.0))
        for sc in needed:
            tasks.setdefault(cell_key(sc), (controlled, sc))
    tasks[_BUMP, None] = (bump, paper_bump(), True)
    for r in chosen_readings:
        tasks[_BUMP, r.name] = (bump, r.bump(), False)
        tasks[_BUMP_SEEDS, r.name] = (bump_seeds, r.bump())
        for preview in IGNORING_PREVIEWS:
            tasks[_MARGIN, r.name, preview] = (ignoring_margin, r.ignoring(preview))
    return tasks


def _compute(tables, work, paper, cells, out_dir, chosen_readings, bar):
    """Fill ``tables`` row by row from ``cells`` (so that an interruption keeps what is done).

    A deferred SIGINT or SIGTERM stops it at the first row whose cells are not done yet (and inside
    a co-simulation at its next step).
    """
    tables["passive"] = {**_take(cells, _PASSIVE), "paper": {"peak": paper["passive"]}}
    tables["passive"]["inside_band"] = _inside(paper["passive"], tables["passive"])
    for reading, table, index in work:
        row = paper[table][index]
        sc = reading.scenario(row)
        ours = _take(cells, cell_key(sc))
        entry = {"preview": row["preview"], "delay": row["delay"], "design": row["design"],
                 "lookahead": sc.controller.lookahead,
                 "peak": ours["peak"], "peak_median": ours["peak_median"], "peak_band": ours["peak_band"],
                 "rms": ours["rms"], "stable": ours["stable"],
                 "paper": {"peak": row["peak"]}, "inside_band": _inside(row["peak"], ours)}
        if "performance_index_percent" in row:
            reference = _take(cells, cell_key(reading.scenario(row, preview=0.0)))["performance_index"]
            entry["performance_index_percent"] = 100.0 * ours["performance_index"] / reference
            entry["paper"]["performance_index_percent"] = row["performance_index_percent"]
        tables["readings"][reading.name][table].append(entry)
        if bar is not None:
            bar.update(1)
    _figure2(tables, paper["figure2"], chosen_readings, out_dir, cells)
    for reading in chosen_readings:
        tables["readings"][reading.name]["delay_ignoring_stability"] = [
            _take(cells, (_MARGIN, reading.name, preview)) for preview in IGNORING_PREVIEWS]
    if bar is not None:
        bar.update(2)


def _percentile_of(samples, value):
    """The share of ``samples`` at or below ``value`` (%): where ``value`` sits in their distribution."""
    return 100.0 * float(np.mean(samples <= value))


def _take(cells, key):
    """The result of a cell (``cells``: the executor and the futures by key); after a deferred SIGINT or
    SIGTERM, only if it is done already."""
    executor, futures = cells
    future = futures[key]
    if not future.done():
        stop_if_interrupted()
    while not executor.wait(future, 0.1):
        stop_if_interrupted()
    return executor.result(future)


#: The peaks Figure 2 compares; the paper's text gives no force peak for it (ours is shown, not judged).
FIGURE2_SIGNALS = ("body_acceleration", "tire_deflection")


def _figure2(tables, paper, chosen_readings, out_dir, cells):
    """The bump test co-simulated, passive and in each reading: its peaks and ``figure2.png``."""
    passive_run = _take(cells, (_BUMP, None))
    runs = {r.name: _take(cells, (_BUMP, r.name)) for r in chosen_readings}
    passive_peak = {k: float(np.max(np.abs(passive_run[k]))) for k in FIGURE2_SIGNALS}
    sc = paper_bump()
    tables["figure2"] = {"design_delay": sc.controller.delay, "plant_delay": sc.true_delay,
                         "preview": sc.controller.preview, "passive_peak": passive_peak,
                         "paper": {k: paper[k] for k in ("passive_peak", "controlled_peak", "reduction_percent")}}
    for reading in chosen_readings:
        peak = {k: float(np.max(np.abs(runs[reading.name][k]))) for k in PERFORMANCE}
        seeds = {k: np.array(v) for k, v in _take(cells, (_BUMP_SEEDS, reading.name)).items()}
        median, band = peaks_band(seeds)
        tables["figure2"]["seeds"] = len(seeds["body_acceleration"])
        tables["readings"][reading.name]["figure2"] = {
            "controlled_peak": peak,
            "reduction_percent": {k: 100.0 * (1.0 - peak[k] / passive_peak[k]) for k in FIGURE2_SIGNALS},
            "peak_median": median, "peak_band": band,
            "inside_band": {k: band[k][0] <= paper["controlled_peak"][k] <= band[k][1] for k in FIGURE2_SIGNALS},
            "paper_percentile": {k: _percentile_of(seeds[k], paper["controlled_peak"][k]) for k in FIGURE2_SIGNALS},
            "run_percentile": {k: _percentile_of(seeds[k], peak[k]) for k in FIGURE2_SIGNALS},
        }
    plots.result_histories(out_dir / "figure2.png",
                         {f"{r.label} (rho4 = {r.control_force_weight:g})": runs[r.name] for r in chosen_readings},
                         passive_run, plots.loop_title("Figure 2, bump at 10 m/s", sc.controller.delay,
                                                       sc.true_delay, sc.controller.preview))
