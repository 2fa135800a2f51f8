"""`run --real-time` on a bench: wake-up lateness, each overrun's cause, --rt-priority, --cpu, locked memory.

The attribution is tested on the simulated clock of test_realtime (exact); the scheduling on short paced runs
of the paper's bump, whose figures are checked for consistency only (never for speed).
"""

import errno
import json
import os

import pytest

from suspension_preview.commands import cli
from suspension_preview.commands.run import run_scenario
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi import master as master_module
from suspension_preview.fmi import pacing, scheduling
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.pacing import CAUSES, Pacer
from suspension_preview.fmi.scheduling import RealTime
from suspension_preview.fmi.ssp import write_loop
from helpers import FakeClock

FIFO_MIN, FIFO_MAX = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
CPUS = sorted(os.sched_getaffinity(0))
CPUS_TEXT = scheduling._cpus_text(CPUS)  # tested below
PRIORITY_RULE = f"--rt-priority must be an integer in {FIFO_MIN}..{FIFO_MAX} (SCHED_FIFO's priorities on this system)"
CPU_RULE = f"--cpu must be one of the CPUs this process may run on ({CPUS_TEXT})"
root = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root (CAP_SYS_NICE, CAP_IPC_LOCK)")


class OversleepingClock(FakeClock):
    """A simulated clock whose next sleep lasts ``oversleep`` ns longer than asked (a late wake-up)."""

    oversleep = 0

    def sleep(self, seconds):
        super().sleep(seconds)
        self.now += self.oversleep
        self.oversleep = 0


def paced_with_late_wake_ups(monkeypatch, steps, period_s=0.01):
    """``steps``: per step (oversleep before it, its duration), in ns; one part per step."""
    clock = OversleepingClock()
    monkeypatch.setattr(pacing.time, "sleep", clock.sleep)
    pacer = Pacer(period_s, 1.0, [], clock=clock, stolen=lambda: None)  # the step: one part
    for k, (oversleep, duration) in enumerate(steps):
        clock.oversleep = oversleep
        pacer.start(k)
        clock.now += duration
        pacer.mark()
        pacer.finish(k)
    return pacer.summary(pacer.end())


def test_each_overrun_is_put_down_to_its_cause(monkeypatch):
    ms = 1_000_000
    steps = [(0, 1 * ms)] * 20
    steps[3] = (int(9.5 * ms), 1 * ms)  # wakes 9.5 ms after its slot [30, 40) ms starts, ends at 40.5: 0.5 ms late
    steps[6] = (0, 12 * ms)  # 12 ms in a 10 ms slot: 2 ms late; step 7 starts at 72 ms and ends in time
    steps[10] = (0, 25 * ms)  # ends at 125 ms, 15 ms late; step 11 starts at once and ends at 126 ms, 6 ms late
    steps[15] = (int(0.5 * ms), int(9.8 * ms))  # fits its slot by 0.2 ms but wakes 0.5 ms late: 0.3 ms late
    figures = paced_with_late_wake_ups(monkeypatch, steps)
    causes = figures["overrun_causes"]
    assert figures["overruns"] == 5 == sum(causes[c]["count"] for c in CAUSES)
    assert causes["late_wake_up"] == {"count": 2, "worst_lateness": pytest.approx(0.5e-3, abs=1e-12)}
    assert causes["long_step"] == {"count": 2, "worst_lateness": pytest.approx(15e-3, abs=1e-12)}
    assert causes["carried_over"] == {"count": 1, "worst_lateness": pytest.approx(6e-3, abs=1e-12)}
    assert figures["worst_lateness"] == pytest.approx(15e-3, abs=1e-12)
    # The wake-up lateness runs from when the master was ready (step 11: the end of step 10, not its slot's
    # start 15 ms earlier), so its maximum is step 3's oversleep; every other step woke on time (1 ns bin).
    wake = figures["wake_up_lateness"]
    assert wake["max"] == pytest.approx(9.5e-3, abs=1e-12)
    assert wake["p50"] == pytest.approx(pacing.RATIO * 1e-9, rel=1e-12)  # the upper edge of the 1 ns bin
    assert wake["fraction_of_sample_time"]["max"] == pytest.approx(0.95, abs=1e-9)


def test_an_on_time_run_has_no_wake_up_lateness_and_no_cause(monkeypatch):
    figures = paced_with_late_wake_ups(monkeypatch, [(0, 3_000_000)] * 10)
    assert figures["overruns"] == 0
    assert all(figures["overrun_causes"][c] == {"count": 0, "worst_lateness": 0.0} for c in CAUSES)
    assert figures["wake_up_lateness"]["max"] == pytest.approx(1e-9, abs=1e-12)


@pytest.mark.parametrize("options, message", [
    (["--real-time", "--rt-priority", "0"], f"{PRIORITY_RULE}, got '0'"),
    (["--real-time", "--rt-priority", str(FIFO_MAX + 1)], f"{PRIORITY_RULE}, got '{FIFO_MAX + 1}'"),
    (["--real-time", "--rt-priority", "high"], f"{PRIORITY_RULE}, got 'high'"),
    (["--real-time", "--rt-priority", "1.5"], f"{PRIORITY_RULE}, got '1.5'"),
    (["--real-time", "--cpu", str(max(CPUS) + 1)], f"{CPU_RULE}, got '{max(CPUS) + 1}'"),
    (["--real-time", "--cpu", "-1"], f"{CPU_RULE}, got '-1'"),
    (["--real-time", "--cpu", "first"], f"{CPU_RULE}, got 'first'"),
    (["--rt-priority", "10"], "--rt-priority 10 needs --real-time (it applies to the paced run)"),
    (["--cpu", "0"], "--cpu 0 needs --real-time (it applies to the paced run)"),
])
def test_bad_scheduling_options_are_refused_in_one_line_before_any_work(options, message, tmp_path, capsys):
    out = tmp_path / "never"
    assert cli.main(["run", *options, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"suspension-preview run: error: {message}\n"
    assert captured.out == "" and not out.exists()


def test_the_allowed_cpus_are_named_in_ranges():
    assert scheduling._cpus_text({1, 0}) == "0, 1"
    assert scheduling._cpus_text(set(range(64))) == "0-63"
    assert scheduling._cpus_text({0, 2, 4, 5, 6, 7, 9, 10}) == "0, 2, 4-7, 9, 10"


def test_a_priority_the_system_does_not_permit_is_refused_naming_the_capability(monkeypatch, tmp_path, capsys):
    def refused(pid, policy, param):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refused)
    out = tmp_path / "never"
    assert cli.main(["run", "--real-time", "--rt-priority", "20", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err == ("suspension-preview run: error: --rt-priority 20 is not permitted: SCHED_FIFO needs "
                            "CAP_SYS_NICE (run as root) or an RLIMIT_RTPRIO of at least 20 (ulimit -r)\n")
    assert captured.out == "" and not out.exists()


def test_a_cpu_the_system_does_not_permit_is_refused(monkeypatch, tmp_path, capsys):
    def refused(pid, cpus):
        raise OSError(errno.EINVAL, "Invalid argument")

    monkeypatch.setattr(os, "sched_setaffinity", refused)
    out = tmp_path / "never"
    assert cli.main(["run", "--real-time", "--cpu", str(CPUS[0]), "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"suspension-preview run: error: --cpu {CPUS[0]} is not permitted: Invalid argument\n"
    assert not out.exists()


def scheduling_in_exchanges(monkeypatch):
    """Record, from inside every exchange of the master, how many FMUs it runs and the thread's policy,
    priority and CPUs (the masters step in Python, whose every step goes through ``Master.exchange``)."""
    real, seen = master_module.Master.exchange, []
    monkeypatch.setattr(master_module, "STEPPER", "python")

    def exchange(self):
        seen.append((len(self.instances), os.sched_getscheduler(0), os.sched_getparam(0).sched_priority,
                     frozenset(os.sched_getaffinity(0))))
        return real(self)

    monkeypatch.setattr(master_module.Master, "exchange", exchange)
    return seen


def assert_consistent(rt):
    """A paced run's figures agree with each other: ordered percentiles, causes adding up to the overruns."""
    for figures in (rt["wake_up_lateness"], rt["latency"]["macro_step"]):
        assert 0 < figures["p50"] <= figures["p99"] <= figures["p99.9"] <= figures["max"], figures
        assert figures["fraction_of_sample_time"]["max"] == pytest.approx(figures["max"] / rt["period"], rel=1e-12)
    causes = rt["overrun_causes"]
    assert sorted(causes) == sorted(CAUSES)
    assert sum(c["count"] for c in causes.values()) == rt["overruns"]
    assert max(c["worst_lateness"] for c in causes.values()) == rt["worst_lateness"]
    assert all((c["count"] == 0) == (c["worst_lateness"] == 0) for c in causes.values()), causes


@root
def test_the_paced_run_has_sched_fifo_on_its_cpu_and_the_passive_run_its_old_policy(monkeypatch, tmp_path, fmu_dir):
    before = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
    assert before[0] != os.SCHED_FIFO
    seen = scheduling_in_exchanges(monkeypatch)
    cpu = CPUS[-1]
    scenario = paper_bump().replace({"simulation.duration": 0.5})
    report = run_scenario(scenario, tmp_path / "out", fmu_dir, real_time=RealTime(1.0, priority=10, cpu=cpu))
    assert report.complete
    controlled = [s[1:] for s in seen if s[0] == 3]
    passive = [s[1:] for s in seen if s[0] == 2]
    assert len(controlled) == len(passive) == scenario.steps + 1  # the initial exchange, then steps 1 .. n
    assert set(controlled) == {(os.SCHED_FIFO, 10, frozenset({cpu}))}
    assert set(passive) == {(before[0], before[1].sched_priority, frozenset(before[2]))}
    assert (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0)) == before
    rt = json.loads((tmp_path / "out" / "summary.json").read_text())["real_time"]
    assert (rt["policy"], rt["rt_priority"], rt["cpu"]) == ("SCHED_FIFO", 10, cpu)
    assert rt["memory_locked"] is True and "mlockall" in rt["memory_locked_reason"]
    assert rt["steps"] == scenario.steps
    assert_consistent(rt)
    lines = cli._real_time_lines(rt)
    assert lines[1].startswith("real time: wake-up lateness p50 ")
    assert lines[1].endswith(f"; SCHED_FIFO priority 10, CPU {cpu}, memory locked")


def test_a_paced_run_without_options_keeps_its_thread_and_says_why_memory_is_not_locked(monkeypatch, tmp_path,
                                                                                      fmu_dir):
    """Where mlockall is refused (here: made to fail), the run goes on unlocked and the summary says why."""
    monkeypatch.setattr("suspension_preview.fmi.scheduling.lock_memory",
                        lambda: (False, "mlockall refused (ENOMEM): needs CAP_IPC_LOCK"))
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    seen = scheduling_in_exchanges(monkeypatch)
    report = run_scenario(paper_bump().replace({"simulation.duration": 0.3}), tmp_path / "out", fmu_dir,
                          real_time=1.0)
    assert report.complete
    assert {(s[1], s[3]) for s in seen} == {(before[0], frozenset(before[1]))}
    rt = report.summary["real_time"]
    assert (rt["rt_priority"], rt["cpu"], rt["memory_locked"]) == (None, None, False)
    assert rt["memory_locked_reason"] == "mlockall refused (ENOMEM): needs CAP_IPC_LOCK"
    assert_consistent(rt)


@root
def test_run_system_takes_the_scheduling_options(monkeypatch, tmp_path, fmu_dir, capsys):
    scenario = paper_bump().replace({"simulation.duration": 0.3})
    ssp = write_loop(tmp_path / "loop.ssp", scenario, fmu_paths(fmu_dir))
    seen = scheduling_in_exchanges(monkeypatch)
    out = tmp_path / "out"
    code = cli.main(["run", "--system", str(ssp), "--out", str(out), "--real-time", "--rt-priority", "5",
                     "--cpu", str(CPUS[0])])
    assert code == 0, capsys.readouterr().err
    assert (os.SCHED_FIFO, 5, frozenset({CPUS[0]})) in {s[1:] for s in seen if s[0] == 3}
    assert os.sched_getscheduler(0) != os.SCHED_FIFO
    rt = json.loads((out / "summary.json").read_text())["real_time"]
    assert (rt["policy"], rt["rt_priority"], rt["cpu"], rt["memory_locked"]) == ("SCHED_FIFO", 5, CPUS[0], True)
    assert_consistent(rt)
    assert f"SCHED_FIFO priority 5, CPU {CPUS[0]}, memory locked" in capsys.readouterr().out
