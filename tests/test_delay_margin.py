"""The delay margin: plant delays on which a design stays stable and beats the passive car."""

import json

import numpy as np
import pytest

from suspension_preview.commands.cli import main
from suspension_preview.common.errors import ParameterError
from suspension_preview.core.lqg import design
from suspension_preview.core.scenario import Scenario, paper_bump
from suspension_preview.simulation.analysis import analyze, passive
from suspension_preview.simulation.margin import EXTRA_STEPS, Interval, delay_margin, search_limit, stable_at

#: Sensors 1000 times more precise than the paper's: the predictor trusts them, the loop gain rises and
#: a plant delay 13 samples longer than the design's destabilizes it (the paper's sensors never do in 1 s).
PRECISE = {"controller.delay": 0.05, "controller.preview": 0.0, "noise.suspension_travel": 1e-9,
           "noise.body_acceleration": 1e-6}
#: The same with a force weight 1000 times lower: stable at 0, 3 and 5 samples, unstable at 1, 2, 4 and 6-.
AGGRESSIVE = {**PRECISE, "controller.weights.control_force": 1e-7}


def _brute_force(lqg, limit):
    """Every plant delay 0..limit analysed (eq. 52, :func:`analyze`): the stable ones and the better ones."""
    reference = passive(lqg.scenario)["body_acceleration"]
    loops = [analyze(lqg, lt * lqg.sample_time) for lt in range(limit + 1)]
    return ([loop.stable for loop in loops],
            [loop.stable and loop.rms["body_acceleration"] < reference for loop in loops])


def _run_around(flags, start):
    """The contiguous run of True around ``start`` as an Interval (None if flags[start] is False)."""
    if not flags[start]:
        return None
    lower = upper = start
    while lower > 0 and flags[lower - 1]:
        lower -= 1
    while upper < len(flags) - 1 and flags[upper + 1]:
        upper += 1
    return Interval(lower, upper, upper == len(flags) - 1)


@pytest.mark.parametrize("changes", [{}, PRECISE, AGGRESSIVE], ids=["paper_bump", "precise", "aggressive"])
def test_margin_equals_a_scan_of_every_delay(changes):
    """The outward search with early stops gives the contiguous runs of a brute-force scan of every
    plant delay from 0 to the limit with the closed-loop analysis (exact: the same verdicts)."""
    lqg = design(paper_bump().replace(changes) if changes else paper_bump())
    limit = 40
    margin = delay_margin(lqg, limit_steps=limit)
    stable, better = _brute_force(lqg, limit)
    assert margin.stable == _run_around(stable, lqg.delay_steps)
    assert margin.better == _run_around(better, lqg.delay_steps)


def test_paper_bump_margins():
    """The default scenario: stable on every plant delay searched (0 to 1 s), better than passive on
    0.04 to 0.08 s around its 0.05 s."""
    m = delay_margin(design(paper_bump()))
    assert m.search_limit_steps == 100
    assert m.stable == Interval(0, 100, True)
    assert m.better == Interval(4, 8, False)


def test_a_set_that_is_not_an_interval_gives_the_run_around_the_design_delay():
    """AGGRESSIVE is stable at 3 and 5 samples but not at 4: the answer is [5, 5], not {0, 3, 5}."""
    lqg = design(Scenario().replace(AGGRESSIVE))
    assert [stable_at(lqg, lt) for lt in range(7)] == [True, False, False, True, False, True, False]
    m = delay_margin(lqg, limit_steps=20)
    assert m.stable == Interval(5, 5, False)


def test_the_search_stops_at_the_first_failure():
    """Early stops: PRECISE (stable 0-17 samples) analyses the 18 stable delays and the first unstable
    one, not the 101 of the search range."""
    m = delay_margin(design(Scenario().replace(PRECISE)))
    assert m.stable == Interval(0, 17, False)
    assert m.analysed == 19


def _winding_stable(lqg, plant_delay_steps, points=2 ** 15):
    """Stability by the Nyquist criterion, independent of the state-space verdict.

    Broken at the command, the loop is ``L(z) = Kc (zI - Ac)^-1 [Ga - Ke Dy + Ke P(z) z^-lt]`` with the
    predictor's ``Ac = Fa - Ke Ca`` and the car's ``P(z) = C (zI - F)^-1 G + D`` (no look-ahead row:
    the road does not depend on u). Both open-loop parts are stable, so the loop is stable iff
    ``1 + L`` does not wind around 0 on the unit circle.
    """
    s, d, car = lqg.system, lqg.disc, lqg.scenario.vehicle
    Ac = s.Fa - lqg.Ke @ s.Ca
    Bv = s.Ga - lqg.Ke @ s.Dy
    C = np.vstack([np.eye(4)[0], car.body_acceleration_row])
    D = np.array([0.0, 1.0 / car.sprung_mass])
    assert max(abs(np.linalg.eigvals(Ac))) < 1.0 and max(abs(np.linalg.eigvals(d.F))) < 1.0
    z = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, points + 1))
    car_response = np.linalg.solve(z[:, None, None] * np.eye(4) - d.F, np.broadcast_to(d.G, (len(z), 4))[..., None])
    P = (C @ car_response)[..., 0] + D
    P = np.concatenate([P, np.zeros((len(z), s.Ca.shape[0] - 2))], axis=1) * z[:, None] ** -plant_delay_steps
    inner = np.linalg.solve(z[:, None, None] * np.eye(len(Ac)) - Ac, (Bv + P @ lqg.Ke.T)[..., None])[..., 0]
    f = 1.0 + inner @ lqg.Kc
    winding = np.sum(np.angle(f[1:] / f[:-1])) / (2 * np.pi)
    return bool(abs(winding) < 0.5)


def test_stability_boundary_agrees_with_the_nyquist_criterion():
    """PRECISE: stable at 17 samples and unstable at 18 by the spectral-radius verdict and by Nyquist."""
    lqg = design(Scenario().replace(PRECISE))
    for lt, expected in ((0, True), (5, True), (17, True), (18, False), (25, False)):
        assert stable_at(lqg, lt) is expected
        assert _winding_stable(lqg, lt) is expected


def test_search_limit_rule():
    """max(l_d + 50 samples, 1 s), at Ts = 0.01 s: 100 samples up to a 0.5 s design delay, then l_d + 50."""
    assert EXTRA_STEPS == 50
    assert search_limit(design(Scenario().replace({"controller.delay": 0.3}))) == 100
    assert search_limit(design(Scenario().replace({"controller.delay": 0.6, "controller.preview": 0.0}))) == 110


@pytest.mark.parametrize("limit", [4, 2.5, True, 10 ** 6])
def test_limit_out_of_range_is_refused(limit):
    with pytest.raises(ParameterError, match=r"limit_steps must be a whole number of samples from the design delay"):
        delay_margin(design(paper_bump()), limit_steps=limit)


def test_design_prints_the_margins(capsys):
    assert main(["design"]) == 0
    out = capsys.readouterr().out
    assert ("delay margin: plant delays from 0 to 1 s (100 samples) searched in whole samples outward from the "
            "design's 0.05 s") in out
    assert "  stable: 0 to 1 s (0 to 100 samples), up to the search limit (perhaps farther)" in out
    assert ("  better than passive (RMS body acceleration): 0.04 to 0.08 s (4 to 8 samples): a drift of 0.01 s down "
            "and 0.03 s up") in out


def test_design_json_has_the_margins_with_units(capsys):
    assert main(["design", "--json"]) == 0
    margin = json.loads(capsys.readouterr().out)["delay_margin"]
    assert margin["unit"] == "s" and margin["sample_time"] == 0.01
    assert margin["searched"] == {"from": 0.0, "to": 1.0, "from_samples": 0, "to_samples": 100}
    assert margin["stable"] == {"from": 0.0, "to": 1.0, "from_samples": 0, "to_samples": 100,
                                "to_is_search_limit": True}
    assert margin["better_than_passive"] == {"from": 0.04, "to": 0.08, "from_samples": 4, "to_samples": 8,
                                             "to_is_search_limit": False}


def test_a_design_too_long_for_the_search_says_so(capsys):
    """Tp = 2 s: 5 + 100 + 200 = 305 > MAX_SEARCH_DIMENSION at the search limit; design prints why, the JSON
    has null intervals and the reason, and the rest of the output is there."""
    from suspension_preview.simulation.margin import MAX_SEARCH_DIMENSION, not_searched

    assert MAX_SEARCH_DIMENSION == 300
    assert not_searched(design(Scenario().replace({"controller.preview": 1.9}))) is None  # 5 + 100 + 190
    assert main(["design", "paper_table1", "--preview", "2", "--json"]) == 0
    margin = json.loads(capsys.readouterr().out)["delay_margin"]
    assert (margin["searched"], margin["stable"], margin["better_than_passive"]) == (None, None, None)
    assert margin["not_searched"] == ("the plant's augmented state would reach 305 (5 + 100 + 200 samples of delay "
                                      "and preview) at the search limit, over the 300 the search takes on (its cost "
                                      "grows as the cube)")
    assert main(["design", "paper_table1", "--preview", "2"]) == 0
    out = capsys.readouterr().out
    assert "steady-state RMS" in out and f"delay margin: not searched: {margin['not_searched']}\n" in out
