"""Tests of the ISO 2631-1 W_k weighting, weighted RMS and vibration dose value."""

import numpy as np
import pytest
from scipy import integrate, signal

from suspension_preview.reports.comfort import (
    WkFilter,
    vibration_dose_value,
    weighted_acceleration,
    weighted_rms,
    wk_filter,
    wk_weighting,
    wk_weighting_tf,
)

# ISO 2631-1:1997 Table 3, W_k weighting factors (x 1000), bands 0.1 Hz to 80 Hz.
# The factors belong to the nominal centre frequencies used as keys here; at the exact
# centres 10^(n/10) Hz the curve differs from them by up to 1.8 %.
TABLE_3_WK = {
    0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121, 0.25: 182, 0.315: 263,
    0.4: 352, 0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484,
    1.6: 494, 2.0: 531, 2.5: 631, 3.15: 804, 4.0: 967, 5.0: 1039,
    6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902, 16.0: 768, 20.0: 636,
    25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186, 80.0: 132,
}  # fmt: skip


@pytest.mark.parametrize("frequency, factor", TABLE_3_WK.items())
def test_wk_weighting_matches_iso_2631_table_3(frequency, factor):
    # Table 3 gives 3 significant figures, so rounding alone is up to 0.38 % (at 0.132);
    # tolerance 0.5 % relative.
    assert wk_weighting(frequency) == pytest.approx(factor / 1000.0, rel=5e-3)


def test_wk_weighting_tf_has_the_same_magnitude():
    frequency = np.logspace(-2, 3, 101)
    numerator, denominator = wk_weighting_tf()
    _, response = signal.freqs(numerator, denominator, worN=2.0 * np.pi * frequency)
    # Same sections, multiplied out: agreement to rounding error, 1e-9 relative.
    np.testing.assert_allclose(np.abs(response), wk_weighting(frequency), rtol=1e-9)
    assert (len(numerator) - 1, len(denominator) - 1) == (5, 8)


@pytest.mark.parametrize("sample_time", [0.001, 0.01, 0.02])
@pytest.mark.parametrize("bin_index", [3, 40, 123, 499])
def test_weighted_rms_of_sine_is_amplitude_over_root_two_times_weighting(
    sample_time, bin_index
):
    n, amplitude = 1000, 0.7
    frequency = bin_index / (n * sample_time)  # on an rFFT bin: no leakage
    t = np.arange(n) * sample_time
    acceleration = amplitude * np.sin(2.0 * np.pi * frequency * t + 0.3)
    expected = amplitude / np.sqrt(2.0) * wk_weighting(frequency)
    # Exact in exact arithmetic; 1e-9 relative leaves room for FFT rounding only.
    assert weighted_rms(acceleration, sample_time) == pytest.approx(expected, rel=1e-9)


def test_weighted_rms_of_white_noise_matches_psd_integral():
    sample_time, sigma, n = 0.01, 0.8, 2**15
    rng = np.random.default_rng(20240611)
    acceleration = rng.normal(0.0, sigma, n)
    # White noise of variance sigma^2 has the one-sided PSD G = 2 sigma^2 dt up to Nyquist.
    nyquist = 0.5 / sample_time
    integral, _ = integrate.quad(
        lambda f: wk_weighting(f) ** 2, 0.0, nyquist, points=[0.4, 2.37, 3.35, 12.5], limit=200
    )
    expected = 2.0 * sigma**2 * sample_time * integral
    # Each rFFT bin power is exponentially distributed, so the estimate's relative standard
    # deviation is sqrt(sum w^2) / sum w with w = |W_k|^2 at the bins (about 1 % here).
    # Tolerance: 4 standard deviations.
    w = wk_weighting(np.fft.rfftfreq(n, d=sample_time)) ** 2
    relative_std = np.sqrt(np.sum(w**2)) / np.sum(w)
    assert 0.005 < relative_std < 0.03
    assert weighted_rms(acceleration, sample_time) ** 2 == pytest.approx(
        expected, rel=4.0 * relative_std
    )


@pytest.mark.parametrize("frequency", [0.5, 4.0, 8.0, 31.5])
def test_vdv_of_sine_over_whole_periods(frequency):
    sample_time, duration, amplitude = 0.01, 10.0, 1.3
    t = np.arange(round(duration / sample_time)) * sample_time
    acceleration = amplitude * np.cos(2.0 * np.pi * frequency * t)
    # Over whole periods the mean of sin^4 is 3/8, and the sampled sum is exact too.
    expected = (3.0 / 8.0 * duration * (amplitude * wk_weighting(frequency)) ** 4) ** 0.25
    # 1e-9 relative: only FFT rounding separates the two.
    assert vibration_dose_value(acceleration, sample_time) == pytest.approx(
        expected, rel=1e-9
    )


def test_constant_acceleration_has_no_weighted_content():
    # W_k(0) = 0: a steady offset (gravity, sensor bias) carries no comfort weight.
    assert wk_weighting(0.0) == 0.0
    assert weighted_rms(np.full(256, 9.81), 0.01) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    "metric", [weighted_acceleration, weighted_rms, vibration_dose_value]
)
def test_batched_input_equals_row_by_row(metric):
    runs = np.random.default_rng(7).normal(size=(3, 500))
    expected = np.array([metric(row, 0.01) for row in runs])
    # The same transforms, vectorised: equal to 1e-12 relative.
    np.testing.assert_allclose(metric(runs, 0.01), expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "metric", [weighted_acceleration, weighted_rms, vibration_dose_value]
)
@pytest.mark.parametrize(
    "acceleration, sample_time, message",
    [
        ([0.0, 1.0, 0.0], -0.01, r"sample_time must be > 0 s, got -0\.01 s"),
        ([0.0, 1.0, 0.0], 0.0, r"sample_time must be > 0 s, got 0 s"),
        ([0.0, 1.0, 0.0], float("nan"), r"sample_time must be finite, got nan"),
        ([0.0, 1.0, 0.0], float("inf"), r"sample_time must be finite, got inf"),
        ([0.0, 1.0, 0.0], [0.01, 0.02], r"sample_time must be a real number, got \[0\.01"),
        ([0.0, 1.0, 0.0], True, r"sample_time must be a real number, got True"),
        ([1.0], 0.01, r"acceleration must have >= 2 samples along the last axis, got 1"),
        ([[1.0], [2.0]], 0.01, r"acceleration must have >= 2 samples .*, got 1"),
        (np.zeros((2, 2, 2)), 0.01, r"1-D \(n,\) or 2-D \(runs, n\), got shape \(2, 2, 2\)"),
        (1.0, 0.01, r"acceleration must be 1-D .* got shape \(\)"),
        ([0.0, float("nan"), 1.0], 0.01, r"acceleration must be finite, got nan at index 1"),
        ([[0.0, 1.0], [-np.inf, 1.0]], 0.01,
         r"acceleration must be finite, got -inf at index \(1, 0\)"),
    ],
)  # fmt: skip
def test_bad_input_raises_value_error(metric, acceleration, sample_time, message):
    with pytest.raises(ValueError, match=message):
        metric(acceleration, sample_time)


def test_wk_weighting_rejects_non_finite_frequency():
    with pytest.raises(ValueError, match=r"frequency must be finite, got inf at index 2"):
        wk_weighting([1.0, 2.0, float("inf")])


# --- the causal filter ----------------------------------------------------------------------------


def test_chunked_causal_filter_equals_the_one_shot_filter():
    """WkFilter over uneven chunks (1 to 5000 samples) against weighted_acceleration(causal=True) over the
    whole record: the same recursion with its state carried, so equal to 1e-12 relative (of the peak)."""
    rng = np.random.default_rng(11)
    acceleration = rng.normal(0.0, 1.0, 60_000)
    cuts = np.sort(rng.choice(np.arange(1, acceleration.size), 40, replace=False))
    cuts = np.r_[cuts, 1, 2]  # chunks of one sample too
    wk = WkFilter(0.01)
    chunked = np.concatenate([wk(chunk) for chunk in np.split(acceleration, np.sort(cuts))])
    whole = weighted_acceleration(acceleration, 0.01, causal=True)
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-12 * np.abs(whole).max())


@pytest.mark.parametrize("sample_time, band, tolerance", [
    (0.01, 10.0, 0.015), (0.01, 20.0, 0.05), (0.01, 49.9, 0.10),   # the run's sample time: the stated limits
    (0.0005, 50.0, 0.002),                                          # and it converges to the analogue filter
])  # fmt: skip
def test_causal_filter_magnitude_is_the_weighting(sample_time, band, tolerance):
    """|H(exp(j 2 pi f Ts))| of the discretized filter against the exact |W_k(f)| (an independent formula,
    section by section): within 1.5 % below 10 Hz, 5 % below 20 Hz and 10 % below Nyquist at 0.01 s;
    within 0.2 % up to 50 Hz at 0.5 ms, where the step-invariant discretization approaches the analogue filter."""
    frequency = np.linspace(0.1, band, 2000)
    _, response = signal.sosfreqz(wk_filter(sample_time), worN=2.0 * np.pi * frequency * sample_time)
    np.testing.assert_allclose(np.abs(response), wk_weighting(frequency), rtol=tolerance)


def test_causal_weighted_rms_agrees_with_the_frequency_domain_one():
    """Noise low-passed below 8 Hz, 600 s: the causal and the rFFT weighted RMS agree within 1.5 % (the
    filter's magnitude error below 10 Hz, 1.2 %, plus the start from rest over 0.2 % of the record)."""
    rng = np.random.default_rng(5)
    b, a = signal.butter(6, 8.0, fs=100.0)
    acceleration = signal.lfilter(b, a, rng.normal(0.0, 1.0, 60_000))
    causal = weighted_rms(acceleration, 0.01, causal=True)
    assert causal == pytest.approx(weighted_rms(acceleration, 0.01), rel=0.015)


def test_causal_vdv_of_a_sine():
    """4 Hz over 200 s: VDV^4 = 3/8 T (A |H(f)|)^4 with the filter's own gain |H| (sosfreqz). The start
    from rest (the high-pass settles in a few seconds) changes VDV^4 by under 2 %, so VDV within 0.5 %."""
    sample_time, duration, amplitude, frequency = 0.01, 200.0, 1.3, 4.0
    t = np.arange(round(duration / sample_time)) * sample_time
    _, response = signal.sosfreqz(wk_filter(sample_time), worN=[2.0 * np.pi * frequency * sample_time])
    expected = (3.0 / 8.0 * duration * (amplitude * np.abs(response[0])) ** 4) ** 0.25
    acceleration = amplitude * np.sin(2.0 * np.pi * frequency * t)
    assert vibration_dose_value(acceleration, sample_time, causal=True) == pytest.approx(expected, rel=5e-3)
