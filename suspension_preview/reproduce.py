"""Reproduce the paper's Tables 1-4 and Figure 2 beside the published values, in two readings.

The paper's peaks come from one 10 s random realization, so a single run of ours cannot match them
number for number. For every cell this gives: the peak of one co-simulated 10 s run (FMUs and master),
the median and the 90 % band of the 10 s peak over many seeds (the core's batched simulator, which the
co-simulation equals to rounding), and the steady-state RMS; each paper value is marked as inside or
outside the band. Every row of a given seed shares its road and noise samples (common random numbers).

Two readings of the paper (:class:`Reading`) are computed side by side:

* **as printed**: the paper's conventions as the method states them (rho4 = 1e-4; a Tp = 0 row keeps
  the look-ahead sensor, which then reads w1(k) itself);
* **calibrated**: the Tp = 0 rows are the delay-aware LQG without a look-ahead sensor
  (``controller.lookahead = false``), and rho4 is the effective weight :data:`CALIBRATED_FORCE_WEIGHT`.
  It contradicts the printed rho4; see that constant for where its value comes from.
"""

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from . import interrupts, plots, report, resultset
from .analysis import passive
from .errors import CosimInterrupted, Interrupted, check_positive
from .lqg import design
from .fmi.build import DEFAULT_DIR
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .memory import check_batch
from .progress import bar as progress_bar
from .scenario import Scenario, paper_bump
from .signals import PASSIVE, PERFORMANCE
from .simulate import simulate
from .summary import design_summary

TABLES = ("table1", "table2", "table3", "table4")
BAND = (5.0, 95.0)  # percentiles of the 90 % band
ROAD_SEED0, NOISE_SEED0 = 1000, 5000
MANIFEST = "manifest.json"
#: What a reproduction's result set holds (:mod:`.resultset`); ``manifest.json`` names the run id and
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
    weight = check_positive("--rho4", control_force_weight)
    return (Reading("as_printed", "as printed", printed, True),
            Reading("calibrated", "calibrated", weight, False))


def _peaks_band(peaks):
    return ({s: float(np.median(p)) for s, p in peaks.items()},
            {s: [float(np.percentile(p, BAND[0])), float(np.percentile(p, BAND[1]))] for s, p in peaks.items()})


class _Evaluator:
    """Evaluates (controller settings, plant delay) once, however many rows share it."""

    def __init__(self, seeds, fmu_dir):
        self.road_seeds = [ROAD_SEED0 + i for i in range(seeds)]
        self.noise_seeds = [NOISE_SEED0 + i for i in range(seeds)]
        self.fmu_dir = fmu_dir
        self.cache = {}

    def controlled(self, sc):
        key = (sc.controller, sc.true_delay)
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


def reproduce(out_dir="results/paper", seeds=1000, rows=None, fmu_dir=DEFAULT_DIR, progress=False,
              control_force_weight=CALIBRATED_FORCE_WEIGHT):
    """Compute the tables and Figure 2 in both readings; :func:`.report.write` writes ``tables.json``,
    ``report.md`` and the plots.

    Parameters
    ----------
    out_dir : path
    seeds : int
        Realizations for the median and band of each peak.
    rows : dict, optional
        Table name -> indices of the paper's rows to compute (default: every row of every table).
    fmu_dir : path
        Where the FMUs are built.
    control_force_weight : float
        rho4 (1/N^2) of the calibrated reading (default :data:`CALIBRATED_FORCE_WEIGHT`).

    Returns
    -------
    dict, the content of ``tables.json``: ``passive`` (shared by both readings) and, under
    ``readings``, per reading its tables, ``figure2``, ``in_band`` counts and ``claims``.
    """
    out_dir = Path(out_dir)
    chosen_readings = readings(control_force_weight)
    paper = paper_values()
    chosen = {t: (range(len(paper[t])) if rows is None else rows.get(t, [])) for t in TABLES}
    work = [(r, t, i) for r in chosen_readings for t in TABLES for i in chosen[t]]
    largest = max([r.scenario(paper[t][i]) for r, t, i in work] + [Scenario()],
                  key=lambda sc: sc.controller.delay_steps + sc.controller.preview_steps)
    check_batch("--seeds", seeds, largest.steps, 5 + largest.controller.delay_steps + largest.controller.preview_steps)
    ev = _Evaluator(seeds, fmu_dir)
    tables = {"complete": True, "reason": "", "seeds": seeds, "band_percentiles": list(BAND), "passive": None,
              "figure2": None,
              "readings": {r.name: {"label": r.label, "control_force_weight": r.control_force_weight,
                                    "lookahead_at_zero_preview": r.lookahead_at_zero_preview,
                                    **{t: [] for t in TABLES}, "figure2": None} for r in chosen_readings}}
    with interrupts.deferred() as deferral, resultset.staged(out_dir, OUTPUTS) as stage:
        bar = progress_bar(len(work) + 2, "reproduce") if progress else None
        try:
            _compute(tables, work, paper, ev, stage.path, fmu_dir, chosen_readings, bar)
        except CosimError as exc:
            # Keep every row computed so far; say the tables are incomplete and why.
            tables["complete"] = False
            tables["reason"] = f"interrupted by {interrupts.by(exc.signum)}" if exc.interrupted else str(exc)
        finally:
            if bar is not None:
                bar.close()
        for reading in tables["readings"].values():
            reading["in_band"] = report.in_band_counts(reading, tables["passive"])
            reading["claims"] = report.claims({**reading, "passive": tables["passive"]})
        report.write(stage.path, tables, paper)
        stage.seal(MANIFEST)
    if deferral.signum is not None:
        raise Interrupted(f"interrupted by {interrupts.by(deferral.signum)}; the rows computed so far are in "
                          f"{out_dir}", deferral.signum)
    return json.loads((out_dir / "tables.json").read_text())


def _compute(tables, work, paper, ev, out_dir, fmu_dir, chosen_readings, bar):
    """Fill ``tables`` row by row (so that an interruption keeps what is done).

    A deferred SIGINT or SIGTERM stops it between rows (and inside a co-simulation at its next step).
    """
    base = Scenario()
    tables["passive"] = {**ev.passive(base), "paper": {"peak": paper["passive"]}}
    tables["passive"]["inside_band"] = _inside(paper["passive"], tables["passive"])
    for reading, table, index in work:
        _stop_if_interrupted()
        row = paper[table][index]
        sc = reading.scenario(row)
        ours = ev.controlled(sc)
        entry = {"preview": row["preview"], "delay": row["delay"], "design": row["design"],
                 "lookahead": sc.controller.lookahead,
                 "peak": ours["peak"], "peak_median": ours["peak_median"], "peak_band": ours["peak_band"],
                 "rms": ours["rms"], "stable": ours["stable"],
                 "paper": {"peak": row["peak"]}, "inside_band": _inside(row["peak"], ours)}
        if "performance_index_percent" in row:
            reference = ev.controlled(reading.scenario(row, preview=0.0))["performance_index"]
            entry["performance_index_percent"] = 100.0 * ours["performance_index"] / reference
            entry["paper"]["performance_index_percent"] = row["performance_index_percent"]
        tables["readings"][reading.name][table].append(entry)
        if bar is not None:
            bar.update(1)
    _stop_if_interrupted()
    _figure2(tables, paper["figure2"], chosen_readings, out_dir, fmu_dir)
    if bar is not None:
        bar.update(2)


def _stop_if_interrupted():
    """Stop between rows after a deferred SIGINT or SIGTERM."""
    signum = interrupts.pending()
    if signum is not None:
        raise CosimInterrupted(f"interrupted by {interrupts.by(signum)}", signum=signum)


#: The peaks Figure 2 compares; the paper's text gives no force peak for it (ours is shown, not judged).
FIGURE2_SIGNALS = ("body_acceleration", "tire_deflection")


def _figure2(tables, paper, chosen_readings, out_dir, fmu_dir):
    """The bump test co-simulated, passive and in each reading: its peaks and ``figure2.png``."""
    passive_run = cosimulate(paper_bump(), fmu_dir, passive=True)
    runs = {r.name: cosimulate(r.bump(), fmu_dir) for r in chosen_readings}
    passive_peak = {k: float(np.max(np.abs(passive_run[k]))) for k in FIGURE2_SIGNALS}
    sc = paper_bump()
    tables["figure2"] = {"design_delay": sc.controller.delay, "plant_delay": sc.true_delay,
                         "preview": sc.controller.preview, "passive_peak": passive_peak,
                         "paper": {k: paper[k] for k in ("passive_peak", "controlled_peak", "reduction_percent")}}
    for reading in chosen_readings:
        peak = {k: float(np.max(np.abs(runs[reading.name][k]))) for k in PERFORMANCE}
        tables["readings"][reading.name]["figure2"] = {
            "controlled_peak": peak,
            "reduction_percent": {k: 100.0 * (1.0 - peak[k] / passive_peak[k]) for k in FIGURE2_SIGNALS},
        }
    plots.result_histories(out_dir / "figure2.png",
                         {f"{r.label} (rho4 = {r.control_force_weight:g})": runs[r.name] for r in chosen_readings},
                         passive_run, plots.loop_title("Figure 2, bump at 10 m/s", sc.controller.delay,
                                                       sc.true_delay, sc.controller.preview))
