"""The exported SSP, unchanged, under OpenModelica's OMSimulator: its Python API and its command line.

OMSimulator is found at ``$OMSIMULATOR_HOME`` (an install prefix: ``bin/OMSimulator`` and
``lib/<arch>/OMSimulator``, the Python package with ``libOMSimulator.so``), else at
``/work/tools/omsimulator/install``; without it these tests are skipped with that reason. It is built
from its sources (docs/ssp.md); nothing of it is in this repository.

OMSimulator's fixed-step master is a Jacobi master that adds the step up; the scenarios here have a
plant delay of at least one sample (the bump's l = 5, the class-E road's l = 5), so it computes
the sequential master's trajectories (tests/test_ssp.py says why). Its CSV holds two or more rows per
communication point (before and after the exchange of the inputs, and the remainder step the FMUs
take as the end of the run, docs/fmu_contract.md): the last row of each sample is the one ``run``
writes. The comparison is to 1e-9 of each signal's peak: OMSimulator only carries the FMUs' doubles;
its sums of the time leave ~1e-12 of the peak.
"""

import csv
import os
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import numpy as np
import pytest

from suspension_preview.commands.cli import main

pytestmark = pytest.mark.external

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_HOME = Path("/work/tools/omsimulator/install")
#: The signals compared, and the component that shows each.
SIGNALS = {"body_acceleration": "plant_model", "suspension_travel": "plant_model", "tire_deflection": "plant_model",
           "control_force": "plant_model", "measured_body_acceleration": "plant_model",
           "control_command": "controller_model", "road_height": "road_model", "road_rate": "road_model",
           "preview_measurement": "road_model"}
ROUGH = textwrap.dedent("""\
    # The class-E road of scenarios/rough_class_e.toml, 3 s: road.iso_class (road and controller) as its item.
    [road]
    profile = "random"
    speed = 15.0
    iso_class = "E"
    seed = 11
    [controller]
    delay = 0.05
    preview = 0.3
    [simulation]
    duration = 3.0
""")

API_SCRIPT = textwrap.dedent("""\
    import sys
    from OMSimulator import SSP
    ssp_file, result, stop, step = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    model = SSP(ssp_file, temp_dir=".").instantiate()
    model.setResultFile(result)
    model.setStopTime(stop)
    model.setFixedStepSize(step)  # the Python API does not read the SSD's oms:FixedStepMaster
    model.initialize()
    model.simulate()
    model.terminate()
""")


@pytest.fixture(scope="module")
def omsimulator():
    """(the OMSimulator program, the folder of its Python package)."""
    home = Path(os.environ.get("OMSIMULATOR_HOME") or DEFAULT_HOME)
    program = home / "bin" / "OMSimulator"
    packages = sorted(home.glob("lib/*/OMSimulator/__init__.py")) + sorted(home.glob("lib/OMSimulator/__init__.py"))
    if not program.is_file() or not packages:
        pytest.skip(f"OMSimulator is not installed at {home} (bin/OMSimulator, lib/<arch>/OMSimulator): set "
                    f"OMSIMULATOR_HOME to its install prefix")
    return program, packages[0].parent.parent


@pytest.fixture(scope="module", params=["python", "native"])
def family(request):
    """(the --fmus value, the folder of that family's FMUs)."""
    folder = request.getfixturevalue("native_dir" if request.param == "native" else "fmu_dir")
    return request.param, folder


@pytest.fixture(scope="module", params=["paper_bump", "rough_e_3s"])
def case(request, family, tmp_path_factory):
    """The scenario exported and run by ``suspension-preview``: (the .ssp, run's result.csv, duration in s)."""
    fmus, folder = family
    work = tmp_path_factory.mktemp(f"oms_{fmus}_{request.param}")
    scenario = []
    if request.param == "rough_e_3s":
        (work / "rough_e_3s.toml").write_text(ROUGH)
        scenario = [str(work / "rough_e_3s.toml")]
    options = ["--fmus", fmus, "--fmu-dir", str(folder)]
    assert main(["export", *scenario, "--ssp", str(work / "loop.ssp"), *options]) == 0
    assert main(["run", *scenario, "--out", str(work / "run"), *options]) == 0
    return work / "loop.ssp", work / "run" / "result.csv", 5.0 if request.param == "paper_bump" else 3.0


def read_result(path, step):
    """OMSimulator's CSV as {column: values}, the last row of each sample k = round(t / step)."""
    with open(path) as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array([[float(x) for x in row] for row in rows[1:]])
    samples = np.rint(values[:, 0] / step).astype(int)
    last = np.r_[np.nonzero(np.diff(samples))[0], len(samples) - 1]
    return {name: values[last, i] for i, name in enumerate(header)}


def assert_equals_run(columns, run_csv, duration, step=0.01):
    header = open(run_csv).readline().strip().split(",")
    expected = np.loadtxt(run_csv, delimiter=",", skiprows=1, ndmin=2)
    time = columns["time"]
    np.testing.assert_allclose(time, step * np.arange(round(duration / step) + 1), rtol=0, atol=1e-9)
    for signal, component in SIGNALS.items():
        found = [name for name in columns if name.endswith(f".{component}.{signal}")]
        assert len(found) == 1, (signal, found)
        reference = expected[:, header.index(signal)]
        peak = np.abs(reference).max()
        assert peak > 0, signal
        np.testing.assert_allclose(columns[found[0]], reference, rtol=0, atol=1e-9 * peak, err_msg=signal)


def test_the_python_api_runs_the_ssp_as_run_does(omsimulator, case, tmp_path):
    _, package_dir = omsimulator
    ssp, run_csv, duration = case
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package_dir), str(ROOT)]),
           "LD_LIBRARY_PATH": str(package_dir)}
    done = subprocess.run([sys.executable, "-c", API_SCRIPT, str(ssp), "api.csv", str(duration), "0.01"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "error:" not in done.stdout + done.stderr, done.stdout[-3000:]
    assert_equals_run(read_result(tmp_path / "api.csv", 0.01), run_csv, duration)


def test_the_command_line_runs_the_ssp_as_run_does(omsimulator, case, tmp_path):
    """``OMSimulator --stopTime=T --resultFile=F loop.ssp``: the step size from the SSD's annotation; the stop
    time must be given (the command line's default, 1 s, replaces the file's). A pythonfmu FMU needs
    libpython loaded into the program (LD_PRELOAD) and the packages on PYTHONPATH."""
    program, _ = omsimulator
    ssp, run_csv, duration = case
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    env = {**os.environ, "LD_PRELOAD": str(libpython),
           "PYTHONPATH": os.pathsep.join([sysconfig.get_paths()["purelib"], str(ROOT)])}
    done = subprocess.run([str(program), f"--stopTime={duration}", "--resultFile=cli.csv", f"--tempDir={tmp_path}",
                           str(ssp)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "error:" not in done.stdout + done.stderr, done.stdout[-3000:]
    assert_equals_run(read_result(tmp_path / "cli.csv", 0.01), run_csv, duration)
