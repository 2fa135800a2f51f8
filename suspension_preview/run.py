"""The main job: co-simulate a scenario with the FMUs, controlled and passive, and write the results.

Writes into the output folder, as one result set (:mod:`.resultset`): ``result.csv`` (controlled),
``passive.csv``, ``time_histories.png`` (the paper's Figure 2 layout), ``acceleration_psd.png`` and
``summary.json``, which names the run id and the SHA-256 of every other file. When an FMU fails
part-way, or SIGINT or SIGTERM stops the run (at a step boundary), the rows computed so far are still
written and ``summary.json`` says ``"complete": false`` and why; the passive run is not started
after an interruption.
"""

from dataclasses import dataclass
from pathlib import Path

from . import interrupts, plots, resultset
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .metrics import reductions, ride_metrics
from .progress import bar as progress_bar
from .results import write_csv
from .summary import design_summary

SUMMARY = "summary.json"
OUTPUTS = ("result.csv", "passive.csv", "time_histories.png", "acceleration_psd.png", SUMMARY)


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


def run_scenario(scenario, out_dir, fmu_dir=None, progress=False, family="python", loop=None):
    """Run ``scenario`` controlled and passive through the FMUs of ``family`` ("python" or
    "native", built into ``fmu_dir`` or the family's default folder); write the results to ``out_dir``.

    ``loop`` (a :class:`~.fmi.system.Loop`, e.g. an SSP's) gives the FMUs, their parameter values
    and connections instead of the ones built into ``fmu_dir``. Returns a :class:`RunReport`.
    Scenario errors, a memory need over the limit, and an output folder that is in use or holds
    other files raise before anything is written.
    """
    from .memory import check_run

    check_run(scenario)  # memory: before the design allocates anything
    ds = design_summary(scenario)  # design errors are input errors: raise before any FMU runs
    out_dir = Path(out_dir)
    with interrupts.deferred() as deferral, resultset.staged(out_dir, OUTPUTS) as stage:
        replaced = any((out_dir / name).exists() for name in OUTPUTS)
        summary = write_run(scenario, stage, stage.path, fmu_dir, progress, ds, family, loop)
    return RunReport(out_dir, summary, replaced, deferral.signum is not None, deferral.signum)


def write_run(scenario, stage, folder, fmu_dir=None, progress=False, ds=None, family="python", loop=None):
    """Co-simulate ``scenario`` and write its files into ``folder`` of the result set ``stage``.

    ``folder`` is the stage's folder or a sub-folder of it (reproduce's ``figure2/``); its
    ``summary.json`` is sealed with the stage's run id; ``family`` and ``loop`` as for
    :func:`run_scenario`. Returns the summary.
    """
    ds = design_summary(scenario) if ds is None else ds
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    runs, failures = {}, []
    bar = progress_bar(2 * scenario.steps, scenario.name) if progress else None
    try:
        for label, is_passive in (("controlled", False), ("passive", True)):
            if interrupts.pending() is not None:  # never start the passive run after an interrupt
                break
            try:
                runs[label] = cosimulate(scenario, fmu_dir, passive=is_passive, progress=bar, family=family, loop=loop)
            except CosimError as exc:
                runs[label] = exc.result
                failures.append(f"{label}: {exc}")
                if exc.interrupted:
                    break
    finally:
        if bar is not None:
            bar.close()
    controlled, base = runs.get("controlled"), runs.get("passive")
    if not runs:  # interrupted before the first co-simulation began
        failures.append(f"interrupted by {interrupts.by(interrupts.pending())} before the co-simulation began")
    for name, result in (("result.csv", controlled), ("passive.csv", base)):
        if result is not None:
            write_csv(folder / name, result.time, result.values)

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
    for label, result in runs.items():
        if result is not None:
            summary[label] = {"completed_steps": len(result.time), **ride_metrics(_with_zero_force(result), scenario)}
    if "controlled" in summary and "passive" in summary:
        summary["reduction_percent"] = reductions(summary["controlled"], summary["passive"])

    title = f"{scenario.name}: delay {scenario.controller.delay:g} s, preview {scenario.controller.preview:g} s"
    plots.time_histories(folder / "time_histories.png", controlled, base, title)
    plots.acceleration_psd(folder / "acceleration_psd.png", controlled, base, scenario.controller.sample_time, title)
    return stage.seal(SUMMARY, summary, folder)


def _with_zero_force(result):
    values = dict(result.values)
    values.setdefault("control_force", 0.0 * values["body_acceleration"])
    return values
