"""What one sweep cell computes, by mode, and the result columns (fixed names, SI units).

* ``analytic``: the design and its steady-state closed loop (:func:`~.summary.design_summary`, as
  ``design`` and ``reproduce`` report it): J of eq. 51, stability, the RMS of every performance
  signal, the passive car's.
* ``montecarlo``: the batched simulator over ``seeds`` runs, run ``i`` on road seed
  ``road.seed + i`` and noise seed ``noise.seed + i`` (the same seeds in every cell: common random
  numbers); the median and the 5-95 % band of each run's peak and RMS, controlled and passive.
* ``cosim``: the FMUs through the master, controlled and passive, as ``run`` does; the ride
  metrics of ``run``'s ``summary.json``.
* ``margin``: the design's delay margin (:func:`~.margin.delay_margin`, as ``design`` prints it): the
  contiguous intervals of whole-sample plant delays around the design delay on which the loop stays
  stable and beats the passive car (``plant.delay`` is what it varies, so a value of it is not used).
* ``paper``: the reproduction's cells (:mod:`.paper_cells`), each part's ``compute`` saying which: a
  table row (the co-simulated run's peaks, the median and 90 % band of the peaks over ``seeds``
  runs, run ``i`` on road seed 1000 + i and noise seed 5000 + i in every cell, the steady-state
  RMS, J), the passive car, a bump test, or the plant delay at which a design goes unstable.

:func:`compute_task` is a pure function of its inputs, run on a worker for a group of cells. It
designs through :func:`~.lqg.design` (cached on the design's inputs), so cells that share a design
solve it once per worker process, and it reports how many designs it solved.
"""

import time
from dataclasses import dataclass

import numpy as np

from ..core.lqg import design, design_cache_info  # the cache's misses count the designs solved
from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE, SIGNALS
from ..fmi.controlled_passive import controlled_then_passive
from ..reports.recorder import RunRecorder
from ..reports.summary import delay_margin_summary, design_summary
from ..simulation.simulate import batch_seeds, draw, simulate
from . import paper_cells
from .sweep_file import cell_scenario

BAND = (5.0, 95.0)  # percentiles of the montecarlo bands


@dataclass(frozen=True)
class Column:
    """A result column: its name, type (``float``, ``int``, ``bool``, ``str``) and unit."""

    name: str
    type: type
    unit: str
    description: str


def _signal_columns(prefix, names, what):
    return [Column(f"{prefix}{s}", float, SIGNALS[s].unit, f"{what} {s.replace('_', ' ')}") for s in names]


def _band_columns(prefix, names, who):
    out = []
    for kind in ("peak", "rms"):
        for stat, text in (("median", "median"), ("p5", "5th percentile"), ("p95", "95th percentile")):
            out += _signal_columns(f"{prefix}{kind}_{stat}_", names, f"{who}: {text} over the seeds of the {kind} of")
    return out


_RIDE = [
    Column("samples", int, "1", "samples logged"),
    *_signal_columns("peak_", PERFORMANCE, "peak of"),
    *_signal_columns("rms_", PERFORMANCE, "RMS of"),
    Column("comfort_weighted_rms", float, "m/s2", "ISO 2631-1 W_k-weighted RMS body acceleration"),
    Column("comfort_vdv", float, "m/s1.75", "ISO 2631-1 vibration dose value"),
    Column("tire_load_peak_fraction", float, "1", "peak dynamic tire load / static load"),
    Column("tire_load_rms_fraction", float, "1", "RMS dynamic tire load / static load"),
    Column("tire_load_lifts_off", bool, "", "the tire would leave the road"),
    Column("rattle_three_sigma", float, "m", "3-sigma suspension travel"),
    Column("rattle_three_sigma_fraction", float, "1", "3-sigma travel / vehicle.rattle_space"),
    Column("rattle_peak_fraction", float, "1", "peak travel / vehicle.rattle_space"),
    Column("rattle_exceeded", bool, "", "the travel exceeded vehicle.rattle_space"),
]

COLUMNS = {
    "analytic": (
        Column("stable", bool, "", "the closed loop on the true plant is stable"),
        Column("spectral_radius", float, "1", "upper bound of the closed loop's spectral radius"),
        Column("performance_index", float, "1", "J of eq. 51 of the design (the mean rate of the dimensionless "
                                                 "cost of eq. 23)"),
        Column("closed_loop_performance_index", float, "1", "J of the design on the true plant (eq. 42): the "
                                                            "mean rate of the cost of eq. 23"),
        Column("augmented_state_dimension", int, "1", "dimension of the augmented state"),
        *_signal_columns("rms_", PERFORMANCE, "steady-state RMS of"),
        *_signal_columns("passive_rms_", PASSIVE_SIGNALS, "passive car: steady-state RMS of"),
    ),
    "montecarlo": tuple(_band_columns("", PERFORMANCE, "controlled")
                        + _band_columns("passive_", PASSIVE_SIGNALS, "passive")),
    "cosim": (
        Column("complete", bool, "", "both co-simulations ran to the end"),
        Column("reason", str, "", "why a co-simulation stopped (empty when complete)"),
        *_RIDE,
        *(Column(f"passive_{c.name}", c.type, c.unit, f"passive car: {c.description}")
          for c in _RIDE if c.name not in ("peak_control_force", "rms_control_force")),
    ),
    "margin": (
        Column("searched_to", float, "s", "largest plant delay searched (from 0 s)"),
        *(column for key, what in (("stable", "the loop is stable"),
                                   ("better", "the loop is stable and its RMS body acceleration is below the "
                                              "passive car's"))
          for column in (
              Column(f"{key}_from", float, "s", f"smallest plant delay of the run around the design delay on which "
                                                f"{what} (NaN: not even at the design delay)"),
              Column(f"{key}_to", float, "s", f"largest plant delay of that run"),
              Column(f"{key}_to_is_search_limit", bool, "", f"that run reaches searched_to (it may go on)"))),
        Column("passive_rms_body_acceleration", float, "m/s2", "passive car: steady-state RMS body acceleration"),
    ),
    "paper": (
        *_signal_columns("peak_", PERFORMANCE, "peak of the co-simulated run:"),
        *(column for stat, text in (("median", "median"), ("p5", "5th percentile"), ("p95", "95th percentile"))
          for column in _signal_columns(f"peak_{stat}_", PERFORMANCE, f"{text} over the seeds of the peak of")),
        *_signal_columns("rms_", PERFORMANCE, "steady-state RMS of"),
        Column("stable", bool, "", "the closed loop on the true plant is stable"),
        Column("performance_index", float, "1", "J of eq. 51 of the design"),
        Column("seeds", int, "1", "runs of a bump_seeds cell's band"),
        Column("searched_to", float, "s", "largest plant delay searched (from 0 s)"),
        Column("searched_to_samples", int, "1", "the same in samples"),
        Column("first_unstable", float, "s", "smallest plant delay past the stable run from 0 (NaN: none "
                                             "within searched_to)"),
        Column("first_unstable_samples", int, "1", "the same in samples"),
    ),
}


def columns(mode):
    """The figure columns of ``mode``, in order."""
    return COLUMNS[mode]


@dataclass(frozen=True)
class TaskResult:
    """What a task returns: ``(index, figures, seconds)`` per cell, and the designs it solved."""

    rows: list
    designs_solved: int
    seconds: float


def compute_task(base, mode, seeds, cells, fmu_dir=None, shared=None):
    """Compute ``cells`` (a list of :class:`~.sweep_file.Cell`) of a sweep on ``base``.

    Parameters
    ----------
    base : Scenario
    mode : str             analytic, montecarlo, cosim, margin or paper
    seeds : int            runs per cell (montecarlo)
    cells : list of Cell
    fmu_dir : str, optional  where the FMUs are built (cosim)
    shared : paper_cells.Shared, optional  the seeds, samples and FMUs of the paper's cells (paper)

    Returns
    -------
    TaskResult
    """
    start = time.perf_counter()
    solved = design_cache_info().misses
    cache, drawn, passive_runs = {}, {}, {}
    rows = []
    for cell in cells:
        t0 = time.perf_counter()
        scenario = cell_scenario(base, cell.values, cache)
        if mode == "analytic":
            figures = _analytic(scenario)
        elif mode == "montecarlo":
            figures = _montecarlo(scenario, seeds, drawn, passive_runs)
        elif mode == "margin":
            figures = _margin(scenario)
        elif mode == "paper":
            figures = paper_cells.compute(cell.compute, shared, scenario)
        else:
            figures = _cosim(scenario, fmu_dir)
        rows.append((cell.index, figures, time.perf_counter() - t0))
    return TaskResult(rows, design_cache_info().misses - solved, time.perf_counter() - start)


def _analytic(scenario):
    ds = design_summary(scenario)
    out = {k: ds[k] for k in ("stable", "spectral_radius", "performance_index", "closed_loop_performance_index",
                              "augmented_state_dimension")}
    out.update({f"rms_{s}": ds["rms"][s] for s in PERFORMANCE})
    out.update({f"passive_rms_{s}": ds["passive_rms"][s] for s in PASSIVE_SIGNALS})
    return out


def _margin(scenario):
    m = delay_margin_summary(scenario)
    searched = m["searched"]  # None: a design too long for the search (MAX_SEARCH_DIMENSION)
    out = {"searched_to": None if searched is None else searched["to"],
           "passive_rms_body_acceleration": m["passive_rms_body_acceleration"]}
    for key, name in (("stable", "stable"), ("better", "better_than_passive")):
        interval = m[name]
        out[f"{key}_from"] = None if interval is None else interval["from"]
        out[f"{key}_to"] = None if interval is None else interval["to"]
        out[f"{key}_to_is_search_limit"] = None if interval is None else interval["to_is_search_limit"]
    return out


def montecarlo_seeds(scenario, seeds):
    """Road and noise seeds of the ``seeds`` runs of a montecarlo cell (:func:`~.simulate.batch_seeds`)."""
    return batch_seeds(scenario, seeds)


def _bands(runs, names, prefix):
    out = {}
    for kind in ("peak", "rms"):
        for s in names:
            values = getattr(runs, kind)(s)
            out[f"{prefix}{kind}_median_{s}"] = float(np.median(values))
            out[f"{prefix}{kind}_p5_{s}"] = float(np.percentile(values, BAND[0]))
            out[f"{prefix}{kind}_p95_{s}"] = float(np.percentile(values, BAND[1]))
    return out


#: Passive figures of a montecarlo cell by their inputs, kept by each worker process across tasks
#: (random roads only: a profile file may change between two sweeps on the same cluster).
_PASSIVE_BANDS = {}
PASSIVE_CACHE = 64  # entries (a few kB each)


def _montecarlo(scenario, seeds, drawn, passive_runs):
    """The figures of a montecarlo cell. ``drawn`` and ``passive_runs`` (dicts kept through a task)
    hold the runs' inputs and the passive figures already computed (see :data:`_PASSIVE_BANDS`)."""
    d = design(scenario)
    road_seeds, noise_seeds = montecarlo_seeds(scenario, seeds)
    # The runs' inputs and the passive car do not depend on the controller: one draw per road, noise,
    # sample time, preview length and duration, one passive run per car and these.
    inputs_key = (scenario.road, scenario.noise, scenario.controller.sample_time,
                  scenario.controller.preview_steps, scenario.simulation, seeds)
    if inputs_key not in drawn:
        drawn[inputs_key] = draw(scenario, scenario.steps, road_seeds, noise_seeds, d.preview_steps)
    inputs = drawn[inputs_key]
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop grows to inf: its figures say so
        out = _bands(simulate(d, road_seeds=road_seeds, noise_seeds=noise_seeds, draws=inputs), PERFORMANCE, "")
    key = (scenario.vehicle, *inputs_key)
    bands = _PASSIVE_BANDS if scenario.road.profile == "random" else passive_runs
    if key not in bands:
        runs = simulate(d, road_seeds=road_seeds, noise_seeds=noise_seeds, without_controller=True, draws=inputs)
        if bands is _PASSIVE_BANDS and len(_PASSIVE_BANDS) >= PASSIVE_CACHE:
            del _PASSIVE_BANDS[next(iter(_PASSIVE_BANDS))]  # the oldest
        bands[key] = _bands(runs, PASSIVE_SIGNALS, "passive_")
    out.update(bands[key])
    return out


def ride_figures(metrics, prefix=""):
    """The cosim columns of one run's :func:`~.metrics.ride_metrics` (``prefix`` "passive_" for the passive car)."""
    flat = {"samples": metrics["samples"]}
    for group in ("peak", "rms"):
        flat.update({f"{group}_{s}": v for s, v in metrics[group].items()})
    for group in ("comfort", "tire_load", "rattle"):
        flat.update({f"{group}_{k}": v for k, v in metrics[group].items()})
    names = {c.name for c in _RIDE}
    return {f"{prefix}{k}": v for k, v in flat.items() if k in names and f"{prefix}{k}" in _COSIM_NAMES}


def _cosim(scenario, fmu_dir):
    """The ride metrics of ``run``'s ``summary.json``, from :func:`~.controlled_passive.controlled_then_passive`
    with recorders that keep the statistics and write no CSV; the rows computed so far are judged."""
    outcome = controlled_then_passive(scenario, lambda label: RunRecorder(None, scenario, scenario.steps + 1),
                                      fmu_dir=fmu_dir)
    out = {}
    for label, prefix in (("controlled", ""), ("passive", "passive_")):
        recorder = outcome.sinks.get(label)
        if recorder is not None and recorder.rows:
            out.update(ride_figures(recorder.metrics(), prefix))
    out["complete"] = not outcome.failures
    out["reason"] = "; ".join(outcome.failures)
    return out


_COSIM_NAMES = {c.name for c in COLUMNS["cosim"]}
