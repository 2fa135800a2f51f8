"""The preview LQG controller as a running object: one sample per call (the controller FMU's core).

At ``t_k`` it shows ``u(k) = -Kc xh(k)``, computed from measurements up to ``k-1`` (no direct
feedthrough). :meth:`PreviewController.step` takes ``ya(k)`` and advances the predictor (eq. 46) to
``xh(k+1)``. A non-finite measurement (a sensor dropout) is left out of that step's update: the
gain is that of the steady-state predictor for the channels that did arrive.
"""

import weakref
from math import isfinite

import numpy as np
import scipy.linalg

from .errors import ParameterError

_PARTIAL_GAINS = weakref.WeakKeyDictionary()  # design -> {channels: gain}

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
    cache = _PARTIAL_GAINS.setdefault(design, {})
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

    With every measurement present the whole step is one matrix-vector product:
    ``u = -Kc xh`` and the innovation ``ya - Ca xh - Dy u`` are linear in ``xh``, so
    ``xh(k+1) = M xh(k) + Ke ya(k)`` with ``M = Fa - Ga Kc - Ke (Ca - Dy Kc)``, and the next command
    is ``-Kc xh(k+1)``; stacking both gives ``[xh(k+1); u(k+1)] = W [xh(k); ya(k)]``.

    Parameters
    ----------
    design : Design
        The designed controller (see :func:`suspension_preview.design`).
    """

    def __init__(self, design):
        self.design = design
        s, Kc, Ke = design.system, design.Kc, design.Ke
        n = s.dimension
        M = s.Fa - np.outer(s.Ga, Kc) - Ke @ (s.Ca - np.outer(s.Dy, Kc))
        self._W = np.vstack([np.hstack([M, Ke]), np.hstack([-Kc @ M, -Kc @ Ke])[None, :]])
        self._n = n
        # Two buffers [xh; ya] used in turn: the product of one is written into the head of the
        # other, [xh(k+1); u(k+1)], so no copy is made per step.
        self._z = np.zeros(n + 3)
        self._spare = np.zeros(n + 3)
        self._heads = {id(self._z): self._z[:n + 1], id(self._spare): self._spare[:n + 1]}
        self._product = self._W.dot
        self.reset()

    def reset(self):
        """Back to the start: ``xh(0) = 0``, no dropouts counted."""
        self._z[:] = 0.0
        self.command = 0.0  # u(k) = -Kc xh(k) (N)
        self.step_count = 0
        self.dropouts = [0, 0, 0]

    @property
    def estimate(self):
        """``xh(k)``, shape (n,) (a copy)."""
        return self._z[:self._n].copy()

    def step(self, measured_suspension_travel, measured_body_acceleration, preview_measurement):
        """Take ``ya(k)`` (m, m/s^2, m/s) and advance to ``k+1``; :attr:`command` is then ``u(k+1)`` (N).

        Returns the names of the channels dropped this step (non-finite values), usually ``()``.
        """
        self.step_count += 1
        n, z = self._n, self._z
        if isfinite(measured_suspension_travel) and isfinite(measured_body_acceleration) \
                and isfinite(preview_measurement):
            z[n] = measured_suspension_travel
            z[n + 1] = measured_body_acceleration
            z[n + 2] = preview_measurement
            spare = self._spare
            self._product(z, out=self._heads[id(spare)])
            self.command = float(spare[n])
            self._z, self._spare = spare, z
            return ()
        y = (measured_suspension_travel, measured_body_acceleration, preview_measurement)
        available = np.isfinite(np.array(y, dtype=float))
        measured = np.where(available, np.array(y, dtype=float), 0.0)
        xh = predict_step(z[None, :n], np.array([self.command]), measured[None, :], self.design, available)[0]
        z[:n] = xh
        self.command = -float(self.design.Kc @ xh)
        for i, ok in enumerate(available):
            self.dropouts[i] += not ok
        return tuple(name for name, ok in zip(CHANNELS, available) if not ok)

    def get_state(self):
        """Everything that evolves, as plain Python data (JSON-able)."""
        return {"estimate": self._z[:self._n].tolist(), "command": self.command, "step_count": self.step_count,
                "dropouts": list(self.dropouts)}

    def set_state(self, state):
        """Restore what :meth:`get_state` returned."""
        estimate = np.array(state["estimate"], dtype=float)
        if estimate.shape != (self._n,):
            raise ParameterError(f"controller state must have {self._n} estimates, got {estimate.size}")
        self._z[:self._n] = estimate
        self.command = float(state["command"])
        self.step_count = int(state["step_count"])
        self.dropouts = [int(c) for c in state["dropouts"]]
