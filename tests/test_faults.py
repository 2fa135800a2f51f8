"""Faults at run time: any finite or non-finite measurement (in the controller, the batched simulator and
the controller FMU), a diverged estimate, a road height that the road rate does not explain, a wrong
communication step under ``fmpy simulate``."""

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from suspension_preview import Scenario, design
from suspension_preview.core.controller import CHANNELS, PreviewController, predict_step
from suspension_preview.fmi.build import fmu_paths

from helpers import initialized, start

TS = 0.01
LIMITS = Scenario().controller.measurement_range.limits  # the defaults, in the order of CHANNELS
BIGGEST = sys.float_info.max


def _garbage(rng, channel):
    """A reading no sensor gives: NaN, +-inf, or a finite value beyond the channel's plausible range, up to
    the largest double (magnitudes log-uniform, and now and then exactly 1e300, 1e308 or the largest)."""
    kind = rng.integers(6)
    sign = rng.choice([-1.0, 1.0])
    if kind == 0:
        return math.nan
    if kind == 1:
        return sign * math.inf
    if kind == 2:
        return sign * float(rng.choice([1e300, 1e308, BIGGEST]))
    exponent = rng.uniform(math.log10(LIMITS[channel]) + 1e-9, math.log10(BIGGEST))
    return sign * min(10.0 ** exponent, BIGGEST)


def test_fuzzed_controller_fmu_stays_finite_and_recovers(fmu_dir):
    """100,000 steps of the built controller FMU under fmpy (about 5 s), bursts of garbage on all three inputs
    between stretches of 10 s of good readings, against a clean twin fed the good readings throughout.

    Every command is finite and every status OK (the estimate never leaves floating point, so no Discard
    either); every garbage reading is a counted dropout, logged once per channel. Recovery: 10 s after
    good readings resume the command is within 1e-6 of the twin's, relative to the twin's largest command.
    An absolute 1e-6 N is out of reach: the design's slowest closed-loop predictor mode (|z| = 0.984 per
    sample) shrinks a difference only by about 1e-7 in 10 s, and a burst leaves differences of hundreds
    of newtons (the commands themselves are that large).
    """
    rng = np.random.default_rng(20261216)
    steps = 100_000
    good = rng.standard_normal((steps, 3)) * [0.2, 5.0, 0.4]  # the shipped runs' reading spreads
    readings = good.copy()
    recovery_points = []  # last step of each good stretch: 10 s after a burst ended
    k = 100  # the run starts with a clean second
    while k < steps:
        burst = int(rng.integers(1, 500))
        for j in range(k, min(k + burst, steps)):
            for c in range(3):
                if rng.random() < 0.5:
                    readings[j, c] = _garbage(rng, c)
        k += burst + 1000
        if k <= steps:
            recovery_points.append(k - 1)
    bad = ~(np.abs(readings) <= LIMITS)
    assert bad.sum() > 20_000 and np.isnan(readings).any() and np.isinf(readings).any()

    inst = initialized(fmu_paths(fmu_dir)["controller"], name="fuzzed")
    twin = PreviewController(design(Scenario()))
    try:
        assert inst.slave.getReal([inst.vr("performance_index")])[0] == twin.design.performance_index
        vrs = [inst.vr(name) for name in CHANNELS]
        out = [inst.vr("control_command")]
        commands, clean, statuses = np.empty(steps), np.empty(steps), []
        for j, (row, good_row) in enumerate(zip(readings.tolist(), good.tolist())):
            inst.slave.setReal(vrs, row)
            try:
                inst.slave.doStep(j * TS, TS)
                statuses.append(0)
            except FMICallException as exc:
                statuses.append(exc.status)
            twin.step(*good_row)
            commands[j] = inst.slave.getReal(out)[0]
            clean[j] = twin.command
        dropped = inst.slave.getInteger([inst.vr("dropped_measurements")])[0]
        warnings_logged = [m for s, _, m in inst.messages if s == "Warning"]
    finally:
        inst.free()
    assert set(statuses) == {0}
    assert np.all(np.isfinite(commands))
    assert commands[:100].tolist() == clean[:100].tolist()  # the same controller as the twin, bit for bit
    assert dropped == bad.sum()
    for name in CHANNELS:
        assert sum(m.count(f"{name} is ") for m in warnings_logged) == 1, name
    scale = np.abs(clean).max()
    gap = np.abs(commands - clean)[recovery_points]
    assert len(recovery_points) > 70 and gap.max() <= 1e-6 * scale, (gap.max(), scale)


@pytest.mark.parametrize("channel", range(3))
def test_huge_finite_reading_is_a_counted_dropout_logged_once(channel):
    ctrl, refs = start("controller", {})
    name = CHANNELS[channel]
    for k, value in enumerate((1e308, -1e300, 1e300)):
        ctrl.set_real([refs[name]], [value])
        assert ctrl.do_step(k * TS, TS) is True
        assert math.isfinite(ctrl.get_real([refs["control_command"]])[0])
    assert ctrl.get_integer([refs["dropped_measurements"]]) == [3]
    logged = [m.msg for m in ctrl.log_queue if name in m.msg]
    assert len(logged) == 1 and "beyond its plausible range" in logged[0] and "1e+308" in logged[0], logged
    assert f"controller.measurement_range.{('suspension_travel', 'body_acceleration', 'preview')[channel]}" \
        in logged[0]


def test_readings_within_the_range_are_measurements():
    """The range's edge itself is a measurement; just beyond it, a dropout."""
    ctrl = PreviewController(design(Scenario()))
    assert ctrl.step(*LIMITS) == ()
    assert ctrl.step(LIMITS[0], -LIMITS[1], np.nextafter(LIMITS[2], math.inf)) == ("preview_measurement",)
    assert ctrl.dropouts == [0, 0, 1]


def test_batched_predictor_drops_what_the_controller_drops():
    """The simulator's batched step applies the same rule run by run: a run with an implausible reading is
    updated as the running controller updates it, the others with the full gain."""
    lqg = design(Scenario())
    rng = np.random.default_rng(3)
    xh = rng.standard_normal((3, lqg.system.dimension)) * 0.01
    u = -(xh @ lqg.Kc)
    y = rng.standard_normal((3, 3)) * [0.2, 5.0, 0.4]
    y[0, 1] = 1e300
    y[2, :] = [math.nan, -math.inf, 5e3]
    batched = predict_step(xh, u, y, lqg)
    for run in range(3):
        ctrl = PreviewController(lqg)
        ctrl.set_state({"estimate": xh[run].tolist(), "head": 0, "command": float(u[run]), "step_count": 0,
                        "dropouts": [0, 0, 0]})
        ctrl.step(*y[run])
        np.testing.assert_allclose(batched[run], ctrl.estimate, rtol=1e-9, atol=1e-12, err_msg=str(run))
    assert ctrl.dropouts == [1, 1, 1]
    np.testing.assert_array_equal(batched[1], predict_step(xh[1:2], u[1:2], y[1:2], lqg, np.ones(3, bool))[0])


@pytest.mark.parametrize("family", ["python", "native"])
def test_a_diverged_estimate_is_discard_until_reset(request, family):
    """A range as wide as floating point lets 1.7e308 in: the estimate overflows, doStep says Discard with the
    reason, the command shown stays finite, and only fmi2Reset brings the instance back (both families)."""
    wide = {"controller.measurement_range.suspension_travel": 1.7e308}
    folder = request.getfixturevalue("fmu_dir" if family == "python" else "native_dir")
    inst = initialized(fmu_paths(folder)["controller"], wide, "wide")
    try:
        travel, out = inst.vr("measured_suspension_travel"), [inst.vr("control_command")]
        statuses = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow warning in the product
            for k in range(4):
                inst.slave.setReal([travel], [1.7e308])
                try:
                    inst.slave.doStep(k * TS, TS)
                    statuses.append(0)
                except FMICallException as exc:
                    statuses.append(exc.status)
                assert math.isfinite(inst.slave.getReal(out)[0])
        assert statuses[-2:] == [2, 2] and set(statuses) <= {0, 2}, statuses
        assert "state estimate is no longer finite" in inst.log_text()
        inst.slave.reset()
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(wide)
        inst.slave.exitInitializationMode()
        inst.slave.setReal([travel], [0.01])
        inst.slave.doStep(0.0, TS)  # raises unless the instance is back to OK
        assert inst.slave.getReal(out)[0] != 0.0
    finally:
        inst.free()


def test_performance_index_is_the_designs_after_initialization(fmu_dir):
    params = {"controller.delay": 0.1, "controller.preview": 0.2}
    inst = initialized(fmu_paths(fmu_dir)["controller"], params, "j")
    try:
        variable = inst.variables["performance_index"]
        assert (variable.causality, variable.variability, variable.unit) == ("calculatedParameter", "fixed", "1")
        expected = design(Scenario().replace(params)).performance_index
        assert inst.slave.getReal([inst.vr("performance_index")])[0] == pytest.approx(expected, rel=1e-12)
        assert expected != pytest.approx(design(Scenario()).performance_index, rel=1e-3)
    finally:
        inst.free()


# --- the plant: road height against road rate ------------------------------------------------------

def _drive_plant(plant, refs, heights, rates):
    for k, (height, rate) in enumerate(zip(heights, rates)):
        plant.set_real([refs["road_height"], refs["road_rate"]], [height, rate])
        assert plant.do_step(k * TS, TS) is True
    return [m.msg for m in plant.log_queue if "road_height" in m.msg]


def test_plant_warns_once_when_road_height_moves_without_road_rate():
    plant, refs = start("plant", {})
    heights = np.where(np.arange(40) >= 10, 0.05, 0.0)  # a 5 cm step fed as a height only
    logged = _drive_plant(plant, refs, heights, np.zeros(40))
    assert len(logged) == 1 and "t=0.1 s" in logged[0] and "moved by 0.05 m" in logged[0], logged


def test_plant_is_silent_when_road_height_follows_road_rate():
    """The road's own heights and mean rates (z0(k+1) = z0(k) + Ts w1(k), to rounding) raise no warning."""
    rng = np.random.default_rng(4)
    rates = rng.standard_normal(300) * 3.0
    heights = 5.0 + np.concatenate([[0.0], np.cumsum(TS * rates)])  # far from 0, where rounding is largest
    plant, refs = start("plant", {})
    assert _drive_plant(plant, refs, heights[:-1], rates[:-1]) == []
    nudged = heights.copy()
    nudged[150:] += 1e-6  # a micrometre the rate does not explain is reported
    plant, refs = start("plant", {}, "nudged")
    assert len(_drive_plant(plant, refs, nudged[:-1], rates[:-1])) == 1


# --- a wrong communication step under fmpy simulate, at its default logging ------------------------

def test_wrong_step_reaches_the_user_of_fmpy_simulate(fmu_dir, tmp_path):
    for kind in ("plant", "controller"):
        proc = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(fmu_paths(fmu_dir)[kind]),
                               "--output-interval", "0.02", "--output-file", str(tmp_path / f"{kind}.csv")],
                              capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
        lines = [line for line in proc.stderr.splitlines() if "communication step" in line]
        assert lines == [f"[ERROR] SuspensionPreview{kind.title()} 'SuspensionPreview{kind.title()}': do_step(t=0.0 "
                         f"s): communication step must equal sample_time=0.01 s, got 0.02 s (fmi2Fatal)"], \
            proc.stderr[-2000:]
