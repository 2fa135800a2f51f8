"""Benchmark: the structured design against the dense scipy DARE pair, and the batched simulator.

Run ``python benchmarks/design.py``. For n = 40, 135, 265 (Ts = 0.01 s: (l, Np) = (5, 30), (30, 100),
(10, 250)) and 555 (the 1 kHz design with 0.05 s delay and 0.5 s preview, (50, 500)) it prints the best
of several interleaved runs of

- ``structured``: the structured gains (``lqg_gains(system)``: the car's two 4 x 4 DAREs, the chains'
  recursions, ``Kc, Ke`` and the dense ``Pc, Pe`` written out),
- ``design``: the whole uncached structured design (discretization, augmentation, gains, J; ``design_lqg``),
- ``dense``: the two ``scipy.linalg.solve_discrete_are`` calls alone on the n x n matrices,

their ratio dense / structured, with BLAS on one thread and on its default (threadpoolctl), and the
scaling exponent k of each column (least squares of log time on log n, time ~ n^k). Then 1000 seeds
of the paper's 10 s scenario through the batched simulator.
"""

import time

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits

from suspension_preview import Scenario, design, simulate
from suspension_preview.core.lqg import design_lqg, lqg_gains, system_for

#: (sample time (s), l, Np), giving n = 4 + l + Np + 1 = 40, 135, 265, 555.
CASES = [(0.01, 5, 30), (0.01, 30, 100), (0.01, 10, 250), (0.001, 50, 500)]


def best_of_interleaved(functions, repeat):
    """Best times of ``functions`` run alternately, so that machine load hits them alike."""
    times = [[] for _ in functions]
    for _ in range(repeat):
        for fn, spent in zip(functions, times):
            start = time.perf_counter()
            fn()
            spent.append(time.perf_counter() - start)
    return [min(t) for t in times]


def exponent(ns, times):
    """k of ``time ~ n^k``, least squares on the logarithms."""
    x, y = np.log(ns), np.log(times)
    return float(np.polyfit(x, y, 1)[0])


def table(threads):
    label = "default" if threads is None else str(threads)
    print(f"BLAS threads: {label}")
    print(f"{'(Ts, l, Np)':>18} {'n':>4} {'structured (s)':>15} {'design (s)':>11} {'dense (s)':>10} {'ratio':>8}")
    rows = []
    paper = Scenario()
    for ts, l, Np in CASES:
        sc = paper.replace({"controller.sample_time": ts, "controller.delay": l * ts, "controller.preview": Np * ts,
                            "simulation.duration": max(1.0, 10 * ts)})
        s = system_for(sc, l)
        n = s.dimension
        repeat = 15 if n < 100 else 5 if n < 300 else 3

        def dense(s=s):
            scipy.linalg.solve_discrete_are(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]),
                                            s=s.Na[:, None] if s.delay_steps == 0 else None)
            scipy.linalg.solve_discrete_are(s.Fa.T, s.Ca.T, s.process_noise, s.Va)

        structured, whole, bare = best_of_interleaved(
            [lambda s=s: lqg_gains(s), lambda sc=sc: design_lqg(sc), dense], repeat)
        rows.append((n, structured, whole, bare))
        print(f"{str((ts, l, Np)):>18} {n:>4} {structured:>15.5f} {whole:>11.5f} {bare:>10.4f} "
              f"{bare / structured:>7.0f}x")
    ns = [r[0] for r in rows]
    print(f"{'scaling exponent k':>23} {exponent(ns, [r[1] for r in rows]):>15.2f} "
          f"{exponent(ns, [r[2] for r in rows]):>11.2f} {exponent(ns, [r[3] for r in rows]):>10.2f}")
    print()


def main():
    blas = [f"{i['internal_api']} ({i['num_threads']} threads)" for i in threadpool_info() if i["user_api"] == "blas"]
    print(f"BLAS: {', '.join(blas) or 'unknown'}")
    with threadpool_limits(limits=1, user_api="blas"):
        table(1)
    table(None)

    d = design(Scenario())
    seeds = range(1000)
    start = time.perf_counter()
    runs = simulate(d, road_seeds=seeds, noise_seeds=[s + 10000 for s in seeds])
    elapsed = time.perf_counter() - start
    print(f"batched simulator: {len(seeds)} seeds x {runs.time.size} steps (10 s, n = {d.system.dimension}) "
          f"in {elapsed:.2f} s ({len(seeds) * 10.0 / elapsed:.0f} simulated seconds per second)")


if __name__ == "__main__":
    main()
