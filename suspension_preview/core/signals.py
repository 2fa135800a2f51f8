"""The signals of the loop: one table of names, units and meanings.

Every logged signal, result-file column, FMU input or output and plot label takes its unit and
description from here. Units are written as in FMI 2.0 model descriptions (``m/s2``); ``label``
is the form printed for people (``m/s^2``).
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """One signal at the sampling instants ``t_k`` (SI units).

    Attributes
    ----------
    name : str          variable name in the FMUs, the result files and the library
    unit : str          FMI unit string
    label : str         unit as printed for people
    description : str   what the signal is, at which instant
    """

    name: str
    unit: str
    label: str
    description: str


_TABLE = (
    Signal("road_height", "m", "m", "Road height z0 under the wheel at t_k"),
    Signal("road_rate", "m/s", "m/s", "Mean road rate w1(k) over [t_k, t_k+1] (held over the step)"),
    Signal("preview_measurement", "m/s", "m/s",
           "Look-ahead sensor: road rate w1(k + Np) preview seconds ahead, plus noise"),
    Signal("control_command", "N", "N",
           "Commanded actuator force u(k) = -Kc xh(k); it acts after the plant's delay"),
    Signal("control_force", "N", "N", "Actuator force in effect on [t_k, t_k+1], u(k - l)"),
    Signal("body_acceleration", "m/s2", "m/s^2", "Body acceleration zs'' at t_k (true)"),
    Signal("suspension_travel", "m", "m", "Suspension travel zs - zu at t_k (true)"),
    Signal("tire_deflection", "m", "m", "Tire deflection zu - z0 at t_k (true)"),
    Signal("measured_suspension_travel", "m", "m", "Suspension travel sensor: truth plus white noise"),
    Signal("measured_body_acceleration", "m/s2", "m/s^2", "Body acceleration sensor: truth plus white noise"),
    Signal("body_displacement", "m", "m", "Absolute body displacement zs at t_k"),
    Signal("wheel_displacement", "m", "m", "Absolute wheel displacement zu at t_k"),
)

#: Name -> :class:`Signal`, in the order of the result files' columns.
SIGNALS = {s.name: s for s in _TABLE}

#: Columns of result.csv and passive.csv, after ``time``.
COLUMNS = tuple(SIGNALS)

#: What the discrete simulator logs (the columns a co-simulation has beyond the plant's own).
SIMULATED = COLUMNS[:10]

#: The four signals of the paper's tables; the passive car has no force, so the first three.
PERFORMANCE = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force")
PASSIVE_SIGNALS = PERFORMANCE[:3]


def unit(name):
    """FMI unit string of signal ``name``."""
    return SIGNALS[name].unit


def label(name):
    """``name (unit)`` as printed for people, e.g. ``body_acceleration (m/s^2)``."""
    return f"{name} ({SIGNALS[name].label})"
