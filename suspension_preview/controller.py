"""The preview LQG controller as a running object: one sample per call (the controller FMU's core).

At ``t_k`` it shows ``u(k) = -Kc xh(k)``, computed from measurements up to ``k-1`` (no direct
feedthrough). :meth:`PreviewController.step` takes ``ya(k)`` and advances the predictor (eq. 46) to
``xh(k+1)``. A non-finite measurement (a sensor dropout) is left out of that step's update: the
gain is that of the steady-state predictor for the channels that did arrive. A design without the
look-ahead sensor (``controller.lookahead = false``) measures the car's two sensors only and
ignores the look-ahead reading it is given.
"""

from math import isfinite

import numpy as np

from .augment import CHANNELS  # noqa: F401  (the channels a controller can measure; the FMU's inputs)
from .errors import ParameterError


def predict_step(xh, u, y, lqg, available=None, gain=None):
    """One step of eq. 46 for a batch of estimates, using the shift structure of ``Fa``.

    Parameters
    ----------
    xh : (runs, n) array      estimates xh(k)
    u : (runs,) array         commands u(k) (N)
    y : (runs, m) array       measurements ya(k) of the channels of ``lqg.system.channels``:
                              travel (m), body acceleration (m/s^2)(, look-ahead (m/s))
    lqg : Design
    available : (m,) bool array, optional    channels that arrived (default: all)
    gain : (n, k) array, optional
        Predictor gain of the ``k`` available channels, if already at hand (default:
        ``lqg.predictor_gain(available)``).

    Returns
    -------
    (runs, n) array, xh(k+1). Cost O(runs n) instead of O(runs n^2).
    """
    system = lqg.system
    new = system.transition(xh, u)
    innovation = y - system.outputs(xh, u)
    if available is None or available.all():
        return new + innovation @ lqg.Ke.T
    if not available.any():
        return new
    gain = lqg.predictor_gain(available) if gain is None else gain
    return new + innovation[:, available] @ gain.T


class PreviewController:
    """A running delay-aware preview LQG controller.

    With every measurement present the whole step is one matrix-vector product:
    ``u = -Kc xh`` and the innovation ``ya - Ca xh - Dy u`` are linear in ``xh``, so
    ``xh(k+1) = M xh(k) + Ke ya(k)`` with ``M = Fa - Ga Kc - Ke (Ca - Dy Kc)``, and the next command
    is ``-Kc xh(k+1)``; stacking both gives ``[xh(k+1); u(k+1)] = W [xh(k); ya(k)]``. Without the
    look-ahead sensor ``ya`` is the two sensor readings and the look-ahead reading is ignored.

    Parameters
    ----------
    lqg : Design
        The designed controller (see :func:`suspension_preview.design`), kept as :attr:`design`.
    """

    def __init__(self, lqg):
        self.design = lqg
        s, Kc, Ke = lqg.system, lqg.Kc, lqg.Ke
        n = s.dimension
        M = s.Fa - np.outer(s.Ga, Kc) - Ke @ (s.Ca - np.outer(s.Dy, Kc))
        self._W = np.vstack([np.hstack([M, Ke]), np.hstack([-Kc @ M, -Kc @ Ke])[None, :]])
        self._n = n
        self._lookahead = s.lookahead
        self.channels = s.channels  # the measured channels, in the order of ya
        # Two buffers [xh; ya] used in turn: the product of one is written into the head of the
        # other, [xh(k+1); u(k+1)], so no copy is made per step.
        self._z = np.zeros(n + len(self.channels))
        self._spare = np.zeros(n + len(self.channels))
        self._heads = {id(self._z): self._z[:n + 1], id(self._spare): self._spare[:n + 1]}
        self._product = self._W.dot
        self._gains = {}  # available channels -> predictor gain, for the steps with a dropout
        self.reset()

    def reset(self):
        """Back to the start: ``xh(0) = 0``, no dropouts counted."""
        self._z[:] = 0.0
        self.command = 0.0  # u(k) = -Kc xh(k) (N)
        self.step_count = 0
        self.dropouts = [0] * len(self.channels)  # per channel of :attr:`channels`

    @property
    def estimate(self):
        """``xh(k)``, shape (n,) (a copy)."""
        return self._z[:self._n].copy()

    def step(self, measured_suspension_travel, measured_body_acceleration, preview_measurement):
        """Take ``ya(k)`` (m, m/s^2, m/s) and advance to ``k+1``; :attr:`command` is then ``u(k+1)`` (N).

        Without the look-ahead sensor ``preview_measurement`` is ignored (any value, NaN included).
        Returns the names of the channels dropped this step (non-finite values), usually ``()``.
        """
        self.step_count += 1
        n, z, lookahead = self._n, self._z, self._lookahead
        if isfinite(measured_suspension_travel) and isfinite(measured_body_acceleration) \
                and (not lookahead or isfinite(preview_measurement)):
            z[n] = measured_suspension_travel
            z[n + 1] = measured_body_acceleration
            if lookahead:
                z[n + 2] = preview_measurement
            spare = self._spare
            self._product(z, out=self._heads[id(spare)])
            self.command = float(spare[n])
            self._z, self._spare = spare, z
            return ()
        y = (measured_suspension_travel, measured_body_acceleration, preview_measurement)[:len(self.channels)]
        available = np.isfinite(np.array(y, dtype=float))
        measured = np.where(available, np.array(y, dtype=float), 0.0)
        key = tuple(available.tolist())
        if key not in self._gains:
            self._gains[key] = self.design.predictor_gain(available)
        xh = predict_step(z[None, :n], np.array([self.command]), measured[None, :], self.design, available,
                          self._gains[key])[0]
        z[:n] = xh
        self.command = -float(self.design.Kc @ xh)
        for i, ok in enumerate(available):
            self.dropouts[i] += not ok
        return tuple(name for name, ok in zip(self.channels, available) if not ok)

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
