"""Benchmark: the batched simulator's random draws, and a montecarlo cell end to end, against a baseline checkout.

Run ``python benchmarks/montecarlo_draws.py [--runs 200] [--steps 1000] [--repeats 5] [--baseline 30111df]``.
Prints, in one invocation:

* the draws alone, per sample (ns), best of ``--repeats``: numpy's PCG64 ``standard_normal`` as the
  simulator drew before (``default_rng([seed, stream])`` per run and stream: two sensor samples and one
  look-ahead sample per step, one road rate per step plus the preview) against the streams of
  :mod:`suspension_preview.core.noise` (Philox words in one call per run and stream, AS241 in place, a
  cache-sized chunk at a time) for the same counts; and :func:`~suspension_preview.simulation.simulate.draw`
  (scaling, heights and the step-major copies included);
* a ``montecarlo`` sweep task end to end (:func:`~suspension_preview.sweeps.cells.compute_task`: the
  design, the draws, the controlled and the passive batch of each cell), ours and the baseline's
  (the code at ``REV``, checked out with ``git worktree`` into a temporary folder), each in a fresh
  subprocess, alternating ours and baseline ``--repeats`` times so a slow spell of the machine falls on
  both; the median wall and CPU times and their ratios (> 1: ours faster), and ``simulate.draw`` alone
  in each (the least CPU time). On a shared machine the CPU times (``time.process_time``) are the
  steadier figure.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

#: The montecarlo task: 4 cells (two delays x two previews) of a class-C road, `--runs` seeds of `--steps`.
TASK = """
import json, sys, time
from suspension_preview.sweeps.cells import compute_task
from suspension_preview.sweeps.sweep_file import sweep_from_dict
runs, steps = int(sys.argv[1]), int(sys.argv[2])
sweep = sweep_from_dict({"mode": "montecarlo", "seeds": runs,
                         "base": {"road": {"profile": "random"}, "simulation": {"duration": steps * 0.01}},
                         "axes": {"plant.delay": [0.05, 0.1], "controller.preview": [0.1, 0.3]}})
cells = list(sweep.cells())
compute_task(sweep.base, sweep.mode, 2, cells[:1])  # imports and caches warm, not timed
start, cpu = time.perf_counter(), time.process_time()
compute_task(sweep.base, sweep.mode, sweep.seeds, cells)
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
from suspension_preview.simulation.simulate import draw
scenario, seeds, drawn = sweep.base, list(range(runs)), []
for _ in range(3):  # simulate.draw alone, the least CPU time of three
    start = time.process_time()
    draw(scenario, steps, seeds, seeds)
    drawn.append(time.process_time() - start)
print(json.dumps([wall, cpu, min(drawn)]))
"""


def best(function, repeats):
    """The least CPU time (s) of ``repeats`` calls: on a shared machine less disturbed than wall time."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        function()
        times.append(time.process_time() - start)
    return min(times)


def old_draws(seeds, steps, preview_steps):
    """The samples as the simulator drew them before: numpy's default_rng([seed, stream]) per run."""
    sensors = np.stack([np.random.default_rng([s, 1]).standard_normal((steps, 2)) for s in seeds])
    preview = np.stack([np.random.default_rng([s, 2]).standard_normal(steps) for s in seeds])
    rates = np.stack([np.random.default_rng([s, 0]).standard_normal(steps + preview_steps) for s in seeds])
    return sensors, preview, rates


def new_draws(seeds, steps, preview_steps):
    from suspension_preview.core.noise import standard_normals_of_seeds

    return (standard_normals_of_seeds(seeds, 1, 2 * steps), standard_normals_of_seeds(seeds, 2, steps),
            standard_normals_of_seeds(seeds, 0, steps + preview_steps))


def draws(runs, steps, repeats):
    from suspension_preview.core.scenario import Scenario
    from suspension_preview.simulation.simulate import draw

    scenario = Scenario().replace({"road.profile": "random", "simulation.duration": steps * 0.01})
    preview_steps = scenario.controller.preview_steps
    seeds = list(range(runs))
    samples = runs * (4 * steps + preview_steps)
    old = best(lambda: old_draws(seeds, steps, preview_steps), repeats)
    new = best(lambda: new_draws(seeds, steps, preview_steps), repeats)
    whole = best(lambda: draw(scenario, steps, seeds, seeds), repeats)
    print(f"draws of {runs} runs x {steps} steps ({samples} samples), least CPU time of {repeats}:")
    print(f"  old (PCG64 standard_normal):  {1e9 * old / samples:6.2f} ns per sample")
    print(f"  new (Philox + AS241):         {1e9 * new / samples:6.2f} ns per sample  (new / old {new / old:.2f})")
    print(f"  simulate.draw (new, all):     {1e9 * whole / samples:6.2f} ns per sample")


def task_time(code_root, runs, steps):
    env = {"PYTHONPATH": str(code_root), "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", TASK, str(runs), str(steps)], capture_output=True, text=True,
                         env=env, cwd=code_root, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200, help="runs (seeds) per batch")
    parser.add_argument("--steps", type=int, default=1000, help="steps per run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline", default="30111df", metavar="REV",
                        help="git revision of the baseline (PCG64 draws), or 'none'")
    args = parser.parse_args()
    draws(args.runs, args.steps, args.repeats)
    with tempfile.TemporaryDirectory(prefix="montecarlo_draws_") as tmp:
        codes = {"ours": ROOT}
        if args.baseline != "none":
            baseline = Path(tmp) / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline), args.baseline],
                           check=True, capture_output=True)
            codes["baseline"] = baseline
        try:
            times = {name: [] for name in codes}
            for _ in range(args.repeats):
                for name, root in codes.items():
                    times[name].append(task_time(root, args.runs, args.steps))
        finally:
            if "baseline" in codes:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(codes["baseline"])],
                               check=True, capture_output=True)
    print(f"montecarlo task, 4 cells of {args.runs} runs x {args.steps} steps (controlled and passive), "
          f"median of {args.repeats} (wall s, CPU s):")
    for name, values in times.items():
        wall, cpu = median(v[0] for v in values), median(v[1] for v in values)
        print(f"  {name:8s} {wall:7.3f} s wall, {cpu:7.3f} s CPU   "
              f"(CPU of each: {', '.join(f'{v[1]:.3f}' for v in values)})")
    samples = args.runs * (4 * args.steps + 30)
    for name, values in times.items():
        print(f"  {name:8s} simulate.draw alone: {1e9 * min(v[2] for v in values) / samples:6.2f} ns per sample (CPU)")
    if "baseline" in times:
        for i, what in enumerate(("wall", "CPU", "simulate.draw CPU")):
            ratio = median(v[i] for v in times["baseline"]) / median(v[i] for v in times["ours"])
            print(f"  baseline / ours, {what}: {ratio:.3f} (> 1: ours faster)")

if __name__ == "__main__":
    main()
