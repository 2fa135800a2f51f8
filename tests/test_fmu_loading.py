"""The pythonfmu FMUs in a plain fmpy script: any order, builds of different sources side by side, a clean exit.

The script the tests run imports fmpy only, nothing of ours: it is what a user writes.
"""

import itertools
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from suspension_preview.fmi.build import FMUS, package_dir, source_dir

REPO = Path(__file__).resolve().parents[1]

#: Simulate each FMU given, one after the other, in one process; print each result's row count.
SCRIPT = """
import sys
import fmpy
for path in sys.argv[1:]:
    print(len(fmpy.simulate_fmu(path, stop_time=0.05, step_size=0.01)))
"""
ROWS = 6  # 0 ... 0.05 s in steps of 0.01 s


def _simulate_in_order(paths, cwd):
    """Run SCRIPT on ``paths`` in a fresh Python process (outside the repository, so that only the
    FMUs can provide our code); returns (exit code, stdout, stderr)."""
    done = subprocess.run([sys.executable, "-c", SCRIPT, *map(str, paths)], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    return done.returncode, done.stdout, done.stderr


def _fmu(folder, name):
    return Path(folder) / f"{FMUS[name][1]}.fmu"


def test_any_order_exits_cleanly_three_times(fmu_dir, tmp_path):
    """All six orders of loading and running the three FMUs, three times each (two processes at a time):
    every process exits 0 and every FMU gives its rows. pythonfmu 0.7.0's exit-time heap corruption
    used to abort such a script (signal 6) in about half of the runs unless it installed our exit guard;
    at even 0.3 per run, 18 clean runs would happen by chance with probability 0.7^18 = 0.0016."""
    orders = [order for order in itertools.permutations(FMUS) for _ in range(3)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda order: _simulate_in_order([_fmu(fmu_dir, n) for n in order], tmp_path),
                             orders))
    failures = [(order, code, err[-300:]) for order, (code, out, err) in zip(orders, runs)
                if code != 0 or out.split() != [str(ROWS)] * 3]
    assert failures == []


@pytest.fixture(scope="module")
def second_build(tmp_path_factory):
    """FMUs built from other sources: a copy of the tree whose plant script imports a module the
    first build does not have."""
    tree = tmp_path_factory.mktemp("second_tree")
    shutil.copytree(package_dir(), tree / "suspension_preview", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(source_dir(), tree / "fmu_src", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "build_fmu.py", tree)
    shutil.copytree(REPO / "native", tree / "native")  # the build script also knows the native family
    (tree / "suspension_preview" / "second_build.py").write_text('"""Only in the second build."""\n')
    plant = tree / "fmu_src" / FMUS["plant"][0]
    plant.write_text(plant.read_text().replace("from pythonfmu import",
                                               "from suspension_preview import second_build  # noqa: F401\n"
                                               "from pythonfmu import", 1))
    out = tree / "fmu"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    built = subprocess.run([sys.executable, "build_fmu.py", "--out", str(out)], cwd=tree, env=env,
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr[-2000:]
    return out


@pytest.mark.parametrize("order", [("road", "plant*", "controller"), ("plant*", "road", "controller*"),
                                   ("controller", "plant*", "road*", "road")])
def test_builds_of_different_sources_mix(fmu_dir, second_build, tmp_path, order):
    """FMUs of two builds (* = the second) in one process each run their own bundle: under one
    shared module name the second plant would be served the first build's package, which lacks
    the module it imports (ModuleNotFoundError)."""
    paths = [_fmu(second_build if n.endswith("*") else fmu_dir, n.rstrip("*")) for n in order]
    code, out, err = _simulate_in_order(paths, tmp_path)
    assert (code, out.split()) == (0, [str(ROWS)] * len(order)), err[-500:]
