"""Benchmark: the batched simulator's step loops against the reference, with and without the draws.

Run ``python benchmarks/batched.py [--runs 1000] [--steps 1000] [--repeat 8] [--against TREE]``. At (l, Np) = (30, 100)
(n = 135), ``--runs`` seeds x ``--steps`` steps, with BLAS on one thread and on its default
(threadpoolctl), it prints the best of ``--repeat`` interleaved runs, in nanoseconds per run and step, of

- the step loops on samples drawn beforehand (:func:`~suspension_preview.simulation.simulate.draw`):
  ``simulate(..., method="dense")`` (the reference loop) against ``"structured-numpy"`` (the structured
  loop in numpy) and ``"structured"`` (compiled, :mod:`suspension_preview.simulation.structured_loop`), each one's
  ratio to the dense and the largest difference of a signal relative to its peak;
- end to end, ``simulate`` drawing its samples itself, the dense against the structured, and the
  drawing alone (``draw``).

With ``--against TREE`` (another checkout of the project, e.g. ``git worktree add /tmp/before cc2813c``) it
then times that tree's batched simulator (its default method, samples drawn beforehand, and end to end) in a
child process with that tree's package first on its path, alternately with this tree's structured loop, and
prints both and their ratios: a baseline measured in the same run, on the same machine.

``benchmarks/step.py`` prints the same table among its others.
"""

import argparse
import json
import os
import subprocess
import sys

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


#: The child process that times another tree's batched simulator: the best of ``repeat`` runs of its step loop
#: (samples drawn beforehand) and of ``simulate`` end to end, in seconds, as JSON on stdout.
_AGAINST = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
# An editable install's finder would give this checkout's package whatever the path: that tree's comes first.
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in getattr(f, "__module__", type(f).__module__)]
from threadpoolctl import threadpool_limits
from suspension_preview import Scenario, design, simulate
try:
    from suspension_preview.simulation.simulate import draw
except ImportError:
    from suspension_preview.simulate import draw
runs, steps, repeat, threads = (int(a) for a in sys.argv[2:6])
with threadpool_limits(limits=threads or None, user_api="blas"):
    sc = Scenario().replace({"controller.sample_time": 0.01, "controller.delay": 0.3, "controller.preview": 1.0,
                             "simulation.duration": 1.0})
    d = design(sc)
    seeds = range(runs)
    draws = draw(sc, steps, seeds, seeds, d.preview_steps)
    best = {"loop": float("inf"), "end_to_end": float("inf")}
    for _ in range(repeat):
        for key, run in (("loop", lambda: simulate(d, steps, seeds, seeds, draws=draws)),
                         ("end_to_end", lambda: simulate(d, steps, seeds, seeds))):
            start = time.perf_counter()
            run()
            best[key] = min(best[key], time.perf_counter() - start)
print(json.dumps({"file": sys.modules["suspension_preview"].__file__, **best}))
"""


def against_table(tree, runs, steps, repeat, threads):
    """This tree's structured loop against ``tree``'s batched simulator, alternately, in one run."""
    sc = scenario(0.01, 30, 100)
    d = design(sc)
    seeds = range(runs)
    draws = draw(sc, steps, seeds, seeds, d.preview_steps)
    ours = {"loop": [], "end_to_end": []}
    theirs = {"loop": [], "end_to_end": []}
    for _ in range(2):
        child = subprocess.run([sys.executable, "-c", _AGAINST, str(tree), str(runs), str(steps), str(repeat // 2),
                                str(threads or 0)], capture_output=True, text=True)
        if child.returncode != 0:
            sys.exit(f"{tree}: its batched simulator did not run: {(child.stderr.strip().splitlines() or ['?'])[-1]}")
        found = json.loads(child.stdout.splitlines()[-1])
        for key in theirs:
            theirs[key].append(found[key])
        best = best_of_interleaved([lambda: simulate(d, steps, seeds, seeds, draws=draws),
                                    lambda: simulate(d, steps, seeds, seeds)], repeat // 2)
        for key, spent in zip(ours, best):
            ours[key].append(spent)
    per = 1e9 / (runs * steps)
    print(f"against {found['file']} (load average {os.getloadavg()[0]:.1f}):")
    for key, what in (("loop", "step loop (samples drawn beforehand)"), ("end_to_end", "end to end")):
        a, b = min(theirs[key]) * per, min(ours[key]) * per
        print(f"{what:>38}: {a:>5.0f} ns per run and step there, {b:>4.0f} here (structured): {a / b:.1f}x")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=8)
    parser.add_argument("--against", metavar="TREE", help="another checkout of the project to time beside this one")
    args = parser.parse_args()
    for threads in (1, None):
        print(f"BLAS threads: {'default' if threads is None else threads}")
        with threadpool_limits(limits=threads, user_api="blas"):
            simulator_table(args.runs, args.steps, args.repeat)
            if args.against:
                against_table(args.against, args.runs, args.steps, args.repeat, threads)


if __name__ == "__main__":
    main()
