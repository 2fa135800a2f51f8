"""The one parameter schema: keys, round trips, the FMUs' tables, and a parameter added in two edits."""

import json
import math
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from suspension_preview.common.errors import ParameterError, ScenarioError
from suspension_preview.fmi.build import BASE_UNITS, fmu_paths, package_dir, source_dir
from suspension_preview.fmi.parameters import (FMU_NAMES, FMUS_OF, fmu_parameters, fmu_start_values, parameter_table,
                                               scenario_of_fmu)
from suspension_preview.core.scenario import (PARAMETERS, Scenario, flatten, load_scenario, paper_bump, scenario_from_dict,
                                         unflatten)

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

EVERY_OPTIONAL_SET = {"road.roughness": 1.0e-4, "plant.delay": 0.2, "controller.delay": 0.1,
                      "vehicle.suspension_damping": 0.0, "noise.seed": 9, "road.profile": "bump",
                      "controller.weights.control_force": 2.0e-3, "simulation.duration": 3.0}


def _scenarios():
    yield "default", Scenario()
    yield "paper_bump", paper_bump()
    yield "optional_set", Scenario().replace(EVERY_OPTIONAL_SET)
    for path in sorted(SCENARIOS.glob("*.toml")):
        yield path.stem, load_scenario(path)


@pytest.mark.parametrize("name, scenario", list(_scenarios()), ids=lambda v: v if isinstance(v, str) else "")
def test_scenario_keys_scenario(name, scenario):
    keys = flatten(scenario)
    assert set(keys) == set(PARAMETERS)
    assert unflatten(keys, name=scenario.name) == scenario


@pytest.mark.parametrize("name, scenario", list(_scenarios()), ids=lambda v: v if isinstance(v, str) else "")
@pytest.mark.parametrize("fmu", FMU_NAMES)
def test_scenario_fmu_start_values_scenario(name, scenario, fmu):
    """What an FMU is given describes the same FMU again, and each key keeps its meaning."""
    values = fmu_start_values(scenario, fmu)
    assert set(values) == {p.key for p in fmu_parameters(fmu)}
    again = scenario_of_fmu(values, fmu, "test")
    assert fmu_start_values(again, fmu) == values
    keys, back = flatten(scenario), flatten(again)
    for key in values:
        if key == "plant.delay":
            assert back[key] == scenario.true_delay
        else:
            assert back[key] == keys[key], key


def test_optional_parameters_in_an_fmu():
    """road.roughness unset is 0 in an FMU (the class value), plant.delay unset is the design's delay."""
    assert fmu_start_values(Scenario(), "road")["road.roughness"] == 0.0
    assert scenario_of_fmu({"road.roughness": 0.0}, "controller", "c").road.roughness is None
    assert scenario_of_fmu({"road.roughness": 1e-4}, "controller", "c").road.roughness_value == 1e-4
    assert fmu_start_values(Scenario().replace({"controller.delay": 0.3}), "plant")["plant.delay"] == 0.3
    assert fmu_start_values(Scenario().replace({"plant.delay": 0.2}), "plant")["plant.delay"] == 0.2


def test_an_fmu_is_not_judged_by_values_it_cannot_set():
    """A road FMU at Ts = 3 ms: the design delay it lacks (0.05 s) is not on its grid, and need not be."""
    sc = scenario_of_fmu({"controller.sample_time": 0.003, "controller.preview": 0.3}, "road", "road r")
    assert sc.controller.preview_steps == 100


def test_every_parameter_is_declared_completely():
    for p in PARAMETERS.values():
        assert p.description and p.rule.text, p.key
        assert (p.unit is not None) == (p.type is float), p.key
        assert p.unit is None or p.unit in BASE_UNITS, p.key
        if p.default is not None:
            assert p.rule.check(p.key, p.default) == p.default, p.key
        assert p.default is not None or p.optional, p.key
        assert set(FMUS_OF.get(p.key, ())) <= set(FMU_NAMES), p.key


def test_every_key_is_read_from_toml():
    """Each key of the schema, given in a TOML-shaped table with a valid value, lands on that key."""
    for p in PARAMETERS.values():
        value = {"road.roughness": 1e-4, "plant.delay": 0.1}.get(p.key, p.default)
        data = {}
        *tables, name = p.key.split(".")
        node = data
        for t in tables:
            node = node.setdefault(t, {})
        node[name] = value
        assert flatten(scenario_from_dict(data))[p.key] == value, p.key


@pytest.mark.parametrize("values, message", [
    ({"vehicle.mass": 1.0}, r"^unknown parameter 'vehicle\.mass'$"),
    ({"road.seed": -1}, r"^road\.seed must be a whole number from 0 to 2147483647, got -1$"),
    ({"road.profile": "ramp"}, r"^road\.profile must be one of random, bump, file, got 'ramp'$"),
    ({"controller.weights.control_force": 0.0}, r"^controller\.weights\.control_force must be >= 1e-12 1/N2, got 0 1/N2$"),
    ({"simulation.duration": 0.0}, r"^simulation\.duration must be > 0 s, got 0 s$"),
])
def test_unflatten_applies_the_rules(values, message):
    with pytest.raises(ParameterError, match=message):
        unflatten(values)


def test_fmu_errors_name_the_fmu():
    with pytest.raises(ScenarioError, match=r"^plant p1: plant\.delay must be >= 0 s, got -0\.1 s$"):
        scenario_of_fmu({"plant.delay": -0.1}, "plant", "plant p1")


@pytest.mark.parametrize("fmu", FMU_NAMES)
def test_model_descriptions_carry_the_schema(fmu_dir, fmu):
    """Each built FMU lists exactly its schema parameters, with their start values and units."""
    root = ET.fromstring(zipfile.ZipFile(fmu_paths(fmu_dir)[fmu]).read("modelDescription.xml"))
    params = {sv.get("name"): sv for sv in root.iter("ScalarVariable") if sv.get("causality") == "parameter"}
    assert list(params) == [name for name, *_ in parameter_table(fmu)]
    for name, start, unit, description in parameter_table(fmu):
        typed = next(iter(params[name]))
        assert typed.get("unit") == unit
        got = typed.get("start")
        if isinstance(start, float):
            assert float(got) == start and not math.isnan(float(got)), name
        elif isinstance(start, bool):
            assert got == str(start).lower(), name  # xs:boolean
        else:
            assert got == str(start), name
        assert params[name].get("description") == description


def test_a_parameter_added_to_the_schema_and_the_fmu_table(tmp_path):
    """Two edits (a field in a settings class, its line in ``fmi.parameters.FMUS_OF``) reach TOML validation,
    the keys and the FMU model description."""
    shutil.copytree(package_dir(), tmp_path / "suspension_preview",
                    ignore=shutil.ignore_patterns("__pycache__", "fmu_src"))
    shutil.copytree(source_dir(), tmp_path / "fmu_src", ignore=shutil.ignore_patterns("__pycache__"))
    scenario_py = tmp_path / "suspension_preview" / "core" / "scenario.py"
    anchor = '    TABLE = "noise"\n'
    text = scenario_py.read_text()
    assert text.count(anchor) == 1
    scenario_py.write_text(text.replace(anchor, anchor + '\n    spare_gain: float = parameter(1.5, "1", "A throwaway '
                                        'parameter", Number(0.0, True))\n'))
    parameters_py = tmp_path / "suspension_preview" / "fmi" / "parameters.py"
    anchor = '    "noise.seed": ("plant", "road"),\n'
    text = parameters_py.read_text()
    assert text.count(anchor) == 1
    parameters_py.write_text(text.replace(anchor, anchor + '    "noise.spare_gain": ("controller",),\n'))
    code = textwrap.dedent("""
        import json, sys, zipfile
        from xml.etree import ElementTree as ET
        from suspension_preview.common.errors import ScenarioError
        from suspension_preview.core.scenario import Scenario, flatten, scenario_from_dict
        from suspension_preview.fmi.build import build_all
        out = {"keys": flatten(Scenario()).get("noise.spare_gain")}
        out["toml"] = flatten(scenario_from_dict({"noise": {"spare_gain": 2.5}}))["noise.spare_gain"]
        for bad in (-1, "x"):
            try:
                scenario_from_dict({"noise": {"spare_gain": bad}}, source="s.toml")
                out[repr(bad)] = "accepted"
            except ScenarioError as exc:
                out[repr(bad)] = str(exc)
        paths = build_all(sys.argv[1])
        root = ET.fromstring(zipfile.ZipFile(paths["controller"]).read("modelDescription.xml"))
        sv = [v for v in root.iter("ScalarVariable") if v.get("name") == "noise.spare_gain"]
        out["fmu"] = [(v.get("causality"), v[0].get("start"), v[0].get("unit"), v.get("description")) for v in sv]
        root = ET.fromstring(zipfile.ZipFile(paths["plant"]).read("modelDescription.xml"))
        out["plant"] = [v.get("name") for v in root.iter("ScalarVariable") if v.get("name") == "noise.spare_gain"]
        print(json.dumps(out))
    """)
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "fmu")], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["keys"] == 1.5 and out["toml"] == 2.5
    assert out["-1"] == "s.toml: noise.spare_gain must be > 0, got -1"  # dimensionless: no unit
    assert out["'x'"] == "s.toml: noise.spare_gain must be a number, got 'x'"
    assert out["fmu"] == [["parameter", "1.5", "1", "A throwaway parameter (must be > 0)"]]
    assert out["plant"] == []
