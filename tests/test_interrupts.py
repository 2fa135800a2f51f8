"""Interrupts and lost Dask peers end the command in one line, with its usual exit code, and leave nothing
half-written: SIGINT while the console script starts, while ``sweep`` starts its local cluster, in bursts,
after a run's last step and after the command is over; a scheduler that is lost or cannot be reached.

Every test runs the command line in a process of its own and sends real signals, at moments the process
chooses itself (a hook that signals its own process, or its process group as Ctrl-C at a terminal does)
or, for the start-up, at seeded moments. Nothing here asserts on wall-clock time.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from suspension_preview.reports.result_set import check

from helpers import wait_for

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


def _console_script():
    """The console script as pip writes it, for the entry point that pyproject.toml declares."""
    entry = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["suspension-preview"]
    module, function = entry.split(":")
    return f"import sys\nfrom {module} import {function}\nif __name__ == '__main__':\n    sys.exit({function}())\n"


def _as_at_a_terminal():
    """SIGINT at its default in the child, as in a command typed at a terminal. A shell without job control
    starts its background commands with SIGINT ignored (POSIX), and a process that inherits that ignores
    Ctrl-C on purpose (Python installs no handler, nor does the package): a test run started that way would
    otherwise test nothing of what a user at a terminal meets."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args, prelude="", cwd=None, **popen):
    """``suspension-preview ARGS`` through the console script, after ``prelude`` (Python code); a Popen."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.Popen([PYTHON, "-c", prelude + "\n" + _console_script(), *map(str, args)], cwd=cwd or ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_as_at_a_terminal, **popen)


def _run(args, prelude="", timeout=300, **popen):
    p = _start(args, prelude, **popen)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


# --- start-up ---------------------------------------------------------------------------------------

#: A design of a long augmented state (a preview of 3 s in steps of 5 ms, n = 615), so that the command lasts
#: beyond its imports; the moments below are drawn within the time it takes here, measured first.
SLOW_DESIGN = "[controller]\npreview = 3.0\nsample_time = 0.005\n"

#: The child prints this once the package is imported, just before the console script calls its function;
#: the moments count from it. Before, the interpreter starts and imports the package (a millisecond: its
#: ``__init__`` defines names and imports nothing heavy), where no code of the package can handle a signal yet.
READY = "import suspension_preview\nprint('ready', flush=True)\n"


def test_sigint_at_twenty_moments_of_the_start_up_exits_130_in_one_line(tmp_path):
    """From the console script's first import to the command's work (imports of numpy, scipy, the command line,
    the parser, the design): always exit 130, one line, never a traceback."""
    scenario = tmp_path / "slow.toml"
    scenario.write_text(SLOW_DESIGN)
    lasts = []
    for _ in range(2):  # from "ready" to the end of the command, uninterrupted: the shorter of two runs
        p = _start(["design", scenario], READY)
        assert p.stdout.readline() == "ready\n"
        start = time.monotonic()
        complete, _ = p.communicate(timeout=300)
        lasts.append(time.monotonic() - start)
        assert p.returncode == 0
    delays = np.random.default_rng(20260110).uniform(0.0, 0.7 * min(lasts), 20)
    outcomes = []
    for delay in delays:
        p = _start(["design", scenario], READY)
        assert p.stdout.readline() == "ready\n"
        time.sleep(delay)
        if p.poll() is not None:  # this run was faster than the two measured: nothing left to interrupt
            p.communicate()
            outcomes.append("finished")
            continue
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=300)
        if (p.returncode, out, err) == (0, complete, ""):  # the signal came once the work and its output were done
            outcomes.append("finished")
            continue
        assert (p.returncode, "Traceback" in err) == (130, False), (delay, err[-3000:])
        assert re.fullmatch(r"suspension-preview( design)?: interrupted\n", err), (delay, err[-3000:])
        outcomes.append(err.split(":")[0])
    assert outcomes.count("finished") <= 5, outcomes
    print(f"\n20 start-up interrupts within {0.7 * min(lasts):.2f} s: {outcomes.count('suspension-preview')} before the "
          f"command was parsed, "
          f"{outcomes.count('suspension-preview design')} after, {outcomes.count('finished')} after the command ended")


def _signal_on_import(module, signum="SIGINT"):
    """A prelude: the process signals itself as soon as ``module`` is looked for (its import begins)."""
    return (f"import os, signal, sys\n"
            f"class _Hook:\n"
            f"    def find_spec(self, name, path=None, target=None):\n"
            f"        if name == {module!r}:\n"
            f"            sys.meta_path.remove(self)\n"
            f"            os.kill(os.getpid(), signal.{signum})\n"
            f"        return None\n"
            f"sys.meta_path.insert(0, _Hook())\n")


@pytest.mark.parametrize("module, args", [
    ("suspension_preview.commands.cli", ["design"]),
    ("argparse", ["design"]),
    ("numpy", ["design"]),
    ("datetime", ["design"]),  # imported by numpy's C core, whose C code would turn the interrupt into an ImportError
    ("scipy.linalg", ["design"]),
])
def test_sigint_inside_an_import_exits_130_in_one_line(module, args):
    """The interrupt is raised once the import is over (an import cannot always be interrupted cleanly); which
    line then depends on whether the command was known by then."""
    code, out, err = _run(args, _signal_on_import(module))
    assert code == 130 and re.fullmatch(r"suspension-preview( design)?: interrupted\n", err), err[-3000:]
    assert out == ""


def test_sigint_while_version_looks_itself_up_is_never_a_traceback():
    """``--version`` imports importlib.metadata only when asked for. Its interrupt is raised once that import is
    over, unless the version is printed by then (the command is over: it stands)."""
    code, out, err = _run(["--version"], _signal_on_import("importlib.metadata"))
    assert (code, out, err) in ((130, "", "suspension-preview: interrupted\n"), (0, "suspension-preview 0.1.0\n", "")), \
        (code, out, err[-3000:])


# --- sweep: the local cluster -----------------------------------------------------------------------

def _sweep_file(tmp_path, cells=4):
    path = tmp_path / "mc.toml"
    delays = [round(0.01 * i, 2) for i in range(cells // 2)]
    path.write_text(f'mode = "montecarlo"\nseeds = 8\n[base.simulation]\nduration = 1.0\n'
                    f'[axes]\n"controller.delay" = {delays}\n"controller.preview" = [0.0, 0.1]\n')
    return path


def _stored_cells(out):
    return sorted(i for p in (out / "cells").glob("*.json") for i, _, _ in json.loads(p.read_text())["cells"])


def _assert_consistent_sweep(out, total):
    """sweep.json agrees with the cells stored, results.csv holds exactly those, no temporary file is left."""
    summary = json.loads((out / "sweep.json").read_text())
    stored = _stored_cells(out)
    assert summary["done"] == len(stored) and summary["missing"] == total - len(stored)
    assert summary["complete"] == (len(stored) == total) and summary["running"] is False
    assert len((out / "results.csv").read_text().splitlines()) == 1 + len(stored)
    assert not list(out.rglob("*.tmp"))
    return summary


#: A prelude: Ctrl-C at a terminal (SIGINT to the whole process group) as the local cluster starts, or once
#: its worker processes are up, from within the sweep's own start of it.
CTRL_C_AT_CLUSTER = """import os, signal
import suspension_preview.sweeps.cluster as engine
_start = engine.local_cluster
def local_cluster(workers):
    if {before}:
        os.killpg(0, signal.SIGINT)
    cluster = _start(workers)
    if not {before}:
        os.killpg(0, signal.SIGINT)
    return cluster
engine.local_cluster = local_cluster
"""


@pytest.mark.parametrize("before", [True, False], ids=["as-it-starts", "once-the-workers-are-up"])
def test_ctrl_c_while_the_local_cluster_starts_stops_the_sweep_130(tmp_path, before):
    """Neither lost nor left to the workers: no task is handed out, exit 130, one line, sweep.json says why."""
    path, out = _sweep_file(tmp_path), tmp_path / "out"
    code, _, err = _run(["sweep", path, "--out", out, "--workers", "2", "--no-plots"],
                        CTRL_C_AT_CLUSTER.format(before=before), start_new_session=True)
    assert code == 130 and len(err.splitlines()) == 1, err[-3000:]
    assert err.startswith("suspension-preview sweep: incomplete: 0 of 4 cells done, 4 missing (interrupted by the "
                          "user); results so far in "), err
    summary = _assert_consistent_sweep(out, 4)
    assert summary["computed_this_run"] == 0 and "interrupted by the user" in summary["reason"]


#: A prelude: from the first stored task on, Ctrl-C to the process group every 20 ms for 3 s (the cancelling,
#: the cluster's close, the writing of the results and the exit all under way meanwhile).
CTRL_C_BURST = """import os, signal, threading, time
import suspension_preview.sweeps.store as engine
_write = engine.CellStore.write
def _burst():
    for _ in range(150):
        os.killpg(0, signal.SIGINT)
        time.sleep(0.02)
def write(store, rows):
    _write(store, rows)
    if not getattr(engine, "_burst_started", False):
        engine._burst_started = True
        threading.Thread(target=_burst, daemon=True).start()
engine.CellStore.write = write
"""


def test_a_burst_of_ctrl_c_during_a_sweep_ends_in_one_line_130(tmp_path):
    path, out = _sweep_file(tmp_path, cells=8), tmp_path / "out"
    code, _, err = _run(["sweep", path, "--out", out, "--workers", "2", "--no-plots"], CTRL_C_BURST,
                        start_new_session=True)
    assert code == 130 and len(err.splitlines()) == 1, err[-3000:]
    assert err.startswith("suspension-preview sweep: "), err
    summary = _assert_consistent_sweep(out, 8)
    assert summary["done"] >= 1 and (summary["complete"] or "interrupted by the user" in summary["reason"])


# --- sweep: an existing scheduler -------------------------------------------------------------------

def _spawn(*args):
    return subprocess.Popen([PYTHON, "-m", *args], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_as_at_a_terminal)


def test_a_lost_scheduler_ends_the_sweep_in_one_line_exit_1(tmp_path):
    """The scheduler killed once the first task is stored: exit 1 (incomplete), one line naming the lost
    scheduler, the finished cells kept and named in sweep.json."""
    scheduler_file = tmp_path / "scheduler.json"
    processes = [_spawn("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                        "--scheduler-file", str(scheduler_file))]
    try:
        wait_for(scheduler_file.exists, "the scheduler")
        address = json.loads(scheduler_file.read_text())["address"]
        processes.append(_spawn("distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                                "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "10"))
        path, out = _sweep_file(tmp_path, cells=12), tmp_path / "out"
        sweep = _start(["sweep", path, "--out", out, "--scheduler", address, "--no-plots"])
        wait_for(lambda: list((out / "cells").glob("*.json")) or sweep.poll() is not None, "the first task")
        processes[0].kill()
        _, err = sweep.communicate(timeout=300)
    finally:
        for p in processes:
            p.kill()
            p.wait(timeout=60)
    assert sweep.returncode == 1 and len(err.splitlines()) == 1, err[-3000:]
    assert re.match(r"suspension-preview sweep: incomplete: \d+ of 12 cells done, \d+ missing \(the scheduler is "
                    r"gone", err), err
    summary = _assert_consistent_sweep(out, 12)
    assert 0 < summary["done"] < 12


def test_an_unreachable_scheduler_is_refused_in_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from suspension_preview.commands import cli
    from suspension_preview.sweeps import cluster as sweep_cluster

    monkeypatch.setattr(sweep_cluster, "CONNECT", 2.0)  # the connection's timeout, 10 s by default
    path, out = _sweep_file(tmp_path), tmp_path / "a" / "b"
    code = cli.main(["sweep", str(path), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2 and re.fullmatch(r"suspension-preview sweep: error: --scheduler tcp://127\.0\.0\.1:1: cannot "
                                      r"reach the scheduler \([^\n]*\)\n", err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc.toml"]  # no folder, no lock file


# --- run: late interrupts ---------------------------------------------------------------------------

RUN = "[road]\nprofile = \"bump\"\nspeed = 10.0\nbump_start = 0.1\n[controller]\npreview = 0.1\n" \
      "[simulation]\nduration = 0.3\n"

#: A prelude: once the run's last figure is drawn (after both co-simulations, before the set is sealed), SIGINT
#: to this process every 10 ms until it ends.
SIGINT_FROM_THE_PLOTS_ON = """import os, signal, threading, time
import suspension_preview.reports.plots as plots
_psd = plots.acceleration_psd
def _burst():
    while True:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
def acceleration_psd(*args, **kwargs):
    result = _psd(*args, **kwargs)
    threading.Thread(target=_burst, daemon=True).start()
    return result
plots.acceleration_psd = acceleration_psd
"""

#: A prelude: SIGINT to this process, twice, while the interpreter runs its exit handlers (the command is over).
SIGINT_AT_EXIT = """import atexit, os, signal, time
def _late():
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)
    os.kill(os.getpid(), signal.SIGINT)
atexit.register(_late)
"""


@pytest.fixture
def earlier_set(tmp_path, fmu_dir):
    """A scenario file and an output folder that holds a complete set of it already."""
    scenario, out = tmp_path / "bump.toml", tmp_path / "out"
    scenario.write_text(RUN)
    code, _, err = _run(["run", scenario, "--out", out, "--fmu-dir", fmu_dir])
    assert code == 0 and check(out) == [], err
    return scenario, out, json.loads((out / "summary.json").read_text())["run_id"]


def test_sigint_bursts_after_the_last_step_of_a_run_end_in_one_line_130(earlier_set, fmu_dir):
    """The complete new set, sealed and consistent; exit 130 and one line that says so."""
    scenario, out, earlier = earlier_set
    code, _, err = _run(["run", scenario, "--out", out, "--fmu-dir", fmu_dir], SIGINT_FROM_THE_PLOTS_ON)
    assert code == 130 and err == (f"suspension-preview run: interrupted after the last step; the complete results "
                                   f"are in {out}\n"), err[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert check(out) == [] and summary["complete"] is True and summary["run_id"] != earlier
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".out")) == []  # no staging folder


def test_sigint_once_the_command_is_over_changes_nothing(earlier_set, fmu_dir):
    """Its output and exit code stay those of the command; no traceback from the exit handlers."""
    scenario, out, earlier = earlier_set
    code, stdout, err = _run(["run", scenario, "--out", out, "--fmu-dir", fmu_dir], SIGINT_AT_EXIT)
    assert (code, err) == (0, ""), err[-3000:]
    assert f"results in {out}" in stdout
    assert check(out) == [] and json.loads((out / "summary.json").read_text())["run_id"] != earlier
