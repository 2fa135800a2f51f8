"""The FMU classes instantiated directly in Python (no FMI binary), against the core components."""

import math

import numpy as np
import pytest

from suspension_preview import design
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.slave import FmuError
from suspension_preview.simulation.simulate import SIGNALS, simulate

from helpers import load, start, with_steps


def test_direct_classes_equal_the_simulator(paper):
    """The contract by hand: road -> controller -> plant -> measurements, then step, to 1e-12."""
    for l, Np in [(0, 10), (5, 30)]:
        sc = with_steps(paper, l, Np).replace({"simulation.duration": 2.0})
        params = start_values(sc)
        (road, rr), (ctrl, cr), (plant, pr) = (start(n, params[n]) for n in ("road", "controller", "plant"))
        log = {name: [] for name in SIGNALS}
        for k in range(sc.steps):
            r = dict(zip(("road_height", "road_rate", "preview_measurement"),
                         road.get_real([rr["road_height"], rr["road_rate"], rr["preview_measurement"]])))
            u = ctrl.get_real([cr["control_command"]])[0]
            plant.set_real([pr["control_command"], pr["road_height"], pr["road_rate"]],
                           [u, r["road_height"], r["road_rate"]])
            names = [n for n in SIGNALS if n in pr]
            p = dict(zip(names, plant.get_real([pr[n] for n in names])))
            ctrl.set_real([cr["measured_suspension_travel"], cr["measured_body_acceleration"],
                           cr["preview_measurement"]],
                          [p["measured_suspension_travel"], p["measured_body_acceleration"], r["preview_measurement"]])
            row = {**r, **p, "control_command": u}
            for name in SIGNALS:
                log[name].append(row[name])
            for slave in (road, ctrl, plant):
                assert slave.do_step(k * 0.01, 0.01) is True
        ref = simulate(design(sc))
        for name in SIGNALS:
            scale = np.abs(ref[name][0]).max()
            np.testing.assert_allclose(log[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_plant_outputs_follow_the_command_when_there_is_no_delay():
    plant, refs = start("plant", {"plant.delay": 0.0})
    plant.set_real([refs["control_command"]], [250.0])
    assert plant.get_real([refs["body_acceleration"]])[0] == pytest.approx(1.0, rel=1e-15)  # u / ms
    plant.set_real([refs["control_command"]], [-500.0])
    assert plant.get_real([refs["control_force"]])[0] == -500.0


def test_outputs_are_defined_in_initialization_mode():
    road = load("road")(instance_name="init")
    refs = {v.name: vr for vr, v in road.vars.items()}
    road.enter_initialization_mode()
    rate = road.get_real([refs["road_rate"]])[0]
    road.exit_initialization_mode()
    assert rate != 0.0 and road.get_real([refs["road_rate"]])[0] == rate


def test_parameters_are_fixed_after_initialization():
    ctrl, refs = start("controller", {})
    with pytest.raises(FmuError, match=r"parameter controller\.delay is fixed"):
        ctrl.set_real([refs["controller.delay"]], [0.1])


def test_wrong_step_size_raises_and_later_steps_are_refused():
    ctrl, refs = start("controller", {})
    with pytest.raises(FmuError, match="communication step must equal"):  # fmi2Fatal through pythonfmu
        ctrl.do_step(0.0, 0.005)
    assert ctrl.do_step(0.0, 0.01) is False  # refused until reset
    assert any("communication step must equal" in m.msg for m in ctrl.log_queue)


def test_instances_run_the_same_design_with_their_own_state():
    """Two controllers of equal parameters have equal gains; stepping one leaves the other at rest,
    and neither can change the design they share."""
    a, refs_a = start("controller", {}, "a")
    b, refs_b = start("controller", {}, "b")
    for name in ("Kc", "Ke"):
        np.testing.assert_array_equal(getattr(a.controller.design, name), getattr(b.controller.design, name))
    a.set_real([refs_a["measured_body_acceleration"]], [0.5])
    assert a.do_step(0.0, 0.01) is True
    assert a.get_real([refs_a["control_command"]])[0] != 0.0
    assert b.get_real([refs_b["control_command"]])[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        a.controller.design.Kc[0] = 0.0


def test_a_nan_measurement_is_a_counted_dropout_not_a_failure():
    ctrl, refs = start("controller", {})
    ctrl.set_real([refs["measured_body_acceleration"]], [math.nan])
    assert ctrl.do_step(0.0, 0.01) is True
    assert math.isfinite(ctrl.get_real([refs["control_command"]])[0])
    assert ctrl.get_integer([refs["dropped_measurements"]]) == [1]
    assert any("measured_body_acceleration is not finite" in m.msg for m in ctrl.log_queue)
