"""LQG design: gains against python-control, eq. 51 against the closed-loop covariance, Tp trends."""

import numpy as np
import pytest

import control
from suspension_preview.analysis import analyze
from suspension_preview.lqg import design

from conftest import with_steps


def test_l0_np0_gains_match_python_control(paper):
    d = design(with_steps(paper, 0, 0))
    s = d.system
    assert s.dimension == 5
    K, _, _ = control.dlqr(s.Fa, s.Ga[:, None], s.Qa, np.array([[s.Ra]]), s.Na[:, None])
    # dlqe returns the predictor gain L of x[n+1] = A x + B u + L (y - C x - D u): our Ke.
    L, _, _ = control.dlqe(s.Fa, np.eye(s.dimension), s.Ca, s.process_noise, s.Va)
    np.testing.assert_allclose(d.Kc, np.ravel(K), rtol=1e-8, atol=1e-10 * np.abs(d.Kc).max())
    np.testing.assert_allclose(d.Ke, L, rtol=1e-8, atol=1e-10 * np.abs(d.Ke).max())


@pytest.mark.parametrize("l, Np", [(0, 0), (0, 10), (1, 0), (5, 30), (30, 10), (10, 40)])
def test_eq51_equals_closed_loop_covariance(paper, l, Np):
    d = design(with_steps(paper, l, Np))
    loop = analyze(d)
    assert loop.stable
    assert loop.performance_index == pytest.approx(d.performance_index, rel=1e-8)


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


def test_design_is_cached_on_its_inputs(paper):
    a = design(paper)
    b = design(paper.replace({"simulation.duration": 20.0, "road.seed": 7}))  # not design inputs
    assert a.Kc is b.Kc
    c = design(paper.replace({"noise.preview": 1e-3}))
    assert c.Kc is not a.Kc
