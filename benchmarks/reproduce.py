"""Benchmark: ``reproduce`` end to end, today's code in one process and in worker processes, against a baseline.

Run ``python benchmarks/reproduce.py [--seeds 1000] [--jobs 2] [--baseline 9033c20]``. Each run is the
command line in a process of its own, with the same arguments, one after the other in this run:

* the baseline commit's ``reproduce`` (its tree taken with ``git archive``; default 9033c20, before the
  batched simulator wrote its rows in place and the cells went to worker processes), unless
  ``--baseline none``;
* today's ``reproduce --jobs 1`` (every cell in one process);
* today's ``reproduce --jobs N``.

Each checkout's FMUs are built before its run is timed. Prints the wall time of each, their ratios, the
machine's load average before each run, whether today's two runs wrote every file byte for byte the same
(the manifest compared without its run id), and how the baseline's files compare with today's: byte for
byte, and for ``tables.json`` (whose numbers may differ in the last digits where the simulator sums in
another order) number by number, with the largest relative difference.
"""

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _checkout(commit, into):
    """The tree of ``commit`` in the folder ``into``."""
    archive = into / "tree.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", commit], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def _python(tree, *args, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([sys.executable, *args], cwd=tree, env=env, check=True, **kwargs)


def _timed_reproduce(tree, out, fmu_dir, seeds, extra=()):
    _python(tree, "-c", f"from suspension_preview.fmi.build import ensure_built; ensure_built({str(fmu_dir)!r})")
    load = os.getloadavg()[0]
    start = time.perf_counter()
    _python(tree, "-m", "suspension_preview.commands.cli", "reproduce", "--out", str(out), "--seeds", str(seeds),
            "--fmu-dir", str(fmu_dir), *extra, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start, load


def _files(out):
    """Name -> bytes of every file of a result set, the manifest without its run id."""
    files = {p.name: p.read_bytes() for p in sorted(Path(out).iterdir()) if p.is_file()}
    manifest = json.loads(files.pop("manifest.json"))
    manifest.pop("run_id")
    files["manifest.json"] = json.dumps(manifest, sort_keys=True).encode()
    return files


def _numbers(a, b, path="", found=None):
    """``(floats compared, floats that differ, (largest relative difference, where))`` of two JSON values
    of the same shape; raises ValueError where they differ in anything but a float's value."""
    found = [0, 0, (0.0, "")] if found is None else found
    if isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys():
        for key in a:
            _numbers(a[key], b[key], f"{path}.{key}", found)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            _numbers(x, y, f"{path}[{i}]", found)
    elif isinstance(a, float) and isinstance(b, float):
        found[0] += 1
        if a != b:
            found[1] += 1
            relative = abs(a - b) / max(abs(a), abs(b))
            if relative > found[2][0]:
                found[2] = (relative, path)
    elif a != b:
        raise ValueError(f"{path}: {a!r} against {b!r}")
    return found


def _compare(baseline, today, name):
    differ = sorted(k for k in set(baseline) | set(today) if baseline.get(k) != today.get(k))
    print(f"  {name}: files that differ byte for byte: {', '.join(differ) or 'none'}")
    if "tables.json" in differ:
        try:
            count, changed, (worst, where) = _numbers(json.loads(baseline["tables.json"]),
                                                      json.loads(today["tables.json"]))
            print(f"  tables.json: {changed} of {count} numbers differ, by at most {worst:.2e} (relative, at {where})")
        except ValueError as exc:
            print(f"  tables.json differs in more than its numbers' last digits: {exc}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--baseline", default="9033c20", help="a commit, or none")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="reproduce_benchmark_") as tmp:
        tmp = Path(tmp)
        runs = {}
        if args.baseline != "none":
            tree = _checkout(args.baseline, tmp)
            runs[f"baseline {args.baseline}"] = (tree, tmp / "baseline", tmp / "fmu-baseline", ())
        runs["today --jobs 1"] = (ROOT, tmp / "jobs1", tmp / "fmu", ("--jobs", "1"))
        runs[f"today --jobs {args.jobs}"] = (ROOT, tmp / "jobsN", tmp / "fmu", ("--jobs", str(args.jobs)))
        times, outputs = {}, {}
        for name, (tree, out, fmu_dir, extra) in runs.items():
            elapsed, load = _timed_reproduce(tree, out, fmu_dir, args.seeds, extra)
            times[name] = elapsed
            outputs[name] = _files(out)
            print(f"{name:<22} {elapsed:8.1f} s   (load average {load:.2f} at its start)", flush=True)
        names = list(times)
        first = names[0]
        for name in names[1:]:
            print(f"{first} / {name}: {times[first] / times[name]:.2f}")
        if len(names) == 3:
            print(f"{names[1]} / {names[2]}: {times[names[1]] / times[names[2]]:.2f}")
        jobs1, jobsN = names[-2], names[-1]
        print(f"{jobs1} and {jobsN}: every file byte for byte the same: {outputs[jobs1] == outputs[jobsN]}")
        if len(names) == 3:
            print(f"{first} against today:")
            _compare(outputs[first], outputs[jobsN], jobsN)


if __name__ == "__main__":
    main()
