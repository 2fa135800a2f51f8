"""The three FMUs of a scenario, wired by equal names and run by the :class:`~.master.Master`."""

from .. import interrupts
from .build import DEFAULT_DIR, ensure_built
from .master import Master
from .parameters import start_values


def cosimulate(scenario, fmu_dir=None, passive=False, steps=None, progress=False):
    """Co-simulate ``scenario`` with the FMUs (built into ``fmu_dir`` if missing or stale).

    ``passive`` leaves the controller out: the plant's command input stays 0. Returns a
    :class:`~.master.Result`; raises :class:`~.master.CosimError` (with the partial result) if an
    FMU fails, :class:`~.master.CosimInterrupted` after SIGINT or SIGTERM (deferred while the FMUs
    are instantiated, stepped and freed; :mod:`..interrupts`).
    """
    paths = ensure_built(DEFAULT_DIR if fmu_dir is None else fmu_dir)
    names = ["road", "plant"] if passive else ["road", "controller", "plant"]
    parameters = start_values(scenario)
    with interrupts.deferred(), Master({n: paths[n] for n in names}, scenario.controller.sample_time,
                                       {n: parameters[n] for n in names}) as master:
        return master.run(scenario.steps if steps is None else steps, progress=progress)
