"""Closed loop, delay mismatch, passive baseline and the stability verdict."""

import math

import numpy as np
import pytest
import scipy.linalg

from suspension_preview.core.lqg import design
from suspension_preview.simulation.analysis import analyze, passive, spectral_radius_bound, steady_covariance


@pytest.mark.parametrize("preview", [0.1, 0.3])
@pytest.mark.parametrize("delay", [0.3, 0.4])
def test_ignoring_a_large_delay_is_worse_than_passive(paper, preview, delay):
    """The paper's headline (Tables 3-4): designed for l = 0 on a 0.3-0.4 s plant, the body
    acceleration RMS exceeds the passive car's; designed with the delay it is below."""
    base = passive(paper)["body_acceleration"]
    ignoring = analyze(design(paper.replace({"controller.delay": 0.0, "controller.preview": preview})),
                       plant_delay=delay)
    aware = analyze(design(paper.replace({"controller.delay": delay, "controller.preview": preview})))
    assert ignoring.rms["body_acceleration"] > base
    assert aware.rms["body_acceleration"] < base


def test_passive_matches_an_independent_lyapunov_solve(paper):
    d = design(paper)
    P = scipy.linalg.solve_discrete_lyapunov(d.disc.F, np.outer(d.disc.H, d.disc.H) * d.system.Wa)
    ca = paper.vehicle.body_acceleration_row
    p = passive(paper)
    assert p["suspension_travel"] == pytest.approx(math.sqrt(P[0, 0]), rel=1e-10)
    assert p["tire_deflection"] == pytest.approx(math.sqrt(P[1, 1]), rel=1e-10)
    assert p["body_acceleration"] == pytest.approx(math.sqrt(ca @ P @ ca), rel=1e-10)


def test_plant_delay_defaults_to_the_scenarios_plant(paper):
    """Without plant_delay the loop is closed on the scenario's plant (plant.delay 0.1 s here), not
    on the design's delay (0.05 s); with the design's delay it is the matched loop, whose cost is
    J of eq. 51 (rel. 1e-8, as in test_design), and the mismatch costs more."""
    sc = paper.replace({"plant.delay": 0.1})
    d = design(sc)
    default, given = analyze(d), analyze(d, plant_delay=0.1)
    matched = analyze(d, plant_delay=sc.controller.delay)
    assert (default.design_delay_steps, default.plant_delay_steps, matched.plant_delay_steps) == (5, 10, 5)
    assert default.rms == given.rms
    assert matched.performance_index == pytest.approx(d.performance_index, rel=1e-8)
    assert default.performance_index > 1.01 * matched.performance_index


def test_steady_covariance_matches_scipy():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((30, 30))
    A *= 0.95 / max(abs(np.linalg.eigvals(A)))
    W = rng.standard_normal((30, 5))
    W = W @ W.T
    P = steady_covariance(A, W)
    np.testing.assert_allclose(P, scipy.linalg.solve_discrete_lyapunov(A, W), rtol=1e-9, atol=1e-12 * np.abs(P).max())


def test_spectral_radius_bound_sees_through_a_long_shift_block():
    """A 100-long nilpotent shift beside a mode 0.95, in a rotated basis: the bound gives 0.95.

    (In floating point such a block is indistinguishable from radius eps^(1/100) ~ 0.7, so the
    bound is only tight above that floor; the closed loops here have radius ~0.98.)"""
    n = 101
    J = np.diag(np.ones(n - 1), 1)
    J[0, 0] = 0.95
    T, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((n, n)))
    assert spectral_radius_bound(T @ J @ T.T) == pytest.approx(0.95, abs=1e-4)


def test_unstable_closed_loop_is_reported(paper):
    """An undamped suspension (cs = 0) left to the controller's damping: the design that ignores
    a 0.05 s delay goes unstable on the delayed plant; the delay-aware one does not."""
    sc = paper.replace({"vehicle.suspension_damping": 0.0, "controller.preview": 0.0})
    ignoring = analyze(design(sc.replace({"controller.delay": 0.0})), plant_delay=0.05)
    assert not ignoring.stable
    assert ignoring.spectral_radius > 1.0
    assert math.isinf(ignoring.rms["body_acceleration"])
    aware = analyze(design(sc))
    assert aware.stable and aware.spectral_radius < 1.0
