"""Controlled, then passive: the one function that co-simulates a scenario both ways.

:func:`controlled_then_passive` runs the FMUs through the master, first with the controller, then
without it (the plant's command input left at 0), each run's rows going to its own sink as the run
goes (a :class:`~.recorder.RunRecorder`, with or without a CSV) or, without sinks, kept in memory in
the master's :class:`~.fmi.master.Result`. ``run`` (:func:`~.run.write_run`) writes its result set
from it, a sweep's ``cosim`` cell takes its ride metrics from it, and ``reproduce``'s co-simulated
cells take their peaks and Figure 2's histories from it.

The rules, the same for every caller: an FMU that fails part-way stops that run, its rows so far are
kept and the failure is recorded (``"controlled: <why>"``); a SIGINT or SIGTERM (deferred to a step
boundary, :mod:`.interrupts`) stops the run under way and the passive run is not started after it.
"""

from dataclasses import dataclass, field

from ..common import interrupts
from .master import CosimError
from .system import cosimulate

#: The two runs, in the order they run: label and whether the controller is left out.
RUNS = (("controlled", False), ("passive", True))


@dataclass
class Outcome:
    """What :func:`controlled_then_passive` ran.

    Attributes
    ----------
    sinks : dict     label -> the sink its rows went to, for every run begun (None without sinks)
    results : dict   label -> the master's :class:`~.fmi.master.Result` (the rows so far when it failed)
    errors : dict    label -> the :class:`~.fmi.master.CosimError` that stopped it
    real_time : dict or None  the paced run's figures (``real_time`` given), else None
    """

    sinks: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    real_time: dict = None

    @property
    def failures(self):
        """``"<label>: <why>"`` of every run that stopped, in the order they ran."""
        return [f"{label}: {exc}" for label, exc in self.errors.items()]


def controlled_then_passive(scenario, sink=None, labels=("controlled", "passive"), fmu_dir=None, family="python",
                            loop=None, real_time=None, progress=False):
    """Co-simulate ``scenario`` controlled, then passive.

    Parameters
    ----------
    scenario : Scenario
    sink : callable, optional
        ``sink(label)`` gives the sink of that run's rows (see :meth:`~.fmi.master.Master.run`), called
        as the run starts and closed (``sink.close()``) when it ends; None keeps the rows in the results.
    labels : tuple of str
        Which of ``controlled`` and ``passive`` to run (in that order).
    fmu_dir, family, loop
        The FMUs (:func:`~.fmi.system.cosimulate`).
    real_time : float, optional
        Pace the controlled run on the wall clock at this factor (the passive run is never paced).
    progress : progress bar or bool, optional
        Updated by both runs (:func:`~.fmi.system.cosimulate`).

    Returns
    -------
    Outcome
    """
    out = Outcome()
    for label, without_controller in RUNS:
        if label not in labels:
            continue
        if interrupts.pending() is not None:  # never start the passive run after an interrupt
            break
        recorder = out.sinks[label] = None if sink is None else sink(label)
        pace = None if without_controller else real_time
        try:
            out.results[label] = cosimulate(scenario, fmu_dir, without_controller=without_controller,
                                            progress=progress, family=family, loop=loop, sink=recorder,
                                            real_time=pace)
        except CosimError as exc:
            out.errors[label] = exc
            out.results[label] = exc.result
            if exc.interrupted:
                break
        finally:
            if recorder is not None:
                recorder.close()
            if pace is not None and out.results.get(label) is not None:
                out.real_time = out.results[label].real_time
    return out
