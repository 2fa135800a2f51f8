"""Recognizing the project's own loop in a system read from an SSP (:func:`loop_of`), and the scenario
that its parameter values describe."""

from ...common.errors import ParameterError, shown_name
from ...core.scenario import PARAMETERS, flatten, unflatten
from ...core.schema import Same
from ..build import FMUS
from ..parameters import FMU_NAMES, resolved, scenario_of
from ..plan import connections_by_name
from ..system import Loop
from .names import LOOP_ORDER
from .read import parameter_value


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
            out[v.name] = parameter_value(f"{component.fmu.name}", v.name, v.type, v.start)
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
