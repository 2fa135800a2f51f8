"""The preview LQG controller as a running object: one sample per call (the controller FMU's core).

At ``t_k`` it shows ``u(k) = -Kc xh(k)``, computed from measurements up to ``k-1`` (no direct
feedthrough). :meth:`PreviewController.step` takes ``ya(k)`` and advances the predictor (eq. 46) to
``xh(k+1)``. A non-finite measurement (a sensor dropout) is left out of that step's update: the
gain is that of the steady-state predictor for the channels that did arrive.
"""

import numpy as np
import scipy.linalg

from .errors import ParameterError

CHANNELS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")


def predict_step(xh, u, y, design, available=None):
    """One step of eq. 46 for a batch of estimates, using the shift structure of ``Fa``.

    Parameters
    ----------
    xh : (runs, n) array      estimates xh(k)
    u : (runs,) array         commands u(k) (N)
    y : (runs, 3) array       measurements ya(k): travel (m), body acceleration (m/s^2), look-ahead (m/s)
    design : Design
    available : (3,) bool array, optional    channels that arrived (default: all)

    Returns
    -------
    (runs, n) array, xh(k+1). Cost O(runs n) instead of O(runs n^2).
    """
    disc, system = design.disc, design.system
    car = design.scenario.vehicle
    l, n = system.delay_steps, system.dimension
    iw = 4 + l
    plant = xh[:, :4]
    applied = xh[:, 4] if l else u  # force the model believes in effect on [t_k, t_k+1]
    predicted = np.stack([plant[:, 0], plant @ car.body_acceleration_row + applied / car.sprung_mass,
                          xh[:, n - 1]], axis=1)
    new = np.empty_like(xh)
    new[:, :4] = plant @ disc.F.T + np.outer(applied, disc.G) + np.outer(xh[:, iw], disc.H)
    if l:
        new[:, 4:iw - 1] = xh[:, 5:iw]
        new[:, iw - 1] = u
    new[:, iw:n - 1] = xh[:, iw + 1:n]
    new[:, n - 1] = 0.0
    if available is None or available.all():
        return new + (y - predicted) @ design.Ke.T
    if not available.any():
        return new
    return new + (y[:, available] - predicted[:, available]) @ _partial_gain(design, available).T


def _partial_gain(design, available):
    """Predictor gain ``Fa Pe Cs' (Cs Pe Cs' + Vs)^-1`` for the subset ``available`` of channels."""
    cache = design.__dict__.setdefault("_partial_gains", {})
    key = tuple(bool(a) for a in available)
    if key not in cache:
        s = design.system
        Cs = s.Ca[available]
        PeCt = design.Pe @ Cs.T
        gain = s.Fa @ scipy.linalg.solve(Cs @ PeCt + s.Va[np.ix_(available, available)], PeCt.T,
                                         assume_a="pos").T
        gain.setflags(write=False)
        cache[key] = gain
    return cache[key]


class PreviewController:
    """A running delay-aware preview LQG controller.

    Parameters
    ----------
    design : Design
        The designed controller (see :func:`suspension_preview.design`).
    """

    def __init__(self, design):
        self.design = design
        self.reset()

    def reset(self):
        """Back to the start: ``xh(0) = 0``, no dropouts counted."""
        self.estimate = np.zeros(self.design.system.dimension)
        self.step_count = 0
        self.dropouts = np.zeros(len(CHANNELS), dtype=np.int64)

    @property
    def command(self):
        """``u(k) = -Kc xh(k)`` (N)."""
        return -float(self.design.Kc @ self.estimate)

    def step(self, measured_suspension_travel, measured_body_acceleration, preview_measurement):
        """Take ``ya(k)`` (m, m/s^2, m/s) and advance to ``k+1``; returns the new command (N).

        Returns the channels that were dropped (non-finite) this step as a tuple of names.
        """
        y = np.array([measured_suspension_travel, measured_body_acceleration, preview_measurement], dtype=float)
        available = np.isfinite(y)
        y[~available] = 0.0
        u = self.command
        self.estimate = predict_step(self.estimate[None, :], np.array([u]), y[None, :], self.design,
                                     available)[0]
        self.dropouts += ~available
        self.step_count += 1
        return tuple(name for name, ok in zip(CHANNELS, available) if not ok)

    def get_state(self):
        """Everything that evolves, as plain Python data (picklable, JSON-able)."""
        return {"estimate": self.estimate.tolist(), "step_count": self.step_count,
                "dropouts": self.dropouts.tolist()}

    def set_state(self, state):
        """Restore what :meth:`get_state` returned."""
        estimate = np.array(state["estimate"], dtype=float)
        if estimate.shape != self.estimate.shape:
            raise ParameterError(f"controller state must have {self.estimate.size} estimates, "
                                 f"got {estimate.size}")
        self.estimate = estimate
        self.step_count = int(state["step_count"])
        self.dropouts = np.array(state["dropouts"], dtype=np.int64)
