"""The FMUs' parameters, generated from the one schema (:mod:`suspension_preview.core.schema`).

An FMU parameter is named by its scenario key (``vehicle.sprung_mass``, ``controller.delay``,
``plant.delay``); the same key means the same thing in every FMU, so one parameter set (an SSP
``.ssv``, a tool's parameter dialog) can serve all three. An unset optional parameter is encoded
in an FMU as its ``fmu_none``: ``road.roughness = 0`` means the ``road.iso_class`` value, and the
plant's ``plant.delay`` is always a value (the scenario's true delay).

Every String parameter with a fixed set of options (a :class:`~suspension_preview.core.schema.Choice`:
``road.profile``, ``road.iso_class``) has an Integer twin (:data:`ENUMERATIONS`:
``road.profile_enum``, ``road.iso_class_enum``) for hosts that cannot set Strings: OMSimulator
applies no String start value from an SSP, and its Python API stops at one. Item ``i`` (from 1) is
the ``i``-th option, declared in the model description as the FMI 2.0 Enumeration type
``RoadProfile`` / ``RoadIsoClass`` in ``<TypeDefinitions>``; the twin itself is an FMI Integer with
``min = 1`` and ``max`` the count of items, because libcosim and ecos see no Enumeration variables.
Each form starts at the schema's default. The two forms must agree: a form left at its start value
defers to the other, and two forms set to different options are refused (:func:`resolved`). After
initialization the String form holds the option in effect.
"""

from dataclasses import dataclass
from xml.etree import ElementTree as ET

from ..common.errors import ParameterError, ScenarioError, shown
from ..core.scenario import PARAMETERS, flatten, unflatten
from ..core.schema import Choice, Same

FMU_NAMES = ("controller", "plant", "road")

_CAR = ("controller", "plant")  # the FMUs that model the car
_ROAD = ("road",)
_DESIGN = ("controller", "road")  # what the design assumes of the road, and the road itself

#: Scenario key -> the FMUs that have it as a parameter of that name, in the schema's order. The keys
#: that no FMU has (``vehicle.rattle_space``, ``simulation.duration``) judge or bound a run in the host.
FMUS_OF = {
    "vehicle.sprung_mass": _CAR,
    "vehicle.unsprung_mass": _CAR,
    "vehicle.suspension_stiffness": _CAR,
    "vehicle.suspension_damping": _CAR,
    "vehicle.tire_stiffness": _CAR,
    "road.profile": _ROAD,
    "road.speed": _DESIGN,
    "road.iso_class": _DESIGN,
    "road.roughness": _DESIGN,
    "road.seed": _ROAD,
    "road.bump_height": _ROAD,
    "road.bump_length": _ROAD,
    "road.bump_start": _ROAD,
    "road.path": _ROAD,
    "controller.sample_time": ("controller", "plant", "road"),
    "controller.delay": ("controller",),
    "controller.preview": ("controller", "road"),
    "controller.lookahead": ("controller",),
    "controller.weights.body_acceleration": ("controller",),
    "controller.weights.suspension_travel": ("controller",),
    "controller.weights.tire_deflection": ("controller",),
    "controller.weights.control_force": ("controller",),
    "controller.measurement_range.suspension_travel": ("controller",),
    "controller.measurement_range.body_acceleration": ("controller",),
    "controller.measurement_range.preview": ("controller",),
    "noise.suspension_travel": _CAR,
    "noise.body_acceleration": _CAR,
    "noise.preview": _DESIGN,
    "noise.seed": ("plant", "road"),
    "plant.delay": ("plant",),
}
#: The scenario keys that no FMU has, but the duration (the host's stop time): an SSP keeps them in an
#: annotation of its own.
HOST_KEYS = tuple(k for k in PARAMETERS if k not in FMUS_OF and k != "simulation.duration")


def fmu_parameters(fmu):
    """The :class:`~suspension_preview.core.schema.Parameter` s of the FMU ``fmu`` ("controller", "plant" or
    "road"), in the schema's order."""
    return [p for p in PARAMETERS.values() if fmu in FMUS_OF.get(p.key, ())]


@dataclass(frozen=True)
class Enumeration:
    """The Integer twin ``name`` of the String parameter ``key``.

    ``type_name`` is the Enumeration SimpleType that declares its items in the model description;
    item ``i`` (1, 2, ...) is ``options[i - 1]``; ``start`` is the item of the String's start.
    """

    key: str
    name: str
    type_name: str
    options: tuple
    start: int
    description: str

    @property
    def bounds(self):
        """The ``min`` and ``max`` attributes of the twin's ``<Integer>`` in a model description."""
        return {"min": "1", "max": str(len(self.options))}

    @property
    def rule_text(self):
        """``one of 1 (random), 2 (bump), 3 (file)``: completes "must be"."""
        return "one of " + ", ".join(f"{i} ({option})" for i, option in enumerate(self.options, 1))

    def item(self, option):
        """The item (1, 2, ...) of ``option``, one of :attr:`options` as the schema stores it."""
        return self.options.index(option) + 1

    def option(self, value):
        """The option of item ``value``; raises ParameterError naming the twin, the value and the rule."""
        if type(value) is not int or not 1 <= value <= len(self.options):
            raise ParameterError(f"{self.name} must be {self.rule_text}, got {shown(value)}")
        return self.options[value - 1]


def _enumeration(p):
    words = p.key.replace(".", "_").split("_")
    type_name = "".join(w.capitalize() for w in words)
    return Enumeration(p.key, f"{p.key}_enum", type_name, tuple(p.rule.options),
                       p.rule.options.index(p.fmu_start()) + 1,
                       f"{p.key} as an item of the enumeration {type_name}, for hosts that cannot set Strings; left "
                       f"at its start, {p.key} decides; set both and they must agree")


#: String parameter key -> its :class:`Enumeration` twin, for every Choice parameter an FMU has.
ENUMERATIONS = {p.key: _enumeration(p) for p in PARAMETERS.values() if isinstance(p.rule, Choice) and p.key in FMUS_OF}
#: Twin name -> :class:`Enumeration`.
TWINS = {e.name: e for e in ENUMERATIONS.values()}


def type_definitions(twins):
    """The ``<TypeDefinitions>`` of a model description with the Enumeration twins ``twins``: one
    SimpleType each, item ``i`` named by its option, value ``i``."""
    types = ET.Element("TypeDefinitions")
    for e in twins:
        enumeration = ET.SubElement(ET.SubElement(types, "SimpleType", name=e.type_name), "Enumeration")
        for i, option in enumerate(e.options, 1):
            ET.SubElement(enumeration, "Item", name=option, value=str(i))
    return types


def parameter_table(fmu):
    """``(name, start, unit, description)`` of each parameter of the FMU ``fmu``: the schema's, each
    Choice followed by its Enumeration twin (an Integer start)."""
    rows = []
    for p in fmu_parameters(fmu):
        rows.append((p.key, p.fmu_start(), p.unit, f"{p.description} (must be {p.rule.describe(p.unit)})"))
        if p.key in ENUMERATIONS:
            e = ENUMERATIONS[p.key]
            rows.append((e.name, e.start, None, f"{e.description} (must be {e.rule_text})"))
    return tuple(rows)


def resolved(values, source):
    """The String values that the Enumeration twins in ``values`` decide: {key: option}.

    A twin at its start value decides nothing. A twin set to another item decides its String,
    unless the String is set to another valid option too: then both forms were set and they
    disagree, refused. A String that is not an option is left to its own rule. Raises
    :class:`ScenarioError` naming ``source``, the twin, its value and the rule.
    """
    out = {}
    for e in ENUMERATIONS.values():
        if e.name not in values:
            continue
        try:
            option = e.option(values[e.name])
            if option == e.options[e.start - 1]:
                continue
            text = values.get(e.key, e.options[e.start - 1])
            rule = PARAMETERS[e.key].rule
            try:
                given = rule.check(e.key, text)
            except ParameterError:
                continue  # not an option: the String's own rule names it
            if given not in (option, e.options[e.start - 1]):
                raise ParameterError(f"{e.name} = {values[e.name]} ({option}) and {e.key} = {shown(text)} "
                                     f"disagree: set one of them, or both to the same option")
        except ParameterError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
        out[e.key] = option
    return out


def enumerated(values):
    """``values`` (key -> value, one FMU's) with each Choice given as its Enumeration twin's item
    instead of its String, for hosts that cannot set Strings."""
    out = {}
    for key, value in values.items():
        if key in ENUMERATIONS:
            e = ENUMERATIONS[key]
            out[e.name] = e.item(PARAMETERS[key].rule.check(key, value))
        else:
            out[key] = value
    return out


def fmu_start_values(scenario, fmu):
    """Key -> value for the FMU ``fmu`` to run ``scenario`` (unset optional ones encoded)."""
    values = flatten(scenario)
    out = {}
    for p in fmu_parameters(fmu):
        value = values[p.key]
        if value is None:
            value = values[p.fmu_none.key] if isinstance(p.fmu_none, Same) else p.fmu_none
        out[p.key] = value
    return out


def start_values(scenario):
    """FMU name -> {parameter: value} to run ``scenario`` (Choices as Strings)."""
    return {fmu: fmu_start_values(scenario, fmu) for fmu in FMU_NAMES}


def scenario_of(values, fmu, source):
    """The Scenario that an FMU's parameter values describe (validated as scenario files are;
    the Enumeration twins applied, :func:`resolved`)."""
    return scenario_of_fmu({**values, **resolved(values, source)}, fmu, source)


def scenario_of_fmu(values, fmu, source):
    """The :class:`~suspension_preview.core.scenario.Scenario` that the parameter values of FMU ``fmu`` describe
    (the Strings as given: :func:`scenario_of` applies the Enumeration twins first).

    Parameters the FMU does not have take their defaults, except lengths of time on the sample
    grid, which take the one value every grid holds (0, and one sample for the duration), so that
    the FMU's own sample time is never judged against a value it cannot set. Raises
    :class:`ScenarioError` naming ``source``, the parameter, its value and the rule.
    """
    data = {}
    own = {p.key for p in fmu_parameters(fmu)}
    sample_time = values.get("controller.sample_time", PARAMETERS["controller.sample_time"].default)
    for p in PARAMETERS.values():
        if p.key in own:
            value = values.get(p.key, p.fmu_start())
            data[p.key] = None if p.optional and not isinstance(p.fmu_none, Same) and value == p.fmu_none else value
        elif p.on_grid and not p.optional:
            data[p.key] = sample_time if p.key == "simulation.duration" else 0.0
    try:
        return unflatten(data, name=source)
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
