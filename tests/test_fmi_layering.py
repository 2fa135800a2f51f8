"""FMI code (fmpy, pythonfmu, which FMU has which parameter) only in ``fmi/``; the layers as a whole are
``tests/test_layers.py``'s."""

import ast
import dataclasses
from pathlib import Path

import suspension_preview
from suspension_preview.core import schema, scenario
from suspension_preview.fmi import parameters

PACKAGE = Path(suspension_preview.__file__).parent
FMI = PACKAGE / "fmi"
FMI_LIBRARIES = {"fmpy", "pythonfmu"}


def imported_modules(path):
    """Top-level names of every module ``path`` imports, at module level or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def outside_fmi():
    return sorted(p for p in PACKAGE.rglob("*.py") if FMI not in p.parents and "__pycache__" not in p.parts)


def test_only_fmi_imports_the_fmi_libraries():
    offenders = {str(p.relative_to(PACKAGE)): sorted(imported_modules(p) & FMI_LIBRARIES) for p in outside_fmi()}
    assert {k: v for k, v in offenders.items() if v} == {}
    assert len(offenders) > 20  # the walk found the core modules


def test_which_fmu_has_which_parameter_lives_in_fmi():
    """The schema keeps the physics and the rules; the FMU mapping is :mod:`.fmi.parameters`' table."""
    assert "fmus" not in {f.name for f in dataclasses.fields(schema.Parameter)}
    assert not {"fmu_parameters", "fmu_start_values", "scenario_of_fmu"} & set(vars(scenario))
    assert set(parameters.FMUS_OF) <= set(scenario.PARAMETERS)
    assert {fmu for fmus in parameters.FMUS_OF.values() for fmu in fmus} == set(parameters.FMU_NAMES)
