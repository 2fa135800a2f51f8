"""Result sets as units: staged, locked, sealed, swapped; concurrent runs, interrupts and kills.

The two heavy tests run the real command line (:func:`suspension_preview.commands.cli.main`) in processes
forked from a fork server that has done the imports once (``forked_cli``), two lanes at a time (the
machine has two cores), on a short bump scenario and a session-wide FMU build. Random moments are
seeded.
"""

import hashlib
import json
import os
import signal
import threading
import time

import numpy as np
import pytest

import forked_cli
from suspension_preview.common.errors import OutputBusyError, OutputError
from suspension_preview.reports.result_set import check, staged

SCENARIO = """# A short bump run for the tests that start many runs.
[road]
profile = "bump"
speed = 10.0
bump_start = 0.1
[controller]
preview = 0.1
[simulation]
duration = {duration}
"""


def _sealed(stage, files):
    for name, text in files.items():
        (stage.path / name).write_text(text)
    return stage.seal("summary.json", {"complete": True})


def test_a_set_replaces_the_earlier_one_only_when_sealed(tmp_path):
    out = tmp_path / "out"
    with staged(out, ("a.csv", "summary.json")) as stage:
        first = _sealed(stage, {"a.csv": "1\n"})
        assert not out.exists()  # nothing in place before the swap
    assert check(out) == [] and json.loads((out / "summary.json").read_text())["run_id"] == first["run_id"]
    assert first["files"] == {"a.csv": hashlib.sha256(b"1\n").hexdigest()}
    with pytest.raises(RuntimeError, match="failed"):
        with staged(out, ("a.csv", "summary.json")) as stage:
            (stage.path / "a.csv").write_text("2\n")
            raise RuntimeError("failed")
    assert (out / "a.csv").read_text() == "1\n" and check(out) == []  # the earlier set, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder, no lock file left


def test_a_mixed_folder_is_detected(tmp_path):
    out = tmp_path / "out"
    with staged(out, ("a.csv", "b.csv", "summary.json")) as stage:
        _sealed(stage, {"a.csv": "1\n", "b.csv": "2\n"})
    (out / "a.csv").write_text("another run's\n")
    (out / "b.csv").unlink()
    (out / "stray.png").write_text("")
    assert check(out) == ["stray.png is not listed in summary.json (another run's file?)",
                          "a.csv does not match its checksum in summary.json",
                          "b.csv is listed in summary.json but missing"]
    (out / "summary.json").write_text("{}")
    assert check(out)[0].startswith(f"{out / 'summary.json'}: no run id and checksums")


def test_a_second_writer_is_refused_and_leftovers_are_cleaned(tmp_path):
    out = tmp_path / "out"
    leftover = tmp_path / ".out.staging-20000101T000000Z-deadbeef"  # of a writer that was killed
    leftover.mkdir()
    (leftover / "result.csv").write_text("partial\n")
    with staged(out, ("summary.json",)) as stage:
        assert not leftover.exists()
        with pytest.raises(OutputBusyError, match=rf"^the output folder {out} is in use by another run "
                                                  rf"\(process {os.getpid()}\); it holds the lock out\.lock beside the folder$"):
            with staged(out, ("summary.json",)):
                pass
        stage.seal("summary.json")
    assert check(out) == []


def test_without_an_atomic_exchange_two_renames_and_a_kill_between_them_is_repaired(tmp_path, monkeypatch):
    """Where renameat2 is missing the swap is two renames; a writer killed between them leaves the earlier set
    under its old name, and the next writer puts it back before anything else."""
    from suspension_preview.reports import result_set as resultset

    monkeypatch.setattr(resultset, "_exchange", lambda a, b: False)
    out = tmp_path / "out"
    for text in ("1\n", "2\n"):
        with staged(out, ("a.csv", "summary.json")) as stage:
            _sealed(stage, {"a.csv": text})
    assert (out / "a.csv").read_text() == "2\n" and check(out) == []
    (tmp_path / ".out.old-19990101T000000Z-deadbeef").mkdir()  # an older leftover
    out.rename(tmp_path / ".out.old-20000101T000000Z-feedface")  # killed between the two renames
    with staged(out, ("a.csv", "summary.json")) as stage:
        assert (out / "a.csv").read_text() == "2\n" and check(out) == []  # the earlier set is back
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")) == [stage.path.name]
        _sealed(stage, {"a.csv": "3\n"})
    assert (out / "a.csv").read_text() == "3\n" and check(out) == []


@pytest.mark.parametrize("setup, message", [
    (lambda out: out.write_text("x"), r"is a file; give a folder"),
    (lambda out: (out.mkdir(), (out / "notes.txt").write_text("mine")),
     r"holds files that are not results of this command \(notes\.txt\)"),
])
def test_a_folder_that_is_not_a_result_set_is_never_replaced(tmp_path, setup, message):
    out = tmp_path / "out"
    setup(out)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(OutputError, match=message):
        with staged(out, ("summary.json",)):
            pass
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing created, nothing removed


# --- the command line, many times -------------------------------------------------------------------


@pytest.fixture(scope="module")
def fork_server():
    return forked_cli.context()


def _scenario(tmp_path, name, duration):
    path = tmp_path / f"{name}.toml"
    path.write_text(SCENARIO.format(duration=duration))
    return path


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def _lanes(work, lanes=2):
    """Run ``work(lane)`` for each lane in a thread of its own (the work is in child processes); re-raise."""
    errors = []

    def run(lane):
        try:
            work(lane)
        except BaseException as exc:  # noqa: BLE001  (re-raised in the test's thread below)
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(lane,)) for lane in range(lanes)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]


@pytest.mark.stress
def test_two_runs_into_one_folder_twenty_times(tmp_path, fmu_dir, fork_server):
    """Each time one run writes its complete, consistent set and the other is refused with one line, exit 2."""
    scenarios = {name: _scenario(tmp_path, name, 0.5) for name in ("first", "second")}
    started = time.monotonic()

    def lane(index):
        out = tmp_path / f"out{index}"
        previous = None
        for trial in range(10):
            logs = {name: tmp_path / f"{name}{index}.log" for name in scenarios}
            procs = {name: forked_cli.start(fork_server, ["run", str(path), "--out", str(out), "--fmu-dir",
                                                          str(fmu_dir)], logs[name])
                     for name, path in scenarios.items()}
            for p in procs.values():
                p.join(120)
            codes = {name: p.exitcode for name, p in procs.items()}
            winners = [name for name, code in codes.items() if code == 0]
            assert sorted(codes.values()) == [0, 2] and len(winners) == 1, (trial, codes)
            (loser,) = set(scenarios) - set(winners)
            refusal = logs[loser].read_text().strip().splitlines()
            assert len(refusal) == 1 and "is in use by another run" in refusal[0] and len(refusal[0]) < 300
            assert check(out) == [], trial
            summary = _summary(out)
            assert summary["scenario"] == winners[0] and summary["complete"] is True
            assert summary["run_id"] != previous
            previous = summary["run_id"]
        assert sorted(p.name for p in tmp_path.glob(f".out{index}.*")) == []  # no staging folder left

    forked_cli.cpu_seconds()
    _lanes(lane)
    print(f"\n20 concurrent pairs: {time.monotonic() - started:.1f} s, {forked_cli.cpu_seconds():.1f} CPU s in the runs")


def _wait_for(condition, timeout=120.0):
    """Poll ``condition()`` every 2 ms until it returns something true; returns it (None at the timeout)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        found = condition()
        if found:
            return found
        time.sleep(0.002)
    return None


@pytest.mark.stress
def test_interrupts_and_kills_leave_one_consistent_set(tmp_path, fmu_dir, fork_server):
    """SIGINT at 50 random moments of a run and SIGKILL at 20, into a folder holding an earlier complete set.

    After each: no crash; exit 130 after SIGINT; the folder holds one consistent set, that is the
    earlier one or (SIGINT) the new one, complete or marked incomplete, or (SIGKILL after the swap) the
    new complete one; after an interrupt inside the co-simulation the passive run was not started.

    Moments: half of the SIGINTs fall inside the co-simulations (a uniform delay after the run's staging
    folder appears, up to the time its co-simulations took in a measured run), the other half and every
    SIGKILL anywhere in a whole run (a uniform delay after the start, up to a measured run's duration).
    """
    scenario = _scenario(tmp_path, "long", 1.0)
    rng = np.random.default_rng(20260109)
    signals = [(signal.SIGINT, "co-simulation")] * 25 + [(signal.SIGINT, "run")] * 25 + [(signal.SIGKILL, "run")] * 20
    plan = [signals[i] for i in rng.permutation(len(signals))]
    fractions = rng.uniform(0.0, 1.0, len(plan))
    tally = {"not reached (the run had ended)": 0, "before the run began": 0, "mid co-simulation": 0,
             "after the last step": 0}
    started = time.monotonic()

    def run(out, log):
        return forked_cli.start(fork_server, ["run", str(scenario), "--out", str(out), "--fmu-dir", str(fmu_dir)],
                                log)

    def lane(index):
        out, log = tmp_path / f"out{index}", tmp_path / f"run{index}.log"

        def new_stage(known):
            return _wait_for(lambda: set(tmp_path.glob(f".out{index}.staging-*")) - known)

        for _ in range(2):  # the earlier complete set; the second run, warm, is the one measured
            t0 = time.monotonic()
            p = run(out, log)
            (stage,) = new_stage(set())
            t_stage = time.monotonic()
            _wait_for(lambda: (stage / "result.csv").exists() or p.exitcode is not None)
            cosimulation = time.monotonic() - t_stage
            p.join(120)
            whole = time.monotonic() - t0
            assert p.exitcode == 0 and check(out) == [] and _summary(out)["complete"] is True
        for trial in range(index, len(plan), 2):
            (signum, where), fraction = plan[trial], fractions[trial]
            earlier = _summary(out)["run_id"]
            known = set(tmp_path.glob(f".out{index}.staging-*"))  # left by a killed run
            p = run(out, log)
            if where == "co-simulation":
                assert new_stage(known), "no staging folder"
                time.sleep(fraction * cosimulation)
            else:
                time.sleep(fraction * whole)
            if p.exitcode is None:
                os.kill(p.pid, signum)
            else:
                tally["not reached (the run had ended)"] += 1
            p.join(120)
            assert p.exitcode is not None, "hung"
            assert check(out) == [], (trial, signum)
            summary = _summary(out)
            if signum == signal.SIGINT:
                assert p.exitcode in (130, 0), (trial, p.exitcode, log.read_text()[-2000:])
                if p.exitcode == 130:
                    if summary["run_id"] == earlier:  # stopped while reading its input: nothing written
                        tally["before the run began"] += 1
                    elif summary["complete"]:
                        tally["after the last step"] += 1
                    else:
                        tally["mid co-simulation"] += 1
                        assert "interrupted by the user" in summary["reason"]
                        if "controlled: " in summary["reason"]:
                            assert "passive" not in summary
            else:
                assert p.exitcode in (-signal.SIGKILL, 0), (trial, p.exitcode)
                assert summary["run_id"] == earlier or summary["complete"] is True
        p = run(out, log)  # a last run cleans what the kills left beside the folder
        p.join(120)
        assert p.exitcode == 0 and list(tmp_path.glob(f".out{index}.*")) == []

    forked_cli.cpu_seconds()
    _lanes(lane)
    print(f"\n50 SIGINT + 20 SIGKILL: {time.monotonic() - started:.1f} s, {forked_cli.cpu_seconds():.1f} CPU s in the "
          f"runs that were not killed; outcomes {tally}")
    assert tally["mid co-simulation"] >= 15  # the moments do reach inside the co-simulation


def test_the_check_command(tmp_path, capsys):
    from suspension_preview.commands.cli import main

    out = tmp_path / "out"
    with staged(out, ("a.csv", "summary.json")) as stage:
        sealed = _sealed(stage, {"a.csv": "1\n"})
    assert main(["check", str(out)]) == 0
    assert capsys.readouterr().out == f"{out}: one consistent result set, run {sealed['run_id']}\n"
    (out / "a.csv").write_text("2\n")
    assert main(["check", str(out)]) == 1
    assert capsys.readouterr().err == f"{out}: a.csv does not match its checksum in summary.json\n"
