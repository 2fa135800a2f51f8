"""Reproduce the paper's Tables 1-4 and Figure 2 beside the published values.

The paper's peaks come from one 10 s random realization, so a single run of ours cannot match them
number for number. For every cell this gives: the peak of one co-simulated 10 s run (FMUs and master),
the median and the 90 % band of the 10 s peak over many seeds (the core's batched simulator, which the
co-simulation equals to rounding), and the steady-state RMS; each paper value is marked as inside or
outside the band. Every row of a given seed shares its road and noise samples (common random numbers).
"""

import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np

from . import interrupts, report, resultset
from .analysis import passive
from .errors import CosimInterrupted, Interrupted
from .lqg import design
from .fmi.build import DEFAULT_DIR
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .memory import check_batch
from .progress import bar as progress_bar
from .run import write_run
from .scenario import Scenario, paper_bump
from .signals import PASSIVE, PERFORMANCE
from .simulate import simulate
from .summary import design_summary

TABLES = ("table1", "table2", "table3", "table4")
BAND = (5.0, 95.0)  # percentiles of the 90 % band
ROAD_SEED0, NOISE_SEED0 = 1000, 5000
MANIFEST = "manifest.json"
#: What a reproduction's result set holds (:mod:`.resultset`); ``manifest.json`` names the run id and
#: every other file's SHA-256, ``figure2/`` is the Figure 2 run's own set (same run id).
OUTPUTS = ("tables.json", "report.md", "figure2.png", "performance_index.png", "rms_against_delay.png", "figure2",
           MANIFEST)


def paper_values():
    """The paper's numbers (SI units), transcribed once in ``data/paper_tables.json``."""
    return json.loads(resources.files("suspension_preview").joinpath("data/paper_tables.json").read_text())


def _scenario(row):
    design_delay = row["delay"] if row["design"] == "delay-aware" else 0.0
    return Scenario().replace({"controller.delay": design_delay, "controller.preview": row["preview"],
                               "plant.delay": row["delay"]})


def _peaks_band(peaks):
    return ({s: float(np.median(p)) for s, p in peaks.items()},
            {s: [float(np.percentile(p, BAND[0])), float(np.percentile(p, BAND[1]))] for s, p in peaks.items()})


class _Evaluator:
    """Evaluates (design delay, preview, plant delay) once, however many rows share it."""

    def __init__(self, seeds, fmu_dir):
        self.road_seeds = [ROAD_SEED0 + i for i in range(seeds)]
        self.noise_seeds = [NOISE_SEED0 + i for i in range(seeds)]
        self.fmu_dir = fmu_dir
        self.cache = {}

    def controlled(self, sc):
        key = (sc.controller.delay, sc.controller.preview, sc.true_delay)
        if key not in self.cache:
            ds = design_summary(sc)
            run = cosimulate(sc, self.fmu_dir)
            batch = simulate(design(sc), road_seeds=self.road_seeds, noise_seeds=self.noise_seeds)
            median, band = _peaks_band({s: batch.peak(s) for s in PERFORMANCE})
            self.cache[key] = {
                "peak": {s: float(np.max(np.abs(run[s]))) for s in PERFORMANCE},
                "peak_median": median, "peak_band": band, "rms": ds["rms"], "stable": ds["stable"],
                "performance_index": ds["performance_index"],
            }
        return self.cache[key]

    def passive(self, sc):
        run = cosimulate(sc, self.fmu_dir, passive=True)
        batch = simulate(design(sc), road_seeds=self.road_seeds, noise_seeds=self.noise_seeds, passive=True)
        median, band = _peaks_band({s: batch.peak(s) for s in PASSIVE})
        return {"peak": {s: float(np.max(np.abs(run[s]))) for s in PASSIVE},
                "peak_median": median, "peak_band": band, "rms": passive(sc)}


def _inside(paper, ours):
    return {s: (ours["peak_band"][s][0] <= v <= ours["peak_band"][s][1]) for s, v in paper.items()
            if s in ours["peak_band"]}


def reproduce(out_dir="results/paper", seeds=1000, rows=None, fmu_dir=DEFAULT_DIR, progress=False):
    """Compute the tables and Figure 2; :func:`.report.write` writes ``tables.json``, ``report.md`` and the plots.

    Parameters
    ----------
    out_dir : path
    seeds : int
        Realizations for the median and band of each peak.
    rows : dict, optional
        Table name -> indices of the paper's rows to compute (default: every row of every table).
    fmu_dir : path
        Where the FMUs are built.

    Returns
    -------
    dict, the content of ``tables.json``.
    """
    out_dir = Path(out_dir)
    paper = paper_values()
    chosen = {t: (range(len(paper[t])) if rows is None else rows.get(t, [])) for t in TABLES}
    work = [(t, i) for t in TABLES for i in chosen[t]]
    largest = max([_scenario(paper[t][i]) for t, i in work] + [Scenario()],
                  key=lambda sc: sc.controller.delay_steps + sc.controller.preview_steps)
    check_batch("--seeds", seeds, largest.steps, 5 + largest.controller.delay_steps + largest.controller.preview_steps)
    ev = _Evaluator(seeds, fmu_dir)
    tables = {"complete": True, "reason": "", "seeds": seeds, "band_percentiles": list(BAND), "passive": None,
              **{t: [] for t in TABLES}, "figure2": None}
    with interrupts.deferred() as deferral, resultset.staged(out_dir, OUTPUTS) as stage:
        bar = progress_bar(len(work) + 2, "reproduce") if progress else None
        try:
            _compute(tables, work, paper, ev, stage, fmu_dir, bar)
        except CosimError as exc:
            # Keep every row computed so far; say the tables are incomplete and why.
            tables["complete"] = False
            tables["reason"] = f"interrupted by {interrupts.by(exc.signum)}" if exc.interrupted else str(exc)
        finally:
            if bar is not None:
                bar.close()
        tables["claims"] = report.claims(tables)
        report.write(stage.path, tables, paper)
        stage.seal(MANIFEST)
    if deferral.signum is not None:
        raise Interrupted(f"interrupted by {interrupts.by(deferral.signum)}; the rows computed so far are in "
                          f"{out_dir}", deferral.signum)
    return json.loads((out_dir / "tables.json").read_text())


def _compute(tables, work, paper, ev, stage, fmu_dir, bar):
    """Fill ``tables`` row by row (so that an interruption keeps what is done).

    A deferred SIGINT or SIGTERM stops it between rows (and inside a co-simulation at its next step).
    """
    base = Scenario()
    tables["passive"] = {**ev.passive(base), "paper": {"peak": paper["passive"]}}
    tables["passive"]["inside_band"] = _inside(paper["passive"], tables["passive"])
    for done, (table, index) in enumerate(work, start=1):
        _stop_if_interrupted()
        row = paper[table][index]
        sc = _scenario(row)
        ours = ev.controlled(sc)
        entry = {"preview": row["preview"], "delay": row["delay"], "design": row["design"],
                 "peak": ours["peak"], "peak_median": ours["peak_median"], "peak_band": ours["peak_band"],
                 "rms": ours["rms"], "stable": ours["stable"],
                 "paper": {"peak": row["peak"]}, "inside_band": _inside(row["peak"], ours)}
        if "performance_index_percent" in row:
            reference = ev.controlled(_scenario({**row, "preview": 0.0}))["performance_index"]
            entry["performance_index_percent"] = 100.0 * ours["performance_index"] / reference
            entry["paper"]["performance_index_percent"] = row["performance_index_percent"]
        tables[table].append(entry)
        if bar is not None:
            bar.update(1)

    _stop_if_interrupted()
    s = write_run(paper_bump(), stage, stage.path / "figure2", fmu_dir)
    shutil.copyfile(stage.path / "figure2" / "time_histories.png", stage.path / "figure2.png")
    if not s["complete"]:
        _stop_if_interrupted()
        raise CosimError(f"Figure 2 run: {s['reason']}")
    f2 = paper["figure2"]
    tables["figure2"] = {
        "passive_peak": {k: s["passive"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "controlled_peak": {k: s["controlled"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "reduction_percent": {k: s["reduction_percent"]["peak"][k] for k in ("body_acceleration", "tire_deflection")},
        "paper": {k: f2[k] for k in ("passive_peak", "controlled_peak", "reduction_percent")},
    }
    if bar is not None:
        bar.update(2)


def _stop_if_interrupted():
    """Stop between rows after a deferred SIGINT or SIGTERM."""
    signum = interrupts.pending()
    if signum is not None:
        raise CosimInterrupted(f"interrupted by {interrupts.by(signum)}", signum=signum)
