"""`run --real-time`: pacing on the wall clock, overruns and step latencies.

The pacing arithmetic is tested on a simulated clock (exact); one run of the paper's bump is paced
on the real clock for 10 s.
"""

import json
import signal
import time

import numpy as np
import pytest

from helpers import FakeClock, signal_in_exchange
from suspension_preview.commands import cli
from suspension_preview.commands.run import run_scenario
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi import pacing
from suspension_preview.fmi.pacing import Latencies, Pacer


def paced(monkeypatch, durations_ns, period_s=0.01, names=("road", "plant")):
    """Run a pacer through steps whose parts take ``durations_ns[k]`` (exchange, then each FMU)."""
    clock = FakeClock()
    monkeypatch.setattr(pacing.time, "sleep", clock.sleep)
    pacer = Pacer(period_s, 1.0, names, clock=clock, stolen=lambda: 7 * clock.now // 100)  # 7 % of the time
    for k, parts in enumerate(durations_ns):
        pacer.start(k)
        for d in parts:
            clock.now += d
            pacer.mark()
        pacer.finish(k)
    return pacer, pacer.end(), clock


def test_an_on_time_run_takes_steps_times_the_period_and_has_no_overrun(monkeypatch):
    pacer, wall, _ = paced(monkeypatch, [(100_000, 200_000, 300_000)] * 50)
    assert pacer.overruns == 0
    assert wall == pytest.approx(50 * 0.01, abs=1e-9)  # the last slot is waited out
    figures = pacer.summary(wall)
    assert figures["achieved_factor"] == pytest.approx(1.0, abs=1e-9)
    assert figures["latency"]["macro_step"]["max"] == pytest.approx(600e-6, abs=1e-12)
    assert figures["latency"]["plant"]["fraction_of_sample_time"]["max"] == pytest.approx(300e-6 / 0.01, abs=1e-12)
    assert figures["stolen_time"] == pytest.approx(0.07 * 0.5, abs=1e-9)  # the counter's change over the run


def test_a_late_step_is_one_overrun_and_the_run_catches_up(monkeypatch):
    steps = [(1_000_000, 0, 0)] * 20
    steps[5] = (25_000_000, 0, 0)  # 25 ms in a 10 ms slot: 15 ms late; steps 6 and 7 start at once
    pacer, wall, _ = paced(monkeypatch, steps)
    # Step 5: slot [50, 60) ms, ends at 75 ms (15 ms late); step 6 starts at once, ends at 76 > 70 ms (6 ms
    # late); step 7 starts at 76, ends at 77 < 80 ms: on time again.
    assert pacer.overruns == 2
    assert pacer.worst_lateness_ns == 15_000_000
    assert wall == pytest.approx(0.2, abs=1e-9)  # caught up: the run still ends with its last slot


def test_a_run_that_stays_behind_counts_every_late_step(monkeypatch):
    pacer, wall, _ = paced(monkeypatch, [(12_000_000, 0, 0)] * 10)  # 12 ms in every 10 ms slot
    assert pacer.overruns == 10
    assert pacer.worst_lateness_ns == 10 * 2_000_000
    assert pacer.summary(wall)["achieved_factor"] == pytest.approx(10 / 12, rel=1e-9)


def test_latency_percentiles_bound_the_exact_ones_within_a_bin():
    """Percentiles from the histogram are >= numpy's exact ones (inverted CDF) and within one 0.25 % bin."""
    rng = np.random.default_rng(7)
    d = np.round(rng.lognormal(np.log(2e5), 1.0, 100_001)).astype(np.int64)
    lat = Latencies()
    for chunk in np.array_split(d, 7):
        lat.add(chunk)
    for q in (50.0, 99.0, 99.9, 100.0):
        exact = np.percentile(d, q, method="inverted_cdf") * 1e-9
        got = lat.percentile(q)
        assert exact <= got <= exact * pacing.RATIO ** 2 + 1e-18, (q, exact, got)  # the bin's edge rounds up
    assert lat.figures(0.01)["max"] == d.max() * 1e-9  # exact


def test_bad_real_time_factors_are_refused_in_one_line(capsys):
    for text in ("0", "-1", "nan", "inf", "fast"):
        assert cli.main(["run", "--real-time", text, "--out", "/nonexistent/never"]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"suspension-preview run: error: --real-time must be a finite number > 0 "
                       f"(simulated seconds per wall-clock second), got {text!r}")


@pytest.mark.realtime
def test_ten_seconds_of_the_paper_bump_in_real_time(tmp_path, fmu_dir):
    """Wall time of the paced run 10 s within 2 %, no overrun but those the hypervisor's stolen time accounts for,
    plausible latencies, the same rows as unpaced."""
    scenario = paper_bump().replace({"simulation.duration": 10.0})
    start = time.perf_counter()
    report = run_scenario(scenario, tmp_path / "paced", fmu_dir, real_time=1.0)
    elapsed = time.perf_counter() - start
    rt = report.summary["real_time"]
    assert report.complete
    assert rt["wall_time"] == pytest.approx(10.0, rel=0.02)
    assert elapsed >= 10.0 * 0.98  # the independent clock of this test saw the pacing too
    assert rt["achieved_factor"] == pytest.approx(1.0, rel=0.02)
    # No overrun, unless the hypervisor gave this virtual machine's CPUs to other guests during the run (its steal
    # counter, /proc/stat): a step cannot end in time on a CPU it is not given. Each overrun then needs a stall of
    # at least its slot less the step's typical compute time, so the stolen time bounds how many there can be.
    stolen = rt["stolen_time"] or 0.0
    macro = rt["latency"]["macro_step"]
    assert rt["overruns"] * (scenario.controller.sample_time - macro["p50"]) <= stolen, (
        f"{rt['overruns']} overruns, the worst {rt['worst_lateness']} s late, with {stolen} s stolen")
    assert rt["steps"] == scenario.steps
    for name in ("road", "controller", "plant", "exchange", "macro_step"):
        fig = rt["latency"][name]
        assert 0 < fig["p50"] <= fig["p99"] <= fig["p99.9"] <= fig["max"] <= macro["max"], (name, fig)
        assert fig["fraction_of_sample_time"]["p50"] == pytest.approx(fig["p50"] / 0.01, rel=1e-12)
    if not rt["overruns"]:
        assert macro["max"] < scenario.controller.sample_time  # no overrun means every step fit its slot
    unpaced = run_scenario(scenario, tmp_path / "unpaced", fmu_dir)
    assert "real_time" not in unpaced.summary
    for csv in ("result.csv", "passive.csv"):  # pacing changes when the steps run, not what they compute
        assert (tmp_path / "paced" / csv).read_bytes() == (tmp_path / "unpaced" / csv).read_bytes()


def test_ctrl_c_in_a_paced_run_keeps_the_steps_done_and_their_figures(monkeypatch, tmp_path, fmu_dir):
    signal_in_exchange(monkeypatch, signal.SIGINT, 30)
    report = run_scenario(paper_bump(), tmp_path / "out", fmu_dir, real_time=1.0)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert not report.complete and report.signum == signal.SIGINT
    # Step 30 finishes (the signal is deferred while FMU code runs); the run stops before step 31.
    assert summary["real_time"]["steps"] == 31 == summary["controlled"]["samples"]
    assert summary["real_time"]["wall_time"] == pytest.approx(0.31, abs=0.05)
