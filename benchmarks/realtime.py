"""Benchmark: the loop paced in real time, for each family of FMUs, with and without a real-time priority,
on an idle machine and beside a CPU-bound job.

Run ``python benchmarks/realtime.py [--duration S] [--priority N] [--cpu K]`` (default 60 s per run,
SCHED_FIFO priority 50, every CPU; needs gcc for the native FMUs, and CAP_SYS_NICE or root for the
priority, else those runs are left out and the reason printed). Builds both families into a
temporary folder, then runs the paper's bump loop (road, controller, plant) under the project's
master paced at 1x real time, 8 runs: each family, at the default scheduling and at SCHED_FIFO
priority N, idle and beside a CPU-bound job (one busy-loop process per CPU, started by the benchmark
and stopped at the end). Prints for each run the achieved real-time factor, the wake-up lateness
(p50, p99, p99.9, max), the overruns by cause (late wake-up, long step, carried over; the worst of
each), the CPU time the hypervisor gave to other guests (stolen), and the p50, p99, p99.9 and max
latency of each FMU's doStep, of the exchange and of the whole macro step, as a fraction of
sample_time (the HIL budget a bench has to leave free).
"""

import argparse
import multiprocessing
import os
import tempfile
from contextlib import contextmanager, nullcontext
from pathlib import Path

from suspension_preview import Scenario
from suspension_preview.common.errors import ParameterError
from suspension_preview.fmi import native, scheduling
from suspension_preview.fmi.build import build_all
from suspension_preview.fmi.master import Master
from suspension_preview.fmi.pacing import CAUSES
from suspension_preview.fmi.parameters import start_values

PARTS = ("road", "controller", "plant", "exchange", "macro_step")
QUANTILES = ("p50", "p99", "p99.9", "max")


def paced_run(paths, scenario, real_time):
    with Master(paths, scenario.controller.sample_time, start_values(scenario)) as master:
        return master.run(scenario.steps, real_time=real_time).real_time


def _busy():
    while True:
        pass


@contextmanager
def cpu_bound_job():
    """One busy-loop process per CPU this process may run on, stopped on leaving."""
    jobs = [multiprocessing.Process(target=_busy, daemon=True) for _ in os.sched_getaffinity(0)]
    for job in jobs:
        job.start()
    try:
        yield len(jobs)
    finally:
        for job in jobs:
            job.terminate()
        for job in jobs:
            job.join()


def _ms(seconds):
    return "-" if seconds is None else f"{seconds * 1e3:.3f}"


def report(name, rt):
    wake, causes = rt["wake_up_lateness"], rt["overrun_causes"]
    stolen = rt["stolen_time"]
    print(f"\n{name}: achieved factor {rt['achieved_factor']:.5f}, {rt['policy']}"
          + (f" priority {rt['rt_priority']}" if rt["rt_priority"] else "")
          + ("" if rt["cpu"] is None else f" on CPU {rt['cpu']}")
          + f", memory {'locked' if rt['memory_locked'] else 'not locked'}, stolen {_ms(stolen)} ms")
    print("  wake-up lateness (ms)  " + "  ".join(f"{q} {_ms(wake[q])}" for q in QUANTILES))
    print(f"  overruns {rt['overruns']} (worst {_ms(rt['worst_lateness'])} ms): "
          + ", ".join(f"{c} {causes[c]['count']} (worst {_ms(causes[c]['worst_lateness'])} ms)" for c in CAUSES))
    print(f"  {'latency / sample_time':<22}" + "".join(f"{q:>10}" for q in QUANTILES))
    for part in PARTS:
        share = rt["latency"][part]["fraction_of_sample_time"]
        print(f"  {part:<22}" + "".join(f"{share[q]:>10.4f}" for q in QUANTILES))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated (and wall-clock) seconds per run")
    parser.add_argument("--priority", default="50", help="the SCHED_FIFO priority of the prioritized runs")
    parser.add_argument("--cpu", default=None, help="pin every run to this CPU (default: every CPU)")
    args = parser.parse_args()
    scenario = Scenario().replace({"simulation.duration": args.duration})
    cpu = None if args.cpu is None else scheduling.parse_cpu(args.cpu)
    schedulings = {"default": scheduling.RealTime(1.0, None, cpu)}
    try:
        fifo = scheduling.RealTime(1.0, scheduling.parse_priority(args.priority), cpu)
        scheduling.check(fifo)
        schedulings[f"SCHED_FIFO {fifo.priority}"] = fifo
    except ParameterError as exc:
        print(f"runs at a real-time priority left out: {exc}")
    ts = scenario.controller.sample_time
    print(f"paper's loop paced at 1x real time, {args.duration:g} s ({scenario.steps} steps of {ts:g} s) per run")
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        families = {"pythonfmu": build_all(tmp / "python"),
                    "native": native.build_all_native(tmp / "native", platforms=["linux64"])}
        for load in ("idle", "beside a CPU-bound job"):
            with (cpu_bound_job() if load != "idle" else nullcontext(0)) as jobs:
                if jobs:
                    print(f"\n-- {jobs} busy-loop processes started (one per CPU)")
                for family, paths in families.items():
                    for how, real_time in schedulings.items():
                        name = f"{family}, {how}, {load}"
                        figures[name] = rt = paced_run(paths, scenario, real_time)
                        report(name, rt)
    print(f"\n{'run':<48}{'wake p99.9':>11}{'wake max':>10}{'overruns':>9}"
          + "".join(f"{c.replace('_', ' '):>14}" for c in CAUSES) + f"{'stolen':>9}")
    for name, rt in figures.items():
        wake = rt["wake_up_lateness"]
        print(f"{name:<48}{_ms(wake['p99.9']):>11}{_ms(wake['max']):>10}{rt['overruns']:>9}"
              + "".join(f"{rt['overrun_causes'][c]['count']:>14}" for c in CAUSES) + f"{_ms(rt['stolen_time']):>9}")
    print("(milliseconds; stolen: CPU time the hypervisor gave to other guests during the run, all CPUs)")


if __name__ == "__main__":
    main()
