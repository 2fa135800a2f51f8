"""Running statistics of signals that arrive in chunks, each in a fixed amount of memory.

* :class:`Moments`: count, mean, variance, mean square and extremes (chunks combined after Chan,
  Golub and LeVeque, so the variance keeps its accuracy over any length);
* :class:`WelchPSD`: the one-sided PSD by Welch's method, segment by segment;
* :class:`Trace`: what a plot of a long record needs, the min/max envelope per bin of samples and
  the last samples at full resolution.
"""

import math

import numpy as np


class Moments:
    """Count, mean, variance, mean square, minimum and maximum of a 1-D signal given in chunks.

    Non-finite samples propagate (as they do through numpy's reductions over the whole signal).
    """

    def __init__(self):
        self.count = 0
        self.mean = 0.0
        self._m2 = 0.0  # sum of squared deviations from the mean
        self._squares = 0.0
        self.minimum = math.inf
        self.maximum = -math.inf

    def update(self, chunk):
        """Add the samples of ``chunk`` (1-D)."""
        x = np.asarray(chunk, dtype=float)
        m = x.size
        if not m:
            return
        mean = float(np.mean(x))
        m2 = float(np.sum((x - mean) ** 2))
        n = self.count + m
        delta = mean - self.mean
        self._m2 += m2 + delta * delta * self.count * m / n
        self.mean += delta * m / n
        self.count = n
        self._squares += float(np.sum(x * x))
        self.minimum = float(np.minimum(self.minimum, np.min(x)))
        self.maximum = float(np.maximum(self.maximum, np.max(x)))

    @property
    def peak(self):
        """Largest absolute value (nan if any sample was nan)."""
        return float(np.maximum(-self.minimum, self.maximum))

    @property
    def rms(self):
        """Root mean square."""
        return math.sqrt(self._squares / self.count)

    @property
    def std(self):
        """Standard deviation (population, as ``numpy.std``)."""
        return math.sqrt(self._m2 / self.count)


class WelchPSD:
    """One-sided power spectral density by Welch's method, computed segment by segment.

    Segments of ``segment`` samples overlap by half; each has its mean removed and is weighted by
    the periodic Hann window; the periodograms are averaged. This is ``scipy.signal.welch(x, fs,
    nperseg=segment)`` over the whole signal (its defaults), without holding the signal: at most
    one segment plus one chunk is kept. A record shorter than one segment is one segment of its
    own length, as ``welch(x, fs, nperseg=len(x))``.

    Parameters
    ----------
    sample_time : float     Ts (s)
    segment : int           samples per segment, >= 2
    """

    def __init__(self, sample_time, segment=512):
        self.sample_time = float(sample_time)
        self.segment = int(segment)
        self.step = self.segment - self.segment // 2
        self.count = 0
        self.segments = 0
        self._sum = np.zeros(self.segment // 2 + 1)
        self._pending = np.zeros(0)  # samples from the next segment's start on

    def update(self, chunk):
        """Add the samples of ``chunk`` (1-D)."""
        x = np.concatenate((self._pending, np.asarray(chunk, dtype=float)))
        self.count += len(x) - len(self._pending)
        full = (len(x) - self.segment) // self.step + 1 if len(x) >= self.segment else 0
        if full:
            starts = self.step * np.arange(full)
            self._sum += np.sum(_periodograms(x[starts[:, None] + np.arange(self.segment)], self.sample_time),
                                axis=0)
            self.segments += full
            x = x[full * self.step:]
        self._pending = x

    def result(self):
        """Frequencies (Hz) and PSD ((unit)^2/Hz), or None for a record of fewer than 2 samples."""
        if self.segments:
            psd = self._sum / self.segments
            n = self.segment
        elif self.count >= 2:
            n = self.count
            psd = _periodograms(self._pending[None, :], self.sample_time)[0]
        else:
            return None
        return np.fft.rfftfreq(n, d=self.sample_time), psd


def _periodograms(segments, sample_time):
    """One-sided periodograms of the rows of ``segments`` (mean removed, periodic Hann window)."""
    n = segments.shape[-1]
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    spectrum = np.fft.rfft((segments - segments.mean(axis=-1, keepdims=True)) * window, axis=-1)
    psd = np.abs(spectrum) ** 2 * (sample_time / np.sum(window ** 2))
    psd[..., 1:n - n // 2 if n % 2 == 0 else None] *= 2.0  # every bin but 0 Hz (and Nyquist, n even)
    return psd


class Trace:
    """A plot's view of long signals: the min/max envelope per bin of samples and the last samples.

    Parameters
    ----------
    names : sequence of str   the signals kept
    rows : int                the rows the record will have at most (sets the bin width)
    bins : int                envelope bins over ``rows``
    window : int              samples kept at full resolution, the last ones
    """

    def __init__(self, names, rows, bins=2000, window=1001):
        self.names = tuple(names)
        self.width = max(1, math.ceil(rows / bins))
        self.window = int(window)
        self.count = 0
        self._time = np.zeros(0)  # (bins,): time of each bin's first sample
        self._low = {n: np.zeros(0) for n in self.names}
        self._high = {n: np.zeros(0) for n in self.names}
        self._tail = {n: np.zeros(0) for n in ("time",) + self.names}

    def update(self, time, values):
        """Add rows: ``time`` (s, 1-D) and ``values`` (name -> 1-D array, the same length)."""
        time = np.asarray(time, dtype=float)
        if not time.size:
            return
        bins = (self.count + np.arange(time.size)) // self.width
        starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
        continues = self.count % self.width != 0  # the first rows fill the last bin up
        self._time = np.concatenate((self._time, time[starts[1:] if continues else starts]))
        for name in self.names:
            x = np.asarray(values[name], dtype=float)
            low, high = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
            old_low, old_high = self._low[name], self._high[name]
            if continues:
                low[0], high[0] = np.minimum(low[0], old_low[-1]), np.maximum(high[0], old_high[-1])
                old_low, old_high = old_low[:-1], old_high[:-1]
            self._low[name] = np.concatenate((old_low, low))
            self._high[name] = np.concatenate((old_high, high))
        self.count += time.size
        for name, x in (("time", time), *((n, values[n]) for n in self.names)):
            self._tail[name] = np.concatenate((self._tail[name], np.asarray(x, dtype=float)))[-self.window:]

    @property
    def whole(self):
        """True while every row is still held at full resolution (the record fits the window)."""
        return self.count <= self.window

    def envelope(self, name):
        """Time of each bin's first row (s) and the minimum and maximum of ``name`` over the bin."""
        return self._time, self._low[name], self._high[name]

    def tail(self, name):
        """The last ``window`` rows of ``name`` (``"time"`` for the time)."""
        return self._tail[name]
