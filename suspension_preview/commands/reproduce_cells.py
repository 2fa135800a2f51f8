"""The cells of a reproduction, and the executor they run on (:mod:`.engine`).

A cell is a pure function of the process's :class:`Shared` and a scenario: a row's controller on its
plant (:func:`controlled`: its co-simulated run's peaks, the band of the peaks over the seeds, the
steady-state analysis), the passive car (:func:`passive_car`), a bump test of Figure 2 (:func:`bump`,
:func:`bump_seeds`) or the delay margin of a delay-ignoring design (:func:`ignoring_margin`). The
co-simulated runs are :func:`~.controlled_passive.controlled_then_passive`'s, their rows in memory.
``reproduce --jobs 1`` computes them in its own process (:class:`~.engine.InProcess`), ``--jobs N`` in
a pool of N worker processes (:class:`~.engine.ProcessPool`), with the same numbers.
"""

from contextlib import nullcontext

import numpy as np

from ..common import interrupts
from ..common.errors import CosimInterrupted
from ..core.lqg import design
from ..core.signals import PASSIVE, PERFORMANCE
from ..fmi.controlled_passive import controlled_then_passive
from ..fmi.parameters import start_values
from ..fmi.system import Loop
from ..reports.summary import design_summary
from ..simulation.analysis import passive
from ..simulation.margin import delay_margin
from ..simulation.simulate import draw, simulate
from ..sweeps import engine

BAND = (5.0, 95.0)  # percentiles of the 90 % band
ROAD_SEED0, NOISE_SEED0 = 1000, 5000


def peaks_band(peaks):
    return ({s: float(np.median(p)) for s, p in peaks.items()},
            {s: [float(np.percentile(p, BAND[0])), float(np.percentile(p, BAND[1]))] for s, p in peaks.items()})


class Shared:
    """What every cell of a reproduction shares: the seeds, their samples (drawn once per process, for
    the longest preview), the FMUs, and the BLAS threads of the command's process (``blas``, as
    :func:`threadpoolctl.threadpool_info` lists them)."""

    def __init__(self, seeds, preview_steps, fmu_paths, blas):
        self.road_seeds = [ROAD_SEED0 + i for i in range(seeds)]
        self.noise_seeds = [NOISE_SEED0 + i for i in range(seeds)]
        self.preview_steps = preview_steps
        self.fmu_paths = fmu_paths
        self.blas = blas
        self._draws = None
        self._threads = None  # in a worker process: its threadpoolctl controller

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

    def cosimulate(self, sc, passive=False):
        """One of :func:`~.controlled_passive.controlled_then_passive`'s runs, its rows in memory; raises
        the :class:`~.fmi.master.CosimError` that stopped it."""
        label = "passive" if passive else "controlled"
        with self.exact():  # the controller FMU designs its controller itself
            outcome = controlled_then_passive(sc, labels=(label,), loop=Loop(self.fmu_paths, start_values(sc)))
        if label in outcome.errors:
            raise outcome.errors[label]
        if label not in outcome.results:  # a deferred SIGINT or SIGTERM before it began
            stop_if_interrupted()
        return outcome.results[label]

    def simulate(self, sc, passive=False):
        with self.exact():
            lqg = design(sc)
        return simulate(lqg, road_seeds=self.road_seeds, noise_seeds=self.noise_seeds, passive=passive,
                        draws=self.draws(sc))

    def design_summary(self, sc):
        with self.exact():
            return design_summary(sc)


def controlled(shared, sc):
    """One cell: the controller of ``sc`` on its plant (its co-simulated run, peak bands, analysis)."""
    ds = shared.design_summary(sc)
    run = shared.cosimulate(sc)
    batch = shared.simulate(sc)
    median, band = peaks_band({s: batch.peak(s) for s in PERFORMANCE})
    return {
        "peak": {s: float(np.max(np.abs(run[s]))) for s in PERFORMANCE},
        "peak_median": median, "peak_band": band, "rms": ds["rms"], "stable": ds["stable"],
        "performance_index": ds["performance_index"],
    }


def passive_car(shared, sc):
    """The passive car's cell."""
    run = shared.cosimulate(sc, passive=True)
    batch = shared.simulate(sc, passive=True)
    median, band = peaks_band({s: batch.peak(s) for s in PASSIVE})
    return {"peak": {s: float(np.max(np.abs(run[s]))) for s in PASSIVE},
            "peak_median": median, "peak_band": band, "rms": passive(sc)}


def bump(shared, sc, passive):
    """One co-simulated bump test of Figure 2."""
    return shared.cosimulate(sc, passive=passive)


#: Noise seeds of Figure 2's band (at most the ``seeds`` of the tables): the bump is the same in every run,
#: only the sensor and look-ahead noise differ.
FIGURE2_SEEDS = 200
#: The previews of Tables 3-4, whose delay-ignoring (l_d = 0) designs :func:`ignoring_margin` searches.
IGNORING_PREVIEWS = (0.1, 0.3)


def bump_seeds(shared, sc):
    """The bump test of ``sc`` over ``min(FIGURE2_SEEDS, seeds)`` noise seeds (the batched simulator): the
    controlled peak of each run, per signal."""
    with shared.exact():
        lqg = design(sc)
    n = min(FIGURE2_SEEDS, len(shared.noise_seeds))
    runs = simulate(lqg, road_seeds=shared.road_seeds[:n], noise_seeds=shared.noise_seeds[:n])
    return {s: runs.peak(s).tolist() for s in PERFORMANCE}


def ignoring_margin(shared, sc):
    """Where the delay-ignoring design of ``sc`` (l_d = 0) goes unstable: the first whole-sample plant delay
    past the stable run from 0 (:func:`~.margin.delay_margin`), or None within the searched range."""
    with shared.exact():
        lqg = design(sc)
        m = delay_margin(lqg)
    ts, stable = m.sample_time, m.stable
    first = None if stable.upper_is_search_limit else stable.upper_steps + 1
    return {"preview": sc.controller.preview, "searched_to": round(m.search_limit_steps * ts, 12),
            "searched_to_samples": m.search_limit_steps,
            "first_unstable": None if first is None else round(first * ts, 12), "first_unstable_samples": first}


def cell_key(sc):
    """Cells are evaluated once per (controller settings, plant delay), however many rows share them."""
    return sc.controller, sc.true_delay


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


def in_worker(fn, *args):
    """A cell: ``fn`` of the process's :class:`Shared` and ``args``."""
    return fn(_worker_shared, *args)


def cells_executor(shared, jobs):
    """The cells' executor: this process for ``jobs`` 1, else a pool of ``jobs`` worker processes. Both submit
    in the order the rows ask for the cells, and the rows take them in that order, so the output does not
    depend on which worker finished first."""
    if jobs == 1:
        return engine.InProcess(start_worker, (shared, False))
    return engine.ProcessPool(jobs, start_worker, (shared, True))


def stop_if_interrupted():
    """Stop between rows after a deferred SIGINT or SIGTERM."""
    signum = interrupts.pending()
    if signum is not None:
        raise CosimInterrupted(f"interrupted by {interrupts.by(signum)}", signum=signum)
