"""Every parameter a native FMU is given is read by it: for each native FMU and each of its parameters (the
schema's ``Parameter.fmus``, and the Enumeration twins of ``fmi/parameters.py``), another valid value changes
what the FMU shows (its outputs over a run, its calculated parameters). A parameter that matters only in some
mode is listed in :data:`ONLY_IN_MODE` with that mode, and is tested in it instead.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from helpers import initialized
from suspension_preview.common.errors import ParameterError
from suspension_preview.core.schema import Choice, Flag, Number, Seed, Text
from suspension_preview.fmi import native, native_tables

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_PROFILE = ROOT / "scenarios" / "profiles" / "sample_profile.csv"
STEPS = 150   # of one sample (0.01 s at the start values): past the default bump (1 s of flat road, 5 m at 20 m/s)

#: Parameters that matter only in some mode: (FMU, parameter) -> the values that put the FMU in that mode, set
#: in both runs ("{other}": a second profile file). Each is tested in its mode instead of at the defaults.
ONLY_IN_MODE = {
    ("road", "road.bump_height"): {"road.profile": "bump"},   # the default random road has no bump
    ("road", "road.bump_length"): {"road.profile": "bump"},
    ("road", "road.bump_start"): {"road.profile": "bump"},
    ("road", "road.path"): {"road.profile": "file", "road.path": str(SAMPLE_PROFILE)},  # only a file is read
    ("controller", "controller.lookahead"): {"controller.preview": 0.0},  # no look-ahead sensor: no preview
}

#: The other value of a parameter whose rule-derived one (:func:`other_value`) does not show in a short run:
#: a reading beyond its range is a dropout, and the controller's inputs here are standard normal.
OTHER_VALUES = {
    "controller.measurement_range.suspension_travel": 0.5,
    "controller.measurement_range.body_acceleration": 0.5,
    "controller.measurement_range.preview": 0.5,
    "road.path": "{other}",
}


def other_value(variable, values):
    """Another value of ``variable`` that its rule accepts, in the mode ``values``."""
    if variable.name in OTHER_VALUES:
        return OTHER_VALUES[variable.name]
    if variable.enumeration is not None:
        return variable.start % len(variable.enumeration.options) + 1
    p = variable.parameter
    rule, start = p.rule, values.get(variable.name, variable.start)
    if isinstance(rule, Flag):
        return not start
    if isinstance(rule, Choice):
        options = rule.options
        return options[(options.index(start) + 1) % len(options)]
    if isinstance(rule, Seed):
        return start + 1
    if isinstance(rule, Text):
        raise AssertionError(f"{variable.name}: a Text parameter needs its value in OTHER_VALUES")
    assert isinstance(rule, Number), variable.name
    if variable.name == "controller.sample_time":
        return start / 2  # every delay and preview stays on the grid
    if p.on_grid:
        return start + values.get("controller.sample_time", 0.01)
    for candidate in (start * 1.5, start * 0.5, rule.minimum * 10, 1.0):
        if candidate != start and math.isfinite(candidate):
            try:
                p.rule.check(variable.name, candidate)
            except ParameterError:
                continue
            return candidate
    raise AssertionError(f"{variable.name}: no other value within its rule")


def shown(path, values, steps=STEPS):
    """The outputs (Real and Integer) and calculated parameters of the FMU at ``path`` at each of ``steps``
    steps of one sample, with inputs drawn from a seeded generator (the road height the sum of its rate)."""
    h = values.get("controller.sample_time", 0.01)
    inst = initialized(path, values, logging_on=False)
    md = inst.md.modelVariables
    reals = [inst.vr(v.name) for v in md if v.causality in ("output", "calculatedParameter") and v.type == "Real"]
    integers = [inst.vr(v.name) for v in md if v.causality == "output" and v.type == "Integer"]
    inputs = [v.name for v in md if v.causality == "input"]
    rng = np.random.default_rng(20261220)
    height, rows = 0.0, []
    for k in range(steps):
        draws = {name: float(rng.standard_normal()) for name in inputs}
        if "road_rate" in draws:
            draws["road_rate"] *= 0.1
            draws["road_height"] = height
            height += h * draws["road_rate"]
        if draws:
            inst.set(draws)
        rows.append([*inst.slave.getReal(reals), *inst.slave.getInteger(integers)])
        inst.slave.doStep(k * h, h)
    inst.free()
    return np.array(rows, dtype=float)


def cases():
    for fmu in native.MODELS:
        for v in native_tables.variables(fmu):
            if v.causality == "parameter":
                yield pytest.param(fmu, v.name, id=f"{fmu}-{v.name}")


@pytest.fixture(scope="module")
def other_profile(tmp_path_factory):
    """The sample profile with every height doubled."""
    lines = SAMPLE_PROFILE.read_text().splitlines()
    out = []
    for line in lines:
        parts = line.split(",")
        if len(parts) == 2 and not line.startswith("#") and parts[0][:1].isdigit():
            line = f"{parts[0]},{2 * float(parts[1])!r}"
        out.append(line)
    path = tmp_path_factory.mktemp("profile") / "doubled.csv"
    path.write_text("\n".join(out) + "\n")
    return path


@pytest.mark.parametrize("fmu, name", list(cases()))
def test_changing_a_parameter_changes_what_the_fmu_shows(native_dir, other_profile, fmu, name):
    path = native.native_paths(native_dir)[fmu]
    variable = next(v for v in native_tables.variables(fmu) if v.name == name)
    mode = dict(ONLY_IN_MODE.get((fmu, name), {}))
    other = other_value(variable, mode)
    if other == "{other}":
        other = str(other_profile)
    base = shown(path, mode)
    changed = shown(path, {**mode, name: other})
    assert not np.array_equal(base, changed, equal_nan=True), (
        f"the native {fmu} FMU shows the same with {name} = {other!r} as with {mode.get(name, variable.start)!r}"
        f" (mode {mode})")


def test_the_lists_name_parameters_of_their_fmus():
    names = {fmu: {v.name for v in native_tables.variables(fmu) if v.causality == "parameter"} for fmu in native.MODELS}
    assert [key for key in ONLY_IN_MODE if key[1] not in names[key[0]]] == []
    every = set().union(*names.values())
    assert [name for name in OTHER_VALUES if name not in every] == []
