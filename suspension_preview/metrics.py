"""What a run is judged by: peaks and RMS, ISO 2631-1 comfort, tire load and rattle space (SI units)."""

import math

import numpy as np

from .comfort import vibration_dose_value, weighted_rms
from .signals import PASSIVE, PERFORMANCE


def _finite(x):
    return float(x) if math.isfinite(x) else None


def ride_metrics(values, scenario):
    """Metrics of one logged run (a dict of 1-D arrays at the sampling instants).

    Returns a dict with ``peak`` and ``rms`` of :data:`~.signals.PERFORMANCE`; ``comfort`` (ISO 2631-1 W_k-weighted
    RMS body acceleration ``weighted_rms`` in m/s^2 and ``vdv`` in m/s^1.75); ``tire_load``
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
        out["comfort"] = {"weighted_rms": float(weighted_rms(acc, ts)), "vdv": float(vibration_dose_value(acc, ts))}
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


def reductions(controlled, passive):
    """Percent reduction of the controlled peaks and RMS against the passive ones (positive = better)."""
    out = {}
    for kind in ("peak", "rms"):
        out[kind] = {}
        for s in PASSIVE:
            a, b = controlled[kind].get(s), passive[kind].get(s)
            out[kind][s] = 100.0 * (1.0 - a / b) if a is not None and b else None
    return out
