"""The cells of the paper's reproduction (a sweep's ``mode = "paper"``), and the executor they run on.

A cell is a pure function of the process's :class:`Shared` and a scenario, one per part's
``compute`` (:data:`COMPUTE`): a table row's controller on its plant (``row``: its co-simulated run's
peaks, the band of the peaks over the seeds with common random numbers, the steady-state analysis),
the passive car (``passive``), a bump test of Figure 2 co-simulated (``bump``, ``passive_bump``) or
over the seeds (``bump_seeds``), or where a design goes unstable as the plant's delay grows
(``first_unstable``). Each returns its figures as flat columns (:mod:`.cells`); the bump's run and
the per-seed peaks of ``bump_seeds`` ride beside them under :data:`PAYLOAD`, which the report reads
and a sweep's store leaves out. The co-simulated runs are
:func:`~.controlled_passive.controlled_then_passive`'s, their rows in memory. ``reproduce --jobs 1``
computes them in its own process (:class:`~.engine.InProcess`), ``--jobs N`` in a pool of N worker
processes (:class:`~.engine.ProcessPool`), ``sweep`` on Dask, with the same numbers.
"""

import os
from contextlib import nullcontext

import numpy as np

from ..common import interrupts
from ..common.errors import CosimInterrupted
from ..core.lqg import design as design_of
from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE
from ..fmi.controlled_passive import controlled_then_passive
from ..fmi.parameters import start_values
from ..fmi.system import Loop
from ..reports.summary import design_summary
from ..simulation.analysis import passive
from ..simulation.margin import delay_margin
from ..simulation.simulate import draw, simulate
from . import engine

BAND = (5.0, 95.0)  # percentiles of the 90 % band
#: Run i of a cell's band has road seed ROAD_SEED0 + i and noise seed NOISE_SEED0 + i, in every cell.
ROAD_SEED0, NOISE_SEED0 = 1000, 5000
#: Noise seeds of Figure 2's band (at most the sweep's ``seeds``): the bump is the same in every run,
#: only the sensor and look-ahead noise differ.
FIGURE2_SEEDS = 200
#: The key of a cell's figures that holds what is not a column: the bump's run (``run``, a
#: :class:`~.fmi.master.Result`) and the per-seed peaks of ``bump_seeds`` (``peaks``, signal -> list).
PAYLOAD = "payload"


def peaks_band(peaks):
    """The median and the 90 % band (:data:`BAND`) of each signal's peaks: two dicts signal -> value(s)."""
    return ({s: float(np.median(p)) for s, p in peaks.items()},
            {s: [float(np.percentile(p, BAND[0])), float(np.percentile(p, BAND[1]))] for s, p in peaks.items()})


def band_figures(peaks):
    """``peak_median_<s>``, ``peak_p5_<s>`` and ``peak_p95_<s>`` of :func:`peaks_band`."""
    median, band = peaks_band(peaks)
    out = {}
    for s in peaks:
        out.update({f"peak_median_{s}": median[s], f"peak_p5_{s}": band[s][0], f"peak_p95_{s}": band[s][1]})
    return out


class Shared:
    """What every cell of a reproduction shares: the seeds, their samples (drawn once per process, for
    the longest preview, ``preview_steps``), the FMUs, and the BLAS threads of the process that made it
    (``blas``, as :func:`threadpoolctl.threadpool_info` lists them)."""

    def __init__(self, seeds, preview_steps, fmu_paths, blas):
        self.road_seeds = [ROAD_SEED0 + i for i in range(seeds)]
        self.noise_seeds = [NOISE_SEED0 + i for i in range(seeds)]
        self.preview_steps = preview_steps
        self.fmu_paths = fmu_paths
        self.blas = blas
        self.origin = os.getpid()
        self._draws = None
        self._threads = None  # in a worker process: its threadpoolctl controller

    @property
    def key(self):
        """What makes two of them the same (a worker keeps one, with its samples)."""
        return len(self.road_seeds), self.preview_steps, repr(self.fmu_paths), repr(self.blas)

    def in_worker(self):
        """In a worker process: BLAS on one thread (two workers share two cores), but see :meth:`exact`."""
        from threadpoolctl import ThreadpoolController

        self._threads = ThreadpoolController()
        self._threads.limit(limits=1, user_api="blas")

    def exact(self):
        """A block run with the BLAS threads of the command's process. The designs' Riccati solutions,
        the closed-loop covariances and the controller FMU's products sum in BLAS, whose rounding
        depends on how many threads share a product: run there, they give the numbers of ``--jobs 1``
        to the last digit. (The batched simulator's products do not depend on it: checked bit for bit
        on 23 cells of 1000 runs.)"""
        return nullcontext() if self._threads is None else self._threads.limit(limits=self.blas)

    def draws(self, sc):
        if self._draws is None:
            self._draws = draw(sc, road_seeds=self.road_seeds, noise_seeds=self.noise_seeds,
                               preview_steps=self.preview_steps)
        return self._draws

    def cosimulate(self, sc, without_controller=False):
        """One of :func:`~.controlled_passive.controlled_then_passive`'s runs, its rows in memory; raises
        the :class:`~.fmi.master.CosimError` that stopped it."""
        label = "passive" if without_controller else "controlled"
        with self.exact():  # the controller FMU designs its controller itself
            outcome = controlled_then_passive(sc, labels=(label,), loop=Loop(self.fmu_paths, start_values(sc)))
        if label in outcome.errors:
            raise outcome.errors[label]
        if label not in outcome.results:  # a deferred SIGINT or SIGTERM before it began
            stop_if_interrupted()
        return outcome.results[label]

    def simulate(self, sc, without_controller=False):
        with self.exact():
            design = design_of(sc)
        return simulate(design, road_seeds=self.road_seeds, noise_seeds=self.noise_seeds,
                        without_controller=without_controller, draws=self.draws(sc))

    def design_summary(self, sc):
        with self.exact():
            return design_summary(sc)


#: The cells that run on the shared samples (:meth:`Shared.draws`).
DRAWN = ("row", "passive")


def shared_for(sweep, cells, fmu_paths, blas):
    """The :class:`Shared` of ``cells`` of the paper sweep ``sweep``: its ``seeds``, the samples drawn for
    the longest preview of the cells that use them (:data:`DRAWN`), the FMUs ``fmu_paths``."""
    steps = max((sweep.scenario(c).controller.preview_steps for c in cells if c.compute in DRAWN), default=0)
    return Shared(sweep.seeds, steps, fmu_paths, blas)


def _peaks(run, signals):
    return {f"peak_{s}": float(np.max(np.abs(run[s]))) for s in signals}


def row(shared, sc):
    """A table row: the controller of ``sc`` on its plant (its co-simulated run, peak bands, analysis)."""
    ds = shared.design_summary(sc)
    run = shared.cosimulate(sc)
    batch = shared.simulate(sc)
    return {**_peaks(run, PERFORMANCE), **band_figures({s: batch.peak(s) for s in PERFORMANCE}),
            **{f"rms_{s}": ds["rms"][s] for s in PERFORMANCE}, "stable": ds["stable"],
            "performance_index": ds["performance_index"]}


def passive_car(shared, sc):
    """The passive car: its co-simulated run's peaks, their band over the seeds, its steady-state RMS."""
    run = shared.cosimulate(sc, without_controller=True)
    batch = shared.simulate(sc, without_controller=True)
    rms = passive(sc)
    return {**_peaks(run, PASSIVE_SIGNALS), **band_figures({s: batch.peak(s) for s in PASSIVE_SIGNALS}),
            **{f"rms_{s}": rms[s] for s in PASSIVE_SIGNALS}}


def bump(shared, sc):
    """One co-simulated bump test of Figure 2, controlled: its peaks, the run under :data:`PAYLOAD`."""
    run = shared.cosimulate(sc)
    return {**_peaks(run, PERFORMANCE), PAYLOAD: {"run": run}}


def passive_bump(shared, sc):
    """The passive car's co-simulated bump test."""
    run = shared.cosimulate(sc, without_controller=True)
    return {**_peaks(run, PASSIVE_SIGNALS), PAYLOAD: {"run": run}}


def bump_seeds(shared, sc):
    """The bump test of ``sc`` over ``min(FIGURE2_SEEDS, seeds)`` noise seeds (the batched simulator): the
    band of the controlled peaks, each run's peak per signal under :data:`PAYLOAD`."""
    with shared.exact():
        design = design_of(sc)
    n = min(FIGURE2_SEEDS, len(shared.noise_seeds))
    runs = simulate(design, road_seeds=shared.road_seeds[:n], noise_seeds=shared.noise_seeds[:n])
    peaks = {s: runs.peak(s).tolist() for s in PERFORMANCE}
    return {**band_figures({s: np.array(v) for s, v in peaks.items()}), "seeds": n, PAYLOAD: {"peaks": peaks}}


def first_unstable(shared, sc):
    """Where the design of ``sc`` goes unstable: the first whole-sample plant delay past the stable run
    from 0 (:func:`~.margin.delay_margin`), or None within the searched range."""
    with shared.exact():
        m = delay_margin(design_of(sc))
    ts, stable = m.sample_time, m.stable
    first = None if stable.upper_is_search_limit else stable.upper_steps + 1
    return {"searched_to": round(m.search_limit_steps * ts, 12), "searched_to_samples": m.search_limit_steps,
            "first_unstable": None if first is None else round(first * ts, 12), "first_unstable_samples": first}


#: A part's ``compute`` -> its cell.
COMPUTE = {"row": row, "passive": passive_car, "bump": bump, "passive_bump": passive_bump,
           "bump_seeds": bump_seeds, "first_unstable": first_unstable}


_worker_shared = None  # the Shared of the process that computes cells


def start_worker(shared, pooled):
    """Where a process starts computing cells (:mod:`.engine`'s initializer). A pooled worker leaves SIGINT
    and SIGTERM to the command's process (it stops the work and keeps what is done) and runs BLAS on one
    thread (:meth:`Shared.exact` keeps the numbers of one process)."""
    global _worker_shared
    if pooled:
        interrupts.leave_to_parent()
        shared.in_worker()
    _worker_shared = shared


def process_shared(shared):
    """This process's :class:`Shared` like ``shared``: the one its worker started with (its samples drawn
    once), else ``shared`` itself, kept for the next cells (on a Dask worker, which has no initializer;
    BLAS on one thread there too, when it is not the process that made ``shared``)."""
    global _worker_shared
    if _worker_shared is None or _worker_shared.key != shared.key:
        if os.getpid() != shared.origin:
            shared.in_worker()
        _worker_shared = shared
    return _worker_shared


def compute(kind, shared, sc):
    """The figures of the cell ``kind`` (a key of :data:`COMPUTE`) of ``sc``."""
    return COMPUTE[kind](process_shared(shared), sc)


def cells_executor(shared, jobs):
    """The cells' executor: this process for ``jobs`` 1, else a pool of ``jobs`` worker processes. Both submit
    in the order the rows ask for the cells, and the rows take them in that order, so the output does not
    depend on which worker finished first."""
    if jobs == 1:
        return engine.InProcess(start_worker, (shared, False))
    return engine.ProcessPool(jobs, start_worker, (shared, True))


def stop_if_interrupted():
    """Stop between cells after a deferred SIGINT or SIGTERM."""
    signum = interrupts.pending()
    if signum is not None:
        raise CosimInterrupted(f"interrupted by {interrupts.by(signum)}", signum=signum)
