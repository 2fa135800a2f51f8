"""The three FMUs of a scenario, wired by equal names and run by the :class:`~.master.Master`."""

from .build import DEFAULT_DIR, ensure_built
from .master import Master
from .parameters import start_values


def cosimulate(scenario, fmu_dir=None, passive=False, steps=None, progress=False, sink=None):
    """Co-simulate ``scenario`` with the FMUs (built into ``fmu_dir`` if missing or stale).

    ``passive`` leaves the controller out: the plant's command input stays 0. The rows, at
    ``t_0 .. t_steps`` (``steps + 1``, the stop time included), go to ``sink`` as the run goes if one
    is given (see :meth:`~.master.Master.run`). Returns a :class:`~.master.Result`; raises
    :class:`~.master.CosimError` (with the partial result) if an FMU fails.
    """
    paths = ensure_built(DEFAULT_DIR if fmu_dir is None else fmu_dir)
    names = ["road", "plant"] if passive else ["road", "controller", "plant"]
    parameters = start_values(scenario)
    with Master({n: paths[n] for n in names}, scenario.controller.sample_time,
                {n: parameters[n] for n in names}) as master:
        return master.run(scenario.steps if steps is None else steps, progress=progress, sink=sink)
