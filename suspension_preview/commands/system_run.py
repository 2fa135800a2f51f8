"""``run --system FILE.ssp``: any SSP 1.0 system run by the project's master.

Connections and parameter values come from the file (:func:`~.fmi.ssp.read_system` checks them
against the FMUs first). What is written to the output folder depends on the system:

* **The project's loop** (:func:`~.fmi.ssp.loop_of`: the controller, plant and road FMUs wired by
  equal names, parameter values that describe one scenario): the scenario is recovered from the
  components' parameter values and run as ``run`` runs it, controlled and passive (the same system
  without the controller, the plant's command input left at 0), with the FMUs of the file. The
  files are those of ``run`` on that scenario, bit for bit.
* **Any other system** (another plant with its own variable names, say): ``result.csv`` with the
  time and every Real output the master logs (a name shared by two components is written
  ``component.name``), and ``summary.json`` with the peak and RMS of each column and, under
  ``missing``, what is not written and why (no passive run, no ride metrics or design figures,
  no plots: they need the project's scenario).

Either way the folder is one result set (:mod:`.result_set`), as ``run`` writes it: written under
the lock ``<out>.lock``, sealed (``summary.json`` names the run id and the SHA-256 of every other
file), swapped into place, so ``suspension-preview check`` accepts it; a run that fails part-way or
is interrupted keeps its rows, marked ``"complete": false``.
"""

import os
from pathlib import Path

import numpy as np

from ..common import interrupts
from ..common.errors import AlgebraicLoopError, CosimError, SspError, WiringError, shown_name
from ..fmi.master import Master
from ..fmi.ssp import loop_of, read_system
from ..reports import result_set
from ..reports.files import write_csv
from .run import OUTPUTS, SUMMARY, RunReport, run_scenario

MISSING = {
    "passive.csv": "no passive run: which component is the controller, and that leaving it out means a zero "
                   "command, is known only of the project's loop",
    "controlled, passive, reduction_percent": "ride metrics (ISO 2631-1 comfort, tire load, rattle space) need "
                                              "the project's scenario",
    "design, analytic_rms": "the controller design is known only of the project's loop",
    "time_histories.png, acceleration_psd.png": "the plots show the project's signals",
}


def run_system(path, out_dir=None, progress=False, real_time=None):
    """Run the SSP at ``path`` with the master; write the results to ``out_dir``.

    ``out_dir`` defaults to ``results/<scenario>`` for the project's loop, ``results/<file stem>``
    otherwise. ``real_time``: pace the run on the wall clock at this factor (for the project's loop,
    its controlled run; see :func:`~.run.run_scenario`). Returns a :class:`~.run.RunReport`. Raises :class:`~.errors.SspError` (and
    :class:`~.errors.ParameterError` for a parameter value the loop's FMUs would refuse) before
    anything is written.
    """
    with read_system(path) as system:
        loop, scenario, why = loop_of(system)
        default = scenario.name if scenario is not None else system.path.stem
        out_dir = Path(out_dir) if out_dir else Path("results") / default
        if loop is not None:
            if scenario.road.profile == "file" and os.path.isabs(scenario.road.path):
                scenario.road.make_profile()  # a profile the road FMU would refuse: refused before any work
            return run_scenario(scenario, out_dir, progress=progress, loop=loop, real_time=real_time)
        return _run_other(system, out_dir, why, progress, real_time)


def _run_other(system, out_dir, why, progress, real_time):
    """Run a system that is not the project's loop; write ``result.csv`` and ``summary.json`` as one result set.

    The set goes through :func:`~.result_set.staged` as ``run``'s does: the lock beside ``out_dir``,
    a staging folder, ``summary.json`` sealed with the run id and the SHA-256 of ``result.csv``, the
    swap into place. A run that fails part-way or is interrupted (SIGINT, SIGTERM: at the next step
    boundary) keeps its rows, marked ``"complete": false`` with the reason.
    """
    where = shown_name(system.path.name)
    try:
        master = Master(system.fmus, system.step_size, system.parameters, system.connections)
    except AlgebraicLoopError as exc:
        raise SspError(f"{where}: the master cannot order the outputs: {exc}") from None
    except (WiringError, CosimError) as exc:  # an FMU that cannot be instantiated
        raise SspError(f"{where}: {str(exc).splitlines()[0]}") from None
    out_dir = Path(out_dir)
    with master, interrupts.deferred() as deferral, result_set.staged(out_dir, OUTPUTS) as stage:
        replaced = any((out_dir / name).exists() for name in OUTPUTS)
        failure = ""
        try:
            result = master.run(system.steps, system.start_time, progress=progress, real_time=real_time)
        except CosimError as exc:
            result, failure = exc.result, str(exc)
        write_csv(stage.path / "result.csv", result.time, result.values, columns=tuple(result.values))
        summary = {
            "system": system.name,
            "file": str(system.path),
            "complete": not failure,
            "reason": failure,
            "steps": system.steps,
            "completed_steps": len(result.time),
            "start_time": system.start_time,
            "step_size": system.step_size,
            "components": {name: c.source for name, c in system.components.items()},
            "not_the_loop": why,
            "signals": {name: _peak_rms(values) for name, values in result.values.items()},
            "missing": MISSING,
        }
        if real_time is not None:
            summary["real_time"] = result.real_time
        summary = stage.seal(SUMMARY, summary)
    return RunReport(out_dir, summary, replaced, deferral.signum is not None, deferral.signum)


def _peak_rms(values):
    values = np.asarray(values, dtype=float)
    if not values.size:
        return {"peak": None, "rms": None}
    return {"peak": float(np.max(np.abs(values))), "rms": float(np.sqrt(np.mean(values ** 2)))}
