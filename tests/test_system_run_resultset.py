"""``run --system`` on an SSP that is not the project's loop writes one result set, as ``run`` does.

Its folder is sealed (``summary.json`` names the run id and the SHA-256 of ``result.csv``), written
under the lock beside it and swapped into place, so ``suspension-preview check`` accepts it; a run that
fails part-way or is interrupted keeps its rows, marked incomplete, and is still one consistent set.
"""

import json
import signal

from suspension_preview.commands.cli import main
from suspension_preview.commands.system_run import run_system
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.ssp import SystemOptions, write_ssp
from suspension_preview.reports.result_set import lock_path, sha256

from helpers import signal_in_exchange


def passive_car(fmu_dir, path, step_size=0.01, stop_time=1.0):
    """An SSP of the road and the plant alone (no controller: its command input left at 0), wired by equal
    names: a system that is not the project's loop."""
    sc = paper_bump()
    paths, values = fmu_paths(fmu_dir), start_values(sc)
    return write_ssp(path, {"road": paths["road"], "plant": paths["plant"]},
                     {"road": values["road"], "plant": values["plant"]},
                     SystemOptions("PassiveCar", sc.name, start_time=0.0, stop_time=stop_time, step_size=step_size))


def check_says(folder, capsys):
    """``suspension-preview check FOLDER``: its exit code and its stdout."""
    capsys.readouterr()
    code = main(["check", str(folder)])
    return code, capsys.readouterr().out


def test_a_system_that_is_not_the_loop_writes_a_set_that_check_accepts(fmu_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--system", str(passive_car(fmu_dir, tmp_path / "road.ssp")), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["not_the_loop"]
    assert sorted(p.name for p in out.iterdir()) == ["result.csv", "summary.json"]
    assert summary["files"] == {"result.csv": sha256(out / "result.csv")}
    assert not lock_path(out).exists() and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    code, text = check_says(out, capsys)
    assert (code, text) == (0, f"{out}: one consistent result set, run {summary['run_id']}\n")


def test_a_second_system_run_replaces_the_first_set_whole(fmu_dir, tmp_path, capsys):
    """A run of the loop, then a system that is not the loop into the same folder: the loop's files go."""
    out = tmp_path / "out"
    assert main(["run", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    assert main(["run", "--system", str(passive_car(fmu_dir, tmp_path / "road.ssp")), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.csv", "summary.json"]
    assert check_says(out, capsys)[0] == 0


def test_a_system_that_fails_part_way_is_a_set_marked_incomplete(fmu_dir, tmp_path, capsys):
    """A step size the FMUs refuse (0.02 s, not its sample time): the first row is kept, exit 1, check 0."""
    out = tmp_path / "out"
    path = passive_car(fmu_dir, tmp_path / "coarse.ssp", step_size=0.02)
    assert main(["run", "--system", str(path), "--out", str(out)]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["complete"] and summary["completed_steps"] == 1 and "doStep at t=0.0 s" in summary["reason"]
    code, text = check_says(out, capsys)
    assert (code, text) == (0, f"{out}: one consistent result set, run {summary['run_id']} (marked incomplete)\n")


def test_an_interrupted_system_run_keeps_its_rows_and_names_the_signal(fmu_dir, tmp_path, monkeypatch):
    """SIGINT during step 20: steps 0..20 are done (the signal is deferred while FMU code runs), the set is
    sealed and marked incomplete, and the report carries the signal (the command's exit 130)."""
    from suspension_preview.reports.result_set import check

    signal_in_exchange(monkeypatch, signal.SIGINT, 20)
    out = tmp_path / "out"
    report = run_system(passive_car(fmu_dir, tmp_path / "road.ssp"), out)
    assert report.interrupted and report.signum == signal.SIGINT and not report.complete
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed_steps"] == 21 and "interrupted by the user" in summary["reason"]
    assert check(out) == []
