"""The main job: co-simulate a scenario with the FMUs, controlled and passive, and write the results.

Writes into the output folder, as one result set (:mod:`.result_set`): ``result.csv`` (controlled),
``passive.csv``, ``time_histories.png`` (the paper's Figure 2 layout), ``acceleration_psd.png`` and
``summary.json``, which names the run id and the SHA-256 of every other file. When an FMU fails
part-way, or SIGINT or SIGTERM stops the run (at a step boundary), the rows computed so far are still
written and ``summary.json`` says ``"complete": false`` and why; the passive run is not started
after an interruption.

The rows are streamed: each co-simulation writes into a :class:`~.recorder.RunRecorder`, which
writes the CSV and keeps the statistics and plot data as the run goes, so memory stays flat
whatever the duration.
"""

from dataclasses import dataclass
from pathlib import Path

from ..common import interrupts
from ..common.memory import check_run
from ..common.progress import bar as progress_bar
from ..fmi.controlled_passive import controlled_then_passive
from ..fmi.system import ensure_family
from ..reports import plots, result_set
from ..reports.metrics import reductions
from ..reports.recorder import RunRecorder
from ..reports.summary import design_summary

SUMMARY = "summary.json"
OUTPUTS = ("result.csv", "passive.csv", "time_histories.png", "acceleration_psd.png", SUMMARY)
CSV = {"controlled": "result.csv", "passive": "passive.csv"}  # each run's rows


@dataclass
class RunReport:
    """What a run wrote: its folder, the summary, whether it replaced earlier results and was interrupted.

    ``signum`` is the signal that interrupted it (SIGINT, SIGTERM), or None. A signal that arrives
    after the last step still leaves a complete set, with ``interrupted`` true.
    """

    out_dir: Path
    summary: dict
    replaced: bool

    interrupted: bool = False
    signum: int = None

    @property
    def complete(self):
        return self.summary["complete"]


def run_scenario(scenario, out_dir, fmu_dir=None, progress=False, family="python", loop=None, real_time=None,
                 started=None):
    """Run ``scenario`` controlled and passive through the FMUs of ``family`` ("python" or
    "native", built into ``fmu_dir`` or the family's default folder); write the results to ``out_dir``.

    ``loop`` (a :class:`~.fmi.system.Loop`, e.g. an SSP's) gives the FMUs, their parameter values
    and connections instead of the ones built into ``fmu_dir``. ``real_time``: a factor > 0 paces
    the controlled run on the wall clock (the passive reference after it runs unpaced); its figures
    go to the summary's ``real_time``. ``started`` (a function of no arguments) is called once the input
    is checked and the output folder held, before the FMUs are built and run. Returns a :class:`RunReport`.
    Scenario errors, a memory need over the limit, and an output folder that is in use or holds
    other files raise before anything is written.
    """
    check_run(scenario)  # memory: before the design allocates anything
    ds = design_summary(scenario)  # design errors are input errors: raise before any FMU runs
    out_dir = Path(out_dir)
    with interrupts.deferred() as deferral, result_set.staged(out_dir, OUTPUTS) as stage:
        if started is not None:
            started()
        if loop is None:  # built before the progress bar starts: a build says so on lines of its own
            ensure_family(family, fmu_dir, progress=progress)
        replaced = any((out_dir / name).exists() for name in OUTPUTS)
        summary = write_run(scenario, stage, stage.path, fmu_dir, progress, ds, family, loop, real_time)
    return RunReport(out_dir, summary, replaced, deferral.signum is not None, deferral.signum)


def write_run(scenario, stage, folder, fmu_dir=None, progress=False, ds=None, family="python", loop=None,
              real_time=None):
    """Co-simulate ``scenario`` and write its files into ``folder`` of the result set ``stage``.

    ``folder`` is the stage's folder or a sub-folder of it; its ``summary.json`` is sealed with the
    stage's run id; ``family``, ``loop`` and ``real_time`` as for :func:`run_scenario`. Returns the summary.
    """
    ds = design_summary(scenario) if ds is None else ds
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    bar = progress_bar(2 * (scenario.steps + 1), scenario.name) if progress else None
    try:
        outcome = controlled_then_passive(
            scenario, lambda label: RunRecorder(folder / CSV[label], scenario, scenario.steps + 1),
            fmu_dir=fmu_dir, family=family, loop=loop, real_time=real_time, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    runs, failures, paced = outcome.sinks, outcome.failures, outcome.real_time
    if not runs:  # interrupted before the first co-simulation began
        failures.append(f"interrupted by {interrupts.by(interrupts.pending())} before the co-simulation began")
        runs["controlled"] = RunRecorder(folder / "result.csv", scenario, scenario.steps + 1)
        runs["controlled"].close()
    controlled, base = runs["controlled"], runs.get("passive")

    summary = {
        "scenario": scenario.name,
        "complete": not failures,
        "reason": "; ".join(failures),
        "steps": scenario.steps,
        "sample_time": scenario.controller.sample_time,
        "design": {k: ds[k] for k in ("delay", "preview", "plant_delay", "performance_index",
                                      "augmented_state_dimension", "stable")},
        "analytic_rms": {"controlled": ds["rms"], "passive": ds["passive_rms"],
                         "note": "steady state on the random road the design assumes"},
    }
    if real_time is not None:
        summary["real_time"] = paced
    for label, recorder in runs.items():
        summary[label] = recorder.metrics()
    if "controlled" in summary and "passive" in summary:
        summary["reduction_percent"] = reductions(summary["controlled"], summary["passive"])

    c = scenario.controller
    title = (f"{scenario.name}: design delay {c.delay:g} s, plant delay {scenario.true_delay:g} s, "
             f"preview {c.preview:g} s")
    if failures:
        title += "\nINCOMPLETE: " + ", ".join(
            f"{label} " + (f"to t = {(r.rows - 1) * c.sample_time:g} s" if r.rows else "no rows")
            for label, r in runs.items()) + f" of {scenario.duration:g} s"
    plots.time_histories(folder / "time_histories.png", controlled.trace, base and base.trace, title,
                         limits=plots.limits(scenario.vehicle, summary), complete=not failures)
    plots.acceleration_psd(folder / "acceleration_psd.png", controlled.psd, base and base.psd, title,
                           complete=not failures)
    return stage.seal(SUMMARY, summary, folder)
