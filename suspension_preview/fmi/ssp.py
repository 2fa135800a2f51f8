"""The loop as one importable system: SSP 1.0 files (System Structure and Parameterization).

An ``.ssp`` is a zip archive with

* ``SystemStructure.ssd``: the components (one FMU each, ``type="application/x-fmu-sharedlibrary"``
  written out), their connectors (every input, output and non-String parameter of the FMU, with its
  type and unit from the FMU's model description; an Enumeration typed by its SimpleType, declared
  in the SSD's ``Enumerations``), every connection (the loop's are the equal-name wiring the master
  uses, written out), the unit definitions and the default experiment (start, stop);
* ``resources/<fmu>.fmu``: the FMUs;
* ``resources/<component>.ssv``: one SSP 1.0 parameter set per component, bound to it without a
  prefix, so a parameter's name is the FMU variable's name. All sets share one name (the
  scenario's): ecos applies a set by name (``--parameterSet``) across components, libcosim the
  first set of each component, OMSimulator every binding.

The loop's components are named :data:`COMPONENTS` (``road_model``, ``controller_model``,
``plant_model``), never a first part of a parameter key. The step size is where each master reads
it: libcosim's ``osp:FixedStepAlgorithm baseStepSize`` in the default experiment, OMSimulator's
``oms:FixedStepMaster stepSize`` in the system's ``org.openmodelica`` annotation (ecos's command
line takes ``--stepSize``). The system's annotations also hold the scenario keys no FMU has.
Component sources are ``resources/<fmu>.fmu``, or, with ``proxyfmu=True``,
``proxyfmu://localhost?file=resources/<fmu>.fmu``: ecos then runs each FMU in a ``proxyfmu`` process
of its own (only ecos reads such sources). docs/ssp.md says how each tool runs the file.

:func:`read_system` reads one back for :mod:`suspension_preview.system_run`: the archive and its
FMUs read by :mod:`.archive` (limits on sizes, no member that leaves its folder, no link, no XML
with a DTD), validated against the SSP 1.0 schemas shipped in fmpy, the FMUs extracted, every
connector, connection and parameter checked against the FMUs' model descriptions
(:class:`~suspension_preview.errors.SspError`, one line, naming the file and the element).
:func:`loop_of` tells whether a system is the project's own loop and, if so, which scenario its
parameter values describe.
"""

import math
import posixpath
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

from ..errors import ArchiveError, ParameterError, SspError, shown_name, steps_of
from ..scenario import PARAMETERS, flatten, unflatten
from ..schema import Same
from . import archive
from .archive import Archive, XmlError, check_xml, member_name_problem
from .build import FMUS
from .master import connections_by_name, discard, unpack
from .parameters import FMU_NAMES, enumerated, resolved, scenario_of, start_values
from .system import Loop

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
#: Component order of the loop: the order the master reads and steps them in :mod:`.system`.
LOOP_ORDER = ("road", "controller", "plant")
#: The loop's component names in an SSP, by role. No parameter key starts with one of them and a dot
#: (keys start with vehicle, road, controller, noise, plant, simulation): OMSimulator reads a parameter
#: ``road.profile`` of a component named ``road`` as its variable ``profile``. The loop is recognized by
#: its FMUs' model identifiers, not by these names (SSPs that name the components by role still run).
COMPONENTS = {"road": "road_model", "controller": "controller_model", "plant": "plant_model"}


def _q(tag):
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


# --- writing -------------------------------------------------------------------------------------

def write_loop(path, scenario, fmu_paths, proxyfmu=False):
    """Write the loop's SSP for ``scenario`` to ``path``: the three FMUs at ``fmu_paths`` (name ->
    .fmu), the scenario's parameter values, its duration and sample time."""
    parameters = start_values(scenario)
    values = flatten(scenario)
    judging = {k: values[k] for k, p in PARAMETERS.items() if not p.fmus and k != "simulation.duration"}
    return write_ssp(path, {COMPONENTS[role]: fmu_paths[role] for role in LOOP_ORDER},
                     {COMPONENTS[role]: ssv_values(parameters[role]) for role in LOOP_ORDER}, name=LOOP_NAME,
                     parameter_set=scenario.name,
                     start_time=0.0, stop_time=scenario.duration, step_size=scenario.controller.sample_time,
                     proxyfmu=proxyfmu, scenario_values=judging)


def ssv_values(values):
    """One FMU's parameter values as the loop's ``.ssv`` holds them: each Choice as its Integer twin
    (:func:`~.parameters.enumerated`), and any other String that equals the FMU's start value
    (``road.path = ""``) left out, so that hosts that apply no String values (OMSimulator) run the
    scenario. A file profile's ``road.path`` stays a String (OMSimulator cannot run that one)."""
    return {k: v for k, v in enumerated(values).items() if not (isinstance(v, str) and v == PARAMETERS[k].fmu_start())}


def write_ssp(path, fmus, parameters, *, name, parameter_set, start_time, stop_time, step_size,
              connections=None, proxyfmu=False, scenario_values=None):
    """Write an SSP 1.0 archive of the components ``fmus`` (component name -> .fmu path).

    Parameters
    ----------
    parameters : dict
        Component name -> {variable name: value}: each component's ``.ssv`` (all named
        ``parameter_set``).
    start_time, stop_time, step_size : float
        The default experiment and the communication step (s).
    connections : list of ((component, output), (component, input)), optional
        Default: every output feeds the inputs of the same name in the other components.
    proxyfmu : bool
        Write the sources as ``proxyfmu://localhost?file=...`` (ecos's out-of-process FMUs).
    scenario_values : dict, optional
        Scenario keys that no FMU has -> values (Real), kept in an annotation of the SSD.

    Notes
    -----
    Every component has ``type="application/x-fmu-sharedlibrary"`` (SSP 1.0's default, which
    OMSimulator does not apply) and no annotation (OMSimulator refuses one); a String variable has no
    connector (OMSimulator's command line refuses one). A connector of an FMU Enumeration is typed
    ``ssc:Enumeration`` with its SimpleType's name, declared with its items in the SSD's ``Enumerations``; its value in an ``.ssv`` is
    an ``ssv:Integer``. The system carries OMSimulator's annotation (a fixed-step master, ``oms-ma``, at
    ``step_size``) besides libcosim's and ecos's.
    """
    import fmpy

    models = {c: fmpy.read_model_description(str(p)) for c, p in fmus.items()}
    if connections is None:
        connections = connections_by_name(models)
    members = {}
    root = ET.Element(_q("ssd:SystemStructureDescription"), name=name, version="1.0",
                      generationTool="suspension-preview")
    system = ET.SubElement(root, _q("ssd:System"), name=name,
                           description="Quarter car with a delay-aware preview LQG controller and a road")
    elements = ET.SubElement(system, _q("ssd:Elements"))
    units, enumerations = {}, {}
    for component, fmu in fmus.items():
        md = models[component]
        member = f"resources/{Path(fmu).name}"
        source = PROXY_SCHEME + member if proxyfmu else member
        members.setdefault(member, Path(fmu))
        element = ET.SubElement(elements, _q("ssd:Component"), name=component, type=FMU_TYPE, source=source)
        connectors = ET.SubElement(element, _q("ssd:Connectors"))
        for v in md.modelVariables:
            if v.causality not in KINDS or v.type == "String":  # OMSimulator refuses String connectors
                continue
            connector = ET.SubElement(connectors, _q("ssd:Connector"), name=v.name, kind=KINDS[v.causality])
            if v.description:
                connector.set("description", v.description)
            typed = ET.SubElement(connector, _q(f"ssc:{v.type}"))
            if v.type == "Real" and v.unit:
                typed.set("unit", v.unit)
            if v.type == "Enumeration":
                typed.set("name", v.declaredType.name)
                enumerations.setdefault(v.declaredType.name, v.declaredType.items)
        for unit in md.unitDefinitions:
            units.setdefault(unit.name, unit.baseUnit)
        if parameters.get(component):
            ssv = f"resources/{component}.ssv"
            members[ssv] = _parameter_set(parameter_set, parameters[component], md)
            bindings = ET.SubElement(element, _q("ssd:ParameterBindings"))
            ET.SubElement(bindings, _q("ssd:ParameterBinding"), source=ssv)
    wires = ET.SubElement(system, _q("ssd:Connections"))
    for (src, out), (dst, inp) in connections:
        ET.SubElement(wires, _q("ssd:Connection"), startElement=src, startConnector=out, endElement=dst,
                      endConnector=inp)
    annotations = ET.SubElement(system, _q("ssd:Annotations"))  # OMSimulator reads the first annotation only
    oms = ET.SubElement(ET.SubElement(annotations, _q("ssc:Annotation"), type=OMS_ANNOTATION), _q("oms:Annotations"))
    ET.SubElement(ET.SubElement(oms, _q("oms:SimulationInformation")), _q("oms:FixedStepMaster"),
                  description="oms-ma", stepSize=repr(float(step_size)))
    if scenario_values:  # here, not in the root's annotations, which OMSimulator refuses
        values = ET.SubElement(ET.SubElement(annotations, _q("ssc:Annotation"), type=SCENARIO_ANNOTATION),
                               _q("sp:Scenario"))
        for key, value in scenario_values.items():
            ET.SubElement(values, _q("sp:Parameter"), name=key, value=repr(float(value)))
    if enumerations:
        definitions = ET.SubElement(root, _q("ssd:Enumerations"))
        for type_name, items in enumerations.items():
            element = ET.SubElement(definitions, _q("ssc:Enumeration"), name=type_name)
            for item in items:
                ET.SubElement(element, _q("ssc:Item"), name=item.name, value=str(int(item.value)))
    if units:
        definitions = ET.SubElement(root, _q("ssd:Units"))
        for unit, base in sorted(units.items()):
            element = ET.SubElement(definitions, _q("ssc:Unit"), name=unit)
            exponents = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                         if base is not None and getattr(base, k)}
            ET.SubElement(element, _q("ssc:BaseUnit"), exponents)
    experiment = ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime=repr(float(start_time)),
                               stopTime=repr(float(stop_time)))
    annotation = _osp_annotation(experiment)
    algorithm = ET.SubElement(annotation, _q("osp:Algorithm"))
    ET.SubElement(algorithm, _q("osp:FixedStepAlgorithm"), baseStepSize=repr(float(step_size)))
    members[SSD] = _xml(root)

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for member, content in members.items():
            if isinstance(content, Path):
                z.write(content, member, compress_type=zipfile.ZIP_STORED)  # an FMU is a zip already
            else:
                z.writestr(member, content)
    tmp.replace(path)
    return path


def _osp_annotation(element):
    annotations = ET.SubElement(element, _q("ssd:Annotations"))
    return ET.SubElement(annotations, _q("ssc:Annotation"), type=OSP_ANNOTATION)


def _parameter_set(name, values, md):
    """An ``.ssv`` document of ``values`` (variable name -> value), typed and united as in ``md`` (an
    Enumeration's item as an ``ssv:Integer``)."""
    variables = {v.name: v for v in md.modelVariables}
    root = ET.Element(_q("ssv:ParameterSet"), version="1.0", name=name)
    parameters = ET.SubElement(root, _q("ssv:Parameters"))
    for key, value in values.items():
        v = variables[key]
        parameter = ET.SubElement(parameters, _q("ssv:Parameter"), name=key)
        kind = "Integer" if v.type == "Enumeration" else v.type
        typed = ET.SubElement(parameter, _q(f"ssv:{kind}"), value=_text(kind, value))
        if v.type == "Real" and v.unit:
            typed.set("unit", v.unit)
    return _xml(root)


def _text(kind, value):
    if kind == "Real":
        return repr(float(value))  # reads back exactly
    if kind == "Boolean":
        return "true" if value else "false"
    return str(int(value)) if kind == "Integer" else str(value)


def _xml(root):
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# --- reading -------------------------------------------------------------------------------------

@dataclass
class Component:
    """One component of a system read from an SSP: its FMU (extracted), connectors and parameter values."""

    name: str
    source: str
    fmu: Path
    model: object  # fmpy ModelDescription
    connectors: dict  # name -> (kind, type, unit or None)
    parameters: dict  # variable name -> value (typed), the bindings applied in order
    parameter_sets: list  # names of the bound parameter sets

    @property
    def variables(self):
        return {v.name: v for v in self.model.modelVariables}


@dataclass
class System:
    """A flat system read from an SSP and checked against its FMUs (see :func:`read_system`).

    ``connections`` are ``((component, output), (component, input))``; times in s. Use as a
    context manager, or call :meth:`close`, to remove the extracted FMUs.
    """

    path: Path
    name: str
    components: dict  # name -> Component, in the SSD's order
    connections: list
    start_time: float
    stop_time: float
    step_size: float
    scenario_values: dict = field(default_factory=dict)  # the scenario keys no FMU has, from an annotation
    _tmp: str = field(default="", repr=False)

    @property
    def steps(self):
        """Communication steps from start to stop."""
        return steps_of(f"{self.path.name}: DefaultExperiment stopTime - startTime", self.stop_time - self.start_time,
                        self.step_size)

    @property
    def parameters(self):
        return {name: c.parameters for name, c in self.components.items()}

    @property
    def fmus(self):
        return {name: c.fmu for name, c in self.components.items()}

    def close(self):
        if self._tmp:
            for fmu in set(self.fmus.values()):
                discard(fmu)
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = ""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_system(path):
    """Read, validate and check the SSP at ``path``; returns a :class:`System`.

    Raises :class:`SspError` (one line, naming the file and the element) for a file that is not
    an SSP, an SSD or ``.ssv`` that breaks the SSP 1.0 schemas, a nested system, a missing or
    unreadable FMU, a connector or parameter that is not a variable of its FMU, a type, kind or
    unit that differs from the FMU's or between the two ends of a connection, an input fed twice,
    a connection the master cannot carry (not Real, or with a transformation), and a missing
    stop time or step size; a ``source`` (of a component, a parameter binding) that is not a member
    of the archive (absolute, a URI, with a ``..`` that leaves it, or missing).

    Raises :class:`~suspension_preview.errors.ArchiveError` for an archive (the SSP or an FMU in
    it) that :mod:`.archive` refuses, XML with a DTD included, and the FMUs of the system together
    over :data:`~.archive.MAX_TOTAL_BYTES` unpacked; :class:`~suspension_preview.errors.FmuLoadError`
    for an FMU without a model description or a loadable binary for this platform. Each FMU is
    copied to ``<temporary folder>/<index>/<file name>`` (component names are never paths); the
    folder is removed on any failure.
    """
    path = Path(path)
    where = shown_name(path.name)
    if not path.is_file():
        raise SspError(f"{shown_name(path)}: no such file")
    if not zipfile.is_zipfile(path):
        raise SspError(f"{where}: not an SSP file (a zip archive holding {SSD})")
    with Archive(path, where) as ssp:
        if SSD not in ssp.files:
            raise SspError(f"{where}: no {SSD} in the archive")
        try:
            root = ET.fromstring(check_xml(ssp.read(SSD), f"{where}: {SSD}"))
        except XmlError as exc:
            raise SspError(f"{where}: not a valid SSP 1.0 system structure: {exc.detail}") from None
        documents = _documents(where, root, ssp)
        _validate(path, where)
        tmp = tempfile.mkdtemp(prefix="suspension_preview_ssp_")
        try:
            system = _system(path, where, root, ssp, documents, Path(tmp))
        except BaseException:
            for fmu in Path(tmp).glob("*/*"):
                discard(fmu)
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    system._tmp = tmp
    return system


def _member(where, what, source, files):
    """The member of the archive that ``source`` (a ``source`` attribute, ``proxyfmu://`` or not) names;
    :class:`SspError` unless it names one inside the archive."""
    member = source[len(PROXY_SCHEME):] if source.startswith(PROXY_SCHEME) else source
    member = posixpath.normpath(member)
    problem = "is a URI" if "://" in member else member_name_problem(member)
    if problem:
        raise SspError(f"{where}: {what} {shown_name(source)} is not a member of the archive: it {problem}")
    if member not in files:
        raise SspError(f"{where}: {what} {shown_name(source)} is not in the archive")
    return member


def _documents(where, root, ssp):
    """Member -> parsed XML of every document the SSD refers to but a component's FMU (parameter sets,
    mappings, signal dictionaries), each checked by :func:`~.archive.check_xml` before fmpy reads it."""
    documents = {}
    for element in root.iter():
        source = element.get("source")
        if source is None or element.tag == _q("ssd:Component"):
            continue
        what = f"the {element.tag.split('}')[-1]} source"
        member = _member(where, what, source, ssp.files)
        if member not in documents:
            documents[member] = ET.fromstring(check_xml(ssp.read(member), f"{where}: {member}"))
    return documents


def _validate(path, where):
    from fmpy.ssp.ssd import read_ssd

    try:
        read_ssd(str(path), validate=True)
    except KeyError as exc:  # a parameter binding's source that is not in the archive
        raise SspError(f"{where}: a parameter binding's source is not in the archive: {exc.args[0]}") from None
    except Exception as exc:  # fmpy and lxml raise plain exceptions of several kinds
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        detail = lines[1] if len(lines) > 1 and lines[0].startswith("Failed to validate") else " ".join(lines[:1])
        for prefix, uri in NS.items():
            detail = detail.replace(f"{{{uri}}}", f"{prefix}:")
        detail = detail.removeprefix("ERROR ")
        raise SspError(f"{where}: not a valid SSP 1.0 system structure: {detail}") from None


def _system(path, where, root, ssp, documents, tmp):
    system = root.find("ssd:System", NS)
    for tag in ("ssd:System", "ssd:SignalDictionaryReference"):
        nested = system.find(f"ssd:Elements/{tag}", NS)
        if nested is not None:
            raise SspError(f"{where}: element {nested.get('name')!r} is a {tag[4:]}; run --system runs flat "
                           f"systems of FMU components only")
    components, fmus = {}, {}
    for element in system.findall("ssd:Elements/ssd:Component", NS):
        if element.get("name") in components:
            raise SspError(f"{where}: two components are named {element.get('name')!r}")
        component = _component(where, element, ssp, documents, fmus, tmp)
        components[component.name] = component
    connections = [_connection(where, c, components) for c in system.findall("ssd:Connections/ssd:Connection", NS)]
    fed = {}
    for src, dst in connections:
        if dst in fed:
            raise SspError(f"{where}: input {dst[0]}.{dst[1]} is fed by two connections ({fed[dst][0]}.{fed[dst][1]} "
                           f"and {src[0]}.{src[1]})")
        fed[dst] = src
    start, stop, step = _experiment(where, root, components)
    return System(path, root.get("name"), components, connections, start, stop, step, _scenario_values(where, root))


def _scenario_values(where, root):
    values = {}
    path = f"ssd:Annotations/ssc:Annotation[@type='{SCENARIO_ANNOTATION}']/sp:Scenario/sp:Parameter"
    for p in root.findall(f"ssd:System/{path}", NS) or root.findall(path, NS):  # the root's: SSPs written before
        key = p.get("name")
        if key not in PARAMETERS or PARAMETERS[key].fmus or key == "simulation.duration":
            raise SspError(f"{where}: the scenario annotation's {shown_name(key)!r} is not a scenario key that no "
                           f"FMU has")
        values[key] = _value(f"{where}: the scenario annotation", key, "Real", p.get("value"))
    return values


def _component(where, element, ssp, documents, fmus, tmp):
    """The :class:`Component` of ``element``; its FMU member copied once into ``tmp`` for all the
    components that name it (``fmus``: member -> (path, declared unpacked bytes))."""
    name = element.get("name")
    kind = element.get("type", "application/x-fmu-sharedlibrary")
    if kind != "application/x-fmu-sharedlibrary":
        raise SspError(f"{where}: component {name}: type {kind!r} is not an FMU (application/x-fmu-sharedlibrary)")
    source = element.get("source") or ""
    member = _member(where, f"component {name}: its FMU", source, ssp.files)
    label = f"{where}: component {shown_name(name)}: {shown_name(member)}"
    if member not in fmus:
        fmu = tmp / str(len(fmus)) / posixpath.basename(member)  # never a path made of the component's name
        fmu.parent.mkdir()
        ssp.copy(member, fmu)
        with Archive(fmu, label) as contents:
            fmus[member] = fmu, contents.declared_bytes
        if sum(size for _, size in fmus.values()) > archive.MAX_TOTAL_BYTES:
            raise ArchiveError(f"{label}: the system's FMUs unpack to more than "
                               f"{archive.MAX_TOTAL_BYTES / 2 ** 20:.4g} MiB together (MAX_TOTAL_BYTES)")
    fmu = fmus[member][0]
    model = _model_description(label, fmu)
    variables = {v.name: v for v in model.modelVariables}
    connectors = {}
    for c in element.findall("ssd:Connectors/ssd:Connector", NS):
        cname, ckind = c.get("name"), c.get("kind")
        typed = next((t for t in c if t.tag.split("}")[-1] in TYPES), None)
        ctype = typed.tag.split("}")[-1] if typed is not None else None
        unit = typed.get("unit") if typed is not None else None
        v = variables.get(cname)
        label = f"{where}: connector {name}.{cname}"
        if v is None:
            raise SspError(f"{label} is not a variable of {fmu.name}")
        if ckind in KINDS and KINDS.get(v.causality) != ckind:
            raise SspError(f"{label} is {_a(ckind)} in the SSD but {_a(v.causality)} in {fmu.name}")
        if ctype is not None and ctype != v.type:
            raise SspError(f"{label} is {ctype} in the SSD but {v.type} in {fmu.name}")
        if unit and v.unit and unit != v.unit:
            raise SspError(f"{label} has unit {unit!r} in the SSD but {v.unit!r} in {fmu.name}")
        connectors[cname] = (ckind, ctype or v.type, unit or v.unit)
    parameters, sets = {}, []
    for binding in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if binding.get("prefix"):
            raise SspError(f"{where}: component {name}: parameter binding prefixes are not supported "
                           f"(got {binding.get('prefix')!r})")
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise SspError(f"{where}: component {name}: parameter mappings are not supported")
        source = binding.get("source")
        if source:
            parameter_set = documents[_member(where, "the ParameterBinding source", source, ssp.files)]
            label = f"{where}: {source}"
        else:
            parameter_set = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            label = f"{where}: component {name}'s parameter values"
        if parameter_set is None:
            continue
        sets.append(parameter_set.get("name"))
        parameters.update(_parameters(label, parameter_set, variables, fmu.name))
    return Component(name, source=element.get("source"), fmu=fmu, model=model, connectors=connectors,
                     parameters=parameters, parameter_sets=sets)


def _model_description(label, fmu):
    """The model description of ``fmu``, unpacked (and its binary checked) for the master to use."""
    unpacked = unpack(fmu, label)
    unpacked.release()
    return unpacked.model_description


def _parameters(label, parameter_set, variables, fmu):
    values = {}
    for p in parameter_set.findall("ssv:Parameters/ssv:Parameter", NS):
        key = p.get("name")
        typed = next(iter(p))
        kind = typed.tag.split("}")[-1]
        v = variables.get(key)
        if v is None:
            raise SspError(f"{label}: parameter {key!r} is not a variable of {fmu}")
        if v.causality not in ("parameter", "input"):
            raise SspError(f"{label}: parameter {key!r} is {_a(v.causality)} of {fmu}, not a parameter or an input")
        if kind != v.type and (kind, v.type) != ("Integer", "Enumeration"):  # an item is an Integer too
            raise SspError(f"{label}: parameter {key!r} is {kind} but {v.type} in {fmu}")
        unit = typed.get("unit")
        if unit and v.unit and unit != v.unit:
            raise SspError(f"{label}: parameter {key!r} has unit {unit!r} but {v.unit!r} in {fmu}")
        if kind == "Enumeration":  # an item by name
            items = {item.name: int(item.value) for item in v.declaredType.items}
            if typed.get("value") not in items:
                raise SspError(f"{label}: parameter {key!r} must name an item of {v.declaredType.name} "
                               f"({', '.join(items)}), got {shown_name(typed.get('value') or '')!r}")
            values[key] = items[typed.get("value")]
        else:
            values[key] = _value(label, key, kind, typed.get("value"))
    return values


def _value(label, key, kind, text):
    try:
        if kind == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        if kind in ("Integer", "Enumeration"):  # an Enumeration's start is its item's value
            return int(text)
        if kind == "Boolean":
            return {"true": True, "1": True, "false": False, "0": False}[text]
    except (KeyError, ValueError, TypeError):
        raise SspError(f"{label}: parameter {key!r} must be a finite {kind}, got {shown_name(text)!r}") from None
    return text


def _connection(where, element, components):
    ends = [(element.get(f"{side}Element"), element.get(f"{side}Connector")) for side in ("start", "end")]
    text = f"{where}: connection {ends[0][0]}.{ends[0][1]} -> {ends[1][0]}.{ends[1][1]}"
    for (component, connector), causality in zip(ends, ("output", "input")):
        if component is None:
            raise SspError(f"{text}: connections to the system's own connectors are not supported")
        if component not in components:
            raise SspError(f"{text}: there is no component {component!r}")
        c = components[component]
        if connector not in c.connectors:
            known = "a variable" if connector in c.variables else "not a variable"
            raise SspError(f"{text}: {component} has no connector {connector!r} ({known} of {c.fmu.name})")
        if c.variables[connector].causality != causality:
            raise SspError(f"{text}: {component}.{connector} is {_a(c.variables[connector].causality)}, "
                           f"not {_a(causality)}")
    (_, start_type, start_unit), (_, end_type, end_unit) = (components[c].connectors[n] for c, n in ends)
    if start_type != end_type:
        raise SspError(f"{text}: type mismatch, {start_type} to {end_type}")
    if start_type != "Real":
        raise SspError(f"{text}: {start_type} connections are not carried by the master (Reals only)")
    if start_unit and end_unit and start_unit != end_unit:
        raise SspError(f"{text}: unit mismatch, {start_unit!r} to {end_unit!r}")
    if len(element):
        raise SspError(f"{text}: transformations on connections are not supported")
    return tuple(ends)


def _a(word):
    """``an input``, ``a parameter``."""
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def _experiment(where, root, components):
    experiment = root.find("ssd:DefaultExperiment", NS)
    start = float(experiment.get("startTime", 0.0)) if experiment is not None else 0.0
    stop = experiment.get("stopTime") if experiment is not None else None
    if stop is None:
        raise SspError(f"{where}: the DefaultExperiment has no stopTime")
    stop = float(stop)
    if not (math.isfinite(start) and math.isfinite(stop) and stop >= start):
        raise SspError(f"{where}: DefaultExperiment startTime {start!r} and stopTime {stop!r} must be finite, "
                       f"stopTime >= startTime")
    steps = [float(a.get("baseStepSize")) for a in root.iterfind(
        f"ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/"
        f"osp:FixedStepAlgorithm", NS)]
    if not steps:  # no master step: the components' step size hints, else their FMUs' default step
        hints = {float(h.get("value")) for h in root.iterfind(
            f"ssd:System/ssd:Elements/ssd:Component/ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/"
            f"osp:StepSizeHint", NS)}
        defaults = {c.model.defaultExperiment.stepSize for c in components.values()
                    if c.model.defaultExperiment is not None and c.model.defaultExperiment.stepSize}
        steps = sorted(hints) or sorted(float(s) for s in defaults)
        if len(steps) > 1:
            raise SspError(f"{where}: no master step size (osp:FixedStepAlgorithm baseStepSize), and the components "
                           f"suggest several: {', '.join(map(repr, steps))} s")
    if not steps:
        raise SspError(f"{where}: no step size: neither an osp:FixedStepAlgorithm baseStepSize, nor step size hints, "
                       f"nor the FMUs' default experiments give one")
    step = steps[0]
    if not (math.isfinite(step) and step > 0):
        raise SspError(f"{where}: the step size must be a finite number > 0 (s), got {step!r}")
    return start, stop, step


# --- the project's own loop ----------------------------------------------------------------------

def loop_of(system):
    """``(Loop, Scenario, None)`` if ``system`` is the project's loop, else ``(None, None, why)``.

    The project's loop: one component each of the controller, plant and road FMUs (known by their
    model identifiers), connected by equal names and nothing else, starting at 0 with the step
    equal to ``controller.sample_time``, and parameter values that describe one scenario (each
    shared key, e.g. ``road.speed``, equal in every FMU that has it). The scenario is named after
    the parameter set and lasts from start to stop.
    """
    roles = {cls: name for name, (_, cls) in FMUS.items()}
    by_role = {}
    for component in system.components.values():
        role = roles.get(component.model.coSimulation.modelIdentifier if component.model.coSimulation else None)
        if role is None:
            return None, None, f"component {component.name} is not one of the project's FMUs"
        if role in by_role:
            return None, None, f"components {by_role[role].name} and {component.name} are both the {role} FMU"
        by_role[role] = component
    missing = [r for r in FMU_NAMES if r not in by_role]
    if missing:
        return None, None, f"no {', '.join(missing)} FMU"
    rename = {c.name: role for role, c in by_role.items()}
    connections = [((rename[s], o), (rename[d], i)) for (s, o), (d, i) in system.connections]
    expected = connections_by_name({role: by_role[role].model for role in LOOP_ORDER})
    if sorted(connections) != sorted(expected):
        return None, None, "its connections are not the loop's equal-name wiring"
    if system.start_time != 0.0:
        return None, None, f"it starts at {system.start_time!r} s, not 0"
    values = {role: {**_starts(c), **c.parameters} for role, c in by_role.items()}
    sets = {s for c in by_role.values() for s in c.parameter_sets}
    name = sets.pop() if len(sets) == 1 else (system.name or system.path.stem)
    scenario, why = _scenario(values, {r: c.name for r, c in by_role.items()}, name, system)
    if scenario is None:
        return None, None, why
    if system.step_size != scenario.controller.sample_time:
        return None, None, (f"its step size {system.step_size!r} s is not controller.sample_time "
                            f"{scenario.controller.sample_time!r} s")
    loop = Loop({role: by_role[role].fmu for role in LOOP_ORDER},
                {role: by_role[role].parameters for role in LOOP_ORDER}, connections)
    return loop, scenario, None


def _starts(component):
    """The FMU's own start values of its parameters (what it uses where no parameter set says otherwise)."""
    out = {}
    for v in component.model.modelVariables:
        if v.causality == "parameter" and v.start is not None:
            out[v.name] = _value(f"{component.fmu.name}", v.name, v.type, v.start)
    return out


def _scenario(values, components, name, system):
    """``(Scenario, None)`` that every role's parameter values describe, ``(None, why)`` if they differ.

    Raises :class:`ParameterError` (naming the file and the component) for a value that breaks
    its rule: the FMU would refuse it too.
    """
    where = shown_name(system.path.name)
    merged, owner = {}, {}
    for role in LOOP_ORDER:
        source = f"{where}: component {components[role]}"
        given = {**values[role], **resolved(values[role], source)}  # the Enumeration twins applied
        own = {k: v for k, v in given.items() if k in PARAMETERS}
        decoded = flatten(scenario_of(own, role, source))
        for key in own:
            if key in merged and merged[key] != decoded[key]:
                return None, (f"the components disagree on {key}: {merged[key]!r} in {owner[key]}, "
                              f"{decoded[key]!r} in {components[role]}")
            merged.setdefault(key, decoded[key])
            owner.setdefault(key, components[role])
    for p in PARAMETERS.values():  # an optional value that an FMU holds as another key's (plant.delay)
        if isinstance(p.fmu_none, Same) and p.key in merged and merged[p.key] == merged.get(p.fmu_none.key):
            merged[p.key] = None
    merged.update(system.scenario_values)
    merged["simulation.duration"] = system.stop_time - system.start_time
    try:
        return unflatten(merged, name=name), None
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
