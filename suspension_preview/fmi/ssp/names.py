"""The names an SSP 1.0 file of the loop uses: XML namespaces, members, annotations, the loop's components.

Shared by the writer (:mod:`.write`), the reader (:mod:`.read`) and the loop's recognition
(:mod:`.loop`); importing this module registers the namespace prefixes with ElementTree.
"""

from xml.etree import ElementTree as ET

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
    "sp": "urn:suspension-preview:scenario",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)  # libcosim, ecos and OMSimulator match the prefixes literally

SSD = "SystemStructure.ssd"
LOOP_NAME = "SuspensionPreviewLoop"
OSP_ANNOTATION = "com.opensimulationplatform"
#: OMSimulator's vendor annotation: its master algorithm and step size (``oms:SimulationInformation``).
OMS_ANNOTATION = "org.openmodelica"
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: The scenario keys that no FMU has (``vehicle.rattle_space``), by which the results are judged.
SCENARIO_ANNOTATION = "org.suspension-preview.scenario"
PROXY_SCHEME = "proxyfmu://localhost?file="
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
KINDS = {"input": "input", "output": "output", "parameter": "parameter", "calculatedParameter": "calculatedParameter"}
#: Component order of the loop: the order the master reads and steps them in :mod:`..system`.
LOOP_ORDER = ("road", "controller", "plant")
#: The loop's component names in an SSP, by role. No parameter key starts with one of them and a dot
#: (keys start with vehicle, road, controller, noise, plant, simulation): OMSimulator reads a parameter
#: ``road.profile`` of a component named ``road`` as its variable ``profile``. The loop is recognized by
#: its FMUs' model identifiers, not by these names (SSPs that name the components by role still run).
COMPONENTS = {"road": "road_model", "controller": "controller_model", "plant": "plant_model"}


def q(tag):
    """``"ssd:System"`` as ElementTree names it: ``{namespace URI}System``."""
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"

