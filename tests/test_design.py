"""LQG design: gains against python-control, eq. 51 against the closed-loop covariance, Tp trends."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

import control
from suspension_preview.core.lqg import design, design_lqg
from suspension_preview.simulation.analysis import analyze

from helpers import with_steps, without_lookahead


def test_l0_np0_gains_match_python_control(paper):
    d = design(with_steps(paper, 0, 0))
    s = d.system
    assert s.dimension == 5
    K, _, _ = control.dlqr(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]), s.Na[:, None])
    # dlqe returns the predictor gain L of x[n+1] = A x + B u + L (y - C x - D u): our Ke.
    L, _, _ = control.dlqe(s.Fa, np.eye(s.dimension), s.Ca, s.process_noise, s.Va)
    np.testing.assert_allclose(d.Kc, np.ravel(K), rtol=1e-8, atol=1e-10 * np.abs(d.Kc).max())
    np.testing.assert_allclose(d.Ke, L, rtol=1e-8, atol=1e-10 * np.abs(d.Ke).max())


@pytest.mark.parametrize("l", [0, 5, 30])
def test_no_lookahead_gains_match_python_control(paper, l):
    """Without the look-ahead sensor: the same DAREs on the two-output augmented system, solved by
    python-control's dlqr and dlqe (its own DARE solver) on the same matrices, to 1e-8."""
    d = design(without_lookahead(paper, l))
    s = d.system
    assert s.dimension == 5 + l and s.channels == ("measured_suspension_travel", "measured_body_acceleration")
    assert s.Ca.shape == (2, s.dimension) and d.Ke.shape == (s.dimension, 2)
    K, _, _ = control.dlqr(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]), s.Na[:, None])
    L, _, _ = control.dlqe(s.Fa, np.eye(s.dimension), s.Ca, s.process_noise, s.Va)
    np.testing.assert_allclose(d.Kc, np.ravel(K), rtol=1e-8, atol=1e-10 * np.abs(d.Kc).max())
    np.testing.assert_allclose(d.Ke, L, rtol=1e-8, atol=1e-10 * np.abs(d.Ke).max())
    # w1(k) is not measured and w1(k+1) is fresh noise: its prediction, and its gain row, are 0.
    assert np.all(d.Ke[s.lookahead_index] == 0.0)


@pytest.mark.parametrize("l, Np", [(0, 0), (0, 10), (1, 0), (5, 30), (30, 10), (10, 40)])
def test_eq51_equals_closed_loop_covariance(paper, l, Np):
    d = design(with_steps(paper, l, Np))
    loop = analyze(d)
    assert loop.stable
    assert loop.performance_index == pytest.approx(d.performance_index, rel=1e-8)


@pytest.mark.parametrize("l", [0, 1, 5, 30])
def test_no_lookahead_eq51_equals_closed_loop_covariance(paper, l):
    """J of eq. 51 of the design without the look-ahead sensor against the cost computed from the
    closed-loop covariance of eq. 52 (a Lyapunov sum, another computation), to 1e-9."""
    d = design(without_lookahead(paper, l))
    loop = analyze(d)
    assert loop.stable
    assert loop.performance_index == pytest.approx(d.performance_index, rel=1e-9)


def test_the_lookahead_sensor_lowers_the_cost(paper):
    """At Tp = 0 the look-ahead sensor still reads w1(k), which the design without it must guess:
    the design without it costs more; with the same delay and Np = 0 the systems differ only
    in the look-ahead row of Ca and Va."""
    with_sensor, without = design(with_steps(paper, 5, 0)), design(without_lookahead(paper, 5))
    np.testing.assert_array_equal(with_sensor.system.Fa, without.system.Fa)
    np.testing.assert_array_equal(with_sensor.system.Ca[:2], without.system.Ca)
    np.testing.assert_array_equal(with_sensor.system.Va[:2, :2], without.system.Va)
    np.testing.assert_array_equal(with_sensor.Kc, without.Kc)  # the regulator does not see the sensors
    assert without.performance_index > 1.05 * with_sensor.performance_index


def test_dimension_is_4_plus_l_plus_np_plus_1(paper):
    assert design(with_steps(paper, 5, 30)).system.dimension == 40
    assert design(with_steps(paper, 0, 0)).system.dimension == 5


@pytest.mark.parametrize("l", [10, 30])
def test_preview_helps_once_it_covers_the_delay_then_saturates(paper, l):
    previews = list(range(0, l + 81, 5))
    J = np.array([design(with_steps(paper, l, Np)).performance_index for Np in previews])
    # Non-increasing in Tp, to rounding of the Riccati solutions.
    assert np.all(np.diff(J) <= 1e-9 * J[:-1])
    gain = J[0] - J  # what the preview buys
    # A preview 5 samples short of the delay buys under a quarter of what covering it buys ...
    assert gain[previews.index(l - 5)] <= 0.25 * gain[previews.index(l)]
    # ... and it saturates: the last 40 samples of preview add under 2 % of J(0).
    assert J[previews.index(previews[-1] - 40)] - J[-1] <= 0.02 * J[0]


def test_cached_design_equals_the_uncached_one(paper):
    """design() gives what design_lqg() computes, for the caller's scenario; inputs that are not
    design inputs do not change it, a design input does."""
    other = paper.replace({"simulation.duration": 20.0, "road.seed": 7})  # not design inputs
    cached, fresh = design(other), design_lqg(other)
    assert cached.scenario == other
    for name in ("Kc", "Ke", "Pc", "Pe"):
        np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name), err_msg=name)
    np.testing.assert_array_equal(cached.system.Fa, fresh.system.Fa)
    assert cached.performance_index == fresh.performance_index
    changed = paper.replace({"noise.preview": 1e-3})
    assert not np.array_equal(design(changed).Ke, cached.Ke)
    np.testing.assert_array_equal(design(changed).Ke, design_lqg(changed).Ke)


def test_design_solves_once_per_set_of_inputs(paper, monkeypatch):
    calls = []
    solve = scipy.linalg.solve_discrete_are
    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", lambda *a, **k: calls.append(1) or solve(*a, **k))
    sc = paper.replace({"noise.preview": 7.7e-4})  # inputs no other test designs for
    design(sc)
    assert len(calls) == 2  # the control and the filter DARE
    design(sc.replace({"simulation.duration": 3.0, "noise.seed": 11}))
    assert len(calls) == 2
    design_lqg(sc)
    assert len(calls) == 4


def _arrays(obj, path):
    """(path, array) of every array field of a dataclass and of the dataclasses inside it."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            yield f"{path}.{f.name}", value
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from _arrays(value, f"{path}.{f.name}")


@pytest.mark.parametrize("make", [design, design_lqg])
def test_a_design_cannot_be_changed_in_place(paper, make):
    """Every array of a design is read-only: the cached design is shared by every caller."""
    d = make(with_steps(paper, 2, 3))
    arrays = dict(_arrays(d, "design"))
    arrays["design.system.process_noise"] = d.system.process_noise
    arrays["design.predictor_gain"] = d.predictor_gain([0, 2])
    assert {"design.Kc", "design.system.Fa", "design.system.Ca", "design.disc.F"} <= arrays.keys()
    for path, array in arrays.items():
        with pytest.raises(ValueError, match="read-only"):
            array[(0,) * array.ndim] += 1.0


@pytest.mark.parametrize("l, Np", [(0, 0), (0, 10), (1, 0), (5, 30)])
def test_measurement_matrices_are_those_of_eqs_9_to_12(paper, l, Np):
    """Ca, Dy (derived from the one measurement model) against the equations written out."""
    s = design(with_steps(paper, l, Np)).system
    car = paper.vehicle
    ca, ms = car.body_acceleration_row, car.sprung_mass
    Ca, Dy = np.zeros((3, s.dimension)), np.zeros(3)
    Ca[0, 0] = 1.0
    Ca[1, :4] = ca
    Ca[2, 4 + l + Np] = 1.0
    if l:
        Ca[1, 4] = 1.0 / ms
    else:
        Dy[1] = 1.0 / ms
    np.testing.assert_array_equal(s.Ca, Ca)
    np.testing.assert_array_equal(s.Dy, Dy)
    _, _, _, C, D = car.matrices()
    np.testing.assert_array_equal(C, [[1.0, 0.0, 0.0, 0.0], ca])
    np.testing.assert_array_equal(D, [0.0, 1.0 / ms])


@pytest.mark.parametrize("l, Np", [(0, 0), (0, 10), (1, 0), (5, 30)])
def test_structured_steps_equal_the_dense_matrices(paper, l, Np):
    """What the predictor uses (shift structure) against Fa, Ga, Ca, Dy, to rounding (1e-14 of the
    largest term: the two sum the same products in another order)."""
    s = design(with_steps(paper, l, Np)).system
    rng = np.random.default_rng(1)
    xa, u = rng.standard_normal((7, s.dimension)), 1e3 * rng.standard_normal(7)
    dense = xa @ s.Fa.T + np.outer(u, s.Ga)
    np.testing.assert_allclose(s.transition(xa, u), dense, rtol=0, atol=1e-14 * np.abs(dense).max())
    dense = xa @ s.Ca.T + np.outer(u, s.Dy)
    np.testing.assert_allclose(s.outputs(xa, u), dense, rtol=0, atol=1e-14 * np.abs(dense).max())
    np.testing.assert_array_equal(s.force(xa, u), xa @ s.force_row + s.force_direct * u)


@pytest.mark.parametrize("l, Np, lookahead", [(0, 0, True), (5, 30, True), (5, 0, False)])
def test_in_place_steps_equal_the_new_arrays_bit_for_bit(paper, l, Np, lookahead):
    """The simulator's in-place forms (``out=``, ``add_to=``) give exactly the values of the forms that
    return new arrays: the same operations, and ``g + t`` is ``t + g`` in IEEE arithmetic."""
    sc = with_steps(paper, l, Np).replace({"controller.lookahead": lookahead})
    s = design(sc).system
    rng = np.random.default_rng(2)
    xa, u = rng.standard_normal((9, s.dimension)), 1e3 * rng.standard_normal(9)
    gain = rng.standard_normal((9, s.dimension))
    summed = s.transition(xa, u, add_to=gain.copy())
    assert summed.tobytes() == (s.transition(xa, u) + gain).tobytes()
    ya = np.full((9, len(s.channels)), np.nan)
    assert s.outputs(xa, u, out=ya) is ya and ya.tobytes() == s.outputs(xa, u).tobytes()
    readings = rng.standard_normal((9, len(s.channels)))
    expected = s.measurements(readings[:, :2], readings[:, -1])
    assert s.measurements(readings[:, :2], readings[:, -1], out=ya).tobytes() == expected.tobytes()
