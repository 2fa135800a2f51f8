"""The package's layers: FMI code (fmpy, pythonfmu, which FMU has which parameter) only in ``fmi/``, and
no module of ``fmi/`` reaching for another module's private names."""

import ast
import dataclasses
from pathlib import Path

import pytest

import suspension_preview
from suspension_preview import schema, scenario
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


def private_names_imported(path):
    """``(line, name)`` of each private name (``_x``, not a dunder) ``path`` takes from another module:
    ``from .m import _x``, or ``m._x`` where ``m`` is a name it imports from the package
    (``from . import archive``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    found.append((node.lineno, a.name))
                modules.add(a.asname or a.name)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            found.append((node.lineno, f"{node.value.id}.{node.attr}"))
    return found


def outside_fmi():
    return sorted(p for p in PACKAGE.rglob("*.py") if FMI not in p.parents and "__pycache__" not in p.parts)


def test_only_fmi_imports_the_fmi_libraries():
    offenders = {str(p.relative_to(PACKAGE)): sorted(imported_modules(p) & FMI_LIBRARIES) for p in outside_fmi()}
    assert {k: v for k, v in offenders.items() if v} == {}
    assert len(offenders) > 20  # the walk found the core modules


def test_fmi_modules_take_no_private_names_of_other_modules():
    paths = sorted(p for p in FMI.rglob("*.py") if "__pycache__" not in p.parts)
    found = {str(p.relative_to(PACKAGE)): private_names_imported(p) for p in paths}
    assert {k: v for k, v in found.items() if v} == {}
    assert "fmi/ssp/read.py" in found and "fmi/plan.py" in found


@pytest.mark.parametrize("source, expected", [
    ("from .master import _load\n", [(1, "_load")]),
    ("from . import master\nmaster._function(1)\n", [(2, "master._function")]),
    ("from .master import load\nx._y = 1\n", []),  # x is not a module it imports
])
def test_the_private_name_check_finds_them(tmp_path, source, expected):
    path = tmp_path / "m.py"
    path.write_text(source)
    assert private_names_imported(path) == expected


def test_which_fmu_has_which_parameter_lives_in_fmi():
    """The schema keeps the physics and the rules; the FMU mapping is :mod:`.fmi.parameters`' table."""
    assert "fmus" not in {f.name for f in dataclasses.fields(schema.Parameter)}
    assert not {"fmu_parameters", "fmu_start_values", "scenario_of_fmu"} & set(vars(scenario))
    assert set(parameters.FMUS_OF) <= set(scenario.PARAMETERS)
    assert {fmu for fmus in parameters.FMUS_OF.values() for fmu in fmus} == set(parameters.FMU_NAMES)
