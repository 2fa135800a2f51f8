"""The main job: co-simulate a scenario with the FMUs, controlled and passive, and write the results.

Writes into the output folder: ``result.csv`` (controlled), ``passive.csv``, ``summary.json``,
``time_histories.png`` (the paper's Figure 2 layout) and ``acceleration_psd.png``. When an FMU
fails part-way the rows computed so far are still written and ``summary.json`` says
``"complete": false`` and why.
"""

from dataclasses import dataclass
from pathlib import Path

from . import plots
from .fmi.master import CosimError
from .fmi.system import cosimulate
from .metrics import reductions, ride_metrics
from .results import write_csv, write_json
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


def run_scenario(scenario, out_dir, fmu_dir=None, progress=False, family="python", loop=None):
    """Run ``scenario`` controlled and passive through the FMUs of ``family`` ("python" or
    "native", built into ``fmu_dir`` or the family's default folder); write the results to ``out_dir``.

    ``loop`` (a :class:`~.fmi.system.Loop`, e.g. an SSP's) gives the FMUs, their parameter values
    and connections instead of the ones built into ``fmu_dir``. Returns a :class:`RunReport`.
    Scenario errors raise before anything is written.
    """
    ds = design_summary(scenario)  # design errors are input errors: raise before any FMU runs
    out_dir = Path(out_dir)
    replaced = any((out_dir / name).exists() for name in OUTPUTS)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs, failures, interrupted = {}, [], False
    for label, is_passive in (("controlled", False), ("passive", True)):
        try:
            runs[label] = cosimulate(scenario, fmu_dir, passive=is_passive, progress=progress, family=family,
                                     loop=loop)
        except CosimError as exc:
            runs[label] = exc.result
            failures.append(f"{label}: {exc}")
            if exc.interrupted:
                interrupted = True
                runs.setdefault("passive", None)
                break
    controlled, base = runs["controlled"], runs["passive"]
    for name, result in (("result.csv", controlled), ("passive.csv", base)):
        if result is not None:
            write_csv(out_dir / name, result.time, result.values)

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
    write_json(out_dir / "summary.json", summary)

    title = f"{scenario.name}: delay {scenario.controller.delay:g} s, preview {scenario.controller.preview:g} s"
    plots.time_histories(out_dir / "time_histories.png", controlled, base, title)
    plots.acceleration_psd(out_dir / "acceleration_psd.png", controlled, base, scenario.controller.sample_time, title)
    return RunReport(out_dir, summary, replaced, interrupted)


def _with_zero_force(result):
    values = dict(result.values)
    values.setdefault("control_force", 0.0 * values["body_acceleration"])
    return values
