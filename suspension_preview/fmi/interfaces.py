"""What each FMU shows: its description, parameters, inputs, outputs and output dependencies.

One table serves both families of FMUs: the pythonfmu scripts in ``fmu_src/`` take their class
attributes from here, and the native (C) FMUs' model descriptions and variable tables are
generated from it (:mod:`.native`), so the two families cannot drift apart. Parameters come from
the schema (:mod:`.parameters`), signals from :mod:`suspension_preview.core.signals`.
"""

from dataclasses import dataclass, fields

from ..core.controller import CHANNELS
from ..core.plant import OUTPUTS as PLANT_OUTPUTS
from ..core.plant import ROAD_HEIGHT_TOLERANCE
from ..core.scenario import MeasurementRange
from ..core.signals import SIGNALS
from .parameters import parameter_table

#: Controller channel -> the parameter that bounds it (the fields of MeasurementRange follow CHANNELS).
RANGE_KEYS = dict(zip(CHANNELS, (f"{MeasurementRange.TABLE}.{f.name}" for f in fields(MeasurementRange))))


def signal_input(name, note=""):
    """An ``inputs`` row ``(name, start, unit, description)`` for the signal ``name`` (start 0)."""
    signal = SIGNALS[name]
    return (name, 0.0, signal.unit, signal.description + note)


def signal_output(name, note=""):
    """An ``outputs`` row ``(name, unit, description)`` for the signal ``name``."""
    signal = SIGNALS[name]
    return (name, signal.unit, signal.description + note)


@dataclass(frozen=True)
class Interface:
    """The variables of one FMU, in model-description order (parameters, inputs, outputs).

    Attributes
    ----------
    model_name : str      modelName and model identifier
    description : str
    parameters : tuple    ``(name, start, unit, description)``; the type follows the start value
    inputs : tuple        ``(name, start, unit, description)``, Reals
    outputs : tuple       ``(name, unit, description)``; Reals (unit given) or Integers (unit None)
    dependencies : dict   output -> the inputs its value at t_k depends on
    calculated : tuple    ``(name, unit, description)``, Real calculated parameters (fixed once initialized)
    """

    model_name: str
    description: str
    parameters: tuple
    inputs: tuple
    outputs: tuple
    dependencies: dict
    calculated: tuple = ()


#: FMU name -> :class:`Interface`.
INTERFACES = {
    "controller": Interface(
        model_name="SuspensionPreviewController",
        description="Delay-aware stochastic optimal preview LQG controller of an active quarter-car suspension",
        parameters=parameter_table("controller"),
        inputs=tuple(signal_input(name, f" at t_k (NaN, or beyond {RANGE_KEYS[name]}: dropout)") for name in CHANNELS),
        outputs=(
            signal_output("control_command"),
            ("dropped_measurements", None, "Number of measurements skipped so far because they were not finite or "
                                           "beyond their plausible range (controller.measurement_range.*)"),
        ),
        dependencies={"control_command": [], "dropped_measurements": []},
        calculated=(
            ("performance_index", "1", "Performance index J of eq. 51 of the design: the steady-state mean of "
                                       "rho1 zs''^2 + rho2 (zs - zu)^2 + rho3 (zu - z0)^2 + rho4 u^2 with the "
                                       "weights controller.weights.* (dimensionless: each weight carries the "
                                       "inverse unit of its squared signal); fixed once initialization is done"),
        ),
    ),
    "plant": Interface(
        model_name="SuspensionPreviewPlant",
        description=("Quarter-car active suspension with actuator delay and noisy travel/acceleration sensors; "
                     "driven by control_command and road_rate"),
        parameters=parameter_table("plant"),
        inputs=(
            signal_input("control_command", "; with road_rate, the only input that drives the dynamics"),
            signal_input("road_height", f"; it does not drive the dynamics, it only offsets body_displacement and "
                                        f"wheel_displacement, and must follow road_rate: road_height(t_k+1) = "
                                        f"road_height(t_k) + sample_time road_rate(t_k) within "
                                        f"{ROAD_HEIGHT_TOLERANCE:g} (1 m + |road_height|), else a warning is logged "
                                        f"once"),
            signal_input("road_rate", "; with control_command, the only input that drives the dynamics"),
        ),
        outputs=tuple(signal_output(name) for name in PLANT_OUTPUTS),
        dependencies={
            "body_acceleration": ["control_command"], "suspension_travel": [], "tire_deflection": [],
            "control_force": ["control_command"], "measured_suspension_travel": [],
            "measured_body_acceleration": ["control_command"], "body_displacement": ["road_height"],
            "wheel_displacement": ["road_height"],
        },
    ),
    "road": Interface(
        model_name="SuspensionPreviewRoad",
        description="Road profile under the wheel and its look-ahead (preview) sensor",
        parameters=parameter_table("road"),
        inputs=(),
        outputs=tuple(signal_output(name) for name in ("road_height", "road_rate", "preview_measurement")),
        dependencies={"road_height": [], "road_rate": [], "preview_measurement": []},
    ),
}
