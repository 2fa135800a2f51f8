"""Benchmark: step latencies of the loop paced in real time, for each family of FMUs.

Run ``python benchmarks/realtime.py [--duration S]`` (default 60 s per family; needs gcc for the
native FMUs). Builds both families into a temporary folder, then runs the paper's bump loop (road,
controller, plant) under the project's master paced at 1x real time, once with the pythonfmu FMUs
and once with the native ones, and prints for each: the achieved real-time factor, the overruns,
and the p50, p99, p99.9 and max latency of each FMU's doStep, of the exchange and of the whole
macro step, as a fraction of sample_time (the HIL budget a bench has to leave free).
"""

import argparse
import tempfile
from pathlib import Path

from suspension_preview import Scenario
from suspension_preview.fmi import native
from suspension_preview.fmi.build import build_all
from suspension_preview.fmi.master import Master
from suspension_preview.fmi.parameters import start_values

PARTS = ("road", "controller", "plant", "exchange", "macro_step")


def paced_run(paths, scenario):
    with Master(paths, scenario.controller.sample_time, start_values(scenario)) as master:
        return master.run(scenario.steps, real_time=1.0).real_time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated (and wall-clock) seconds per family")
    args = parser.parse_args()
    scenario = Scenario().replace({"simulation.duration": args.duration})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        families = {"pythonfmu": build_all(tmp / "python"),
                    "native": native.build_all_native(tmp / "native", platforms=["linux64"])}
        figures = {family: paced_run(paths, scenario) for family, paths in families.items()}
    ts = scenario.controller.sample_time
    print(f"paper's loop paced at 1x real time, {args.duration:g} s ({scenario.steps} steps of {ts:g} s) per family")
    for family, rt in figures.items():
        print(f"\n{family}: achieved factor {rt['achieved_factor']:.5f}, {rt['overruns']} overruns "
              f"(worst {rt['worst_lateness'] * 1e3:.3g} ms late)")
        print(f"  {'latency / sample_time':<22}{'p50':>10}{'p99':>10}{'p99.9':>10}{'max':>10}")
        for part in PARTS:
            share = rt["latency"][part]["fraction_of_sample_time"]
            print(f"  {part:<22}" + "".join(f"{share[p]:>10.4f}" for p in ("p50", "p99", "p99.9", "max")))
    python, nat = (figures[f]["latency"]["macro_step"]["fraction_of_sample_time"]["p99.9"]
                   for f in ("pythonfmu", "native"))
    print(f"\nmacro step p99.9: pythonfmu {python:.4f}, native {nat:.4f} of sample_time "
          f"(ratio {python / nat:.1f})")


if __name__ == "__main__":
    main()
