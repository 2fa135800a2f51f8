"""The C flags are written once (``suspension_preview.fmi.native``) and every build of the C sources uses them:
the FMUs, their ``sources/CMakeLists.txt``, the core's shim, the compiled stepper, the hosts."""

import importlib.util
import re
from pathlib import Path

from suspension_preview.fmi import native, native_tables, stepper

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("native_core", ROOT / "native" / "shim" / "native_core.py")
native_core = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(native_core)


def test_the_flags_nest():
    assert set(native.PORTABLE_CFLAGS) == {"-std=c99", "-ffp-contract=off"}
    assert native.STRICT_CFLAGS[:len(native.PORTABLE_CFLAGS)] == native.PORTABLE_CFLAGS
    assert "-Werror" in native.STRICT_CFLAGS


def test_every_build_of_the_sources_uses_the_strict_flags():
    for flags in (native.CFLAGS, native_core.CFLAGS, stepper.CFLAGS):
        assert tuple(flags[:len(native.STRICT_CFLAGS)]) == native.STRICT_CFLAGS


def _cmake_options(text):
    return re.search(r"target_compile_options\(Road PRIVATE ([^)]*)\)", text).group(1).split()


def test_cmake_lists_passes_the_portable_flags(monkeypatch):
    text = native_tables.cmake_lists("Road")
    assert _cmake_options(text) == [f for f in native.PORTABLE_CFLAGS if not f.startswith("-std=")]
    monkeypatch.setattr(native_tables, "PORTABLE_CFLAGS", (*native.PORTABLE_CFLAGS, "-fno-fast-math"))
    assert _cmake_options(native_tables.cmake_lists("Road"))[-1] == "-fno-fast-math"
    assert "C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF" in text
    assert "{" not in text.replace("${", "")


def test_no_other_python_file_spells_a_flag():
    """A flag of PORTABLE_CFLAGS as a string literal appears only where it is defined (and in this test)."""
    spelled = []
    for folder in ("suspension_preview", "native", "tests", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path == Path(__file__).resolve():
                continue
            text = path.read_text()
            for flag in native.PORTABLE_CFLAGS:
                if f'"{flag}"' in text or f"'{flag}'" in text:
                    spelled.append(f"{path.relative_to(ROOT)}: {flag}")
    for path in (ROOT / "build_fmu.py",):
        if any(f'"{flag}"' in path.read_text() for flag in native.PORTABLE_CFLAGS):
            spelled.append(str(path.relative_to(ROOT)))
    assert spelled == [f"suspension_preview/common/clib.py: {f}" for f in native.PORTABLE_CFLAGS]
