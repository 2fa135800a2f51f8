"""The native FMUs built for other targets give the linux64 binaries' numbers bit for bit.

Two targets, each running the C host (tests/native_host/host.c) built for it on the loop of the default scenario
(paper_bump, 500 steps of 0.01 s, the parameter values of ``suspension-preview run``), logging every Real output
of the three FMUs at every step:

* **aarch64 Linux under qemu-user**: each FMU's ``sources/`` built with its own ``CMakeLists.txt`` and
  ``aarch64-linux-gnu-gcc`` (a cross build: CMAKE_SYSTEM_NAME=Linux, CMAKE_SYSTEM_PROCESSOR=aarch64, the
  platform folder ``aarch64-linux``), the host run by ``qemu-aarch64 -L /usr/aarch64-linux-gnu``;
* **win64 under wine**: the shipped ``binaries/win64`` (x86_64-w64-mingw32-gcc) and the host built with the same
  compiler.

The rows (printed with ``%.17g``, which reads back to the same double) must be equal bit for bit, the sign of
zero included. Both targets compile with ``-ffp-contract=off`` (no fused multiply-add: aarch64 has one, and gcc
would use it by default), so each arithmetic operation rounds as on x86-64. No output depends on a libm function
whose last bit varies between C libraries: the noise's normals take their log from basic operations
(native/src/sp_noise.c, docs/random_streams.md), so win64, which links mingw-w64's libm, is bit-identical too.

Debian packages: cmake, gcc-aarch64-linux-gnu, qemu-user; gcc-mingw-w64-x86-64, wine64 (.ci/run installs them;
under CI a missing one is a failure).
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi.parameters import start_values

from helpers import IN_CI, compile_host, need, plan_text, run_host

pytestmark = pytest.mark.external

FMUS = ("road", "controller", "plant")
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
EM_AARCH64 = 183  # e_machine of an AArch64 ELF file
def _outputs(unzipped):
    """[(fmu, variable)] of every Real output of the three FMUs."""
    return [(name, v.name) for name in FMUS for v in unzipped[name][1].modelVariables
            if v.causality == "output" and v.type == "Real"]


def _plan(unzipped, **kwargs):
    scenario = paper_bump()
    return plan_text(unzipped, start_values(scenario), _outputs(unzipped), **kwargs) + [
        f"run {scenario.steps} {scenario.controller.sample_time!r}", "free"]


def _with_binaries(lines, binaries):
    """The plan ``lines`` with each FMU's binary replaced by ``binaries[name]``."""
    out = []
    for line in lines:
        words = line.split(" ")
        if words[0] == "fmu":
            words[2] = str(binaries[words[1]])
        out.append(" ".join(words))
    return out


def _rows(stdout):
    return np.array([[float(x) for x in line.split()[1:]] for line in stdout.splitlines() if line.startswith("row ")])


@pytest.fixture(scope="module")
def linux64(unzipped, host, tmp_path_factory):
    """The rows of the loop with the linux64 binaries in the linux64 host."""
    code, rows, statuses, _, out = run_host([str(host)], _plan(unzipped), tmp_path_factory.mktemp("linux64"))
    assert code == 0 and ["run", "all", "0"] in statuses, out[-2000:]
    assert rows.shape == (paper_bump().steps, 1 + len(_outputs(unzipped)))
    return rows


def _names(unzipped):
    """The names of the rows' columns: time, then fmu.variable of each output."""
    return ["time"] + [f"{fmu}.{name}" for fmu, name in _outputs(unzipped)]


def _assert_bit_identical(rows, reference, names, target):
    """``rows`` equal ``reference`` bit for bit (the sign of zero included); columns named ``names``."""
    assert rows.shape == reference.shape, (rows.shape, reference.shape)
    same = rows.view(np.uint64) == reference.view(np.uint64)
    print(f"\n{target}: {rows.shape[0]} rows x {rows.shape[1] - 1} outputs, {np.count_nonzero(~same)} values "
          f"differ from linux64 in any bit")
    differing = [names[j] for j in range(rows.shape[1]) if not same[:, j].all()]
    first = "; ".join(f"row {i} {names[j]} {rows[i, j].hex()} vs {reference[i, j].hex()}"
                      for i, j in np.argwhere(~same)[:5])
    assert not differing, (f"{target} differs from linux64 in {differing}, largest |difference| "
                           f"{np.max(np.abs(rows - reference)):.3g}; first: {first}")


def test_aarch64_build_of_sources_under_qemu_is_bit_identical_to_linux64(unzipped, linux64, tmp_path):
    """Each FMU's sources/ cross-built for aarch64 with its CMakeLists.txt, the loop in the aarch64 host under
    qemu-user: exit 0 and every output of every row equal to linux64's, bit for bit."""
    need("cmake", "aarch64-linux-gnu-gcc", "qemu-aarch64")
    if not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").is_file():
        reason = f"needs the aarch64 C library in {AARCH64_SYSROOT} (Debian: libc6-dev-arm64-cross)"
        pytest.fail(f"CI: {reason}") if IN_CI else pytest.skip(reason)
    binaries = {}
    for name in FMUS:
        folder, md = unzipped[name]
        build, prefix = tmp_path / f"build_{name}", tmp_path / f"aarch64_{name}"
        for args in (["-S", str(folder / "sources"), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                      "-DCMAKE_SYSTEM_NAME=Linux", "-DCMAKE_SYSTEM_PROCESSOR=aarch64",
                      "-DCMAKE_C_COMPILER=aarch64-linux-gnu-gcc", "-DFMI_PLATFORM=aarch64-linux"],
                     ["--build", str(build), "--config", "Release"],
                     ["--install", str(build), "--config", "Release", "--prefix", str(prefix)]):
            proc = subprocess.run(["cmake", *args], capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        binary = prefix / "binaries" / "aarch64-linux" / f"{md.coSimulation.modelIdentifier}.so"
        header = binary.read_bytes()[:20]
        assert header[:4] == b"\x7fELF" and int.from_bytes(header[18:20], "little") == EM_AARCH64, binary
        binaries[name] = binary
    host = compile_host("aarch64-linux-gnu-gcc", tmp_path / "host_aarch64", ("-ldl",))
    command = ["qemu-aarch64", "-L", str(AARCH64_SYSROOT), str(host)]
    code, rows, statuses, _, out = run_host(command, _with_binaries(_plan(unzipped), binaries), tmp_path,
                                            timeout=900)
    assert code == 0, out[-3000:]
    assert ["run", "all", "0"] in statuses, out[-3000:]
    _assert_bit_identical(rows, linux64, _names(unzipped), "aarch64 (qemu-user)")


@pytest.fixture(scope="module")
def win64(unzipped, tmp_path_factory):
    """The rows of the loop with the shipped win64 binaries in the win64 host under wine."""
    need("x86_64-w64-mingw32-gcc", "wine")
    folder = tmp_path_factory.mktemp("win64")
    exe = compile_host("x86_64-w64-mingw32-gcc", folder / "host.exe", ("-static",))
    plan = folder / "win_plan.txt"
    plan.write_text("\n".join(_plan(unzipped, platform="win64", windows_paths=True)) + "\n")
    proc = subprocess.run(["wine", str(exe), "Z:" + str(plan).replace("/", "\\")], capture_output=True,
                          text=True, timeout=900, env={**os.environ, "WINEDEBUG": "-all"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "status run all 0" in proc.stdout, proc.stdout[-3000:]
    return _rows(proc.stdout)


def test_win64_under_wine_is_bit_identical_to_linux64(unzipped, linux64, win64):
    """Every output of every row of the win64 loop under wine equal to linux64's, bit for bit."""
    _assert_bit_identical(win64, linux64, _names(unzipped), "win64 (wine)")
