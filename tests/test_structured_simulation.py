"""The batched simulator's structured closed loop against the reference loop (``method="dense"``).

Tolerance: every signal of every run within 1e-12 of that signal's peak over the batch (they differ by
rounding only, ~1e-15 here).
"""

import numpy as np
import pytest

from suspension_preview import Scenario, design, simulate
from suspension_preview.common.errors import ParameterError
from suspension_preview.simulation.simulate import SIGNALS

from helpers import dropout_scenario, largest_difference, with_steps, without_lookahead

RTOL = 1e-12

CASES = {
    "l30-Np100": (with_steps(Scenario(), 30, 100), None),
    "l0-Np0": (with_steps(Scenario(), 0, 0), None),
    "l0-Np7": (with_steps(Scenario(), 0, 7), None),
    "l3-Np1": (with_steps(Scenario(), 3, 1), None),
    "nola-l4": (without_lookahead(Scenario(), 4), None),
    "nola-l0": (without_lookahead(Scenario(), 0), None),
    "plant-slower": (with_steps(Scenario(), 2, 10), 0.05),
    "plant-faster": (with_steps(Scenario(), 5, 10), 0.0),
    "bump": (with_steps(Scenario().replace({"road.profile": "bump"}), 3, 20), None),
    "dropouts": (dropout_scenario(), None),  # every pattern of channels
}


@pytest.mark.parametrize("case", CASES)
def test_structured_loop_equals_the_reference(case):
    sc, plant_delay = CASES[case]
    lqg = design(sc)
    kwargs = {"steps": 600, "road_seeds": range(6), "noise_seeds": range(10, 16), "plant_delay": plant_delay}
    ours, ref = simulate(lqg, **kwargs), simulate(lqg, method="dense", **kwargs)
    assert set(ours.signals) == set(SIGNALS)
    error = largest_difference(ours, ref)
    assert error <= RTOL, error
    assert np.abs(ref["control_command"]).max() > 0.0


def test_a_run_shorter_than_the_plants_delay():
    """The force in effect is 0 throughout when the run ends before the first command arrives."""
    lqg = design(with_steps(Scenario(), 3, 5))
    kwargs = {"steps": 6, "road_seeds": [1], "noise_seeds": [2], "plant_delay": 0.1}
    ours, ref = simulate(lqg, **kwargs), simulate(lqg, method="dense", **kwargs)
    assert largest_difference(ours, ref) <= RTOL
    assert not ours["control_force"].any() and ours["control_command"].any()


def test_dropouts_happen_in_the_dropout_case():
    """The narrow ranges above make every channel drop out in some runs and steps."""
    sc, _ = CASES["dropouts"]
    ref = simulate(design(sc), steps=600, road_seeds=range(6), noise_seeds=range(10, 16), method="dense")
    assert (np.abs(ref["measured_suspension_travel"]) > 0.004).any()
    assert (np.abs(ref["measured_body_acceleration"]) > 0.6).any()
    assert (np.abs(ref["preview_measurement"]) > 0.35).any()


def test_passive_runs_are_the_same_either_way():
    lqg = design(with_steps(Scenario(), 3, 10))
    a = simulate(lqg, steps=200, road_seeds=range(3), noise_seeds=range(3), without_controller=True)
    b = simulate(lqg, steps=200, road_seeds=range(3), noise_seeds=range(3), without_controller=True, method="dense")
    assert largest_difference(a, b) == 0.0


def test_unknown_method_is_refused():
    with pytest.raises(ParameterError, match="method must be one of structured, structured-numpy, dense, got .fast."):
        simulate(design(Scenario()), steps=10, method="fast")
