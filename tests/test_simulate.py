"""The batched discrete simulator against the covariance analysis, and its noise streams."""

import numpy as np
import pytest

from suspension_preview.common.errors import ParameterError
from suspension_preview.core.lqg import design
from suspension_preview.core.noise import SENSOR_STREAM, Stream, standard_normals
from suspension_preview.simulation.analysis import analyze, passive
from suspension_preview.simulation.simulate import draw, simulate

from helpers import with_steps, without_lookahead

SIGNALS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force")


def _mean_square_band(tr, name, skip, blocks=20):
    """Mean square over runs and time after ``skip`` samples, and its standard error from
    ``blocks`` independent-enough batches per run (batch means)."""
    x = tr[name][:, skip:] ** 2
    runs, n = x.shape
    batches = x[:, : n - n % blocks].reshape(runs, blocks, -1).mean(axis=2).ravel()
    return batches.mean(), batches.std(ddof=1) / np.sqrt(batches.size)


@pytest.mark.parametrize("l, Np, plant_delay", [(5, 30, None), (0, 10, None), (0, 30, 0.3)])
def test_long_run_rms_matches_covariance(paper, l, Np, plant_delay):
    """Mean square within 4 standard errors (two-sided ~99.99 % if batch means are normal)
    plus 0.5 % for the bias of starting from rest."""
    d = design(with_steps(paper, l, Np))
    loop = analyze(d, plant_delay=plant_delay)
    tr = simulate(d, steps=20000, road_seeds=range(16), noise_seeds=range(100, 116), plant_delay=plant_delay)
    for name in SIGNALS:
        mean, se = _mean_square_band(tr, name, skip=1000)
        expected = loop.rms[name] ** 2
        assert abs(mean - expected) <= 4 * se + 0.005 * expected, name


def test_long_run_without_lookahead_matches_covariance(paper):
    """The same check for the design without the look-ahead sensor on a plant with a longer delay."""
    d = design(without_lookahead(paper, 5))
    loop = analyze(d, plant_delay=0.1)
    tr = simulate(d, steps=20000, road_seeds=range(16), noise_seeds=range(200, 216), plant_delay=0.1)
    for name in SIGNALS:
        mean, se = _mean_square_band(tr, name, skip=1000)
        expected = loop.rms[name] ** 2
        assert abs(mean - expected) <= 4 * se + 0.005 * expected, name


def test_passive_run_matches_passive_covariance(paper):
    d = design(paper)
    tr = simulate(d, steps=20000, road_seeds=range(16), noise_seeds=range(16), without_controller=True)
    ref = passive(paper)
    assert np.all(tr["control_force"] == 0.0)
    for name, value in ref.items():
        mean, se = _mean_square_band(tr, name, skip=1000)
        assert abs(mean - value**2) <= 4 * se + 0.005 * value**2, name


def test_runs_are_independent_of_their_batch(paper):
    """Run i of a batch equals the same seeds simulated alone, to rounding."""
    d = design(paper)
    batch = simulate(d, steps=300, road_seeds=[4, 5, 6], noise_seeds=[7, 8, 9])
    alone = simulate(d, steps=300, road_seeds=[5], noise_seeds=[8])
    for name, values in alone.signals.items():
        np.testing.assert_allclose(batch[name][1], values[0], rtol=1e-12, atol=1e-15, err_msg=name)


def test_chunked_draws_equal_one_draw():
    """The FMUs draw sensor noise two samples per step; the simulator draws all at once."""
    whole = standard_normals(3, SENSOR_STREAM, 100).reshape(50, 2)
    g = Stream(3, SENSOR_STREAM)
    chunks = np.array([g.normals(2) for _ in range(50)])
    np.testing.assert_array_equal(whole, chunks)


def test_first_step_follows_the_timing_contract(paper):
    """At k = 0 the plant is at rest: the command is 0 (xh(0) = 0) and the sensors read noise only."""
    d = design(paper)
    tr = simulate(d, steps=3)
    assert tr["control_command"][0, 0] == 0.0
    assert tr["suspension_travel"][0, 0] == 0.0
    s = Stream(paper.noise.seed, SENSOR_STREAM).normals(2)
    assert tr["measured_suspension_travel"][0, 0] == pytest.approx(s[0] * np.sqrt(4.76e-4 / 0.01), rel=1e-15)
    # The command at k = 1 uses the measurement of k = 0: nonzero.
    assert tr["control_command"][0, 1] != 0.0


def test_shared_draws_give_the_same_runs_bit_for_bit(paper):
    """Samples drawn once for a longer preview serve every design: each run is the one it would be alone
    (a shorter draw is a prefix of a longer one); other seeds are refused."""
    seeds = dict(road_seeds=[3, 4, 5], noise_seeds=[6, 7, 8])
    draws = draw(paper, steps=200, preview_steps=paper.controller.preview_steps + 20, **seeds)
    for sc, passive in ((paper, False), (without_lookahead(paper, 5), False), (paper, True)):
        d = design(sc)
        shared = simulate(d, steps=200, without_controller=passive, draws=draws, **seeds)
        alone = simulate(d, steps=200, without_controller=passive, **seeds)
        for name, values in alone.signals.items():
            assert shared[name].tobytes() == values.tobytes(), name
    with pytest.raises(ParameterError, match=r"^draws were drawn for other settings or seeds"):
        simulate(design(paper), steps=200, road_seeds=[3, 4, 9], noise_seeds=[6, 7, 8], draws=draws)
    with pytest.raises(ParameterError, match=r"too few samples \(200 steps, 250 road samples\) for 300 steps"):
        simulate(design(paper), steps=300, draws=draws, **seeds)
