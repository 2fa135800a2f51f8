"""The three FMUs of a scenario, wired by equal names and run by the :class:`~.master.Master`."""

from dataclasses import dataclass

from ..common import interrupts
from . import build, native
from .master import Master
from .parameters import start_values

#: FMU family -> the function that builds its FMUs into a folder (default: the family's folder in the
#: per-user cache, :func:`~.build.cache_dir`) unless they are up to date there.
FAMILIES = {"python": build.ensure_built, "native": native.ensure_native_built}


def ensure_family(family, fmu_dir=None, progress=False):
    """The FMUs of ``family`` ("python": pythonfmu, "native": C), built into ``fmu_dir`` (default
    ``fmu`` or ``fmu-native`` in the per-user cache folder, ``$XDG_CACHE_HOME/suspension-preview``
    or ``~/.cache/suspension-preview``) if missing or stale; returns name -> path. ``progress``:
    a build says so on stderr, with the time it took."""
    return FAMILIES[family](fmu_dir, progress=progress)


@dataclass(frozen=True)
class Loop:
    """The loop's FMUs, parameter values and connections, by FMU name (``controller``, ``plant``, ``road``).

    ``paths``: name -> .fmu; ``parameters``: name -> {variable: value};
    ``connections``: ``((name, output), (name, input))``, or None for the equal-name wiring. An
    SSP's loop comes from :func:`~.ssp.loop_of`.
    """

    paths: dict
    parameters: dict
    connections: list = None


def cosimulate(scenario, fmu_dir=None, without_controller=False, steps=None, progress=False, family="python",
               loop=None, sink=None, real_time=None):
    """Co-simulate ``scenario`` with the FMUs of ``family`` (built into ``fmu_dir`` if missing or
    stale), or with ``loop``'s FMUs, parameter values and connections. The rows, at ``t_0 .. t_steps``
    (``steps + 1``, the stop time included), go to ``sink`` as the run goes if one is given (see
    :meth:`~.master.Master.run`).

    ``without_controller`` leaves the controller out: the plant's command input stays 0. Returns a
    :class:`~.master.Result`; raises :class:`~.master.CosimError` (with the partial result) if an
    FMU fails, :class:`~.master.CosimInterrupted` after SIGINT or SIGTERM (deferred while the FMUs
    are instantiated, stepped and freed; :mod:`..interrupts`). ``real_time``: pace the run on the
    wall clock at this factor (:mod:`.pacing`).
    """
    names = ["road", "plant"] if without_controller else ["road", "controller", "plant"]
    if loop is None:
        loop = Loop(ensure_family(family, fmu_dir), start_values(scenario), None)
    connections = None if loop.connections is None else [
        c for c in loop.connections if c[0][0] in names and c[1][0] in names]
    with interrupts.deferred(), Master({n: loop.paths[n] for n in names}, scenario.controller.sample_time,
                                       {n: loop.parameters[n] for n in names}, connections) as master:
        return master.run(scenario.steps if steps is None else steps, progress=progress, sink=sink,
                          real_time=real_time)
