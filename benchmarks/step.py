"""Benchmark: the structured step against the dense one, in the controller, the batched simulator and the analysis.

Run ``python benchmarks/step.py [--runs 1000] [--steps 1000]``. With BLAS on one thread and on its default
(threadpoolctl), it prints the best of several interleaved runs of

- the Python controller's step (``PreviewController.step``, all readings present) at n = 40, 135, 265, 555
  (Ts = 0.01 s: (l, Np) = (5, 30), (30, 100), (10, 250); and the 1 kHz design (50, 500)),
  ``method="dense"`` (one (n + 1) x (n + 3) product) against ``"structured"`` (the rows of the step matrix
  that are not a chain's shift, on a sliding window), in microseconds per step;
- the batched simulator, ``--runs`` seeds x ``--steps`` steps at (l, Np) = (30, 100), ``simulate(...,
  method="dense")`` (the reference loop) against ``"structured-numpy"`` (the structured loop in numpy) and
  ``"structured"`` (the structured loop compiled, :mod:`suspension_preview.simulation.structured_loop`), in nanoseconds
  per run and step, with the largest difference of a signal relative to its peak, and ``simulate`` end to
  end (drawing its samples itself), dense against structured (``benchmarks/batched.py``, this table alone);
- the closed-loop analysis (``analyze``) at n = 40, 135, 265, dense against structured, in seconds,

their ratios, and the scaling exponent k of each column (time ~ n^k, least squares on the logarithms).
"""

import argparse

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from batched import scenario, simulator_table  # benchmarks/batched.py, next to this script
from design import best_of_interleaved, exponent
from suspension_preview import design
from suspension_preview.simulation.analysis import analyze
from suspension_preview.core.controller import PreviewController

#: (sample time (s), l, Np), giving n = 4 + l + Np + 1 = 40, 135, 265, 555.
CASES = [(0.01, 5, 30), (0.01, 30, 100), (0.01, 10, 250), (0.001, 50, 500)]


def print_exponents(rows, widths):
    """The scaling exponent of each time column of ``rows`` ((n, time, time, ...)), under columns of ``widths``."""
    ns = [r[0] for r in rows]
    print(f"{'scaling exponent k':>23}" + "".join(f" {exponent(ns, [r[i + 1] for r in rows]):>{w}.2f}"
                                                  for i, w in enumerate(widths)))


def controller_table():
    print(f"{'controller step':>18} {'n':>4} {'dense (us)':>11} {'structured (us)':>16} {'ratio':>7}")
    rows = []
    readings = (np.random.default_rng(1).standard_normal((4000, 3)) * [0.01, 1.0, 0.3]).tolist()
    for ts, l, Np in CASES:
        lqg = design(scenario(ts, l, Np))

        def stepping(method):
            step = PreviewController(lqg, method=method).step

            def run():
                for a, b, c in readings:
                    step(a, b, c)
            return run

        dense, structured = best_of_interleaved([stepping("dense"), stepping("structured")], 5)
        dense, structured = dense / len(readings) * 1e6, structured / len(readings) * 1e6
        n = lqg.system.dimension
        rows.append((n, dense, structured))
        print(f"{str((ts, l, Np)):>18} {n:>4} {dense:>11.2f} {structured:>16.2f} {dense / structured:>6.1f}x")
    print_exponents(rows, (11, 16))


def analysis_table():
    print(f"{'analysis':>18} {'n':>4} {'dense (s)':>10} {'structured (s)':>15} {'ratio':>7}")
    rows = []
    for ts, l, Np in CASES[:3]:
        lqg = design(scenario(ts, l, Np))
        dense, structured = best_of_interleaved([lambda: analyze(lqg, method="dense"), lambda: analyze(lqg)], 3)
        n = lqg.system.dimension
        rows.append((n, dense, structured))
        print(f"{str((ts, l, Np)):>18} {n:>4} {dense:>10.4f} {structured:>15.4f} {dense / structured:>6.1f}x")
    print_exponents(rows, (10, 15))


def tables(threads, runs, steps):
    print(f"BLAS threads: {'default' if threads is None else threads}")
    controller_table()
    simulator_table(runs, steps)
    analysis_table()
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    blas = [f"{i['internal_api']} ({i['num_threads']} threads)" for i in threadpool_info() if i["user_api"] == "blas"]
    print(f"BLAS: {', '.join(blas) or 'unknown'}")
    with threadpool_limits(limits=1, user_api="blas"):
        tables(1, args.runs, args.steps)
    tables(None, args.runs, args.steps)


if __name__ == "__main__":
    main()
