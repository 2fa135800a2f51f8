"""A native FMU's ``sources/`` rebuilds with CMake from any folder into a binary that a bare C host loads.

The recipe is the one in ``sources/CMakeLists.txt`` and docs/fmus.md: relative paths, a fresh build folder,
``cmake --install --prefix`` into the unpacked FMU. The C host links neither libm nor anything else but
libc (and libdl): the binary must name libm itself, or loading fails with ``undefined symbol: log2``.
"""

import shutil
import subprocess
import zipfile

import numpy as np
import pytest

from suspension_preview.fmi import native

from helpers import LOGGED, loop_plan, need, run_host, scenario_10s


def _needed(binary):
    """The NEEDED entries of an ELF shared object (``readelf -d``)."""
    out = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
    return [line.split("[", 1)[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line]


@pytest.mark.external
def test_cmake_rebuild_of_sources_runs_in_a_host_without_libm(unzipped, host, native_dir, tmp_path):
    """The controller rebuilt from its sources/ with cmake (relative paths, cwd elsewhere) names libm, and the
    10 s loop in the C host (which does not link libm) gives the shipped binary's rows, bit for bit."""
    need("cmake", "readelf")
    assert not any(name.startswith("libm.") for name in _needed(host))  # nothing in the host provides log2
    folder = tmp_path / "ctrl"
    with zipfile.ZipFile(native.native_paths(native_dir)["controller"]) as z:
        z.extractall(folder)
    identifier = unzipped["controller"][1].coSimulation.modelIdentifier
    shipped = folder / "binaries" / "linux64" / f"{identifier}.so"
    shipped.unlink()
    for args in (["-S", "ctrl/sources", "-B", "build", "-DCMAKE_BUILD_TYPE=Release"],
                 ["--build", "build", "--config", "Release"],
                 ["--install", "build", "--config", "Release", "--prefix", "ctrl"]):
        proc = subprocess.run(["cmake", *args], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert shipped.is_file()
    assert "libm.so.6" in _needed(shipped)

    scenario = scenario_10s()
    reference = loop_plan(unzipped, scenario, scenario.steps)
    rebuilt_unzipped = {**unzipped, "controller": (folder, unzipped["controller"][1])}
    rebuilt = loop_plan(rebuilt_unzipped, scenario, scenario.steps)
    assert rebuilt != reference  # the plan loads the rebuilt binary
    results = [run_host([str(host)], lines, tmp_path) for lines in (reference, rebuilt)]
    for code, rows, statuses, _, out in results:
        assert code == 0, out[-2000:]
        assert "undefined symbol" not in out, out[-2000:]
        assert ["run", "all", "0"] in statuses, out[-2000:]
        assert rows.shape == (scenario.steps, 1 + len(LOGGED))
    assert np.array_equal(results[1][1], results[0][1])
    shutil.rmtree(tmp_path / "build")
