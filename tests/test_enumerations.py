"""The Integer (FMI 2.0 Enumeration) twins of the Choice parameters, in both FMU families.

``road.profile_enum`` and ``road.iso_class_enum`` are for hosts that set no Strings (OMSimulator): a
twin at its start value decides nothing, a twin set to another item decides its String, and two forms
set to different options are refused (docs/fmu_contract.md).
"""

import json
import subprocess
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from suspension_preview.common.errors import ScenarioError
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.native import native_paths
from suspension_preview.fmi.parameters import ENUMERATIONS, enumerated, resolved, start_values

from helpers import BAD_PARAMETERS_HOST, initialized, outputs


@pytest.fixture(params=["pythonfmu", "native"])
def paths(request):
    """The FMUs of one family: name -> path."""
    if request.param == "native":
        return native_paths(request.getfixturevalue("native_dir"))
    return fmu_paths(request.getfixturevalue("fmu_dir"))


def test_each_choice_has_a_twin_of_its_options():
    assert {k: (e.name, e.type_name, e.options, e.start) for k, e in ENUMERATIONS.items()} == {
        "road.profile": ("road.profile_enum", "RoadProfile", ("random", "bump", "file"), 1),
        "road.iso_class": ("road.iso_class_enum", "RoadIsoClass", tuple("ABCDEFGH"), 3)}


@pytest.mark.parametrize("name", ["road", "controller"])
def test_the_model_description_declares_the_items(paths, name):
    root = ET.fromstring(zipfile.ZipFile(paths[name]).read("modelDescription.xml"))
    types = {t.get("name"): [(i.get("name"), int(i.get("value"))) for i in t.iter("Item")]
             for t in root.iterfind("TypeDefinitions/SimpleType")}
    twins = {sv.get("name"): sv.find("Integer") for sv in root.iter("ScalarVariable")
             if sv.get("name").endswith("_enum")}
    expected = [e for e in ENUMERATIONS.values() if name == "road" or e.key == "road.iso_class"]
    assert sorted(twins) == sorted(e.name for e in expected)
    assert sorted(types) == sorted(e.type_name for e in expected)
    for e in expected:
        assert types[e.type_name] == [(option, i) for i, option in enumerate(e.options, 1)]
        integer = twins[e.name]  # an Integer, which every host sees (libcosim and ecos see no Enumeration)
        assert (int(integer.get("start")), integer.get("min"), integer.get("max")) == (e.start, "1",
                                                                                      str(len(e.options)))


def _trajectory(path, params, steps=150):
    inst = initialized(path, params)
    try:
        rows = [outputs(inst)]
        for k in range(steps):
            inst.slave.doStep(k * 0.01, 0.01)
            rows.append(outputs(inst))
        return np.array(rows), inst.slave.getString([inst.vr("road.profile")])[0].decode()
    finally:
        inst.free()


def test_the_twin_alone_sets_the_profile(paths):
    """The bump through road.profile_enum = 2 only: the road of road.profile = "bump", bit for bit (the
    random road's differs), and the String shows the option in effect."""
    bump = {k: v for k, v in start_values(paper_bump())["road"].items() if k != "road.profile"}
    by_string, shown_string = _trajectory(paths["road"], {**bump, "road.profile": "bump"})
    by_twin, shown_twin = _trajectory(paths["road"], {**bump, "road.profile_enum": 2})
    random, _ = _trajectory(paths["road"], bump)
    assert shown_string == shown_twin == "bump"
    np.testing.assert_array_equal(by_twin, by_string)
    assert np.abs(by_twin - random).max() > 1e-3  # m, m/s: the bump is not the random road


def test_the_twin_sets_the_iso_class_of_the_design(paths):
    """The controller's design (its performance index J) from road.iso_class_enum = 5 is the one of "E"."""
    values = start_values(paper_bump())["controller"]
    indices = []
    for extra in ({"road.iso_class": "E"}, {"road.iso_class_enum": 5}, {}):
        inst = initialized(paths["controller"], {**values, **extra})
        indices.append(inst.slave.getReal([inst.vr("performance_index")])[0])
        inst.free()
    assert indices[0] == indices[1] != indices[2]


BAD = [
    ({"road.profile_enum": 4}, "road.profile_enum must be one of 1 (random), 2 (bump), 3 (file), got 4"),
    ({"road.profile_enum": 0}, "road.profile_enum must be one of 1 (random), 2 (bump), 3 (file), got 0"),
    ({"road.profile_enum": 2, "road.profile": "file"},
     "road.profile_enum = 2 (bump) and road.profile = 'file' disagree: set one of them, or both to the same option"),
    ({"road.iso_class_enum": 2, "road.iso_class": "d"},
     "road.iso_class_enum = 2 (B) and road.iso_class = 'd' disagree"),
    ({"road.profile_enum": 3}, "road.path must name a CSV file when road.profile = 'file', got ''"),
]


def test_bad_or_disagreeing_twins_are_refused_with_one_message(paths):
    """Either family refuses at fmi2ExitInitializationMode with the same message, the instance named."""
    cases = [[str(paths["road"]), values] for values, _ in BAD]
    proc = subprocess.run([sys.executable, "-c", BAD_PARAMETERS_HOST, json.dumps(cases)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for (values, message), (status, _, log) in zip(BAD, json.loads(proc.stdout.strip().splitlines()[-1])):
        assert status in (3, 4) and f"road bad: {message}" in log, (values, log)


def test_agreeing_forms_and_a_twin_at_its_start_are_accepted():
    assert resolved({"road.profile_enum": 2, "road.profile": "bump"}, "x") == {"road.profile": "bump"}
    assert resolved({"road.profile_enum": 2, "road.profile": "random"}, "x") == {"road.profile": "bump"}
    assert resolved({"road.profile_enum": 1, "road.profile": "file"}, "x") == {}  # the String decides
    assert resolved({"road.iso_class_enum": 5, "road.iso_class": "e"}, "x") == {"road.iso_class": "E"}
    with pytest.raises(ScenarioError, match=r"^road r: road\.iso_class_enum must be one of 1 \(A\), .*got 2\.0$"):
        resolved({"road.iso_class_enum": 2.0}, "road r")


def test_enumerated_gives_every_choice_as_its_item():
    values = enumerated(start_values(paper_bump().replace({"road.iso_class": "g"}))["road"])
    assert values["road.profile_enum"] == 2 and values["road.iso_class_enum"] == 7
    assert "road.profile" not in values and "road.iso_class" not in values
