"""What a run is judged by: peaks and RMS, ISO 2631-1 comfort, tire load and rattle space (SI units).

:func:`ride_metrics` computes them from whole arrays; :class:`RideStatistics` computes the same
from rows that arrive in chunks, in a fixed amount of memory (a run streams its rows through it).
Comfort uses the causal W_k filter (:mod:`.comfort`), whose state carries from chunk to chunk.
"""

import math

import numpy as np

from ..core.signals import PASSIVE_SIGNALS, PERFORMANCE
from .chunk_statistics import Moments
from .comfort import WkFilter, vibration_dose_value, weighted_rms


def _finite(x):
    return float(x) if math.isfinite(x) else None


def ride_metrics(values, scenario):
    """Metrics of one logged run (a dict of 1-D arrays at the sampling instants).

    Returns a dict with ``peak`` and ``rms`` of :data:`~.signals.PERFORMANCE`; ``comfort`` (ISO 2631-1 W_k-weighted
    RMS body acceleration ``weighted_rms`` in m/s^2 and ``vdv`` in m/s^1.75, causal filter); ``tire_load``
    (dynamic tire load ``kt |zu - z0|`` as a fraction of the static load ``(ms + mu) g``: ``peak_fraction``,
    ``rms_fraction``, and ``lifts_off``, true when the tire would leave the road); and ``rattle``
    (3-sigma suspension travel against ``vehicle.rattle_space``).
    """
    car, ts = scenario.vehicle, scenario.controller.sample_time
    n = len(values["body_acceleration"])
    out = {"samples": n,
           "peak": {s: _finite(np.max(np.abs(values[s]))) if n else None for s in PERFORMANCE},
           "rms": {s: _finite(np.sqrt(np.mean(values[s] ** 2))) if n else None for s in PERFORMANCE}}
    acc = values["body_acceleration"]
    if n >= 2 and np.all(np.isfinite(acc)):
        out["comfort"] = {"weighted_rms": float(weighted_rms(acc, ts, causal=True)),
                          "vdv": float(vibration_dose_value(acc, ts, causal=True))}
    else:
        out["comfort"] = {"weighted_rms": None, "vdv": None}
    static = car.static_tire_load
    # Tire force = static load - kt (zu - z0): it lifts off where the deflection exceeds static / kt.
    tire = car.tire_stiffness * values["tire_deflection"]
    out["tire_load"] = {
        "static_load": static,
        "peak_fraction": _finite(np.max(np.abs(tire)) / static) if n else None,
        "rms_fraction": _finite(np.sqrt(np.mean(tire ** 2)) / static) if n else None,
        "lifts_off": bool(np.any(tire > static)) if n else None,
    }
    travel = values["suspension_travel"]
    three_sigma = 3.0 * float(np.std(travel)) if n else None
    out["rattle"] = {
        "rattle_space": car.rattle_space,
        "three_sigma": three_sigma,
        "three_sigma_fraction": three_sigma / car.rattle_space if n else None,
        "peak_fraction": float(np.max(np.abs(travel))) / car.rattle_space if n else None,
        "exceeded": bool(np.any(np.abs(travel) > car.rattle_space)) if n else None,
    }
    return out


class RideStatistics:
    """:func:`ride_metrics` of rows given in chunks, in a fixed amount of memory.

    Call :meth:`update` with each chunk (a dict of 1-D arrays with every signal of
    :data:`~.signals.PERFORMANCE`), then :meth:`result`; it equals ``ride_metrics`` over the
    concatenated chunks to rounding (sums are taken chunk by chunk).
    """

    def __init__(self, scenario):
        self.car, self.sample_time = scenario.vehicle, scenario.controller.sample_time
        self.moments = {s: Moments() for s in PERFORMANCE}
        self.wk = WkFilter(self.sample_time)
        self.weighted = Moments()  # of the W_k-weighted body acceleration
        self._fourth = 0.0
        self._finite = True

    def update(self, values):
        """Add a chunk of rows."""
        for s, m in self.moments.items():
            m.update(values[s])
        acc = np.asarray(values["body_acceleration"], dtype=float)
        if self._finite and not np.all(np.isfinite(acc)):
            self._finite = False  # no comfort figure for the record (as ride_metrics)
        if self._finite:
            a_w = self.wk(acc)
            self.weighted.update(a_w)
            self._fourth += float(np.sum(a_w ** 4))

    def result(self):
        """The dict of :func:`ride_metrics` for every row given so far."""
        car, n = self.car, self.moments["body_acceleration"].count
        m = self.moments
        out = {"samples": n,
               "peak": {s: _finite(m[s].peak) if n else None for s in PERFORMANCE},
               "rms": {s: _finite(m[s].rms) if n else None for s in PERFORMANCE}}
        if n >= 2 and self._finite:
            out["comfort"] = {"weighted_rms": self.weighted.rms, "vdv": (self._fourth * self.sample_time) ** 0.25}
        else:
            out["comfort"] = {"weighted_rms": None, "vdv": None}
        static, kt = car.static_tire_load, car.tire_stiffness
        tire = m["tire_deflection"]
        # kt > 0: the extremes of kt x are kt times those of x, exactly (rounding is monotonic).
        out["tire_load"] = {
            "static_load": static,
            "peak_fraction": _finite(kt * tire.peak / static) if n else None,
            "rms_fraction": _finite(kt * tire.rms / static) if n else None,
            "lifts_off": bool(kt * tire.maximum > static) if n else None,
        }
        travel = m["suspension_travel"]
        three_sigma = 3.0 * travel.std if n else None
        out["rattle"] = {
            "rattle_space": car.rattle_space,
            "three_sigma": three_sigma,
            "three_sigma_fraction": three_sigma / car.rattle_space if n else None,
            "peak_fraction": travel.peak / car.rattle_space if n else None,
            "exceeded": bool(travel.peak > car.rattle_space) if n else None,
        }
        return out


def reductions(controlled, passive):
    """Percent reduction of the controlled peaks and RMS against the passive ones (positive = better)."""
    out = {}
    for kind in ("peak", "rms"):
        out[kind] = {}
        for s in PASSIVE_SIGNALS:
            a, b = controlled[kind].get(s), passive[kind].get(s)
            out[kind][s] = 100.0 * (1.0 - a / b) if a is not None and b else None
    return out
