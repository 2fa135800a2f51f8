"""Benchmark: the batched simulator's step loops against the reference, with and without the draws.

Run ``python benchmarks/batched.py [--runs 1000] [--steps 1000] [--repeat 8]``. At (l, Np) = (30, 100)
(n = 135), ``--runs`` seeds x ``--steps`` steps, with BLAS on one thread and on its default
(threadpoolctl), it prints the best of ``--repeat`` interleaved runs, in nanoseconds per run and step, of

- the step loops on samples drawn beforehand (:func:`~suspension_preview.simulation.simulate.draw`):
  ``simulate(..., method="dense")`` (the reference loop) against ``"structured-numpy"`` (the structured
  loop in numpy) and ``"structured"`` (compiled, :mod:`suspension_preview.simulation.structured_loop`), each one's
  ratio to the dense and the largest difference of a signal relative to its peak;
- end to end, ``simulate`` drawing its samples itself, the dense against the structured, and the
  drawing alone (``draw``).

``benchmarks/step.py`` prints the same table among its others.
"""

import argparse
import os

import numpy as np
from threadpoolctl import threadpool_limits

from design import best_of_interleaved  # benchmarks/design.py, next to this script
from suspension_preview import Scenario, design, simulate
from suspension_preview.simulation.simulate import SIGNALS, draw

METHODS = ("dense", "structured-numpy", "structured")


def scenario(ts, l, Np):
    """The default scenario at sample time ``ts`` (s), ``l`` steps of delay and ``Np`` of preview."""
    return Scenario().replace({"controller.sample_time": ts, "controller.delay": l * ts,
                               "controller.preview": Np * ts, "simulation.duration": max(1.0, 10 * ts)})


def simulator_table(runs, steps, repeat=8):
    """Print the table of the module's docstring."""
    sc = scenario(0.01, 30, 100)
    lqg = design(sc)
    seeds = range(runs)
    draws = draw(sc, steps, seeds, seeds, lqg.preview_steps)
    results = {}

    def simulating(method):
        def run():
            results[method] = simulate(lqg, steps, seeds, seeds, draws=draws, method=method)
        return run

    def end_to_end(method):
        return lambda: simulate(lqg, steps, seeds, seeds, method=method)

    per = 1e9 / (runs * steps)
    loops = [simulating(method) for method in METHODS]
    whole = [end_to_end("dense"), end_to_end("structured"), lambda: draw(sc, steps, seeds, seeds, lqg.preview_steps)]
    spent = [t * per for t in best_of_interleaved(loops + whole, repeat)]
    times = dict(zip(METHODS, spent))
    print(f"batched simulator, {runs} runs x {steps} steps at (l, Np) = (30, 100), n = {lqg.system.dimension} "
          f"(load average {os.getloadavg()[0]:.1f}):")
    ref = results["dense"]
    for method in METHODS:
        ours = results[method]
        error = max(np.abs(ours[s] - ref[s]).max() / max(np.abs(ref[s]).max(), 1e-300) for s in SIGNALS)
        print(f"{method:>18} {times[method]:>6.0f} ns per run and step, {times['dense'] / times[method]:>5.1f}x"
              f" the dense; largest difference {error:.1e} of a signal's peak")
    dense, structured, drawing = spent[len(METHODS):]
    print(f"{'end to end':>18} {structured:>6.0f} ns per run and step structured, {dense:.0f} dense: "
          f"{dense / structured:.1f}x (the draws alone {drawing:.0f} ns)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=8)
    args = parser.parse_args()
    for threads in (1, None):
        print(f"BLAS threads: {'default' if threads is None else threads}")
        with threadpool_limits(limits=threads, user_api="blas"):
            simulator_table(args.runs, args.steps, args.repeat)


if __name__ == "__main__":
    main()
