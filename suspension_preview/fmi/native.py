"""The native family: the same three FMUs in portable C (``native/``), generated and built here.

Each native FMU has the variables of its pythonfmu twin (:data:`~.interfaces.INTERFACES`: names,
causalities, types, units, descriptions, start values, output dependencies, the controller's
calculated parameter ``performance_index``). From the interface table and the
parameter schema this module writes, per FMU:

* ``fmu_config.h``: the value references as C names (``VR_VEHICLE_SPRUNG_MASS``) and the limits the
  models share with the Python core;
* ``fmu_variables.c``: the variable table (types, start values, rules with their texts) and the
  order of the parameter checks, as the Python scenario applies them;
* ``modelDescription.xml``, with every C file listed in ``<SourceFiles>``;

and builds the FMU: ``sources/`` (every .c/.h and a ``CMakeLists.txt`` that rebuilds the binary from any
folder, :data:`CMAKE_LISTS`), ``binaries/linux64`` (gcc) and, when
``x86_64-w64-mingw32-gcc`` is installed (or required), ``binaries/win64``. Nothing in C names a
parameter's start value or rule: they come from here.
"""

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ..common.errors import FmuBuildError, ParameterError, unit_suffix
from ..core.plant import ROAD_HEIGHT_TOLERANCE
from ..core.road import (MAX_PROFILE_BYTES, MAX_PROFILE_BYTES_SHOWN, MAX_PROFILE_ROWS, MAX_ROAD_DISTANCE, MAX_ROAD_HEIGHT,
                         PROFILE_FIELD_SHOWN)
from ..core.scenario import (MAX_AUGMENTED_DIMENSION, MAX_STEPS, PARAMETERS, REMAINDER_FRACTION, STEP_TOLERANCE,
                             RoadSettings)
from ..core.schema import Choice, Flag, Number, Same, Seed, Text
from ..common.clib import PORTABLE_CFLAGS, STRICT_CFLAGS, announced, cache_dir
from .build import BASE_UNITS
from .interfaces import INTERFACES
from .parameters import TWINS, type_definitions


def _native_dir():
    """The C sources: ``native/`` of a checkout, or the copy installed as ``suspension_preview/native``."""
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "native", package.parent / "native"):
        if (candidate / "src").is_dir() and (candidate / "fmi").is_dir():
            return candidate
    raise FmuBuildError(f"the native C sources (native/src, native/fmi) are not next to {package}")


NATIVE_DIR = _native_dir()
CORE_DIR = NATIVE_DIR / "src"
FRAMEWORK_DIR = NATIVE_DIR / "fmi"
FRAMEWORK_FILES = ("fmu_framework.h", "fmu_models.h", "fmu_framework.c", "fmu_rules.c", "fmu_text.c", "fmu_uri.c")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")

#: The flags every native binary is built with: the strict ones, and only the fmi2 functions exported.
CFLAGS = (*STRICT_CFLAGS, "-fvisibility=hidden")
#: Platform folder -> (compiler, extra flags, library suffix).
PLATFORMS = {
    "linux64": ("gcc", ("-fPIC",), ".so"),
    "win64": ("x86_64-w64-mingw32-gcc", ("-static-libgcc",), ".dll"),
}
PATH_SIZE = 4096  # bytes of a profile path in the road model

MODELS = {"controller": "model_controller.c", "plant": "model_plant.c", "road": "model_road.c"}


def default_dir():
    """Where the native FMUs are built and kept unless a folder is given: ``fmu-native`` in the cache folder
    (:func:`~.build.cache_dir`)."""
    return cache_dir() / "fmu-native"


@dataclass(frozen=True)
class Variable:
    """One variable of a native FMU, in model-description order (value reference = position)."""

    name: str
    kind: str          # Real, Integer, Boolean, String
    causality: str     # parameter, calculatedParameter, input, output
    variability: str   # fixed, continuous, discrete
    start: object      # None: no start value
    unit: str
    description: str
    parameter: object = None  # the schema's Parameter of a parameter
    enumeration: object = None  # the parameters.Enumeration of an Enumeration twin (an Integer in C)

    @property
    def c_name(self):
        return "VR_" + self.name.replace(".", "_").upper()


_KINDS = {float: "Real", int: "Integer", str: "String", bool: "Boolean"}


def variables(fmu):
    """The :class:`Variable` s of the native FMU ``fmu``: its twin's, then the calculated ones."""
    interface = INTERFACES[fmu]
    out = []
    for name, start, unit, description in interface.parameters:
        if name in TWINS:
            out.append(Variable(name, "Integer", "parameter", "fixed", start, unit, description,
                                enumeration=TWINS[name]))
            continue
        p = PARAMETERS[name]
        out.append(Variable(name, _KINDS[p.type], "parameter", "fixed", start, unit, description, p))
    for name, start, unit, description in interface.inputs:
        out.append(Variable(name, "Real", "input", "continuous", float(start), unit, description))
    for name, unit, description in interface.outputs:
        kind, variability = ("Real", "continuous") if unit is not None else ("Integer", "discrete")
        out.append(Variable(name, kind, "output", variability, None, unit, description))
    for name, unit, description in interface.calculated:
        out.append(Variable(name, "Real", "calculatedParameter", "fixed", None, unit, description))
    return out


# --- C tables -------------------------------------------------------------------------------------

def _c_string(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_real(value):
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "-HUGE_VAL"
    return repr(float(value))


def _rule(p):
    """The C initializer of an fmu_rule for Parameter ``p``: its bounds, and its texts with the unit,
    written from the schema's own (fmu_rules.c types none of them)."""
    rule = p.rule
    has_unset = p.optional and p.fmu_none is not None and not isinstance(p.fmu_none, Same)
    unset = (1, _c_real(p.fmu_none)) if has_unset else (0, "0.0")
    unit = _c_string(unit_suffix(p.unit))  # " kg", or "" for a dimensionless value
    if isinstance(rule, Number):
        fields = ("FMU_RULE_NUMBER", '""', int(rule.minimum > -math.inf), _c_real(rule.minimum), int(rule.strict),
                  _c_string(rule.minimum_text(p.unit)), int(rule.maximum < math.inf),
                  _c_real(rule.maximum), _c_string(rule.maximum_text(p.unit)), unit, "NULL", 0, 0)
    elif isinstance(rule, Seed):
        fields = ("FMU_RULE_SEED", _c_string(rule.text), 1, _c_real(rule.minimum), 0, '""', 1,
                  _c_real(rule.maximum), '""', '""', "NULL", 0, 0)
    elif isinstance(rule, Choice):
        fields = ("FMU_RULE_CHOICE", _c_string(rule.text), 0, "0.0", 0, '""', 0, "0.0", '""', '""',
                  f"OPTIONS_{p.key.replace('.', '_').upper()}", len(rule.options), int(rule.fold_case))
    else:
        kind = {Text: "FMU_RULE_TEXT", Flag: "FMU_RULE_FLAG"}[type(rule)]
        fields = (kind, _c_string(rule.text), 0, "0.0", 0, '""', 0, "0.0", '""', '""', "NULL", 0, 0)
    return "{" + ", ".join(str(f) for f in fields + unset) + "}"


def _twin_rule(e):
    """The C initializer of the fmu_rule of Enumeration twin ``e``: a whole number from 1 to its count of
    items, with the text of :attr:`~.parameters.Enumeration.rule_text`."""
    fields = ("FMU_RULE_SEED", _c_string(e.rule_text), 1, "1.0", 0, '""', 1, _c_real(len(e.options)), '""', '""',
              "NULL", 0, 0, 0, "0.0")
    return "{" + ", ".join(str(f) for f in fields) + "}"


#: The end of the message for two forms of a Choice set to different options (parameters.resolved's).
DISAGREE = "disagree: set one of them, or both to the same option"


def _required_message():
    """RoadSettings' own message for a file profile without a path, before its ", got ''"."""
    try:
        RoadSettings(profile="file", path="")
    except ParameterError as exc:
        text = str(exc)
        return text[:text.rindex(", got ")]
    raise FmuBuildError("RoadSettings accepts a file profile without a path: the native check is out of date")


def _checks(fmu, index):
    """The parameter checks of ``fmu``: every rule in the order the Python scenario checks them (each
    table's nested tables before its own fields, as unflatten builds them), then the file profile's
    path and the sample grid. With several bad parameters at once the first one named may differ
    from the Python FMU's; with one, the message is the same."""
    own = [v.name for v in variables(fmu) if v.parameter is not None]
    order = []

    def visit(prefix):
        keys = [k for k in own if k.startswith(prefix) and "." not in k[len(prefix):]]
        tables = []
        for k in own:
            rest = k[len(prefix):]
            if k.startswith(prefix) and "." in rest and prefix + rest.split(".")[0] not in tables:
                tables.append(prefix + rest.split(".")[0])
        for table in tables:
            visit(table + ".")
        order.extend(keys)
    for top in ("vehicle", "road", "controller", "noise", "plant", "simulation"):
        visit(top + ".")
    checks = [f"{{FMU_CHECK_ENUMERATION, {index[v.name]}, {index[v.enumeration.key]}, NULL, {_c_string(DISAGREE)}}}"
              for v in variables(fmu) if v.enumeration is not None]  # applied before the rules, as in Python
    checks += [f"{{FMU_CHECK_RULE, {index[k]}, 0, NULL, NULL}}" for k in order]
    if "road.path" in index:
        checks.append(f"{{FMU_CHECK_REQUIRED, {index['road.path']}, {index['road.profile']}, \"file\", "
                      f"{_c_string(_required_message())}}}")
    checks += [f"{{FMU_CHECK_GRID, {index[k]}, 0, NULL, NULL}}" for k in order if PARAMETERS[k].on_grid]
    return checks


def config_header(fmu):
    """The text of ``fmu_config.h`` for ``fmu``: value references and shared limits."""
    lines = [f"/* Generated by suspension_preview/fmi/native.py for the {fmu} FMU: do not edit. */",
             "#ifndef FMU_CONFIG_H", "#define FMU_CONFIG_H", "", "enum fmu_value_reference {"]
    lines += [f"    {v.c_name} = {i}," for i, v in enumerate(variables(fmu))]
    lines += ["    FMU_VARIABLE_COUNT", "};", "", "/* Which variables this FMU has, for the preprocessor. */"]
    lines += [f"#define FMU_HAS_{v.c_name} 1" for v in variables(fmu)]
    lines += ["",
              f"#define FMU_MAX_AUGMENTED_DIMENSION {MAX_AUGMENTED_DIMENSION}",
              f"#define FMU_MAX_ROAD_HEIGHT {_c_real(MAX_ROAD_HEIGHT)}",
              f"#define FMU_MAX_ROAD_HEIGHT_TEXT \"{MAX_ROAD_HEIGHT:g}\"",
              f"#define FMU_MAX_ROAD_DISTANCE {_c_real(MAX_ROAD_DISTANCE)}",
              f"#define FMU_MAX_ROAD_DISTANCE_TEXT \"{MAX_ROAD_DISTANCE:g}\"",
              f"#define FMU_MAX_PROFILE_BYTES {MAX_PROFILE_BYTES}",
              f"#define FMU_MAX_PROFILE_BYTES_TEXT {_c_string(MAX_PROFILE_BYTES_SHOWN)}",
              f"#define FMU_MAX_PROFILE_ROWS {MAX_PROFILE_ROWS}",
              f"#define FMU_MAX_PROFILE_ROWS_TEXT \"{MAX_PROFILE_ROWS}\"",
              f"#define FMU_PROFILE_FIELD_SHOWN {PROFILE_FIELD_SHOWN}",
              f"#define FMU_ROAD_HEIGHT_TOLERANCE {_c_real(ROAD_HEIGHT_TOLERANCE)}",
              f"#define FMU_PATH_SIZE {PATH_SIZE}",
              f"#define FMU_MAX_STEPS {MAX_STEPS}L",
              f"#define FMU_STEP_TOLERANCE {_c_real(STEP_TOLERANCE)}",
              f"#define FMU_REMAINDER_FRACTION {_c_real(REMAINDER_FRACTION)}", "", "#endif", ""]
    return "\n".join(lines)


_C_TYPES = {"Real": "FMU_REAL", "Integer": "FMU_INTEGER", "Boolean": "FMU_BOOLEAN", "String": "FMU_STRING"}
_C_CAUSALITIES = {"parameter": "FMU_PARAMETER", "calculatedParameter": "FMU_CALCULATED_PARAMETER",
                  "input": "FMU_INPUT", "output": "FMU_OUTPUT"}


def variables_source(fmu, guid):
    """The text of ``fmu_variables.c`` for ``fmu``: the variable table, the checks and fmu_this."""
    vs = variables(fmu)
    index = {v.name: i for i, v in enumerate(vs)}
    lines = [f"/* Generated by suspension_preview/fmi/native.py for the {fmu} FMU: do not edit. */",
             "#include <math.h>", "#include <stddef.h>", "", '#include "fmu_config.h"', '#include "fmu_framework.h"',
             ""]
    for v in vs:
        if v.parameter is not None and isinstance(v.parameter.rule, Choice):
            options = ", ".join(_c_string(o) for o in v.parameter.rule.options)
            lines.append(f"static const char *const OPTIONS_{v.name.replace('.', '_').upper()}[] = {{{options}}};")
    rules = [v for v in vs if v.parameter is not None or v.enumeration is not None]
    lines.append("")
    lines.append("static const fmu_rule RULES[] = {")
    lines += [f"    {_rule(v.parameter) if v.parameter is not None else _twin_rule(v.enumeration)}, /* {v.name} */"
              for v in rules]
    lines += ["};", "", "static const fmu_variable VARIABLES[FMU_VARIABLE_COUNT] = {"]
    rule_index = {v.name: i for i, v in enumerate(rules)}
    for v in vs:
        real = _c_real(v.start) if v.kind == "Real" and v.start is not None else "0.0"
        integer = int(v.start) if v.kind in ("Integer", "Boolean") and v.start is not None else 0
        string = _c_string(v.start) if v.kind == "String" else "NULL"
        rule = f"&RULES[{rule_index[v.name]}]" if v.name in rule_index else "NULL"
        lines.append(f"    {{{_c_string(v.name)}, {_C_TYPES[v.kind]}, {_C_CAUSALITIES[v.causality]}, {real}, "
                     f"{integer}, {string}, {rule}}},")
    lines += ["};", "", "static const fmu_check CHECKS[] = {"]
    lines += [f"    {c}," for c in _checks(fmu, index)]
    lines += ["};", "", f"extern const fmu_model fmu_{fmu}_model;", "",
              "const fmu_description fmu_this = {",
              f"    {_c_string(INTERFACES[fmu].model_name)}, {_c_string(guid)}, {_c_string(fmu)},",
              "    VARIABLES, FMU_VARIABLE_COUNT, CHECKS, sizeof CHECKS / sizeof CHECKS[0],",
              f"    {index['controller.sample_time']}, FMU_MAX_STEPS, FMU_STEP_TOLERANCE, FMU_REMAINDER_FRACTION,",
              f"    &fmu_{fmu}_model,", "};", ""]
    return "\n".join(lines)


# --- the model description -------------------------------------------------------------------------

def _start_text(v):
    if v.kind == "Real":
        return repr(float(v.start))
    if v.kind == "Boolean":
        return "true" if v.start else "false"
    return str(v.start)


def source_files(fmu):
    """The file names in ``sources/`` of the native FMU ``fmu`` (the .c files first, as listed, then the .h
    files and ``CMakeLists.txt``)."""
    core = sorted(p.name for p in CORE_DIR.glob("*.[ch]"))
    names = core + list(FRAMEWORK_FILES) + [MODELS[fmu], "fmu_variables.c", "fmu_config.h"] + list(FMI_HEADERS)
    return (sorted(n for n in names if n.endswith(".c")) + sorted(n for n in names if n.endswith(".h"))
            + ["CMakeLists.txt"])


#: ``sources/CMakeLists.txt`` of a native FMU; {model} is its model identifier.
CMAKE_LISTS = """\
# Builds binaries/<platform>/{model}.so|.dll|.dylib of this FMU from the C99 files beside this file,
# from any folder, with the options of the shipped binaries (C99, {portable}: the same rounding)
# and libm linked (a host that has not loaded libm can load the binary):
#
#   unzip {model}.fmu -d {model}
#   cmake -S {model}/sources -B build -DCMAKE_BUILD_TYPE=Release
#   cmake --build build --config Release
#   cmake --install build --config Release --prefix {model}    # into {model}/binaries/<platform>/
#
# For another target pass its toolchain (-DCMAKE_TOOLCHAIN_FILE=...) and, when the platform folder
# is not <os><bits> (linux64, win64, darwin64, linux32, win32), -DFMI_PLATFORM=<folder>.
cmake_minimum_required(VERSION 3.13)
project({model} LANGUAGES C)

if(WIN32)
  set(_fmi_os win)
elseif(APPLE)
  set(_fmi_os darwin)
else()
  set(_fmi_os linux)
endif()
if(CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(_fmi_bits 64)
else()
  set(_fmi_bits 32)
endif()
set(FMI_PLATFORM "${{_fmi_os}}${{_fmi_bits}}" CACHE STRING "the folder under binaries/")

file(GLOB _fmu_sources "${{CMAKE_CURRENT_SOURCE_DIR}}/*.c")
add_library({model} SHARED ${{_fmu_sources}})
set_target_properties({model} PROPERTIES PREFIX "" C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      C_VISIBILITY_PRESET hidden)
target_include_directories({model} PRIVATE "${{CMAKE_CURRENT_SOURCE_DIR}}")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options({model} PRIVATE {portable})
endif()
if(UNIX)
  target_link_libraries({model} PRIVATE m)  # log2, exp, sqrt, ...: the binary names libm itself
endif()
install(TARGETS {model} LIBRARY DESTINATION "binaries/${{FMI_PLATFORM}}"
        RUNTIME DESTINATION "binaries/${{FMI_PLATFORM}}")
"""


def model_description(fmu, guid):
    """The ``modelDescription.xml`` (bytes) of the native FMU ``fmu``."""
    interface = INTERFACES[fmu]
    vs = variables(fmu)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": interface.model_name, "guid": guid,
        "description": interface.description, "author": "suspension-preview",
        "generationTool": "suspension-preview native", "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": interface.model_name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "false", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files(fmu):
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in vs if v.kind == "Real"}):
        if unit not in BASE_UNITS:
            raise FmuBuildError(f"{interface.model_name}: unit {unit!r} has no SI base units in BASE_UNITS")
        element = ET.SubElement(units, "Unit", name=unit)
        ET.SubElement(element, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[unit].items()})
    twins = [v.enumeration for v in vs if v.enumeration is not None]
    if twins:
        root.append(type_definitions(twins))
    categories = ET.SubElement(root, "LogCategories")
    for name, text in (("logStatusWarning", "warnings (a first dropout, a resource location that is not a file)"),
                       ("logStatusDiscard", "a step that could not be completed"),
                       ("logStatusError", "errors: always logged, debug logging or not"),
                       ("logStatusFatal", "never used"), ("logAll", "everything")):
        ET.SubElement(categories, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="10.0",
                  stepSize=repr(float(PARAMETERS["controller.sample_time"].fmu_start())))
    model_variables = ET.SubElement(root, "ModelVariables")
    for i, v in enumerate(vs):
        attributes = {"name": v.name, "valueReference": str(i), "causality": v.causality,
                      "variability": v.variability, "description": v.description}
        if v.causality == "calculatedParameter":
            attributes["initial"] = "calculated"
        sv = ET.SubElement(model_variables, "ScalarVariable", attributes)
        typed = {}
        if v.start is not None:
            typed["start"] = _start_text(v)
        if v.kind == "Real":
            typed["unit"] = v.unit
        if v.enumeration is not None:
            typed.update(v.enumeration.bounds)
        ET.SubElement(sv, v.kind, typed)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    index = {v.name: i + 1 for i, v in enumerate(vs)}
    for name, _, _ in interface.outputs:
        deps = " ".join(str(index[d]) for d in sorted(interface.dependencies[name], key=index.get))
        ET.SubElement(outputs, "Unknown", index=str(index[name]), dependencies=deps)
    for v in vs:
        if v.causality in ("output", "calculatedParameter"):
            ET.SubElement(initial, "Unknown", index=str(index[v.name]))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def cmake_lists(model):
    """``sources/CMakeLists.txt`` of the FMU ``model``: :data:`CMAKE_LISTS` with the portable flags
    (:data:`PORTABLE_CFLAGS`; C99 is CMake's C_STANDARD)."""
    portable = " ".join(flag for flag in PORTABLE_CFLAGS if not flag.startswith("-std="))
    return CMAKE_LISTS.format(model=model, portable=portable)


# --- building ---------------------------------------------------------------------------------------

def sources_digest():
    """SHA-256 over the C sources and the tables they are generated from: a change means rebuild."""
    digest = hashlib.sha256()
    for path in sorted(CORE_DIR.glob("*.[ch]")) + sorted(FRAMEWORK_DIR.rglob("*.[ch]")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    for fmu in MODELS:
        digest.update(config_header(fmu).encode())
        digest.update(variables_source(fmu, "").encode())
    digest.update(cmake_lists("{model}").encode())
    digest.update(" ".join(CFLAGS).encode())
    return digest.hexdigest()


def guid_of(fmu, digest):
    """A GUID that changes whenever the FMU's sources or tables do."""
    return "{" + str(uuid.UUID(hashlib.sha256(f"{fmu}:{digest}".encode()).hexdigest()[:32])) + "}"


def write_sources(fmu, folder, guid):
    """Write every .c/.h of the native FMU ``fmu`` into ``folder`` (its ``sources/``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for path in CORE_DIR.glob("*.[ch]"):
        shutil.copy2(path, folder / path.name)
    for name in FRAMEWORK_FILES + (MODELS[fmu],):
        shutil.copy2(FRAMEWORK_DIR / name, folder / name)
    for name in FMI_HEADERS:
        shutil.copy2(FRAMEWORK_DIR / "fmi2" / name, folder / name)
    (folder / "fmu_config.h").write_text(config_header(fmu))
    (folder / "CMakeLists.txt").write_text(cmake_lists(INTERFACES[fmu].model_name))
    (folder / "fmu_variables.c").write_text(variables_source(fmu, guid))


def compiler_available(platform):
    """Whether the compiler of ``platform`` ("linux64", "win64") is on PATH."""
    return shutil.which(PLATFORMS[platform][0]) is not None


def compile_binary(sources, platform, out_path):
    """Compile the .c files in ``sources`` into the shared library ``out_path`` for ``platform``."""
    compiler, extra, _ = PLATFORMS[platform]
    files = sorted(str(p) for p in Path(sources).glob("*.c"))
    cmd = [compiler, *CFLAGS, *extra, "-shared", "-I", str(sources), *files, "-o", str(out_path), "-lm"]
    try:
        result = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise FmuBuildError(f"cannot run {compiler} for {platform}: {exc}") from None
    if result.returncode != 0:
        raise FmuBuildError(f"compiling for {platform} failed:\n{' '.join(cmd)}\n{result.stderr}")


def build_native(fmu, out_dir, platforms=None):
    """Build the native FMU ``fmu`` into ``out_dir``; return its path.

    ``platforms``: the binaries to build (default: linux64, and win64 when its compiler is
    installed). The FMU holds ``modelDescription.xml``, ``sources/``, ``binaries/<platform>/``
    and an empty ``resources/``.
    """
    if platforms is None:
        platforms = [p for p in PLATFORMS if p == "linux64" or compiler_available(p)]
    digest = sources_digest()
    guid = guid_of(fmu, digest)
    identifier = INTERFACES[fmu].model_name
    out = Path(out_dir) / f"{identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix="suspension_preview_native_") as tmp:
        tmp = Path(tmp)
        write_sources(fmu, tmp / "sources", guid)
        for platform in platforms:
            folder = tmp / "binaries" / platform
            folder.mkdir(parents=True)
            compile_binary(tmp / "sources", platform, folder / (identifier + PLATFORMS[platform][2]))
        (tmp / "modelDescription.xml").write_bytes(model_description(fmu, guid))
        part = out.with_suffix(".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(tmp / "modelDescription.xml", "modelDescription.xml")
            z.writestr("resources/", b"")
            for path in sorted(tmp.rglob("*")):
                relative = path.relative_to(tmp).as_posix()
                if path.is_file() and relative != "modelDescription.xml":
                    z.write(path, relative)
        os.replace(part, out)
    return out


def build_all_native(out_dir=None, platforms=None):
    """Build and validate (fmpy) the three native FMUs into ``out_dir`` (default :func:`default_dir`); returns
    name -> path."""
    from fmpy.validation import validate_fmu

    out_dir = default_dir() if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    with ThreadPoolExecutor(max_workers=min(3, os.cpu_count() or 1)) as pool:  # each build waits on its compiler
        built = dict(zip(MODELS, pool.map(lambda fmu: build_native(fmu, out_dir, platforms), MODELS)))
    for fmu, path in built.items():
        problems = [str(p) for p in validate_fmu(str(path))]
        if problems:
            raise FmuBuildError(f"{path.name} fails validation: " + "; ".join(problems))
        paths[fmu] = path
    (out_dir / "sources.sha256").write_text(sources_digest() + "\n")
    return paths


def native_paths(out_dir=None):
    """FMU name -> path of its native .fmu in ``out_dir`` (default :func:`default_dir`)."""
    out_dir = default_dir() if out_dir is None else out_dir
    return {fmu: Path(out_dir) / f"{INTERFACES[fmu].model_name}.fmu" for fmu in MODELS}


def ensure_native_built(out_dir=None, progress=False):
    """Build the native FMUs into ``out_dir`` (default :func:`default_dir`) unless they are there and their
    sources have not changed; ``progress`` says so on stderr when it builds (about 20 s, each platform's
    compiler on three files)."""
    out_dir = default_dir() if out_dir is None else Path(out_dir)
    paths = native_paths(out_dir)
    stamp = out_dir / "sources.sha256"
    if all(p.is_file() for p in paths.values()) and stamp.is_file() and stamp.read_text().strip() == sources_digest():
        return paths
    with announced("the native FMUs", out_dir, "about 20 s", progress):
        return build_all_native(out_dir)
