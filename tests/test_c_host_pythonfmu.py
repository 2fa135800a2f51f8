"""The pythonfmu FMUs in a C host (tests/native_host/host.c): load, run, free, unload and exit cleanly.

pythonfmu 0.7.0 destroys its interpreter state twice at a C host's exit; the heap corruption then
aborts the host in a later destructor (scipy's libgfortran, exit code 134) although every result
was written. The FMUs have the C library finalize the interpreter first (see
``suspension_preview.fmi.exit_guard``).

The host embeds Python through the FMU, so it needs libpython loaded (``LD_PRELOAD``) and numpy
and scipy on ``PYTHONPATH``, as any C host of these FMUs (docs/fmus.md, "Hosts").
"""

import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description

from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.ssp import write_loop

from helpers import embedding_environment


STEPS = 50


@pytest.fixture(scope="module")
def embedding_env():
    """The environment a C host of the pythonfmu FMUs needs: libpython preloaded, numpy and scipy on the path."""
    return embedding_environment()


@pytest.fixture(scope="module")
def controller_plan(fmu_dir, tmp_path_factory):
    """Plan lines: load the pythonfmu controller, initialize it, run STEPS steps logging its command, free and
    unload it."""
    path = fmu_paths(fmu_dir)["controller"]
    folder = tmp_path_factory.mktemp("pythonfmu_controller")
    with zipfile.ZipFile(path) as z:
        z.extractall(folder)
    md = read_model_description(str(path))
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    command = next(v for v in md.modelVariables if v.name == "control_command")
    return [f"fmu controller {binary} {md.guid} {(folder / 'resources').as_uri()}", "init",
            f"log controller {command.valueReference}", f"run {STEPS} 0.01", "free"]


def _runs(host, plan, env, tmp_path, count):
    """Run the host ``count`` times on ``plan``: each run's (exit code, rows, status lines, stdout + stderr)."""
    path = tmp_path / "plan.txt"
    path.write_text("\n".join(plan) + "\n")
    results = []
    for _ in range(count):
        proc = subprocess.run([str(host), str(path)], capture_output=True, text=True, timeout=300, env=env)
        lines = proc.stdout.splitlines()
        rows = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("row ")])
        statuses = [line.split()[1:] for line in lines if line.startswith("status ")]
        results.append((proc.returncode, rows, statuses, proc.stdout + proc.stderr))
    return results


def _assert_clean(results):
    first = results[0][1]
    assert first.shape == (STEPS, 2)
    for code, rows, statuses, out in results:
        assert code == 0, out[-2000:]  # 134 (SIGABRT) when the heap was corrupted at exit
        assert "corrupted" not in out, out[-2000:]
        assert ["run", "all", "0"] in statuses, out[-2000:]
        assert np.array_equal(rows, first)


def test_c_host_exits_cleanly_after_unloading_a_pythonfmu_fmu(host, controller_plan, embedding_env, tmp_path):
    """Two runs of the pythonfmu controller in the C host (instantiate, 50 steps, free, dlclose, exit) exit 0
    with the same rows."""
    _assert_clean(_runs(host, controller_plan, embedding_env, tmp_path, 2))


@pytest.mark.stress
def test_c_host_exits_cleanly_20_of_20_runs(host, controller_plan, embedding_env, tmp_path):
    """20 of 20 runs exit 0 with identical rows and no heap-corruption message."""
    _assert_clean(_runs(host, controller_plan, embedding_env, tmp_path, 20))


@pytest.mark.stress
@pytest.mark.external
def test_ecos_in_process_exits_cleanly_20_times(fmu_dir, ecos, tmp_path):
    """ecos (a C++ host) runs the SSP with the three pythonfmu FMUs in its own process 20 times: 20 exits 0
    (before the guard, about 1 in 5 aborted after writing its CSV)."""
    program, env = ecos
    codes = []
    for i in range(20):
        run = tmp_path / f"run{i}"
        run.mkdir()
        path = write_loop(run / "loop.ssp", paper_bump(), fmu_paths(fmu_dir), proxyfmu=False)
        done = subprocess.run([str(program), "simulate", "--path", str(path), "--stepSize", "0.01", "--stopTime", "1",
                               "--parameterSet", "paper_bump"], cwd=run, env={**env, "TMPDIR": str(run)},
                              capture_output=True, text=True, timeout=300)
        codes.append((done.returncode, done.stderr[-300:]))
        assert (run / "loop.csv").is_file(), done.stdout[-2000:] + done.stderr[-2000:]
    assert [c for c, _ in codes] == [0] * 20, codes
