"""The six FMUs (pythonfmu and native, road, controller, plant) in the FMU Compliance Checker (modelica-tools
FMUComplianceChecker built on FMI Library 2.0.3): it parses and checks the model description, loads the binary,
and simulates 1 s in steps of 0.01 s with the start values.

Each gives exit 0, 0 errors from the checker and none logged by the FMU, and 101 finite rows; the warnings are
printed (today one for each FMU: it cannot change its step size to reach the stop time, as the model description
says with canHandleVariableCommunicationStepSize="false").

The checker is built once by hand (docs/toolchains.md) and found through ``SP_FMU_CHECKER`` or as
``fmuCheck.linux64`` in ``helpers.TOOL_FOLDERS``; without it these tests skip, under CI too (no package registry
has it). The pythonfmu FMUs get libpython and the site-packages, as any host that is not Python.
"""

import re
import subprocess

import numpy as np
import pytest

from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths

from helpers import built_tool, embedding_environment

pytestmark = pytest.mark.external


@pytest.fixture(scope="session")  # before the session's FMU builds: a missing tool skips at once
def checker():
    return built_tool("SP_FMU_CHECKER", "fmuCheck.linux64")


def _count(pattern, text):
    found = re.search(pattern, text)
    assert found, f"no {pattern!r} in the checker's summary:\n{text[-2000:]}"
    return int(found.group(1))


@pytest.mark.parametrize("family", ["python", "native"])
@pytest.mark.parametrize("fmu", ["road", "controller", "plant"])
def test_compliance_checker_finds_no_error(checker, fmu_dir, native_dir, family, fmu, tmp_path):
    """fmuCheck on the FMU: exit 0, "0 Error(s)" from the checker, no [ERROR] or [FATAL] line, no FMU-logged
    warning or error, and 101 finite rows of outputs."""
    path = (fmu_paths(fmu_dir) if family == "python" else native.native_paths(native_dir))[fmu]
    log, rows = tmp_path / "log.txt", tmp_path / "out.csv"
    unpacked = tmp_path / "unpacked"
    unpacked.mkdir()
    proc = subprocess.run([str(checker), "-h", "0.01", "-s", "1", "-l", "3", "-t", str(unpacked), "-e", str(log),
                           "-o", str(rows), str(path)], capture_output=True, text=True, timeout=600,
                          env=embedding_environment() if family == "python" else None)
    text = log.read_text() if log.is_file() else ""
    warnings = [line for line in text.splitlines() if line.startswith("[WARNING]")]
    print(f"\n{family} {fmu}: exit {proc.returncode}; " + (f"{len(warnings)} warning(s):" if warnings else
                                                            "no warning"))
    for line in warnings:
        print(f"  {line}")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:] + text[-2000:]
    assert _count(r"Checker reported:\s*\d+ Warning\(s\)\s*(\d+) Error\(s\)", text) == 0, text[-3000:]
    assert _count(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)", text) == 0, text[-3000:]
    assert not [line for line in text.splitlines() if line.startswith(("[ERROR]", "[FATAL]"))], text[-3000:]
    values = np.genfromtxt(rows, delimiter=",", skip_header=1, ndmin=2)
    assert values.shape[0] == 101 and np.all(np.isfinite(values)), values.shape
    np.testing.assert_allclose(values[:, 0], np.arange(101) * 0.01, rtol=0, atol=1e-12)
