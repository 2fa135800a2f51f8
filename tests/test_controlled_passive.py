"""controlled_then_passive: the one co-simulation of a scenario controlled, then passive, and its callers' rules."""

import json
import signal

import numpy as np

from suspension_preview.common import interrupts
from suspension_preview.core.scenario import Scenario
from suspension_preview.fmi.controlled_passive import controlled_then_passive
from suspension_preview.reports.recorder import RunRecorder
from suspension_preview.sweeps.cells import _cosim, ride_figures

from helpers import signal_in_exchange


def _short():
    return Scenario().replace({"simulation.duration": 0.5})


def test_a_sweep_cell_and_run_take_the_same_figures_from_the_same_runs(tmp_path, fmu_dir):
    """The cosim cell (recorders without a CSV) gives the ride metrics ``run`` writes to ``summary.json``."""
    from suspension_preview.commands.run import run_scenario

    sc = _short()
    summary = json.loads((run_scenario(sc, tmp_path / "run", fmu_dir).out_dir / "summary.json").read_text())
    cell = _cosim(sc, fmu_dir)
    assert cell["complete"] is True and cell["reason"] == ""
    expected = {**ride_figures(summary["controlled"]), **ride_figures(summary["passive"], "passive_")}
    assert {k: cell[k] for k in expected} == expected  # exact: the same rows into the same statistics
    assert not list(tmp_path.glob("**/*.tmp"))


def test_an_interrupt_in_the_controlled_run_leaves_the_passive_run_unstarted(monkeypatch, fmu_dir):
    """SIGINT at step 20 of the controlled run: its rows so far are kept, the passive run never begins,
    in a sweep cell as in ``run``."""
    sc = _short()
    signal_in_exchange(monkeypatch, signal.SIGINT, 20)
    with interrupts.deferred() as deferral:
        cell = _cosim(sc, fmu_dir)
    assert deferral.signum == signal.SIGINT
    assert cell["complete"] is False and cell["reason"].startswith("controlled: ")
    assert "passive" not in cell["reason"]  # not begun, so not failed either
    assert 0 < cell["samples"] <= 21
    assert not any(k.startswith("passive_") for k in cell)


def test_without_sinks_the_rows_stay_in_the_results(fmu_dir):
    """No sinks: each run's rows are in the master's result (as ``reproduce``'s cells read them)."""
    sc = _short()
    out = controlled_then_passive(sc, labels=("passive",), fmu_dir=fmu_dir)
    assert list(out.results) == ["passive"] and out.errors == {} and out.sinks == {"passive": None}
    assert len(out.results["passive"]["body_acceleration"]) == sc.steps + 1
    assert float(np.max(np.abs(out.results["passive"]["body_acceleration"]))) > 0.0


def test_a_recorder_without_a_csv_keeps_the_same_figures(tmp_path):
    """RunRecorder(None): the statistics of a recorder that writes its CSV, and no file."""
    sc = _short()
    rng = np.random.default_rng(7)
    n = sc.steps + 1
    values = {s: rng.standard_normal(n) for s in ("body_acceleration", "suspension_travel", "tire_deflection",
                                                  "control_force")}
    time = np.arange(n) * sc.controller.sample_time
    with_csv, without = RunRecorder(tmp_path / "r.csv", sc, n), RunRecorder(None, sc, n)
    for recorder in (with_csv, without):
        recorder.write(time[:10], {k: v[:10] for k, v in values.items()})
        recorder.write(time[10:], {k: v[10:] for k, v in values.items()})
        recorder.close()
    assert without.rows == with_csv.rows == n
    assert without.metrics() == with_csv.metrics()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]
