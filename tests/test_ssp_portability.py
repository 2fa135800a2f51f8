"""The exported SSP in the form every SSP 1.0 tool reads alike (OMSimulator the strictest), no tool needed.

OMSimulator skips a component without an explicit ``type``, reads a parameter ``road.profile`` of a
component named ``road`` as its variable ``profile``, applies no String value of an ``.ssv``, and takes
its master's step size from its own annotation; see docs/ssp.md.
"""

import zipfile
from xml.etree import ElementTree as ET

import pytest

from suspension_preview.cli import main
from suspension_preview.fmi.ssp import NS

FMU_TYPE = "application/x-fmu-sharedlibrary"


@pytest.fixture(scope="module", params=["pythonfmu", "native"])
def exported(request, tmp_path_factory):
    """``suspension-preview export --ssp FILE`` of the paper's bump test: (SSD root, {member: .ssv root})."""
    family = request.param
    folder = request.getfixturevalue("native_dir" if family == "native" else "fmu_dir")
    path = tmp_path_factory.mktemp("portable") / "loop.ssp"
    fmus = ["--fmus", "native"] if family == "native" else []
    assert main(["export", "--ssp", str(path), *fmus, "--fmu-dir", str(folder)]) == 0
    with zipfile.ZipFile(path) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
        ssvs = {n: ET.fromstring(z.read(n)) for n in z.namelist() if n.endswith(".ssv")}
    return ssd, ssvs


def components(ssd):
    return ssd.findall("ssd:System/ssd:Elements/ssd:Component", NS)


def test_every_component_says_it_is_an_fmu(exported):
    ssd, _ = exported
    assert len(components(ssd)) == 3
    assert [c.get("type") for c in components(ssd)] == [FMU_TYPE] * 3


def test_no_component_name_is_a_prefix_of_a_parameter(exported):
    """No connector or parameter is named ``<component>.<...>``: such a name would lose its first part."""
    ssd, ssvs = exported
    names = {c.get("name") for c in components(ssd)}
    variables = {n.get("name") for n in ssd.iter(f"{{{NS['ssd']}}}Connector")}
    variables |= {p.get("name") for s in ssvs.values() for p in s.iter(f"{{{NS['ssv']}}}Parameter")}
    clashes = sorted(f"{c} / {v}" for c in names for v in variables if v.split(".")[0] == c)
    assert not clashes
    assert "plant.delay" in variables and "road.seed" in variables  # the names looked at


def test_the_parameter_sets_hold_no_strings_and_the_choices_as_items(exported):
    _, ssvs = exported
    typed = {}
    for member, root in ssvs.items():
        for p in root.iter(f"{{{NS['ssv']}}}Parameter"):
            element = next(iter(p))
            typed[(member, p.get("name"))] = (element.tag.split("}")[1], element.get("value"))
    assert not [k for k, (kind, _) in typed.items() if kind == "String"]
    road = next(m for m in ssvs if m.startswith("resources/road"))
    controller = next(m for m in ssvs if m.startswith("resources/controller"))
    assert typed[(road, "road.profile_enum")] == ("Integer", "2")  # bump
    assert typed[(road, "road.iso_class_enum")] == typed[(controller, "road.iso_class_enum")] == ("Integer", "3")
    assert not {n for _, n in typed} & {"road.profile", "road.iso_class"}  # the Strings themselves are not set


def test_the_twins_are_integer_connectors_and_no_connector_is_a_string(exported):
    """OMSimulator's command line refuses String connectors; the twins are Integers to every tool."""
    ssd, _ = exported
    typed = {(c.get("name"), next(iter(c)).tag.split("}")[1]) for c in ssd.iter(f"{{{NS['ssd']}}}Connector")}
    assert {("road.profile_enum", "Integer"), ("road.iso_class_enum", "Integer")} <= typed
    assert not [name for name, kind in typed if kind == "String"]


def test_omsimulator_finds_its_master_and_step(exported):
    ssd, _ = exported
    master = ssd.findall("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/oms:Annotations/"
                         "oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert [(m.get("description"), float(m.get("stepSize"))) for m in master] == [("oms-ma", 0.01)]


def test_an_ssp_of_the_previous_layout_still_runs(fmu_dir, tmp_path):
    """Components named by role, without a type, Choices as Strings and the scenario annotation at the root (as
    files written before): still the project's loop, with the scenario back."""
    from suspension_preview.fmi.build import fmu_paths
    from suspension_preview.fmi.parameters import start_values
    from suspension_preview.fmi.ssp import loop_of, read_system, write_ssp
    from suspension_preview.scenario import paper_bump

    scenario = paper_bump().replace({"vehicle.rattle_space": 0.1})
    path = write_ssp(tmp_path / "before.ssp", fmu_paths(fmu_dir), start_values(scenario), name="SuspensionPreviewLoop",
                     parameter_set=scenario.name, start_time=0.0, stop_time=scenario.duration, step_size=0.01,
                     scenario_values={"vehicle.rattle_space": 0.1})
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    ssd = members["SystemStructure.ssd"].decode().replace(f' type="{FMU_TYPE}"', "")
    start = ssd.index('<ssc:Annotation type="org.suspension-preview.scenario">')
    end = ssd.index("</ssc:Annotation>", start) + len("</ssc:Annotation>")
    annotation, ssd = ssd[start:end], ssd[:start] + ssd[end:]
    members["SystemStructure.ssd"] = ssd.replace("</ssd:SystemStructureDescription>", f"<ssd:Annotations>{annotation}"
                                                 f"</ssd:Annotations></ssd:SystemStructureDescription>").encode()
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    with read_system(path) as system:
        assert sorted(system.components) == ["controller", "plant", "road"]
        assert system.components["road"].parameters["road.profile"] == "bump"
        _, back, why = loop_of(system)
    assert why is None and back == scenario
