"""The controller's structured step (the rows of W that are not a chain's shift, on a sliding window)
against the dense step kept as the reference (``PreviewController(..., method="dense")``).

Tolerance: commands within 1e-12 of the dense command's peak over 10,000 steps with dropouts (the two
differ by rounding only, ~1e-15 here: a margin of a thousand for the summation order of the products).
"""

import numpy as np
import pytest

from suspension_preview import Scenario
from suspension_preview.common.errors import EstimateError, ParameterError
from suspension_preview.core.controller import PreviewController, one_matrix_step
from suspension_preview.core.lqg import design
from suspension_preview.core.structured_step import step_rows

from helpers import with_steps, without_lookahead

COMMAND_RTOL = 1e-12
STEPS = 10_000

DESIGNS = [(0, 0, True), (0, 5, True), (1, 1, True), (3, 7, True), (5, 30, True), (30, 100, True),
           (0, 0, False), (4, 0, False)]


def scenario(l, Np, lookahead):
    return with_steps(Scenario(), l, Np) if lookahead else without_lookahead(Scenario(), l)


def readings(seed, steps=STEPS):
    """Seeded readings (m, m/s^2, m/s) with dropouts: one channel NaN every 97 steps, a channel beyond its
    range every 89, everything missing every 131."""
    y = np.random.default_rng(seed).standard_normal((steps, 3)) * [0.01, 1.0, 0.3]
    for k in range(0, steps, 97):
        y[k, k % 3] = np.nan
    for k in range(0, steps, 89):
        y[k, (k + 1) % 3] = 1e9
    y[::131] = np.nan
    return y


def run(controller, y):
    commands, dropped = np.empty(len(y)), []
    for k, (a, b, c) in enumerate(y.tolist()):
        dropped.append(controller.step(a, b, c))
        commands[k] = controller.command
    return commands, dropped


@pytest.mark.parametrize("l, Np, lookahead", DESIGNS, ids=[f"l{l}-Np{Np}-{'la' if la else 'nola'}"
                                                           for l, Np, la in DESIGNS])
def test_structured_step_equals_dense(l, Np, lookahead):
    lqg = design(scenario(l, Np, lookahead))
    ours, ref = PreviewController(lqg), PreviewController(lqg, method="dense")
    assert (ours.method, ref.method) == ("structured", "dense")
    y = readings(7)
    (u, dropped), (u_ref, dropped_ref) = run(ours, y), run(ref, y)
    assert dropped == dropped_ref and any(dropped)
    assert ours.dropouts == ref.dropouts
    error = np.abs(u - u_ref).max() / np.abs(u_ref).max()
    assert error <= COMMAND_RTOL, error
    assert np.abs(ours.estimate - ref.estimate).max() <= COMMAND_RTOL * np.abs(ref.estimate).max()


def test_only_the_dense_rows_are_computed():
    """At (l, Np) = (30, 100): 7 rows of xh(k+1) (the car's four, the newest command, the road element
    just read and the newest) and u(k+1), of W's 136."""
    lqg = design(scenario(30, 100, True))
    s = lqg.system
    rows = step_rows(s, one_matrix_step(s, lqg.Kc, lqg.Ke, np.ones(3, dtype=bool)))
    n = s.dimension
    assert rows.rows.tolist() == [0, 1, 2, 3, s.road_index - 1, n - 2, n - 1]
    assert rows.W.shape == (8, n + 3)


def test_state_carries_the_head_and_restores_in_either_method():
    """A saved state restores into a structured controller, which then steps bit for bit as the
    original, and into a dense one (within the tolerance); the window's start is part of it."""
    lqg = design(scenario(3, 7, True))
    y = readings(3, 200)
    original = PreviewController(lqg)
    run(original, y[:150])
    state = original.get_state()
    assert state["head"] == original._window.head != 0
    twin, dense = PreviewController(lqg), PreviewController(lqg, method="dense")
    twin.set_state(state)
    dense.set_state(state)
    np.testing.assert_array_equal(twin.estimate, original.estimate)
    u, _ = run(original, y[150:])
    np.testing.assert_array_equal(run(twin, y[150:])[0], u)
    assert np.abs(run(dense, y[150:])[0] - u).max() <= COMMAND_RTOL * np.abs(u).max()


@pytest.mark.parametrize("head, message", [
    (-1, "controller state head must be an integer within 0..18, got -1"),
    (19, "controller state head must be an integer within 0..18, got 19"),
    (2.0, "controller state head must be an integer within 0..18, got 2.0"),
])
def test_head_is_checked(head, message):
    """n = 4 + 3 + 8 = 15 and m = 3 channels: the window may start anywhere in 0..n + m."""
    lqg = design(scenario(3, 7, True))
    ctrl = PreviewController(lqg)
    run(ctrl, readings(5, 30))
    before = ctrl.get_state()
    with pytest.raises(ParameterError, match=message):
        ctrl.set_state({**before, "head": head})
    assert ctrl.get_state() == before


def test_non_finite_command_leaves_the_structured_controller_unchanged():
    """A range as wide as floating point lets 1.7e308 in: the estimate overflows within a few steps; the
    step that would show a non-finite command raises and leaves the state as it was before it."""
    lqg = design(scenario(3, 7, True).replace({"controller.measurement_range.suspension_travel": 1.7e308}))
    ctrl = PreviewController(lqg)
    run(ctrl, readings(5, 40)[np.isfinite(readings(5, 40)).all(axis=1)])
    with np.errstate(all="ignore"):
        for _ in range(10):
            before = ctrl.get_state()
            try:
                ctrl.step(1.7e308, 0.0, 0.0)
            except EstimateError as exc:
                assert "no longer finite" in str(exc)
                break
        else:
            pytest.fail("the estimate did not overflow in 10 steps")
    assert ctrl.get_state() == before and np.isfinite(ctrl.command)


def test_unknown_method_is_refused():
    with pytest.raises(ParameterError, match="method must be one of structured, dense, got 'sparse'"):
        PreviewController(design(Scenario()), method="sparse")
