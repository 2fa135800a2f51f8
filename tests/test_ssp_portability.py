"""The exported SSP in the form every SSP 1.0 tool reads alike (OMSimulator the strictest), no tool needed.

OMSimulator skips a component without an explicit ``type``, reads a parameter ``road.profile`` of a
component named ``road`` as its variable ``profile``, applies no String value of an ``.ssv``, and takes
its master's step size from its own annotation; see docs/ssp.md.
"""

import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from suspension_preview.commands.cli import main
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
    from suspension_preview.fmi.ssp import SystemOptions, loop_of, read_system, write_ssp
    from suspension_preview.core.scenario import paper_bump

    scenario = paper_bump().replace({"vehicle.rattle_space": 0.1})
    path = write_ssp(tmp_path / "before.ssp", fmu_paths(fmu_dir), start_values(scenario),
                     SystemOptions("SuspensionPreviewLoop", scenario.name, start_time=0.0, stop_time=scenario.duration,
                                   step_size=0.01, scenario_values={"vehicle.rattle_space": 0.1}))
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


def enumeration_road(fmu, out):
    """A copy of the road FMU whose twin road.profile_enum is an FMI 2.0 Enumeration of RoadProfile (pythonfmu
    sets and gets it as an Integer, by value reference: the binary and the script are unchanged)."""
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    with zipfile.ZipFile(out, "w") as z:
        for info, data in members:
            if info.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                variable = next(v for v in root.iter("ScalarVariable") if v.get("name") == "road.profile_enum")
                typed = variable.find("Integer")
                typed.tag, typed.attrib = "Enumeration", {"declaredType": "RoadProfile", "start": typed.get("start")}
                data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            z.writestr(info, data)
    return out


@pytest.mark.parametrize("item", ["2", "bump"], ids=["ssv-Integer", "ssv-Enumeration"])
def test_an_fmu_enumeration_is_declared_in_the_ssd_and_set_as_an_integer(fmu_dir, tmp_path, item):
    """An FMU's Enumeration variable: an ssc:Enumeration connector of a type the SSD declares; its value from an
    ssv:Integer or an ssv:Enumeration item name, set by the master as an Integer. The run is the bump's."""
    from suspension_preview.fmi.build import fmu_paths
    from suspension_preview.fmi.parameters import start_values
    from suspension_preview.fmi.ssp import SystemOptions, read_system, ssv_values, write_ssp
    from suspension_preview.core.scenario import paper_bump

    scenario = paper_bump().replace({"simulation.duration": 1.5})
    paths = {**fmu_paths(fmu_dir), "road": enumeration_road(fmu_paths(fmu_dir)["road"], tmp_path / "Road.fmu")}
    parameters = {role: ssv_values(values) for role, values in start_values(scenario).items()}
    path = write_ssp(tmp_path / "enum.ssp", paths, parameters,
                     SystemOptions("EnumerationLoop", scenario.name, start_time=0.0, stop_time=1.5, step_size=0.01))
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    ssd = ET.fromstring(members["SystemStructure.ssd"])
    assert [(i.get("name"), i.get("value")) for i in ssd.findall(
        "ssd:Enumerations/ssc:Enumeration[@name='RoadProfile']/ssc:Item", NS)] == [("random", "1"), ("bump", "2"),
                                                                                   ("file", "3")]
    connector = ssd.find("ssd:System/ssd:Elements/ssd:Component[@name='road']/ssd:Connectors/"
                         "ssd:Connector[@name='road.profile_enum']", NS)
    assert connector.find("ssc:Enumeration", NS).get("name") == "RoadProfile"
    if item == "bump":
        old = b'<ssv:Parameter name="road.profile_enum">\n      <ssv:Integer value="2" />'
        assert members["resources/road.ssv"].count(old) == 1
        members["resources/road.ssv"] = members["resources/road.ssv"].replace(
            old, b'<ssv:Parameter name="road.profile_enum">\n      <ssv:Enumeration value="bump" />')
        with zipfile.ZipFile(path, "w") as z:
            for name, data in members.items():
                z.writestr(name, data)
    with read_system(path) as system:  # validated against the SSP 1.0 schemas
        assert system.components["road"].parameters["road.profile_enum"] == 2
    assert main(["run", "--system", str(path), "--out", str(tmp_path / "out")]) == 0
    result = tmp_path / "out" / "result.csv"
    column = open(result).readline().strip().split(",").index("road_height")
    road = np.loadtxt(result, delimiter=",", skiprows=1, usecols=column)  # m
    assert np.all(road[:100] == 0.0) and road.max() > 0.05  # flat until bump_start = 1 s, then the 0.1 m bump
