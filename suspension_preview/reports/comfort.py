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

The causal form (``causal=True``, and :class:`WkFilter` for a signal that arrives in chunks) runs
the standard's analogue filter itself, discretized step-invariantly (the input held over each
sample, as a sampled signal is). It keeps the standard's phase, so it suits VDV and shocks, and
it can run over a signal of any length with a fixed state; its magnitude departs from the exact
weighting by at most 1.2 % below 10 Hz, 4.4 % below 20 Hz and 9.4 % up to the Nyquist frequency at
Ts = 0.01 s (the price of a digital filter whose 100 Hz band limit lies above Nyquist). This is
the form a run's summary reports, since a run streams its results.
"""

from functools import lru_cache

import numpy as np

from ..common.errors import ParameterError, check_positive

__all__ = [
    "WkFilter",
    "vibration_dose_value",
    "weighted_acceleration",
    "weighted_rms",
    "wk_filter",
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


def weighted_acceleration(acceleration, sample_time, causal=False):
    """W_k-weighted acceleration time history.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.
    causal : bool
        False: rFFT, times |W_k(f)|, inverse rFFT (zero-phase and circular, see the module
        notes; the mean is removed since W_k(0) = 0). True: the causal filter of
        :func:`wk_filter` run from rest over the record, as :class:`WkFilter` does in chunks.

    Returns
    -------
    ndarray, same shape as `acceleration`
        Weighted acceleration a_w(t) in m/s^2.

    Raises
    ------
    ParameterError
        If `sample_time` is not finite and > 0, or `acceleration` is not 1-D or 2-D,
        has fewer than 2 samples or holds a non-finite value.
    """
    a, dt = _checked_signal(acceleration, sample_time)
    if causal:
        from scipy.signal import sosfilt

        return sosfilt(wk_filter(dt), a, axis=-1)
    n = a.shape[-1]
    weights = wk_weighting(np.fft.rfftfreq(n, d=dt))
    return np.fft.irfft(np.fft.rfft(a, axis=-1) * weights, n=n, axis=-1)


def weighted_rms(acceleration, sample_time, causal=False):
    """W_k-weighted RMS acceleration a_w, the basic evaluation method of ISO 2631-1.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.
    causal : bool
        Weight with the causal filter rather than in the frequency domain (see
        :func:`weighted_acceleration`).

    Returns
    -------
    float or ndarray of shape (runs,)
        a_w in m/s^2 over the whole record.

    Raises
    ------
    ParameterError
        As :func:`weighted_acceleration`.
    """
    a_w = weighted_acceleration(acceleration, sample_time, causal)
    return _scalar_if_1d(np.sqrt(np.mean(a_w**2, axis=-1)))


def vibration_dose_value(acceleration, sample_time, causal=False):
    """Vibration dose value VDV, the fourth power method of ISO 2631-1.

    VDV = (integral of a_w(t)^4 dt)^(1/4) over the record, with the integral
    taken as the sum of samples times `sample_time`.

    Parameters
    ----------
    acceleration : array_like, shape (n,) or (runs, n)
        Uniformly sampled acceleration in m/s^2, time along the last axis, n >= 2.
    sample_time : float
        Sample time in s, > 0.
    causal : bool
        Weight with the causal filter rather than in the frequency domain (see
        :func:`weighted_acceleration`).

    Returns
    -------
    float or ndarray of shape (runs,)
        VDV in m/s^1.75.

    Raises
    ------
    ParameterError
        As :func:`weighted_acceleration`.
    """
    a_w = weighted_acceleration(acceleration, sample_time, causal)
    return _scalar_if_1d((np.sum(a_w**4, axis=-1) * float(sample_time)) ** 0.25)


def wk_filter(sample_time):
    """The causal digital W_k filter: the analogue filter of Annex A, discretized step-invariantly.

    Parameters
    ----------
    sample_time : float
        Sample time in s, > 0.

    Returns
    -------
    ndarray, shape (4, 6)
        Second-order sections for ``scipy.signal.sosfilt``: the zero-order hold of the four
        analogue sections in series (a state space of order 8), its poles and zeros paired.
    """
    return _wk_filter(check_positive("sample_time", sample_time, "s")).copy()


@lru_cache(maxsize=8)
def _wk_filter(sample_time):
    import scipy.linalg
    from scipy.signal import cont2discrete, tf2ss, zpk2sos

    # The sections in series, section by section (better conditioned than the degree-8 polynomial).
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[_K]])
    for num, den in _sections():
        a, b, c, d = tf2ss(num, den)
        A = np.block([[A, np.zeros((A.shape[0], a.shape[1]))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), sample_time, method="zoh")
    # Poles and the invariant zeros from eigenvalue problems, not from polynomial roots: the low
    # poles and zeros crowd near z = 1 at small sample times, where roots lose their accuracy.
    n = Ad.shape[0]
    pencil = np.block([[Ad, Bd], [Cd, Dd]]), np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n + 1))]])
    zeros = scipy.linalg.eigvals(*pencil)
    zeros = zeros[np.isfinite(zeros)]
    poles = np.linalg.eigvals(Ad)
    # The gain from the response at 5 Hz (inside the pass band).
    z0 = np.exp(2j * np.pi * 5.0 * sample_time)
    response = (Cd @ np.linalg.solve(z0 * np.eye(n) - Ad, Bd) + Dd)[0, 0]
    gain = (response * np.prod(z0 - poles) / np.prod(z0 - zeros)).real
    return zpk2sos(zeros, poles, gain)


class WkFilter:
    """The causal W_k filter of :func:`wk_filter` over a signal that arrives in chunks.

    Its state is carried from one chunk to the next, so the chunks weighted one after the other
    equal the whole record weighted at once (``weighted_acceleration(..., causal=True)``), and
    the memory it needs does not depend on the record's length.

    Parameters
    ----------
    sample_time : float
        Sample time in s, > 0.
    """

    def __init__(self, sample_time):
        self.sos = wk_filter(sample_time)
        self.state = np.zeros((self.sos.shape[0], 2))

    def __call__(self, chunk):
        """Weighted acceleration (m/s^2) of the next ``chunk`` of acceleration (m/s^2, 1-D, finite)."""
        from scipy.signal import sosfilt

        a = _finite_array("acceleration", chunk)
        weighted, self.state = sosfilt(self.sos, a, zi=self.state)
        return weighted


def _checked_signal(acceleration, sample_time):
    dt = check_positive("sample_time", sample_time, "s")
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
