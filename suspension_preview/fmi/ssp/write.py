"""Writing an SSP 1.0 file: the loop of a scenario (:func:`write_loop`), or any FMUs (:func:`write_ssp`)."""

import secrets
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy

from ...core.scenario import PARAMETERS, flatten
from ..parameters import HOST_KEYS, enumerated, start_values
from ..plan import connections_by_name
from .names import (COMPONENTS, FMU_TYPE, KINDS, LOOP_NAME, LOOP_ORDER, OMS_ANNOTATION, OSP_ANNOTATION,
                    PROXY_SCHEME, SCENARIO_ANNOTATION, SSD, q)


@dataclass(frozen=True)
class SystemOptions:
    """How :func:`write_ssp` writes a system.

    Attributes
    ----------
    name : str
        The system's (and the SSD's) name.
    parameter_set : str
        The name of every component's ``.ssv``.
    start_time, stop_time, step_size : float
        The default experiment and the communication step (s).
    connections : list of ((component, output), (component, input)), optional
        Default: every output feeds the inputs of the same name in the other components.
    proxyfmu : bool
        Write the sources as ``proxyfmu://localhost?file=...`` (ecos's out-of-process FMUs).
    scenario_values : dict, optional
        Scenario keys that no FMU has -> values (Real), kept in an annotation of the SSD.
    """

    name: str
    parameter_set: str
    start_time: float
    stop_time: float
    step_size: float
    connections: list = None
    proxyfmu: bool = False
    scenario_values: dict = None


def write_loop(path, scenario, fmu_paths, proxyfmu=False):
    """Write the loop's SSP for ``scenario`` to ``path``: the three FMUs at ``fmu_paths`` (name ->
    .fmu), the scenario's parameter values, its duration and sample time."""
    parameters = start_values(scenario)
    values = flatten(scenario)
    judging = {k: values[k] for k in HOST_KEYS}
    options = SystemOptions(LOOP_NAME, scenario.name, start_time=0.0, stop_time=scenario.duration,
                            step_size=scenario.controller.sample_time, proxyfmu=proxyfmu, scenario_values=judging)
    return write_ssp(path, {COMPONENTS[role]: fmu_paths[role] for role in LOOP_ORDER},
                     {COMPONENTS[role]: ssv_values(parameters[role]) for role in LOOP_ORDER}, options)


def ssv_values(values):
    """One FMU's parameter values as the loop's ``.ssv`` holds them: each Choice as its Integer twin
    (:func:`~..parameters.enumerated`), and any other String that equals the FMU's start value
    (``road.path = ""``) left out, so that hosts that apply no String values (OMSimulator) run the
    scenario. A file profile's ``road.path`` stays a String (OMSimulator cannot run that one)."""
    return {k: v for k, v in enumerated(values).items() if not (isinstance(v, str) and v == PARAMETERS[k].fmu_start())}


def write_ssp(path, fmus, parameters, options):
    """Write an SSP 1.0 archive of the components ``fmus`` (component name -> .fmu path).

    Parameters
    ----------
    parameters : dict
        Component name -> {variable name: value}: each component's ``.ssv`` (all named
        ``options.parameter_set``).
    options : SystemOptions
        The system's name, default experiment, connections and sources.

    Notes
    -----
    Every component has ``type="application/x-fmu-sharedlibrary"`` (SSP 1.0's default, which
    OMSimulator does not apply) and no annotation (OMSimulator refuses one); a String variable has no
    connector (OMSimulator's command line refuses one). A connector of an FMU Enumeration is typed
    ``ssc:Enumeration`` with its SimpleType's name, declared with its items in the SSD's ``Enumerations``; its value in an ``.ssv`` is
    an ``ssv:Integer``. The system carries OMSimulator's annotation (a fixed-step master, ``oms-ma``, at
    ``step_size``) besides libcosim's and ecos's.
    """
    models = {c: fmpy.read_model_description(str(p)) for c, p in fmus.items()}
    connections = connections_by_name(models) if options.connections is None else options.connections
    root = ET.Element(q("ssd:SystemStructureDescription"), name=options.name, version="1.0",
                      generationTool="suspension-preview")
    system = ET.SubElement(root, q("ssd:System"), name=options.name,
                           description="Quarter car with a delay-aware preview LQG controller and a road")
    members, units, enumerations = _elements(system, fmus, models, parameters, options)
    _connections(system, connections)
    _system_annotations(system, options)
    _definitions(root, enumerations, units)
    _default_experiment(root, options)
    members[SSD] = _xml(root)
    return _write_archive(Path(path), members)


def _elements(system, fmus, models, parameters, options):
    """The SSD's ``Elements``, one component per FMU; returns the archive's members so far (member ->
    FMU path or ``.ssv`` bytes) and the units (name -> base unit) and Enumerations (name -> items) used."""
    elements = ET.SubElement(system, q("ssd:Elements"))
    members, units, enumerations = {}, {}, {}
    for component, fmu in fmus.items():
        md = models[component]
        member = f"resources/{Path(fmu).name}"
        source = PROXY_SCHEME + member if options.proxyfmu else member
        members.setdefault(member, Path(fmu))
        element = ET.SubElement(elements, q("ssd:Component"), name=component, type=FMU_TYPE, source=source)
        _connectors(element, md, enumerations)
        for unit in md.unitDefinitions:
            units.setdefault(unit.name, unit.baseUnit)
        if parameters.get(component):
            ssv = f"resources/{component}.ssv"
            members[ssv] = _parameter_set(options.parameter_set, parameters[component], md)
            bindings = ET.SubElement(element, q("ssd:ParameterBindings"))
            ET.SubElement(bindings, q("ssd:ParameterBinding"), source=ssv)
    return members, units, enumerations


def _connectors(element, md, enumerations):
    """The component's ``Connectors``: every input, output and non-String parameter of its FMU (an
    Enumeration's type added to ``enumerations``, name -> items)."""
    connectors = ET.SubElement(element, q("ssd:Connectors"))
    for v in md.modelVariables:
        if v.causality not in KINDS or v.type == "String":  # OMSimulator refuses String connectors
            continue
        connector = ET.SubElement(connectors, q("ssd:Connector"), name=v.name, kind=KINDS[v.causality])
        if v.description:
            connector.set("description", v.description)
        typed = ET.SubElement(connector, q(f"ssc:{v.type}"))
        if v.type == "Real" and v.unit:
            typed.set("unit", v.unit)
        if v.type == "Enumeration":
            typed.set("name", v.declaredType.name)
            enumerations.setdefault(v.declaredType.name, v.declaredType.items)


def _connections(system, connections):
    wires = ET.SubElement(system, q("ssd:Connections"))
    for (src, out), (dst, inp) in connections:
        ET.SubElement(wires, q("ssd:Connection"), startElement=src, startConnector=out, endElement=dst,
                      endConnector=inp)


def _system_annotations(system, options):
    """OMSimulator's fixed-step master at the step size, then the scenario values (if any)."""
    annotations = ET.SubElement(system, q("ssd:Annotations"))  # OMSimulator reads the first annotation only
    oms = ET.SubElement(ET.SubElement(annotations, q("ssc:Annotation"), type=OMS_ANNOTATION), q("oms:Annotations"))
    ET.SubElement(ET.SubElement(oms, q("oms:SimulationInformation")), q("oms:FixedStepMaster"),
                  description="oms-ma", stepSize=repr(float(options.step_size)))
    if options.scenario_values:  # here, not in the root's annotations, which OMSimulator refuses
        values = ET.SubElement(ET.SubElement(annotations, q("ssc:Annotation"), type=SCENARIO_ANNOTATION),
                               q("sp:Scenario"))
        for key, value in options.scenario_values.items():
            ET.SubElement(values, q("sp:Parameter"), name=key, value=repr(float(value)))


def _definitions(root, enumerations, units):
    """The SSD's ``Enumerations`` (name -> items) and ``Units`` (name -> fmpy base unit), where there are any."""
    if enumerations:
        definitions = ET.SubElement(root, q("ssd:Enumerations"))
        for type_name, items in enumerations.items():
            element = ET.SubElement(definitions, q("ssc:Enumeration"), name=type_name)
            for item in items:
                ET.SubElement(element, q("ssc:Item"), name=item.name, value=str(int(item.value)))
    if units:
        definitions = ET.SubElement(root, q("ssd:Units"))
        for unit, base in sorted(units.items()):
            element = ET.SubElement(definitions, q("ssc:Unit"), name=unit)
            exponents = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                         if base is not None and getattr(base, k)}
            ET.SubElement(element, q("ssc:BaseUnit"), exponents)


def _default_experiment(root, options):
    """Start and stop time, and libcosim's fixed step in its annotation."""
    experiment = ET.SubElement(root, q("ssd:DefaultExperiment"), startTime=repr(float(options.start_time)),
                               stopTime=repr(float(options.stop_time)))
    annotations = ET.SubElement(experiment, q("ssd:Annotations"))
    annotation = ET.SubElement(annotations, q("ssc:Annotation"), type=OSP_ANNOTATION)
    algorithm = ET.SubElement(annotation, q("osp:Algorithm"))
    ET.SubElement(algorithm, q("osp:FixedStepAlgorithm"), baseStepSize=repr(float(options.step_size)))


def _write_archive(path, members):
    """The zip at ``path`` of ``members`` (member -> FMU path, stored, or bytes, deflated), written beside
    it under a name of its own and moved into place: a write that fails or is interrupted (Ctrl-C) leaves
    ``path`` as it was and nothing beside it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.part")
    try:
        with zipfile.ZipFile(tmp, "x", zipfile.ZIP_DEFLATED) as z:
            for member, content in members.items():
                if isinstance(content, Path):
                    z.write(content, member, compress_type=zipfile.ZIP_STORED)  # an FMU is a zip already
                else:
                    z.writestr(member, content)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _parameter_set(name, values, md):
    """An ``.ssv`` document of ``values`` (variable name -> value), typed and united as in ``md`` (an
    Enumeration's item as an ``ssv:Integer``)."""
    variables = {v.name: v for v in md.modelVariables}
    root = ET.Element(q("ssv:ParameterSet"), version="1.0", name=name)
    parameters = ET.SubElement(root, q("ssv:Parameters"))
    for key, value in values.items():
        v = variables[key]
        parameter = ET.SubElement(parameters, q("ssv:Parameter"), name=key)
        kind = "Integer" if v.type == "Enumeration" else v.type
        typed = ET.SubElement(parameter, q(f"ssv:{kind}"), value=_text(kind, value))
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
