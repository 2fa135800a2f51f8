"""Running statistics over chunks against the same statistics of the whole signal (numpy, scipy)."""

import numpy as np
import pytest
from scipy.signal import welch

from suspension_preview.core.scenario import Scenario
from suspension_preview.core.signals import PERFORMANCE
from suspension_preview.reports.chunk_statistics import Moments, Trace, WelchPSD
from suspension_preview.reports.metrics import RideStatistics, ride_metrics

from helpers import assert_metrics_agree


def _chunks(x, seed, count=30):
    """``x`` cut at ``count`` seeded random places (chunks of 1 sample to thousands)."""
    cuts = np.sort(np.random.default_rng(seed).choice(np.arange(1, len(x)), count, replace=False))
    return np.split(x, cuts)


def test_moments_equal_numpy_over_the_whole_signal():
    """Offset noise (mean 3, std 0.01: a naive sum of squares would lose digits): 1e-12 relative."""
    x = 3.0 + 0.01 * np.random.default_rng(1).normal(size=50_000)
    m = Moments()
    for chunk in _chunks(x, 2):
        m.update(chunk)
    assert m.count == x.size
    assert (m.peak, m.minimum, m.maximum) == (np.abs(x).max(), x.min(), x.max())  # exact
    assert m.rms == pytest.approx(np.sqrt(np.mean(x ** 2)), rel=1e-12)
    assert m.std == pytest.approx(np.std(x), rel=1e-12)
    assert m.mean == pytest.approx(np.mean(x), rel=1e-12)


@pytest.mark.parametrize("n", [17, 511, 512, 513, 767, 768, 30_001])
def test_welch_by_segments_equals_scipy_on_the_whole_signal(n):
    """The same segments (512, half overlap, or one of the record's length when shorter), Hann window,
    mean removed: equal to scipy.signal.welch to 1e-12 relative (of the largest bin)."""
    x = np.random.default_rng(n).normal(size=n) + 0.5
    psd = WelchPSD(0.01, 512)
    for chunk in _chunks(x, 3, count=min(12, n - 1)):
        psd.update(chunk)
    f, p = psd.result()
    f_ref, p_ref = welch(x, fs=100.0, nperseg=min(n, 512))
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-12 * p_ref.max())


def test_trace_envelope_and_window_hold_the_extremes_and_the_last_rows():
    n, width = 100_003, 167  # bins of 167 rows, the last one partly filled
    rng = np.random.default_rng(4)
    x, time = rng.normal(size=n), 0.01 * np.arange(n)
    trace = Trace(["x"], n, bins=600, window=1001)
    assert trace.width == width
    start = 0
    for chunk in _chunks(x, 5, count=80):
        trace.update(time[start:start + chunk.size], {"x": chunk})
        start += chunk.size
        assert len(trace.envelope("x")[0]) <= 600 and trace.tail("x").size <= 1001  # a fixed budget
    t, low, high = trace.envelope("x")
    bins = [x[k:k + width] for k in range(0, n, width)]
    np.testing.assert_array_equal(t, time[::width])
    np.testing.assert_array_equal(low, [b.min() for b in bins])
    np.testing.assert_array_equal(high, [b.max() for b in bins])
    np.testing.assert_array_equal(trace.tail("x"), x[-1001:])
    np.testing.assert_array_equal(trace.tail("time"), time[-1001:])
    assert not trace.whole


def test_ride_statistics_over_chunks_equal_ride_metrics_of_the_whole_run():
    """Streamed summary against the batch computation on the same rows: every number within 1e-12 relative
    (sums taken chunk by chunk instead of at once), every flag and count equal. A rough road at a small
    rattle space, so that both flags are true somewhere."""
    sc = Scenario().replace({"vehicle.rattle_space": 0.02})
    rng = np.random.default_rng(6)
    n = 40_001
    values = {"body_acceleration": rng.normal(0, 1.0, n), "suspension_travel": rng.normal(0.001, 0.008, n),
              "tire_deflection": rng.normal(0, 0.01, n), "control_force": rng.normal(0, 300.0, n)}
    stats = RideStatistics(sc)
    for cut in _chunks(np.arange(n), 7):
        stats.update({s: values[s][cut] for s in PERFORMANCE})
    batch = ride_metrics(values, sc)
    assert batch["rattle"]["exceeded"] is True and batch["tire_load"]["lifts_off"] is True
    assert_metrics_agree(stats.result(), batch, 1e-12)
