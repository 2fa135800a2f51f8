"""The three FMUs of a scenario, wired by equal names and run by the :class:`~.master.Master`."""

from .build import DEFAULT_DIR, ensure_built
from .master import Master
from .parameters import VEHICLE


def fmu_parameters(scenario):
    """Instance name -> {FMU parameter: value} for the controller, the plant and the road."""
    c, n, r, car = scenario.controller, scenario.noise, scenario.road, scenario.vehicle
    vehicle = {name: getattr(car, name) for name, *_ in VEHICLE}
    controller = {
        "sample_time": c.sample_time, "delay": c.delay, "preview": c.preview, **vehicle,
        **{f"weights.{k}": getattr(c.weights, k) for k in ("body_acceleration", "suspension_travel",
                                                         "tire_deflection", "control_force")},
        "noise.suspension_travel": n.suspension_travel, "noise.body_acceleration": n.body_acceleration,
        "noise.preview": n.preview, "speed": r.speed, "roughness": r.roughness_value,
    }
    plant = {"sample_time": c.sample_time, "delay": scenario.true_delay, **vehicle,
             "noise.suspension_travel": n.suspension_travel, "noise.body_acceleration": n.body_acceleration,
             "noise.seed": n.seed}
    road = {"sample_time": c.sample_time, "profile": r.profile, "speed": r.speed, "iso_class": r.iso_class,
            "roughness": r.roughness or 0.0, "seed": r.seed, "bump_height": r.bump_height,
            "bump_length": r.bump_length, "bump_start": r.bump_start, "path": r.path,
            "preview": c.preview, "noise.preview": n.preview, "noise.seed": n.seed}
    return {"controller": controller, "plant": plant, "road": road}


def cosimulate(scenario, fmu_dir=None, passive=False, steps=None, progress=False):
    """Co-simulate ``scenario`` with the FMUs (built into ``fmu_dir`` if missing or stale).

    ``passive`` leaves the controller out: the plant's command input stays 0. Returns a
    :class:`~.master.Result`; raises :class:`~.master.CosimError` (with the partial result) if an
    FMU fails.
    """
    paths = ensure_built(DEFAULT_DIR if fmu_dir is None else fmu_dir)
    names = ["road", "plant"] if passive else ["road", "controller", "plant"]
    parameters = fmu_parameters(scenario)
    with Master({n: paths[n] for n in names}, scenario.controller.sample_time,
                {n: parameters[n] for n in names}) as master:
        return master.run(scenario.steps if steps is None else steps, progress=progress)
