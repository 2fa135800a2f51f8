"""The closed-loop analysis through its structure (core Lyapunov equation, recursions along the road
chains) against the dense one on the whole 2n x 2n loop (``analyze(..., method="dense")``).

Tolerance 1e-9 relative for every RMS, J, the spectral radius bound and the covariance (relative to its
largest element), on the 44 designs of the structured design's grid, each on its own plant and on
plants two samples slower and without delay. They agree to ~1e-15 here: a margin of a million, for the
designs near the edge of stability where the dense doubling itself loses digits.
"""

import math

import numpy as np
import pytest

from suspension_preview import Scenario
from suspension_preview.common.errors import ParameterError
from suspension_preview.core.lqg import design
from suspension_preview.simulation import structured_analysis
from suspension_preview.simulation.analysis import analyze, closed_loop_matrix, closed_loop_radius, spectral_radius_bound

from helpers import DESIGN_GRID, grid_scenario

RTOL = 1e-9


def agree(a, b):
    return a == b or (math.isfinite(b) and abs(a - b) <= RTOL * abs(b))


@pytest.mark.parametrize("l, Np, lookahead, variant", DESIGN_GRID,
                         ids=[f"l{l}-Np{Np}-{'la' if la else 'nola'}-{v}" for l, Np, la, v in DESIGN_GRID])
def test_structured_analysis_equals_dense(l, Np, lookahead, variant):
    lqg = design(grid_scenario(l, Np, lookahead, variant))
    for plant_steps in sorted({l, l + 2, 0}):
        plant_delay = plant_steps * lqg.sample_time
        ours, ref = analyze(lqg, plant_delay), analyze(lqg, plant_delay, method="dense")
        where = f"plant delay {plant_steps} samples"
        assert ours.stable == ref.stable, where
        assert agree(ours.spectral_radius, ref.spectral_radius), (where, ours.spectral_radius, ref.spectral_radius)
        assert agree(ours.performance_index, ref.performance_index), (where, ours.performance_index)
        for name, value in ref.rms.items():
            assert agree(ours.rms[name], value), (where, name, ours.rms[name], value)
        if ref.stable:
            error = np.abs(ours.covariance - ref.covariance).max() / np.abs(ref.covariance).max()
            assert error <= RTOL, (where, error)


def test_the_structured_path_is_taken_and_left_for_a_loop_without_the_structure(monkeypatch):
    """A structured design's loop splits; a dense design's (its gain's rounding couples the road chain to
    the core) does not, and is analysed dense, to the same values."""
    sc = grid_scenario(5, 10, True, "paper")
    taken = []
    original = structured_analysis.split

    def spy(*args):
        taken.append(original(*args) is not None)
        return original(*args)

    monkeypatch.setattr(structured_analysis, "split", spy)
    ours, dense_design = analyze(design(sc)), analyze(design(sc, method="dense"))
    assert taken == [True, False]
    assert abs(ours.performance_index / dense_design.performance_index - 1.0) <= RTOL


def test_unknown_method_is_refused():
    with pytest.raises(ParameterError, match="method must be one of structured, dense, got 'fast'"):
        analyze(design(Scenario()), method="fast")


@pytest.mark.parametrize("l, Np, plant_steps", [(3, 10, 3), (3, 10, 9), (0, 0, 4), (30, 100, 34)])
def test_stability_bound_of_the_delay_search_equals_dense(l, Np, plant_steps):
    """The delay-margin search's bound (``closed_loop_radius``) is the dense bound of ``closed_loop_matrix``."""
    lqg = design(grid_scenario(l, Np, True, "paper"))
    dense = spectral_radius_bound(closed_loop_matrix(lqg, plant_steps))
    assert abs(closed_loop_radius(lqg, plant_steps) - dense) <= RTOL * dense
