"""Benchmark: the paper's 10 s scenario end to end through the FMUs, against empty FMUs.

Run ``python benchmarks/cosim.py``. Times the master running the controller, plant and road FMUs
(controlled) plus plant and road (passive), 1000 steps each, and the same master stepping empty
pythonfmu FMUs with the same inputs and outputs, in the same process; prints both, their ratio and
the real-time factor (simulated seconds per wall-clock second).
"""

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from fmu_step import build_empty  # noqa: E402

from suspension_preview import Scenario  # noqa: E402
from suspension_preview.fmi.build import build_all  # noqa: E402
from suspension_preview.fmi.master import Master  # noqa: E402
from suspension_preview.fmi.parameters import start_values  # noqa: E402


def timed(fmus, parameters, steps):
    """Wall time of one controlled-style run: instantiate, initialize, step, free."""
    start = time.perf_counter()
    with Master(fmus, 0.01, parameters) as master:
        master.run(steps)
    return time.perf_counter() - start


def main(repeat=5):
    sc = Scenario()
    steps = sc.steps
    with tempfile.TemporaryDirectory() as tmp:
        ours = build_all(Path(tmp) / "fmu")
        empty = {name: build_empty(f"empty_{name}", Path(tmp) / "empty") for name in ("controller", "plant", "road")}
        params = start_values(sc)
        best_ours = best_empty = float("inf")
        for _ in range(repeat):
            t = timed(ours, params, steps) + timed({n: ours[n] for n in ("road", "plant")},
                                                   {n: params[n] for n in ("road", "plant")}, steps)
            best_ours = min(best_ours, t)
            t = timed(empty, {}, steps) + timed({n: empty[n] for n in ("road", "plant")}, {}, steps)
            best_empty = min(best_empty, t)
    simulated = 2 * sc.duration
    print(f"paper scenario, {steps} steps controlled + {steps} passive (n = 40):")
    print(f"  project FMUs: {best_ours:.3f} s   real-time factor {simulated / best_ours:.0f}x")
    print(f"  empty FMUs:   {best_empty:.3f} s   real-time factor {simulated / best_empty:.0f}x")
    print(f"  ratio: {best_ours / best_empty:.2f}")


if __name__ == "__main__":
    main()
