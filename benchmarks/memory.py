"""Benchmark: peak memory and throughput of long ``run``s, ours against a baseline checkout.

Run ``python benchmarks/memory.py [--durations 3600 14400] [--baseline REV]``. Each case is a
``suspension-preview run`` of a random class-C road (the FMUs through the project's master,
controlled and passive) in a subprocess of its own; its peak RSS comes from ``os.wait4`` (the
child's ``ru_maxrss``). The baseline is the code at ``REV`` (default ``febd92a``, before results
were streamed), checked out with ``git worktree`` into a temporary folder and run the same way in
the same invocation. Prints per case the peak RSS, the wall time and the simulated seconds per
wall-clock second, then the growth of peak RSS from the shortest to the longest duration and a
24 h bound extrapolated linearly from the two (or measured, with ``--durations ... 86400``).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DAY = 86400.0
SCENARIO = """# A random class-C road at 20 m/s for the memory benchmark.
[road]
seed = 3
[noise]
seed = 4
[simulation]
duration = {duration!r}
"""


def measure(code_root, duration, work, fmu_dir):
    """Run ``duration`` s with the code in ``code_root``; return (peak RSS in MB, wall time in s)."""
    scenario = work / f"bench_{duration:g}.toml"
    scenario.write_text(SCENARIO.format(duration=float(duration)))
    out = work / f"out_{code_root.name}_{duration:g}"
    env = {**os.environ, "PYTHONPATH": str(code_root)}
    log = work / f"stderr_{code_root.name}_{duration:g}.txt"
    with open(log, "w") as err:  # a file, not a pipe: the child never blocks on a full pipe
        start = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "suspension_preview.commands.cli", "run", str(scenario), "--out",
                                 str(out), "--fmu-dir", str(fmu_dir)], cwd=code_root, env=env,
                                stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{code_root.name} run of {duration:g} s failed ({proc.returncode}): "
                         f"{log.read_text().strip()}")
    return usage.ru_maxrss / 1024.0, wall  # ru_maxrss is in KiB on Linux


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[3600.0, 14400.0], metavar="S")
    parser.add_argument("--baseline", default="febd92a", metavar="REV",
                        help="git revision of the baseline, or 'none' to measure ours only")
    args = parser.parse_args(argv)
    durations = sorted(args.durations)
    with tempfile.TemporaryDirectory(prefix="memory-bench-") as tmp:
        work = Path(tmp)
        baseline = work / "baseline"
        codes = {"ours": ROOT}
        if args.baseline != "none":
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline), args.baseline],
                           check=True, capture_output=True)
            codes["baseline"] = baseline
        try:
            results = {}
            for name, root in codes.items():
                fmu_dir = work / f"fmu_{name}"
                measure(root, 1.0, work, fmu_dir)  # builds its FMUs (not timed)
                for duration in durations:
                    results[name, duration] = measure(root, duration, work, fmu_dir)
                    rss, wall = results[name, duration]
                    print(f"{name:>8} {duration:>8g} s simulated: peak RSS {rss:7.1f} MB, wall {wall:7.1f} s, "
                          f"{duration / wall:6.1f} simulated s per s", flush=True)
        finally:
            if "baseline" in codes:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(baseline)],
                               capture_output=True)
    short, long = durations[0], durations[-1]
    for name in codes if long > short else ():
        (rss0, wall0), (rss1, wall1) = results[name, short], results[name, long]
        slope = max((rss1 - rss0) / (long - short), 0.0)  # a bound: a falling peak is taken as flat
        day = rss1 + slope * (DAY - long)
        how = "measured" if long >= DAY else f"extrapolated linearly from {short:g} s and {long:g} s"
        print(f"{name}: peak RSS {rss0:.1f} MB at {short:g} s -> {rss1:.1f} MB at {long:g} s "
              f"({100.0 * (rss1 / rss0 - 1.0):+.1f} %); 24 h: {day if long < DAY else rss1:.0f} MB ({how})")
    for duration in durations if "baseline" in codes else ():
        ours, base = results["ours", duration][1], results["baseline", duration][1]
        print(f"throughput at {duration:g} s, ours / baseline: {base / ours:.3f} (> 1: ours faster)")


if __name__ == "__main__":
    main()
