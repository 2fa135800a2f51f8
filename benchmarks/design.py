"""Benchmark: the whole design against the bare scipy DARE pair, and the batched simulator.

Run ``python benchmarks/design.py``. Prints, for (l, Np) = (5, 30), (30, 100), (60, 100), the best
of several runs of our design (discretization, augmentation, both DAREs, gains, J; uncached, ``design_lqg``)
and of the two ``scipy.linalg.solve_discrete_are`` calls alone on the same matrices, and their
ratio; then 1000 seeds of the paper's 10 s scenario through the batched simulator.
"""

import time

import numpy as np
import scipy.linalg

from suspension_preview import Scenario, design, simulate
from suspension_preview.lqg import design_lqg


def best_of_interleaved(a, b, repeat):
    """Best times of ``a`` and ``b`` run alternately, so that machine load hits both alike."""
    times = {a: [], b: []}
    for _ in range(repeat):
        for fn in (a, b):
            start = time.perf_counter()
            fn()
            times[fn].append(time.perf_counter() - start)
    return min(times[a]), min(times[b])


def main():
    paper = Scenario()
    print(f"{'(l, Np)':>10} {'n':>4} {'design (s)':>11} {'DARE pair (s)':>14} {'ratio':>6}")
    for l, Np in [(5, 30), (30, 100), (60, 100)]:
        sc = paper.replace({"controller.delay": l * 0.01, "controller.preview": Np * 0.01})
        s = design(sc).system
        repeat = 21 if s.dimension < 100 else 11

        def dare_pair(s=s):
            scipy.linalg.solve_discrete_are(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]))
            scipy.linalg.solve_discrete_are(s.Fa.T, s.Ca.T, s.process_noise, s.Va)

        def whole_design(sc=sc):
            return design_lqg(sc)

        ours, bare = best_of_interleaved(whole_design, dare_pair, repeat)
        print(f"{str((l, Np)):>10} {s.dimension:>4} {ours:>11.4f} {bare:>14.4f} {ours / bare:>6.2f}")

    d = design(paper)
    seeds = range(1000)
    start = time.perf_counter()
    runs = simulate(d, road_seeds=seeds, noise_seeds=[s + 10000 for s in seeds])
    elapsed = time.perf_counter() - start
    print(f"batched simulator: {len(seeds)} seeds x {runs.time.size} steps (10 s, n = {d.system.dimension}) "
          f"in {elapsed:.2f} s ({len(seeds) * 10.0 / elapsed:.0f} simulated seconds per second)")


if __name__ == "__main__":
    main()
