"""The text of a native FMU's generated files, from the interface table and the parameter schema.

Each native FMU has the variables of its pythonfmu twin (:data:`~.interfaces.INTERFACES`: names,
causalities, types, units, descriptions, start values, output dependencies, the controller's
calculated parameter ``performance_index``). From the interface table and the parameter schema this
module writes, per FMU:

* ``fmu_config.h`` (:func:`config_header`): the value references as C names
  (``VR_VEHICLE_SPRUNG_MASS``) and the limits the models share with the Python core;
* ``fmu_variables.c`` (:func:`variables_source`): the variable table (types, start values, rules with
  their texts) and the order of the parameter checks, as the Python scenario applies them;
* ``modelDescription.xml`` (:func:`model_description`), with every C file listed in ``<SourceFiles>``;
* ``sources/CMakeLists.txt`` (:func:`cmake_lists`, :data:`CMAKE_LISTS`).

Nothing in C names a parameter's start value or rule: they come from here. :mod:`.native` copies the
C sources beside these files and builds the binaries.
"""

import math
from dataclasses import dataclass
from xml.etree import ElementTree as ET

from ..common.clib import PORTABLE_CFLAGS
from ..common.errors import FmuBuildError, ParameterError, unit_suffix
from ..core.plant import ROAD_HEIGHT_TOLERANCE
from ..core.road import MAX_ROAD_DISTANCE, MAX_ROAD_HEIGHT
from ..core.road_profile import MAX_PROFILE_BYTES, MAX_PROFILE_BYTES_SHOWN, MAX_PROFILE_ROWS, PROFILE_FIELD_SHOWN
from ..core.scenario import (MAX_AUGMENTED_DIMENSION, MAX_STEPS, PARAMETERS, REMAINDER_FRACTION, STEP_TOLERANCE,
                             RoadSettings)
from ..core.schema import Choice, Flag, Number, Same, Seed, Text
from .build import BASE_UNITS
from .interfaces import INTERFACES
from .parameters import TWINS, type_definitions

PATH_SIZE = 4096  # bytes of a profile path in the road model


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
    lines = [f"/* Generated by suspension_preview/fmi/native_tables.py for the {fmu} FMU: do not edit. */",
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
    lines = [f"/* Generated by suspension_preview/fmi/native_tables.py for the {fmu} FMU: do not edit. */",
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


def model_description(fmu, guid, sources):
    """The ``modelDescription.xml`` (bytes) of the native FMU ``fmu``; ``sources``: the file names in its
    ``sources/`` (:func:`~.native.source_files`), whose .c files ``<SourceFiles>`` lists."""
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
    for name in sources:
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
    _model_structure(root, interface, vs)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _model_structure(root, interface, vs):
    """Append the ``<ModelStructure>`` of the variables ``vs``: each output with the variables it depends on
    (``interface.dependencies``), then the outputs and calculated parameters as initial unknowns."""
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


def cmake_lists(model):
    """``sources/CMakeLists.txt`` of the FMU ``model``: :data:`CMAKE_LISTS` with the portable flags
    (:data:`PORTABLE_CFLAGS`; C99 is CMake's C_STANDARD)."""
    portable = " ".join(flag for flag in PORTABLE_CFLAGS if not flag.startswith("-std="))
    return CMAKE_LISTS.format(model=model, portable=portable)

