"""The communication-step rules of both FMU families (docs/fmu_contract.md), driven through fmpy's FMU2Slave.

A host that adds ``Ts`` up (OMSimulator's fixed-step master) gives steps off ``Ts`` by a few ulps and
currentCommunicationPoints that drift, and ends a 10 s run at 0.01 s with a remainder step of
about 1.7e-13 s: the FMUs take the steps as samples of their own time ``startTime + k Ts``, the
remainder with no new sample (logged once), and refuse any other step or a time off their own by
more than STEP_TOLERANCE.
"""

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from suspension_preview.core.scenario import REMAINDER_FRACTION, STEP_TOLERANCE
from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.instance import FmuInstance

TS = 0.01  # s, the FMUs' default controller.sample_time
CHANNELS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")
REFUSED = {"python": 4, "native": 3}  # pythonfmu 0.7 can only refuse with fmi2Fatal; C returns fmi2Error


@pytest.fixture(params=["python", "native"])
def controller(request):
    """(family, a function making an initialized controller instance of that family)."""
    family = request.param
    if family == "python":
        path = fmu_paths(request.getfixturevalue("fmu_dir"))["controller"]
    else:
        path = native.native_paths(request.getfixturevalue("native_dir"))["controller"]
    made = []

    def make(name="c", start_time=0.0):
        inst = FmuInstance(path, name, logging_on=True)
        made.append(inst)
        inst.slave.setupExperiment(startTime=start_time)
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
        return inst

    yield family, make
    for inst in made:
        inst.free()


def _rows(n, seed=3):
    return np.random.default_rng(seed).standard_normal((n, 3)) * [0.01, 1.0, 0.3]


def _sample(inst, row, t, h):
    """Set the measurements of ``row``, step from ``t`` by ``h``, return control_command after it."""
    inst.slave.setReal([inst.vr(n) for n in CHANNELS], [float(x) for x in row])
    inst.slave.doStep(t, h)
    return inst.slave.getReal([inst.vr("control_command")])[0]


def _exact(inst, rows):
    return [_sample(inst, row, k * TS, TS) for k, row in enumerate(rows)]


def _warnings(inst, text):
    return [m for s, _, m in inst.messages if text in m and s == "Warning"]


def test_an_accumulating_host_gets_the_exact_grid_run_bit_for_bit(controller):
    """t += Ts over 1000 steps (steps the sums' differences), then the remainder to the stop time 10 s:
    every output equals the exact-grid run's bit for bit, the remainder changes nothing."""
    family, make = controller
    rows = _rows(1000)
    exact = _exact(make("exact"), rows)
    inst, stop = make("summed"), 10.0
    t, summed, steps = 0.0, [], []
    while t < stop:
        t_next = min(t + TS, stop)
        steps.append(t_next - t)
        summed.append(_sample(inst, rows[min(len(summed), 999)], t, t_next - t))
        t = t_next
    assert len(steps) == 1001 and 0.0 < steps[-1] < REMAINDER_FRACTION * TS, steps[-3:]  # 1.7e-13 s here
    assert any(h != TS for h in steps[:1000])  # the host's steps are not all exactly Ts
    assert summed[:1000] == exact
    assert summed[1000] == exact[-1]  # the remainder is no new sample
    assert len(_warnings(inst, "remainder step")) == 1, inst.messages


def test_a_remainder_step_takes_no_sample_and_is_logged_once(controller):
    """After 5 samples, two remainder steps (1e-13 s) leave the output as it was and log one warning; the
    next sample is the 6th of the exact-grid run, and the instance still refuses a time off its own."""
    family, make = controller
    rows = _rows(6)
    exact = _exact(make("exact"), rows)
    inst = make("remainder")
    assert _exact(inst, rows[:5]) == exact[:5]
    assert _sample(inst, rows[5], 5 * TS, 1e-13) == exact[4]
    assert _sample(inst, rows[5], 5 * TS + 1e-13, 1e-13) == exact[4]
    assert [m for s, _, m in inst.messages if s in ("Error", "Fatal")] == []
    assert len(_warnings(inst, "remainder step")) == 1, inst.messages
    assert _sample(inst, rows[5], 5 * TS + 2e-13, TS) == exact[5]


@pytest.mark.parametrize("t, h, message", [
    (5 * TS, 1.5 * TS, "communication step must equal sample_time=0.01 s, got 0.015 s"),
    (5 * TS, 0.5 * TS, "communication step must equal sample_time=0.01 s, got 0.005 s"),
    (5 * TS, 2 * REMAINDER_FRACTION * TS, "communication step must equal sample_time=0.01 s, got 2e-08 s"),
    (5 * TS * (1 + 1e-6), TS, "currentCommunicationPoint must be this FMU's time startTime + k*sample_time = "
                              "0.05 s (k=5, within 1e-09 of max(|t|, sample_time)), got 0.05000005 s"),
    (4 * TS, TS, "currentCommunicationPoint must be this FMU's time"),
], ids=["1.5Ts", "0.5Ts", "twice-the-remainder", "time-off-1e-6", "time-one-sample-behind"])
def test_other_steps_and_times_are_refused(controller, t, h, message):
    """A step neither a sample nor a remainder, or a currentCommunicationPoint off the FMU's time by more
    than STEP_TOLERANCE of max(|t|, Ts), is refused (the host's error) with the reason logged."""
    family, make = controller
    assert abs(t - 5 * TS) > STEP_TOLERANCE * 5 * TS or abs(h - TS) > STEP_TOLERANCE * TS
    inst = make("refused")
    _exact(inst, _rows(5))
    with pytest.raises(FMICallException) as info:
        inst.slave.doStep(t, h)
    assert info.value.status == REFUSED[family]
    assert message in inst.log_text(), inst.log_text()


def test_a_restored_state_brings_its_time_back(controller):
    """The FMU's time is part of its state: after restoring the state of sample 10 at sample 20, the step
    from 10 Ts is taken (and equals the first run's), the one from 20 Ts is refused."""
    family, make = controller
    rows = _rows(20)
    inst = make("state")
    _exact(inst, rows[:10])
    state = inst.slave.getFMUstate()
    first = [_sample(inst, row, k * TS, TS) for k, row in enumerate(rows[10:], 10)]
    inst.slave.setFMUstate(state)
    assert _sample(inst, rows[10], 10 * TS, TS) == first[0]
    inst.slave.setFMUstate(state)
    with pytest.raises(FMICallException):
        inst.slave.doStep(20 * TS, TS)
    assert "currentCommunicationPoint must be this FMU's time startTime + k*sample_time = 0.1 s" in inst.log_text()


def test_the_time_counts_from_the_hosts_start_time(controller):
    """With startTime 2.5 s the samples are at 2.5 s + k Ts (the same outputs as from 0 s); a step from
    k Ts alone is refused."""
    family, make = controller
    rows = _rows(5)
    exact = _exact(make("zero"), rows)
    inst = make("late", start_time=2.5)
    assert [_sample(inst, row, 2.5 + k * TS, TS) for k, row in enumerate(rows)] == exact
    with pytest.raises(FMICallException):
        inst.slave.doStep(5 * TS, TS)
    assert "startTime + k*sample_time = 2.55 s (k=5" in inst.log_text(), inst.log_text()
