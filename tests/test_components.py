"""The running components (the FMUs' cores) stepped by hand equal the batched simulator."""

import math

import numpy as np
import pytest

from suspension_preview.core.controller import PreviewController
from suspension_preview.core.lqg import design
from suspension_preview.core.plant import QuarterCarPlant
from suspension_preview.core.road import MeasuredRoad, ProfileEndError, RoadWithLookahead
from suspension_preview.simulation.simulate import SIGNALS, simulate

from helpers import with_steps, without_lookahead


def step_components(scenario, steps, plant_delay=None):
    """The co-simulation timing contract, by hand: controller -> plant -> sensors -> step all."""
    d = design(scenario)
    n = scenario.noise
    ctrl = PreviewController(d)
    plant = QuarterCarPlant(scenario.vehicle, scenario.controller.sample_time,
                            scenario.true_delay if plant_delay is None else plant_delay,
                            (n.suspension_travel, n.body_acceleration), n.seed)
    road = RoadWithLookahead(scenario.road.make_profile(), scenario.controller.sample_time,
                             scenario.controller.preview, n.preview, n.seed)
    log = {name: [] for name in SIGNALS}
    for _ in range(steps):
        u = ctrl.command
        r = road.outputs()
        p = plant.outputs(u, r["road_height"])
        row = {**r, **p, "control_command": u}
        for name in SIGNALS:
            log[name].append(row[name])
        ctrl.step(p["measured_suspension_travel"], p["measured_body_acceleration"], r["preview_measurement"])
        plant.step(u, r["road_rate"])
        road.step()
    return {name: np.array(v) for name, v in log.items()}


@pytest.mark.parametrize("l, Np, plant_delay", [(0, 10, None), (5, 30, None), (30, 10, None), (0, 10, 0.3)])
def test_components_equal_the_simulator(paper, l, Np, plant_delay):
    sc = with_steps(paper, l, Np)
    ours = step_components(sc, 400, plant_delay)
    ref = simulate(design(sc), steps=400, plant_delay=plant_delay)
    for name in SIGNALS:
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(ours[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


@pytest.mark.parametrize("l, plant_delay", [(0, None), (5, None), (5, 0.3)])
def test_components_without_lookahead_equal_the_simulator(paper, l, plant_delay):
    sc = without_lookahead(paper, l)
    ours = step_components(sc, 400, plant_delay)
    ref = simulate(design(sc), steps=400, plant_delay=plant_delay)
    for name in SIGNALS:
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(ours[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_dropout_without_lookahead(paper):
    """Two channels only: a non-finite look-ahead reading is ignored, a lost sensor is counted."""
    ctrl = PreviewController(design(without_lookahead(paper, 5)))
    assert ctrl.channels == ("measured_suspension_travel", "measured_body_acceleration")
    assert ctrl.step(0.01, 0.2, float("nan")) == ()
    assert ctrl.step(float("nan"), 0.2, 0.0) == ("measured_suspension_travel",)
    assert np.isfinite(ctrl.command) and ctrl.dropouts == [1, 0]


def test_bump_components_equal_the_simulator(paper):
    sc = paper.replace({"road.profile": "bump", "road.speed": 10.0, "controller.preview": 0.1, "simulation.duration": 3.0})
    ours = step_components(sc, 300)
    ref = simulate(design(sc))
    for name in SIGNALS:
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(ours[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_state_round_trip_is_bit_identical(paper):
    d = design(paper)
    ctrl = PreviewController(d)
    plant = QuarterCarPlant.from_scenario(paper)
    for k in range(50):
        ctrl.step(0.001 * k, 0.1, 0.01)
        plant.step(ctrl.command, 0.01)
    saved = ctrl.get_state(), plant.get_state()
    first = []
    for _ in range(5):
        ctrl.step(0.002, -0.1, 0.0)
        plant.step(ctrl.command, -0.02)
        first.append((ctrl.command, plant.outputs(ctrl.command)["measured_body_acceleration"]))
    ctrl.set_state(saved[0])
    plant.set_state(saved[1])
    again = []
    for _ in range(5):
        ctrl.step(0.002, -0.1, 0.0)
        plant.step(ctrl.command, -0.02)
        again.append((ctrl.command, plant.outputs(ctrl.command)["measured_body_acceleration"]))
    assert first == again


def test_dropout_skips_the_channel_and_counts(paper):
    d = design(paper)
    ctrl, ref = PreviewController(d), PreviewController(d)
    dropped = ctrl.step(0.01, float("nan"), 0.02)
    assert dropped == ("measured_body_acceleration",)
    assert np.isfinite(ctrl.command) and ctrl.dropouts == [0, 1, 0]
    # The partial gain is the predictor gain for the two channels that arrived (independent solve).
    s = d.system
    idx = [0, 2]
    C = s.Ca[idx]
    K = s.Fa @ d.Pe @ C.T @ np.linalg.inv(C @ d.Pe @ C.T + s.Va[np.ix_(idx, idx)])
    ref.step(0.0, 0.0, 0.0)  # from xh = 0 with y = 0 the update is zero: only the gain matters
    np.testing.assert_allclose(ctrl.estimate, K @ np.array([0.01, 0.02]), rtol=1e-10, atol=1e-14)
    ctrl.step(float("inf"), float("nan"), float("nan"))  # everything lost: predict only
    assert np.isfinite(ctrl.command) and ctrl.dropouts == [1, 2, 1]


def test_measured_profile_ends(tmp_path):
    path = tmp_path / "short.csv"
    path.write_text("0,0\n10,0.01\n")  # 10 m at 20 m/s: 0.5 s, 50 samples
    road = RoadWithLookahead(MeasuredRoad.from_csv(path, 20.0), 0.01, 0.1, 5.06e-4, 2)
    for _ in range(39):
        road.step()
    assert road.outputs()["road_height"] == pytest.approx(0.01 * 39 / 50, rel=1e-12)
    with pytest.raises(ProfileEndError, match=r"ends at 10\.0 m"):
        road.step()  # the look-ahead at k = 40 needs w1(50), past the end


def test_design_with_a_delay_on_a_plant_without_one(paper):
    """The other mismatch: designed for l = 5 on a plant that acts at once (the plant's outputs then
    carry the command given at t_k)."""
    sc = with_steps(paper, 5, 10)
    ours = step_components(sc, 300, plant_delay=0.0)
    ref = simulate(design(sc), steps=300, plant_delay=0.0)
    for name in SIGNALS:
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(ours[name], ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)


@pytest.mark.parametrize("profile", ["random", "bump", "file"])
def test_road_holds_a_window_and_equals_the_whole_profile(paper, tmp_path, profile):
    """Over 3 blocks the road shows the profile's ``samples`` of the whole run bit for bit, holds at most
    one block plus the look-ahead, and a state saved early restores to the very same outputs."""
    from suspension_preview.core.road import ROAD_BLOCK

    changes = {"road.profile": profile, "road.speed": 10.0}
    if profile == "file":
        path = tmp_path / "long.csv"
        distance = np.linspace(0.0, 2000.0, 4001)
        path.write_text("".join(f"{d!r},{0.01 * math.sin(d / 7.0)!r}\n" for d in distance.tolist()))
        changes["road.path"] = str(path)
    sc = paper.replace(changes)
    road = RoadWithLookahead.from_scenario(sc)
    steps, np_ = 3 * ROAD_BLOCK + 17, sc.controller.preview_steps
    heights, rates = sc.road.make_profile().samples(0.01, steps + np_ + 1)
    saved, seen = None, []
    for k in range(steps):
        out = road.outputs()
        seen.append((out["road_height"], out["road_rate"]))
        if k == 100:
            saved = (road.get_state(), out)
        road.step()
        assert road._rates.size <= ROAD_BLOCK + np_ + 2
    np.testing.assert_array_equal(np.array(seen), np.column_stack((heights[:steps], rates[:steps])))
    road.set_state(saved[0])
    assert road.outputs() == saved[1]
