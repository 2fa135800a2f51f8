"""Reading an SSP 1.0 file back (:func:`read_system`): the archive and its FMUs checked, the SSD and
``.ssv`` documents validated against the SSP 1.0 schemas shipped in fmpy, every connector,
connection and parameter checked against the FMUs' model descriptions.

The archive and its FMUs are read by :mod:`..archive` (limits on sizes, no member that leaves its
folder, no link, no XML with a DTD); a problem is an :class:`~suspension_preview.common.errors.SspError`,
one line, naming the file and the element.
"""

import math
import posixpath
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy.ssp.ssd import read_ssd

from ...common.errors import ArchiveError, SspError, shown_name, steps_of
from .. import archive
from ..archive import Archive, XmlError, check_xml, member_name_problem
from ..instance import discard, unpack
from ..parameters import HOST_KEYS
from .names import KINDS, NS, OSP_ANNOTATION, PROXY_SCHEME, SCENARIO_ANNOTATION, SSD, TYPES, q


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

    Raises :class:`~suspension_preview.common.errors.ArchiveError` for an archive (the SSP or an FMU in
    it) that :mod:`..archive` refuses, XML with a DTD included, and the FMUs of the system together
    over :data:`~..archive.MAX_TOTAL_BYTES` unpacked; :class:`~suspension_preview.common.errors.FmuLoadError`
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
    mappings, signal dictionaries), each checked by :func:`~..archive.check_xml` before fmpy reads it."""
    documents = {}
    for element in root.iter():
        source = element.get("source")
        if source is None or element.tag == q("ssd:Component"):
            continue
        what = f"the {element.tag.split('}')[-1]} source"
        member = _member(where, what, source, ssp.files)
        if member not in documents:
            documents[member] = ET.fromstring(check_xml(ssp.read(member), f"{where}: {member}"))
    return documents


def _validate(path, where):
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
        if key not in HOST_KEYS:
            raise SspError(f"{where}: the scenario annotation's {shown_name(key)!r} is not a scenario key that no "
                           f"FMU has")
        values[key] = parameter_value(f"{where}: the scenario annotation", key, "Real", p.get("value"))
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
    fmu = _extracted(label, member, ssp, fmus, tmp)
    model = _model_description(label, fmu)
    variables = {v.name: v for v in model.modelVariables}
    connectors = _connectors(where, element, variables, fmu.name)
    parameters, sets = _bound_parameters(where, element, ssp, documents, variables, fmu.name)
    return Component(name, source=element.get("source"), fmu=fmu, model=model, connectors=connectors,
                     parameters=parameters, parameter_sets=sets)


def _extracted(label, member, ssp, fmus, tmp):
    """The FMU ``member`` of ``ssp`` copied to ``tmp/<index>/<file name>``, once (``fmus``: member ->
    (path, declared unpacked bytes)); :class:`ArchiveError` once all of them unpack to too much."""
    if member not in fmus:
        fmu = tmp / str(len(fmus)) / posixpath.basename(member)  # never a path made of the component's name
        fmu.parent.mkdir()
        ssp.copy(member, fmu)
        with Archive(fmu, label) as contents:
            fmus[member] = fmu, contents.declared_bytes
        if sum(size for _, size in fmus.values()) > archive.MAX_TOTAL_BYTES:
            raise ArchiveError(f"{label}: the system's FMUs unpack to more than "
                               f"{archive.MAX_TOTAL_BYTES / 2 ** 20:.4g} MiB together (MAX_TOTAL_BYTES)")
    return fmus[member][0]


def _connectors(where, element, variables, fmu):
    """Connector name -> (kind, type, unit or None) of the component ``element``, each checked against
    its variable in the FMU (``variables``: name -> fmpy variable; ``fmu``: the file's name)."""
    name = element.get("name")
    connectors = {}
    for c in element.findall("ssd:Connectors/ssd:Connector", NS):
        cname, ckind = c.get("name"), c.get("kind")
        typed = next((t for t in c if t.tag.split("}")[-1] in TYPES), None)
        ctype = typed.tag.split("}")[-1] if typed is not None else None
        unit = typed.get("unit") if typed is not None else None
        v = variables.get(cname)
        label = f"{where}: connector {name}.{cname}"
        if v is None:
            raise SspError(f"{label} is not a variable of {fmu}")
        if ckind in KINDS and KINDS.get(v.causality) != ckind:
            raise SspError(f"{label} is {_a(ckind)} in the SSD but {_a(v.causality)} in {fmu}")
        if ctype is not None and ctype != v.type:
            raise SspError(f"{label} is {ctype} in the SSD but {v.type} in {fmu}")
        if unit and v.unit and unit != v.unit:
            raise SspError(f"{label} has unit {unit!r} in the SSD but {v.unit!r} in {fmu}")
        connectors[cname] = (ckind, ctype or v.type, unit or v.unit)
    return connectors


def _bound_parameters(where, element, ssp, documents, variables, fmu):
    """``(values, set names)`` of the component ``element``'s parameter bindings, applied in order."""
    name = element.get("name")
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
        parameters.update(_parameters(label, parameter_set, variables, fmu))
    return parameters, sets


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
            values[key] = parameter_value(label, key, kind, typed.get("value"))
    return values


def parameter_value(label, key, kind, text):
    """The value of parameter ``key`` of FMI type ``kind`` written as ``text`` (an XML attribute): a finite
    float, an int, a bool (``true``/``1``, ``false``/``0``) or the string; :class:`SspError` naming
    ``label``, the key, the kind and the text otherwise."""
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
