"""The structured design (the car's 4 x 4 DAREs plus the chains' recursions) against the dense one.

Tolerances, relative to each matrix's largest element: ``Kc``, ``Ke``, ``Pc``, ``Pe``, the controller's
step matrix ``W`` and the predictor gain of every subset of channels 1e-9; J of eq. 51 1e-10. The
dense DAREs themselves agree with the structured ones to ~1e-10 at n = 135 (their residuals are
~1e-15 both): the tolerances leave a margin of ten.
"""

import itertools

import numpy as np
import pytest

from suspension_preview import Scenario
from suspension_preview.core.controller import one_matrix_step
from suspension_preview.core.lqg import design, design_lqg, lqg_gains
from suspension_preview.core.structured_design import structure_of

from helpers import DESIGN_GRID, DESIGN_IDS, grid_scenario, relative

GAIN_RTOL = 1e-9
J_RTOL = 1e-10


def subsets(m):
    """Every non-empty subset of m channels, as bool masks."""
    return [np.array(mask) for mask in itertools.product((False, True), repeat=m) if any(mask)]


@pytest.mark.parametrize("l, Np, lookahead, variant", DESIGN_GRID, ids=DESIGN_IDS)
def test_structured_equals_dense(l, Np, lookahead, variant):
    sc = grid_scenario(l, Np, lookahead, variant)
    ours, ref = design_lqg(sc), design_lqg(sc, method="dense")
    assert (ours.method, ref.method) == ("structured", "dense")
    for name in ("Kc", "Ke", "Pc", "Pe"):
        error = relative(getattr(ours, name), getattr(ref, name))
        assert error <= GAIN_RTOL, f"{name}: {error:.2e}"
    assert abs(ours.performance_index / ref.performance_index - 1.0) <= J_RTOL
    s = ours.system
    for mask in subsets(len(s.channels)):
        gain, dense_gain = ours.predictor_gain(mask), ref.predictor_gain(mask)
        assert gain.shape == dense_gain.shape
        assert relative(gain, dense_gain) <= GAIN_RTOL, mask
        W = one_matrix_step(s, ours.Kc, gain, mask)
        assert relative(W, one_matrix_step(ref.system, ref.Kc, dense_gain, mask)) <= GAIN_RTOL, mask


@pytest.mark.parametrize("l, Np, lookahead", [(0, 0, True), (3, 7, True), (4, 0, False)])
def test_filter_covariance_has_the_structured_form(l, Np, lookahead):
    """Pe (dense) = diag(Pxx, 0 on the commands, c .. c Wa on the road chain), c = Wa Veta / (Wa + Veta),
    and c = Wa without the look-ahead sensor; every other element of the dense Pe is below 1e-12 of its largest."""
    sc = grid_scenario(l, Np, lookahead, "paper")
    Pe = design_lqg(sc, method="dense").Pe
    s = design(sc).system
    Wa = s.Wa
    c = Wa * s.Va[2, 2] / (Wa + s.Va[2, 2]) if lookahead else Wa
    road = np.diagonal(Pe)[s.road_index:]
    np.testing.assert_allclose(road, [c] * Np + [Wa], rtol=1e-12)
    rest = Pe.copy()
    rest[:4, :4] = 0.0
    rest[np.arange(s.road_index, s.dimension), np.arange(s.road_index, s.dimension)] = 0.0
    assert np.abs(rest).max() <= 1e-12 * np.abs(Pe).max()


def test_a_system_without_the_layout_is_solved_dense():
    """A look-ahead noise correlated with a car sensor breaks the block-diagonal innovation: the
    structure is refused and lqg_gains gives the dense gains exactly."""
    import dataclasses

    s = design(grid_scenario(2, 3, True, "paper")).system
    Va = s.Va.copy()
    Va[0, 2] = Va[2, 0] = 0.3 * np.sqrt(Va[0, 0] * Va[2, 2])
    changed = dataclasses.replace(s, Va=Va)
    assert structure_of(s) is not None and structure_of(changed) is None
    for ours, ref in zip(lqg_gains(changed), lqg_gains(changed, method="dense")):
        np.testing.assert_array_equal(ours, ref)


def test_a_car_dare_that_fails_falls_back_to_the_dense_design():
    """A heavy undamped body on a stiff light wheel with a near-perfect look-ahead sensor: the car's 4 x 4
    filter DARE fails in floating point, the dense one does not, and that dense design is the result."""
    corner = Scenario().replace({
        "vehicle.sprung_mass": 1e4, "vehicle.unsprung_mass": 1.0, "vehicle.suspension_damping": 0.0,
        "vehicle.tire_stiffness": 1e7, "controller.weights.suspension_travel": 1e12,
        "controller.weights.tire_deflection": 1e12, "controller.weights.control_force": 1e-12,
        "noise.suspension_travel": 1e6, "noise.body_acceleration": 1e6, "noise.preview": 1e-12,
        "controller.delay": 0.02, "controller.preview": 0.03})
    d, ref = design_lqg(corner), design_lqg(corner, method="dense")
    assert d.method == "dense"
    np.testing.assert_array_equal(d.Kc, ref.Kc)
    np.testing.assert_array_equal(d.Ke, ref.Ke)


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method must be one of 'structured', 'dense', got 'qz'"):
        design(Scenario(), method="qz")
