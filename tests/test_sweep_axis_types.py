"""A sweep axis takes what a scenario file takes: numbers, not numeric strings; and a montecarlo
sweep's run seeds (road.seed + i, noise.seed + i) stay seeds."""

import pytest

from suspension_preview.common.errors import ScenarioError
from suspension_preview.sweeps.sweep_file import sweep_from_dict


@pytest.mark.parametrize("values, message", [
    (["0.1", 0.2], "sweep: axis road.speed, value '0.1': road.speed must be a number, got '0.1'"),
    ([10.0, True], "sweep: axis road.speed, value True: road.speed must be a number, got True"),
    ([0.05], "sweep: axis road.speed, value 0.05: road.speed must be >= 0.1 m/s, got 0.05 m/s"),
])
def test_an_axis_value_must_be_a_number_as_in_a_scenario_file(values, message):
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict({"axes": {"road.speed": values}})
    assert str(info.value) == message


def test_a_seed_axis_must_hold_integers():
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict({"axes": {"road.seed": [1, 2.5]}})
    assert str(info.value) == "sweep: axis road.seed, value 2.5: road.seed must be an integer, got 2.5"


def test_numbers_still_make_an_axis():
    sweep = sweep_from_dict({"axes": {"road.speed": [10, 20.5]}})
    assert [c.values["road.speed"] for c in sweep.cells()] == [10.0, 20.5]


def test_montecarlo_run_seeds_stay_within_the_seed_range():
    ok = sweep_from_dict({"mode": "montecarlo", "seeds": 10, "axes": {"road.seed": [2147483638]}})
    assert ok.seeds == 10
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict({"mode": "montecarlo", "seeds": 10, "axes": {"road.seed": [2147483639]}})
    assert str(info.value) == ("sweep: road.seed must be <= 2147483638 with seeds = 10 (run i uses road.seed + i, "
                               "a whole number from 0 to 2147483647), got 2147483639")
    with pytest.raises(ScenarioError, match=r"noise\.seed must be <= 2147483638 .* got 2147483647$"):
        sweep_from_dict({"mode": "montecarlo", "seeds": 10, "base": {"noise": {"seed": 2147483647}},
                         "part": [{"name": "a", "axes": {"noise.seed": [1]}}, {"name": "b", "axes": {"road.seed": [1]}}]})
