"""The study of the paper's numbers: which conventions explain the relative index of Tables 1-2.

Each test pins one claim of the account in report.md and docs/study.md, on the analytic index
(J of eq. 51 relative to the Tp = 0 row), so it runs in seconds. "Offset" is the largest
|ours - paper| over the cells computed, in points of the relative index; it is a lower bound of
the offset over the whole row when only some cells are computed.
"""

import dataclasses
import itertools

import numpy as np
import pytest

import suspension_preview.core.discretize as discretization
from suspension_preview.commands.reproduce import CALIBRATED_FORCE_WEIGHT, paper_values
from suspension_preview.core.cost import cost_matrices
from suspension_preview.core.discretize import discretize
from suspension_preview.core.lqg import lqg_gains, performance_index, system_for

PAPER = {t: {r["preview"]: r["performance_index_percent"] for r in paper_values()[t]} for t in ("table1", "table2")}
DELAY_STEPS = {"table1": 5, "table2": 30}
#: The cells of Table 1 where the conventions below are farthest from the paper (a subset keeps it fast).
WORST_CELLS = (0.05, 0.1, 0.6)


def _cost(system):
    Kc, _, Pc, Pe = lqg_gains(system)
    return performance_index(system, Kc, Pc, Pe)


def relative_index(scenario, previews, table="table1", modify=lambda s: s, disc=None, delay_steps=None,
                   lookahead_reference=True):
    """Relative index (%) at ``previews`` of ``scenario``'s design, each augmented system passed
    through ``modify`` (a convention under test); ``lookahead_reference``: whether the Tp = 0 reference
    keeps the look-ahead sensor."""
    c = scenario.controller
    disc = discretize(scenario.vehicle, c.weights, c.sample_time) if disc is None else disc
    l = DELAY_STEPS[table] if delay_steps is None else delay_steps

    def cost(preview, lookahead=True):
        sc = scenario.replace({"controller.preview": preview, "controller.lookahead": lookahead})
        return _cost(modify(system_for(sc, l, disc)))

    reference = cost(0.0, lookahead_reference)
    return {tp: 100.0 * (cost(tp) if tp > 0 else reference) / reference for tp in previews}


def offset(index, table="table1"):
    """Largest |ours - paper| (points) over the cells of ``index``."""
    return max(abs(v - PAPER[table][tp]) for tp, v in index.items())


def _scaled_noise(road, sensors, lookahead):
    """The per-sample variances R/Ts (ours) multiplied by these factors."""
    def modify(system):
        Va = system.Va.copy()
        Va[:2, :2] *= sensors
        if system.lookahead:
            Va[2, 2] *= lookahead
        return dataclasses.replace(system, Wa=system.Wa * road, Va=Va)
    return modify


def test_the_noise_variance_conventions_do_not_explain_table1(paper):
    """Per-sample variance R/Ts, R or R Ts for the road, the sensors and the look-ahead sensor,
    independently (27 combinations): Table 1 stays at least 17 points from the paper in its worst
    cell (17.7 at best)."""
    ts = paper.controller.sample_time
    factors = (1.0, ts, ts * ts)  # R/Ts -> R/Ts, R, R Ts
    disc = discretize(paper.vehicle, paper.controller.weights, ts)
    offsets = [offset(relative_index(paper, (0.05, 0.6), modify=_scaled_noise(*f), disc=disc))
               for f in itertools.product(factors, repeat=3)]
    assert len(offsets) == 27
    assert min(offsets) > 17.0


def test_the_sensor_noise_hardly_matters_while_tp0_has_the_lookahead_sensor(paper):
    """Rv x 1000 moves the Table 1 row by less than 0.5 points while the Tp = 0 design has the
    look-ahead sensor (it reads w1(k) itself, and the model rebuilds the plant state from it);
    without that sensor at Tp = 0 the same change moves it by more than 1 point."""
    previews = [tp for tp in PAPER["table1"] if tp > 0]
    noisy = _scaled_noise(1.0, 1000.0, 1.0)
    for lookahead, bound in ((True, lambda moved: moved < 0.5), (False, lambda moved: moved > 1.0)):
        base = relative_index(paper, previews, lookahead_reference=lookahead)
        changed = relative_index(paper, previews, modify=noisy, lookahead_reference=lookahead)
        moved = max(abs(changed[tp] - base[tp]) for tp in previews)
        assert bound(moved), (lookahead, moved)


def _printed_q34(car, weights):
    """Q with q34 as the paper prints it, -rho1 cs / ms^2 (the right value is -rho1 cs^2 / ms^2)."""
    Q, N, R21, R22 = cost_matrices(car, weights)
    Q = Q.copy()
    Q[2, 3] = Q[3, 2] = -weights.body_acceleration * car.suspension_damping / car.sprung_mass**2
    return Q, N, R21, R22


def test_q34_as_printed_does_not_explain_table1(paper, monkeypatch):
    c = paper.controller
    right = discretize(paper.vehicle, c.weights, c.sample_time)
    monkeypatch.setattr(discretization, "cost_matrices", _printed_q34)
    printed = discretize(paper.vehicle, c.weights, c.sample_time)
    assert not np.allclose(printed.Q1, right.Q1)  # the printed q34 reached the sampled cost
    assert offset(relative_index(paper, WORST_CELLS, disc=printed)) > 16.0


def test_a_sampled_cost_does_not_explain_table1(paper):
    """The cost sampled at the instants (x'Qx Ts + 2 x'N u Ts + R21 u^2 Ts) instead of integrated over
    each sample (eqs. 25-39): farther from the paper still."""
    ts = paper.controller.sample_time
    disc = discretize(paper.vehicle, paper.controller.weights, ts)
    Q, N, R21, _ = cost_matrices(paper.vehicle, paper.controller.weights)
    sampled = dataclasses.replace(disc, Q1=Q * ts, Q12=N * ts, Q21=R21 * ts)
    assert offset(relative_index(paper, WORST_CELLS, disc=sampled)) > 16.0


@pytest.mark.parametrize("weights", [
    {"suspension_travel": 2.0e4, "tire_deflection": 2.0e4},                             # travel, tire in cm
    {"suspension_travel": 2.0e4, "tire_deflection": 2.0e4, "body_acceleration": 3.0e6},  # and acceleration in cm/s^2
])
def test_weights_in_cm_do_not_explain_table1(paper, weights):
    sc = paper.replace({f"controller.weights.{k}": v for k, v in weights.items()})
    assert offset(relative_index(sc, WORST_CELLS)) > 16.0


def test_a_delay_one_sample_longer_does_not_explain_table1(paper):
    sc = paper.replace({"controller.delay": 0.06})
    assert offset(relative_index(sc, WORST_CELLS, delay_steps=6)) > 16.0


def test_the_as_printed_reading_is_far_from_table1(paper):
    """Today's conventions: the paper's shape, but about 16 points low once saturated."""
    index = relative_index(paper, PAPER["table1"])
    assert 15.0 < PAPER["table1"][0.6] - index[0.6] < 17.0
    assert offset(index) > 17.0


def _calibrated(paper, table):
    return paper.replace({"controller.weights.control_force": CALIBRATED_FORCE_WEIGHT,
                          "controller.delay": DELAY_STEPS[table] * paper.controller.sample_time})


@pytest.mark.parametrize("table", ["table1", "table2"])
def test_the_calibrated_reading_reproduces_the_index(paper, table):
    """Both changes together (Tp = 0 without a look-ahead sensor, rho4 = 1.76e-3): every cell of
    Tables 1 and 2 within 2 points of the paper (0.8 and 1.3 at worst)."""
    index = relative_index(_calibrated(paper, table), PAPER[table], table, lookahead_reference=False)
    assert offset(index, table) < 2.0


def test_either_change_alone_falls_short(paper):
    """(a) alone (the printed rho4): Table 1 stays more than 15 points off; (b) alone (the look-ahead
    sensor kept at Tp = 0): its Tp = 0.02 cell is more than 3 points above the paper's 90."""
    only_a = relative_index(paper, WORST_CELLS, lookahead_reference=False)
    assert offset(only_a) > 15.0
    only_b = relative_index(_calibrated(paper, "table1"), [0.02])
    assert only_b[0.02] - PAPER["table1"][0.02] > 3.0
