"""The three FMUs of a scenario, wired by equal names and run by the :class:`~.master.Master`."""

from . import build, native
from .master import Master
from .parameters import start_values

#: FMU family -> (default folder, function that builds the FMUs there unless they are up to date).
FAMILIES = {"python": (build.DEFAULT_DIR, build.ensure_built), "native": (native.DEFAULT_DIR, native.ensure_native_built)}


def ensure_family(family, fmu_dir=None):
    """The FMUs of ``family`` ("python": pythonfmu, "native": C), built into ``fmu_dir`` (default
    ``build/fmu`` or ``build/fmu-native``) if missing or stale; returns name -> path."""
    default_dir, ensure = FAMILIES[family]
    return ensure(default_dir if fmu_dir is None else fmu_dir)


def cosimulate(scenario, fmu_dir=None, passive=False, steps=None, progress=False, family="python"):
    """Co-simulate ``scenario`` with the FMUs of ``family`` (built into ``fmu_dir`` if missing or stale).

    ``passive`` leaves the controller out: the plant's command input stays 0. Returns a
    :class:`~.master.Result`; raises :class:`~.master.CosimError` (with the partial result) if an
    FMU fails.
    """
    paths = ensure_family(family, fmu_dir)
    names = ["road", "plant"] if passive else ["road", "controller", "plant"]
    parameters = start_values(scenario)
    with Master({n: paths[n] for n in names}, scenario.controller.sample_time,
                {n: parameters[n] for n in names}) as master:
        return master.run(scenario.steps if steps is None else steps, progress=progress)
