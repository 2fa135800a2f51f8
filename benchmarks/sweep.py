"""Benchmark: sweeps on local Dask clusters of one and two workers.

Run ``python benchmarks/sweep.py [--repeats 3]``. Prints

* the wall time of a 200-cell ``montecarlo`` sweep (40 plant delays x 5 previews; 20 seeds of 2 s
  per cell) on one local worker process and on two, ``--repeats`` times each, alternating (1, 2, 1,
  2, ...), so that a slow spell of the machine falls on both sizes; the speed-up of each pair and
  the ratio of the median wall times;
* the scheduling overhead of each sweep: its compute wall time (first task submitted to last
  result) times the workers against the sum of its cells' compute times, and the mean cell time;
* the same cells, with the same task plan, in plain processes, one and two at once with no Dask
  (``plain``): what the machine itself gives two processes of this work, against which the
  cluster's speed-up is to be read;
* a mismatch sweep, ``analytic``, of 50 plant delays over 5 design delays (250 cells): the designs
  it solved, counted by the workers' design caches.

The clusters are the sweep command's own local cluster (:func:`~suspension_preview.sweeps.cluster.local_cluster`),
started before the clock starts (their start-up is printed apart); each sweep writes into a fresh folder.
On a machine shared with other work the ratios move with its load: the 1-minute load average before
each sweep is printed beside it, and so is the share of the machine's CPU time the hypervisor gave
to other guests during the sweep (``stolen``, /proc/stat; on a virtual machine two workers may not
get two whole CPUs, and two virtual CPUs may be two threads of one core).
"""

import os
import sys
import tempfile
import time
from statistics import median
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's package, also in the workers

from suspension_preview.fmi.pacing import stolen_ns  # noqa: E402
from suspension_preview.sweeps.cluster import local_cluster  # noqa: E402
from suspension_preview.sweeps.sweep import run_sweep  # noqa: E402
from suspension_preview.sweeps.sweep_file import sweep_from_dict  # noqa: E402

MONTECARLO = {"mode": "montecarlo", "seeds": 20, "base": {"simulation": {"duration": 2.0}},
              "axes": {"plant.delay": {"start": 0.0, "stop": 0.39, "step": 0.01},
                       "controller.preview": [0.0, 0.1, 0.2, 0.3, 0.4]}}
MISMATCH = {"mode": "analytic",
            "axes": {"controller.delay": [0.0, 0.1, 0.2, 0.3, 0.4],
                     "plant.delay": {"start": 0.0, "stop": 0.49, "step": 0.01}}}


def cluster(workers):
    from distributed import Client

    start = time.perf_counter()
    local = local_cluster(workers)  # the local cluster of the sweep command
    client = Client(local)
    client.run(lambda: __import__("suspension_preview.sweeps.cells"))  # imports are start-up, not work
    return local, client, time.perf_counter() - start


def timed_sweep(definition, client, folder):
    sweep = sweep_from_dict(definition)
    start = time.perf_counter()
    report = run_sweep(sweep, folder, client=client)
    wall = time.perf_counter() - start
    if not report.complete:
        raise RuntimeError(f"sweep incomplete: {report.summary['reason']}")
    return wall, report.summary


def _plain_cells(tasks):
    """Compute ``tasks`` (lists of cells of :data:`MONTECARLO`) in this process; its compute time (s)."""
    from threadpoolctl import threadpool_limits

    from suspension_preview.sweeps.cells import compute_task

    sweep = sweep_from_dict(MONTECARLO)
    start = time.perf_counter()
    with threadpool_limits(1):  # as a Dask worker's BLAS (its nanny sets OPENBLAS_NUM_THREADS=1 and the like)
        for task in tasks:
            compute_task(sweep.base, sweep.mode, sweep.seeds, task)
    return time.perf_counter() - start


def plain(processes):
    """The wall time (s) of the montecarlo sweep's cells in ``processes`` forked processes, no Dask:
    the sweep's own task plan for that many workers, each task handed to the first process free."""
    import multiprocessing

    from suspension_preview.sweeps.sweep import cell_design_key, plan

    sweep = sweep_from_dict(MONTECARLO)
    tasks = plan(sweep.cells(), sweep.mode, processes, cell_design_key(sweep, {}))
    with multiprocessing.get_context("fork").Pool(processes) as pool:
        pool.map(_plain_cells, [[]] * processes)  # started before the clock starts
        start = time.perf_counter()
        pool.map(_plain_cells, [[task] for task in tasks], chunksize=1)
        return time.perf_counter() - start


def main():
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="sweeps of each cluster size (default 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        walls = {1: [], 2: []}
        print(f"{'workers':>7} {'load':>5} {'stolen':>7} {'start-up (s)':>12} {'cells':>6} {'wall (s)':>9} "
              f"{'compute wall (s)':>17} "
              f"{'cell sum (s)':>13} {'mean cell (ms)':>15} {'overhead':>9}")
        for repeat in range(args.repeats):
            for workers in (1, 2):
                local, client, startup = cluster(workers)
                load, stolen = os.getloadavg()[0], stolen_ns()
                try:
                    wall, s = timed_sweep(MONTECARLO, client, tmp / f"mc{workers}-{repeat}")
                    stolen = None if stolen is None else (stolen_ns() - stolen) * 1e-9 / wall
                finally:
                    client.close()
                    local.close()
                t = s["timing"]
                overhead = t["compute_wall_seconds"] * workers / t["cell_seconds_this_run"] - 1.0
                walls[workers].append(t["compute_wall_seconds"])
                print(f"{workers:>7} {load:>5.2f} {'-' if stolen is None else f'{100 * stolen / 2:.1f}%':>7} "
                      f"{startup:>12.2f} {s['cells']:>6} {wall:>9.2f} {t['compute_wall_seconds']:>17.2f} "
                      f"{t['cell_seconds_this_run']:>13.2f} "
                      f"{1000 * t['cell_seconds_this_run'] / s['cells']:>15.1f} {100 * overhead:>8.1f}%", flush=True)
        pairs = ", ".join(f"{one / two:.2f}x" for one, two in zip(walls[1], walls[2]))
        print(f"montecarlo, 200 cells: 2 workers against 1 (compute wall time; target >= 1.7x): "
              f"ratio of the medians {median(walls[1]) / median(walls[2]):.2f}x; each pair {pairs}")

        plain_walls = {1: [], 2: []}
        for repeat in range(args.repeats):
            for processes in (1, 2):
                plain_walls[processes].append(plain(processes))
        pairs = ", ".join(f"{one / two:.2f}x" for one, two in zip(plain_walls[1], plain_walls[2]))
        print(f"plain: the same cells in 1 process {median(plain_walls[1]):.2f} s, in 2 at once "
              f"{median(plain_walls[2]):.2f} s (medians): ratio of the medians "
              f"{median(plain_walls[1]) / median(plain_walls[2]):.2f}x; each pair {pairs}")

        local, client, _ = cluster(2)
        try:
            wall, s = timed_sweep(MISMATCH, client, tmp / "mismatch")
        finally:
            client.close()
            local.close()
        print(f"mismatch, {s['cells']} cells (50 plant delays x 5 design delays) on 2 workers in {wall:.2f} s: "
              f"{s['designs_solved_this_run']} designs solved in {s['engine']['tasks']} tasks")


if __name__ == "__main__":
    main()
