"""The C mirror of the Python core against its manifest ``native/mirror.toml``.

Every entry must be current: its Python names import, its C function is defined in the file it names, its
tests exist (``def test_...`` in the test file), and every function a header of ``native/src`` exports has an
entry. Every comment in ``native/`` that cites a Python name ``module.name`` (a module of the package) cites
one that resolves, or a parameter of the schema. The tables of ``sp_core.h`` and ``docs/architecture.md`` are
the ones written from the manifest, each C limit of the manifest equals its Python constant, and ``steps_of``
gives the same verdict in C and in Python.
"""

import ctypes
import importlib
import importlib.util
import math
import re
from pathlib import Path

import pytest

from suspension_preview.common.errors import ParameterError, steps_of
from suspension_preview.core.scenario import PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "native"
_spec = importlib.util.spec_from_file_location("native_mirror", NATIVE / "mirror.py")  # a checkout's tool
mirror = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mirror)
MANIFEST = mirror.load()
FUNCTIONS = MANIFEST["function"]
_spec = importlib.util.spec_from_file_location("native_core", NATIVE / "shim" / "native_core.py")
native_core = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(native_core)


def without_comments(text):
    return re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)


def comments(text):
    return re.findall(r"/\*.*?\*/|//[^\n]*", text, flags=re.S)


def resolve(dotted):
    """The object a dotted name names: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attribute in parts[i:]:
            obj = getattr(obj, attribute)
        return obj
    raise ImportError(f"no module in {dotted!r}")


def c_definition(text, name):
    """The body of C function ``name`` defined at file scope in ``text`` (comments removed), or None."""
    match = re.search(rf"^[A-Za-z_][\w \t*]*[ \t*]{name}\s*\([^;{{}}]*\)\s*\{{", without_comments(text), flags=re.M)
    if match is None:
        return None
    code = without_comments(text)
    depth, i = 0, match.end() - 1
    for j in range(i, len(code)):
        depth += {"{": 1, "}": -1}.get(code[j], 0)
        if depth == 0:
            return code[i:j + 1]
    return None


def exported_functions(header):
    """Names of the functions a header declares at file scope (not static)."""
    code = without_comments(header.read_text())
    names = re.findall(r"^(?!typedef|static|#)[A-Za-z_][\w \t*]*?[ \t*]+\**(sp_\w+)\s*\(", code, flags=re.M)
    return set(names)


def defined_tests(test_file):
    return set(re.findall(r"^def (test_\w+)\s*\(", (ROOT / test_file).read_text(), flags=re.M))


def test_every_python_name_resolves():
    unresolved = []
    for entry in FUNCTIONS:
        for name in entry["python"]:
            try:
                resolve(name)
            except (ImportError, AttributeError) as error:
                unresolved.append(f"{entry['c']}: {name} ({error})")
        if not entry["python"]:
            assert entry.get("note"), f"{entry['c']}: no Python name and no note"
    assert unresolved == []


def test_every_c_function_is_defined_in_its_file():
    missing = []
    for entry in FUNCTIONS:
        file, name = mirror.split_c(entry)
        path = ROOT / file
        if not path.is_file() or c_definition(path.read_text(), name) is None:
            missing.append(entry["c"])
    assert missing == []


def test_every_exported_function_has_one_entry():
    listed = [mirror.split_c(entry)[1] for entry in FUNCTIONS]
    exported = set().union(*(exported_functions(h) for h in (NATIVE / "src").glob("*.h")))
    assert len(exported) > 80
    assert sorted(exported - set(listed)) == []
    assert sorted(name for name in set(listed) if listed.count(name) > 1) == []


def test_every_test_exists():
    missing = []
    for entry in FUNCTIONS:
        assert entry["tests"], f"{entry['c']}: no test pins it"
        for test in entry["tests"]:
            file, _, name = test.partition("::")
            if not (ROOT / file).is_file() or name not in defined_tests(file):
                missing.append(f"{entry['c']}: {test}")
    assert missing == []


def _cited_names():
    """(file, the text cited, the dotted name) of every ``module.name`` a comment in native/ cites, for the
    package's modules."""
    package = ROOT / "suspension_preview"
    modules = {p.stem: ".".join(("suspension_preview", *p.relative_to(package).with_suffix("").parts))
               for p in package.rglob("*.py") if p.stem != "__init__"}  # module names are unique in the package
    pattern = re.compile(r"(?<![\w.])(%s)\.([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)" % "|".join(sorted(modules)))
    for path in sorted(NATIVE.rglob("*.[ch]")):
        for comment in comments(path.read_text()):
            for match in pattern.finditer(comment):
                if match.group(2) not in ("py", "h", "c"):
                    yield path.relative_to(ROOT), match.group(0), f"{modules[match.group(1)]}.{match.group(2)}"


def test_comments_cite_python_names_that_resolve():
    parameters = set(PARAMETERS)
    prefixes = {key.rsplit(".", i)[0] for key in parameters for i in range(1, key.count(".") + 1)}
    cited, stale = 0, []
    for path, short, dotted in _cited_names():
        cited += 1
        if short in parameters or short in prefixes or short.rstrip(".*") in prefixes:
            continue
        try:
            resolve(dotted)
        except (ImportError, AttributeError):
            stale.append(f"{path}: {short}")
    assert cited > 30
    assert stale == []


def test_tables_are_written_from_the_manifest():
    for path, text in mirror.rendered(MANIFEST).items():
        assert path.read_text() == text, f"{path}: run python native/mirror.py"


def test_the_core_table_lists_every_c_file():
    table = mirror.core_table(MANIFEST)
    for source in (NATIVE / "src").glob("sp_*.c"):
        assert f" *   {source.stem} " in table


def _define(path, name):
    match = re.search(rf"^#define\s+{name}\s+(\S+)", path.read_text(), flags=re.M)
    assert match, f"{path}: no #define {name}"
    return float(match.group(1).rstrip("uUlL"))


def test_each_c_limit_equals_its_python_constant():
    assert MANIFEST["limit"]
    for limit in MANIFEST["limit"]:
        file, name = mirror.split_c(limit)
        expression = limit["python"]
        inner = re.fullmatch(r"len\((.+)\)", expression)
        value = len(resolve(inner.group(1))) if inner else resolve(expression)
        assert _define(ROOT / file, name) == value, f"{limit['c']} != {expression} = {value!r}"


# --- steps_of: one definition per language ---------------------------------------------------------------------

TS = 0.01
#: (duration s, sample time s): on the grid, the rounding edges of 0.1 / 0.01 and 0.3 / 0.1, the 1e-9 relative
#: tolerance on both sides (relative to one sample below one sample), ties (half a sample), long runs, bad values.
STEPS_CASES = [
    (0.0, TS), (0.05, TS), (0.1, TS), (0.3, 0.1), (0.7, 0.1), (1.0, 0.001), (0.015, TS), (0.025, TS),
    (0.055, TS), (1e-11, TS), (0.99e-11, TS), (1.01e-11, TS), (2e-11, TS),
    *((0.05 * (1 + 1e-9 * f), TS) for f in (0.5, 0.99, 1.0, 1.01, 2.0)),
    *((0.05 * (1 - 1e-9 * f), TS) for f in (0.5, 0.99, 1.0, 1.01, 2.0)),
    (1000.0, TS), (1000.0 + 1e-7, TS), (1e6, 0.001), (1e6 + 2e-3, 0.001), (12345.678, 0.001),
    (-0.0, TS), (-0.01, TS), (math.nan, TS), (math.inf, TS), (0.05, 0.02), (1 / 3, 1 / 3), (2 / 3, 1 / 3),
]


@pytest.fixture(scope="module")
def core_library(tmp_path_factory):
    """native/src compiled as a shared library (the shim's build), with sp_steps_of callable."""
    lib = ctypes.CDLL(str(native_core.build(tmp_path_factory.mktemp("mirror"))))
    lib.sp_steps_of.restype = ctypes.c_int
    lib.sp_steps_of.argtypes = [ctypes.c_char_p, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                ctypes.POINTER(ctypes.c_long), ctypes.c_void_p]
    return lib


def test_steps_of_is_the_same_in_c_and_python(core_library):
    long_max = 2 ** (8 * ctypes.sizeof(ctypes.c_long) - 1) - 1
    for duration, ts in STEPS_CASES:
        try:
            expected = steps_of("d", duration, ts)
        except ParameterError:
            expected = None
        steps = ctypes.c_long(-1)
        status = core_library.sp_steps_of(b"d", duration, ts, long_max, ctypes.byref(steps), None)
        got = steps.value if status == 0 else None
        assert got == expected, f"steps_of({duration!r}, {ts!r}): C {got}, Python {expected}"
    verdicts = {steps_of_or_none(d, ts) is None for d, ts in STEPS_CASES}
    assert verdicts == {True, False}


def steps_of_or_none(duration, ts):
    try:
        return steps_of("d", duration, ts)
    except ParameterError:
        return None


def test_steps_of_has_one_c_definition():
    """The FMU rules take the verdict of sp_steps_of and only write the message."""
    body = c_definition((NATIVE / "fmi" / "fmu_rules.c").read_text(), "fmu_steps_of")
    assert body is not None and "sp_steps_of(" in body
    rounding = [p.relative_to(ROOT) for p in NATIVE.rglob("*.c") if "floor(ratio + 0.5)" in without_comments(p.read_text())]
    assert rounding == [Path("native/src/sp_errors.c")]


# --- the limits of the generated tables ------------------------------------------------------------------------

#: Each limit fmu_config.h defines -> the Python constant it is written from.
GENERATED_LIMITS = {
    "FMU_MAX_AUGMENTED_DIMENSION": "suspension_preview.core.scenario.MAX_AUGMENTED_DIMENSION",
    "FMU_MAX_STEPS": "suspension_preview.common.errors.MAX_STEPS",
    "FMU_STEP_TOLERANCE": "suspension_preview.core.scenario.STEP_TOLERANCE",
    "FMU_REMAINDER_FRACTION": "suspension_preview.core.scenario.REMAINDER_FRACTION",
    "FMU_MAX_ROAD_HEIGHT": "suspension_preview.core.road.MAX_ROAD_HEIGHT",
    "FMU_MAX_ROAD_DISTANCE": "suspension_preview.core.road.MAX_ROAD_DISTANCE",
    "FMU_MAX_PROFILE_BYTES": "suspension_preview.core.road_profile.MAX_PROFILE_BYTES",
    "FMU_MAX_PROFILE_ROWS": "suspension_preview.core.road_profile.MAX_PROFILE_ROWS",
    "FMU_PROFILE_FIELD_SHOWN": "suspension_preview.core.road_profile.PROFILE_FIELD_SHOWN",
    "FMU_ROAD_HEIGHT_TOLERANCE": "suspension_preview.core.plant.ROAD_HEIGHT_TOLERANCE",
    "FMU_PATH_SIZE": "suspension_preview.fmi.native_tables.PATH_SIZE",
}


def test_generated_limits_equal_the_python_constants():
    from suspension_preview.fmi import native, native_tables

    for fmu in native.MODELS:
        defined = dict(re.findall(r"^#define (FMU_(?!HAS_)\w+) (.+)$", native_tables.config_header(fmu), flags=re.M))
        numbers = {name: value for name, value in defined.items() if not name.endswith("_TEXT")}
        assert sorted(numbers) == sorted(GENERATED_LIMITS)
        for name, constant in GENERATED_LIMITS.items():
            assert float(numbers[name].rstrip("L")) == resolve(constant), f"{fmu}: {name}"
        assert defined["FMU_MAX_PROFILE_BYTES_TEXT"] == f'"{resolve("suspension_preview.core.road_profile.MAX_PROFILE_BYTES_SHOWN")}"'


def test_the_c_spells_no_limit_itself():
    """The C code takes each limit from fmu_config.h: none of the distinctive values is written in it."""
    values = [resolve(constant) for constant in GENERATED_LIMITS.values()]
    spellings = {text for v in values if abs(v) >= 10_000
                 for text in (repr(v), f"{v:g}", str(int(v)), f"{v / 2**20:g} MiB")}
    spellings.add("16 MiB")
    found = []
    for path in sorted(NATIVE.rglob("*.[ch]")):
        code = without_comments(path.read_text())
        found += [f"{path.relative_to(ROOT)}: {s}" for s in spellings if re.search(rf"(?<![\w.]){re.escape(s)}(?![\w.])", code)]
    assert found == []


def test_the_core_admits_every_step_count_the_scenario_does():
    """SP_MAX_STEPS bounds l and Np in the core: above what MAX_AUGMENTED_DIMENSION = 5 + l + Np leaves."""
    from suspension_preview.core.scenario import MAX_AUGMENTED_DIMENSION

    assert _define(NATIVE / "src" / "sp_errors.h", "SP_MAX_STEPS") >= MAX_AUGMENTED_DIMENSION - 5
