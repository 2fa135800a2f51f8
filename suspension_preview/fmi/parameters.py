"""The FMUs' parameters: names as the scenario keys, the paper's values as start values.

A table's keys are written ``weights.body_acceleration``, ``noise.preview`` and so on; the
vehicle, controller and road keys stand alone. :func:`scenario_of` maps parameter values onto a
:class:`~suspension_preview.scenario.Scenario`, so the FMUs validate exactly as scenario files do.
"""

from ..scenario import scenario_from_dict

SAMPLE_TIME = ("sample_time", 0.01, "s", "Sample time Ts; the communication step must equal it")

VEHICLE = (
    ("sprung_mass", 250.0, "kg", "Body (sprung) mass ms"),
    ("unsprung_mass", 30.0, "kg", "Wheel (unsprung) mass mu"),
    ("suspension_stiffness", 1.0e4, "N/m", "Suspension spring stiffness ks"),
    ("suspension_damping", 1000.0, "N.s/m", "Suspension damping cs"),
    ("tire_stiffness", 1.0e5, "N/m", "Tire stiffness kt"),
)

SENSOR_NOISE = (
    ("noise.suspension_travel", 4.76e-4, "m2.s", "White-noise intensity of the suspension travel sensor"),
    ("noise.body_acceleration", 0.25, "m2/s3", "White-noise intensity of the body acceleration sensor"),
)

PREVIEW_NOISE = ("noise.preview", 5.06e-4, "m2/s", "White-noise intensity of the look-ahead sensor")

CONTROLLER_PARAMETERS = (
    SAMPLE_TIME,
    ("delay", 0.05, "s", "Actuator delay the design assumes (a whole number of samples)"),
    ("preview", 0.3, "s", "Preview time Tp of the look-ahead sensor (a whole number of samples)"),
    *VEHICLE,
    ("weights.body_acceleration", 300.0, "s4/m2", "Cost weight rho1 on the squared body acceleration"),
    ("weights.suspension_travel", 2.0, "1/m2", "Cost weight rho2 on the squared suspension travel"),
    ("weights.tire_deflection", 2.0, "1/m2", "Cost weight rho3 on the squared tire deflection"),
    ("weights.control_force", 1.0e-4, "1/N2", "Cost weight rho4 on the squared control force (> 0)"),
    *SENSOR_NOISE,
    PREVIEW_NOISE,
    ("speed", 20.0, "m/s", "Vehicle speed the design assumes"),
    ("roughness", 2.56e-4, "m3", "Road roughness Gd(n0) at n0 = 0.1 cycle/m the design assumes (ISO 8608 C)"),
)

PLANT_PARAMETERS = (
    SAMPLE_TIME,
    ("delay", 0.05, "s", "True actuator delay lambda (a whole number of samples); the controller's delay is "
                         "the one its design assumes"),
    *VEHICLE,
    *SENSOR_NOISE,
    ("noise.seed", 2, None, "Seed of the sensor noise stream"),
)

ROAD_PARAMETERS = (
    SAMPLE_TIME,
    ("profile", "random", None, "Road profile: random (ISO 8608), bump (eq. 53) or file (CSV of distance, height)"),
    ("speed", 20.0, "m/s", "Vehicle speed"),
    ("iso_class", "C", None, "ISO 8608 class A-H of a random road (used when roughness = 0)"),
    ("roughness", 0.0, "m3", "Roughness Gd(n0) of a random road; 0 means the iso_class value"),
    ("seed", 1, None, "Seed of the random road"),
    ("bump_height", 0.1, "m", "Bump height Am"),
    ("bump_length", 5.0, "m", "Bump length L"),
    ("bump_start", 1.0, "s", "Time of flat road before the bump"),
    ("path", "", None, "CSV file of distance (m), height (m) for profile = file"),
    ("preview", 0.3, "s", "Look-ahead time Tp of the preview sensor (a whole number of samples); "
                          "must equal the controller's preview"),
    PREVIEW_NOISE,
    ("noise.seed", 2, None, "Seed of the look-ahead sensor noise stream"),
)

_TABLE_OF = {
    **{name: "vehicle" for name, *_ in VEHICLE},
    "sample_time": "controller", "delay": "controller", "preview": "controller",
    "speed": "road", "roughness": "road", "iso_class": "road", "seed": "road", "profile": "road",
    "bump_height": "road", "bump_length": "road", "bump_start": "road", "path": "road",
}


def scenario_of(values, source):
    """The :class:`Scenario` that a set of FMU parameter values describes.

    Raises :class:`~suspension_preview.errors.ScenarioError` naming ``source``, the parameter,
    its value and the rule.
    """
    data = {"simulation": {"duration": values["sample_time"]}}
    for name, value in values.items():
        table, _, key = name.rpartition(".")
        if table == "weights":
            data.setdefault("controller", {}).setdefault("weights", {})[key] = value
        elif table == "noise":
            data.setdefault("noise", {})[key] = value
        elif name in _TABLE_OF:
            data.setdefault(_TABLE_OF[name], {})[name] = value
    road = data.get("road", {})
    if "iso_class" in road and road.get("roughness") == 0.0:
        del road["roughness"]  # the road FMU's 0 means "use the class"
    return scenario_from_dict(data, source=source)
