"""Ride comfort of vertical body acceleration after ISO 2631-1:1997.

The frequency weighting W_k (z-axis, seated or standing) of Annex A, the weighted
root-mean-square acceleration a_w and the vibration dose value VDV.

The weighting is applied in the frequency domain with the exact magnitude of the
analogue filter. At the usual sample time of 0.01 s the Nyquist frequency (50 Hz)
lies below the 100 Hz band limit, so a bilinear (or any low-order digital) copy of
the filter would bend the weighting near Nyquist; the rFFT route has no such error
at any sample time. Two consequences of that choice:

* the record is treated as one period of a periodic signal (no start-up transient,
  the end wraps onto the start); and
* the weighting is zero-phase. a_w depends on the magnitude only and is exact;
  the weighted time history, and so the VDV, lacks the phase shift of the
  standard's causal filter, which matters only for shock-like signals.
"""

import numpy as np

from .errors import ParameterError, check_positive

__all__ = [
    "vibration_dose_value",
    "weighted_acceleration",
    "weighted_rms",
    "wk_weighting",
    "wk_weighting_tf",
]

# W_k parameters of ISO 2631-1:1997 Annex A, also tabulated in ISO 8041:
# frequencies in Hz, quality factors dimensionless.
_F1, _F2, _Q1 = 0.4, 100.0, 1.0 / np.sqrt(2.0)  # band limiting, Butterworth 2nd order
_F3, _F4, _Q4 = 12.5, 12.5, 0.63  # acceleration-velocity transition
_F5, _Q5, _F6, _Q6 = 2.37, 0.91, 3.35, 0.91  # upward step
_K = 1.0  # gain


def _sections():
    """Return the four filter sections as (numerator, denominator) in descending powers of s."""
    w1, w2, w3, w4, w5, w6 = (2.0 * np.pi * f for f in (_F1, _F2, _F3, _F4, _F5, _F6))
    high_pass = ([1.0, 0.0, 0.0], [1.0, w1 / _Q1, w1**2])
    low_pass = ([w2**2], [1.0, w2 / _Q1, w2**2])
    transition = ([1.0 / w3, 1.0], [1.0 / w4**2, 1.0 / (w4 * _Q4), 1.0])
    # (w5/w6)^2 puts the step's gain at 0.5 below f5 and 1 above f6.
    step = (
        [(w5 / w6) ** 2 / w5**2, (w5 / w6) ** 2 / (w5 * _Q5), (w5 / w6) ** 2],
        [1.0 / w6**2, 1.0 / (w6 * _Q6), 1.0],
    )
    return high_pass, low_pass, transition, step


def wk_weighting_tf():
    """Analogue transfer function of the W_k weighting.

    Returns
    -------
    numerator, denominator : ndarray
        Polynomial coefficients in s (rad/s), highest power first, as used by
        ``scipy.signal.freqs``; the denominator is monic. Degrees 5 and 8.
    """
    numerator, denominator = np.array([_K]), np.array([1.0])
    for num, den in _sections():
        numerator = np.polymul(numerator, num)
        denominator = np.polymul(denominator, den)
    return numerator / denominator[0], denominator / denominator[0]


def wk_weighting(frequency):
    """Magnitude of the W_k frequency weighting.

    Parameters
    ----------
    frequency : array_like
        Frequency in Hz, finite.

    Returns
    -------
    ndarray or float
        |W_k(j 2 pi f)|, dimensionless; 0 at 0 Hz, about 1.05 at its peak near 6 Hz.

    Raises
    ------
    ParameterError
        If any frequency is not finite.
    """
    f = _finite_array("frequency", frequency)
    s = 2j * np.pi * f
    # Section by section rather than through the degree-8 polynomial: better conditioned.
    magnitude = np.full(f.shape, _K)
    for num, den in _sections():
        magnitude = magnitude * np.abs(np.polyval(num, s) / np.polyval(den, s))
    return magnitude if magnitude.ndim else float(magnitude)


def weighted_acceleration(acceleration, sample_time):
    """W_k-weighted acceleration time history.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.

    Returns
    -------
    ndarray, same shape as `acceleration`
        Weighted acceleration a_w(t) in m/s^2: rFFT, times |W_k(f)|, inverse rFFT.
        Zero-phase and circular (see the module notes); the mean is removed since
        W_k(0) = 0.

    Raises
    ------
    ParameterError
        If `sample_time` is not finite and > 0, or `acceleration` is not 1-D or 2-D,
        has fewer than 2 samples or holds a non-finite value.
    """
    a, dt = _checked_signal(acceleration, sample_time)
    n = a.shape[-1]
    weights = wk_weighting(np.fft.rfftfreq(n, d=dt))
    return np.fft.irfft(np.fft.rfft(a, axis=-1) * weights, n=n, axis=-1)


def weighted_rms(acceleration, sample_time):
    """W_k-weighted RMS acceleration a_w, the basic evaluation method of ISO 2631-1.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.

    Returns
    -------
    float or ndarray of shape (runs,)
        a_w in m/s^2 over the whole record.

    Raises
    ------
    ParameterError
        As :func:`weighted_acceleration`.
    """
    a_w = weighted_acceleration(acceleration, sample_time)
    return _scalar_if_1d(np.sqrt(np.mean(a_w**2, axis=-1)))


def vibration_dose_value(acceleration, sample_time):
    """Vibration dose value VDV, the fourth power method of ISO 2631-1.

    VDV = (integral of a_w(t)^4 dt)^(1/4) over the record, with the integral
    taken as the sum of samples times `sample_time`.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.

    Returns
    -------
    float or ndarray of shape (runs,)
        VDV in m/s^1.75.

    Raises
    ------
    ParameterError
        As :func:`weighted_acceleration`.
    """
    a_w = weighted_acceleration(acceleration, sample_time)
    return _scalar_if_1d((np.sum(a_w**4, axis=-1) * float(sample_time)) ** 0.25)


def _checked_signal(acceleration, sample_time):
    dt = check_positive("sample_time", sample_time)
    a = np.asarray(acceleration, dtype=float)
    if a.ndim not in (1, 2):
        raise ParameterError(
            f"acceleration must be 1-D (n,) or 2-D (runs, n), got shape {a.shape}"
        )
    if a.shape[-1] < 2:
        raise ParameterError(
            f"acceleration must have >= 2 samples along the last axis, got {a.shape[-1]}"
        )
    return _finite_array("acceleration", a), dt


def _finite_array(name, values):
    values = np.asarray(values, dtype=float)
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        where = f" at index {index[0] if len(index) == 1 else index}" if index else ""
        raise ParameterError(f"{name} must be finite, got {float(values[index])!r}{where}")
    return values


def _scalar_if_1d(result):
    return float(result) if np.ndim(result) == 0 else result
