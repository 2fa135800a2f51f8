"""The main job: co-simulate a scenario with the FMUs, controlled and passive, and write the results.

Writes into the output folder: ``result.csv`` (controlled), ``passive.csv``, ``summary.json``,
``time_histories.png`` (the paper's Figure 2 layout) and ``acceleration_psd.png``. When an FMU
fails part-way the rows computed so far are still written and ``summary.json`` says
``"complete": false`` and why.

The rows are streamed: each co-simulation writes into a :class:`~.stream.RunRecorder`, which
writes the CSV and keeps the statistics and plot data as the run goes, so memory stays flat
whatever the duration.
"""

from dataclasses import dataclass
from pathlib import Path

from . import plots
from .fmi.build import DEFAULT_DIR
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .metrics import reductions
from .results import write_json
from .stream import RunRecorder
from .summary import design_summary

OUTPUTS = ("result.csv", "passive.csv", "summary.json", "time_histories.png", "acceleration_psd.png")


@dataclass
class RunReport:
    """What a run wrote: its folder, the summary, whether it replaced earlier results and was interrupted."""

    out_dir: Path
    summary: dict
    replaced: bool

    interrupted: bool = False

    @property
    def complete(self):
        return self.summary["complete"]


def run_scenario(scenario, out_dir, fmu_dir=DEFAULT_DIR, progress=False):
    """Run ``scenario`` controlled and passive through the FMUs; write the results to ``out_dir``.

    Returns a :class:`RunReport`. Scenario errors raise before anything is written.
    """
    ds = design_summary(scenario)  # design errors are input errors: raise before any FMU runs
    out_dir = Path(out_dir)
    replaced = any((out_dir / name).exists() for name in OUTPUTS)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs, failures, interrupted = {}, [], False
    for label, is_passive, csv in (("controlled", False, "result.csv"), ("passive", True, "passive.csv")):
        runs[label] = recorder = RunRecorder(out_dir / csv, scenario, scenario.steps + 1)
        try:
            cosimulate(scenario, fmu_dir, passive=is_passive, progress=progress, sink=recorder)
        except CosimError as exc:
            failures.append(f"{label}: {exc}")
            if exc.interrupted:
                interrupted = True
                break
        finally:
            recorder.close()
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
    for label, recorder in runs.items():
        summary[label] = recorder.metrics()
    if "controlled" in summary and "passive" in summary:
        summary["reduction_percent"] = reductions(summary["controlled"], summary["passive"])
    write_json(out_dir / "summary.json", summary)

    c = scenario.controller
    title = (f"{scenario.name}: design delay {c.delay:g} s, plant delay {scenario.true_delay:g} s, "
             f"preview {c.preview:g} s")
    if failures:
        title += "\nINCOMPLETE: " + ", ".join(
            f"{label} " + (f"to t = {(r.rows - 1) * c.sample_time:g} s" if r.rows else "no rows")
            for label, r in runs.items()) + f" of {scenario.duration:g} s"
    plots.time_histories(out_dir / "time_histories.png", controlled.trace, base and base.trace, title,
                         limits=plots.limits(scenario.vehicle, summary), complete=not failures)
    plots.acceleration_psd(out_dir / "acceleration_psd.png", controlled.psd, base and base.psd, title,
                           complete=not failures)
    return RunReport(out_dir, summary, replaced, interrupted)
