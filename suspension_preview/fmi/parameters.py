"""The FMUs' parameters, generated from the one schema (:mod:`suspension_preview.schema`).

An FMU parameter is named by its scenario key (``vehicle.sprung_mass``, ``controller.delay``,
``plant.delay``); the same key means the same thing in every FMU, so one parameter set (an SSP
``.ssv``, a tool's parameter dialog) can serve all three. An unset optional parameter is encoded
in an FMU as its ``fmu_none``: ``road.roughness = 0`` means the ``road.iso_class`` value, and the
plant's ``plant.delay`` is always a value (the scenario's true delay).
"""

from ..scenario import fmu_parameters, fmu_start_values, scenario_of_fmu

FMU_NAMES = ("controller", "plant", "road")


def parameter_table(fmu):
    """``(name, start, unit, description)`` of each parameter of the FMU ``fmu``."""
    return tuple((p.key, p.fmu_start(), p.unit, f"{p.description} (must be {p.rule.describe(p.unit)})")
                 for p in fmu_parameters(fmu))


def start_values(scenario):
    """FMU name -> {parameter: value} to run ``scenario``."""
    return {fmu: fmu_start_values(scenario, fmu) for fmu in FMU_NAMES}


def scenario_of(values, fmu, source):
    """The Scenario that an FMU's parameter values describe (validated as scenario files are)."""
    return scenario_of_fmu(values, fmu, source)
