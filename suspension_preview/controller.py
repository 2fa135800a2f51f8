"""The preview LQG controller as a running object: one sample per call (the controller FMU's core).

At ``t_k`` it shows ``u(k) = -Kc xh(k)``, computed from measurements up to ``k-1`` (no direct
feedthrough). :meth:`PreviewController.step` takes ``ya(k)`` and advances the predictor (eq. 46) to
``xh(k+1)``. A reading that is not finite, or beyond its channel's plausible range
(``controller.measurement_range``), is a sensor dropout: it is left out of that step's update, whose
gain is that of the steady-state predictor for the channels that did arrive. A design without the
look-ahead sensor (``controller.lookahead = false``) measures the car's two sensors only and
ignores the look-ahead reading it is given.
"""

from math import isfinite

import numpy as np

from .augment import CHANNELS
from .errors import EstimateError, ParameterError, check_count, check_reals, check_record, shown


def measurement_limits(lqg):
    """Largest plausible ``|reading|`` of each channel of ``lqg.system.channels``, shape (m,) (SI units).

    From the scenario's ``controller.measurement_range`` (given in the order of :data:`CHANNELS`).
    """
    by_channel = dict(zip(CHANNELS, lqg.scenario.controller.measurement_range.limits))
    return np.array([by_channel[name] for name in lqg.system.channels])


def plausible(y, limits):
    """Which readings count as measurements: finite and within ``+-limits`` (NaN compares false).

    ``y`` (..., m) and ``limits`` (m,); returns a bool array shaped like ``y``.
    """
    return np.abs(y) <= limits


def predict_step(xh, u, y, lqg, available=None, gain=None, out=None):
    """One step of eq. 46 for a batch of estimates, using the shift structure of ``Fa``.

    Parameters
    ----------
    xh : (runs, n) array      estimates xh(k)
    u : (runs,) array         commands u(k) (N)
    y : (runs, m) array       measurements ya(k) of the channels of ``lqg.system.channels``:
                              travel (m), body acceleration (m/s^2)(, look-ahead (m/s))
    lqg : Design
    available : (m,) bool array, optional
        Channels that arrived in every run. Default: in each run, the channels whose readings are
        :func:`plausible` (a run with a dropout is updated with the gain of the channels it has).
    gain : (n, k) array, optional
        Predictor gain of the ``k`` available channels, if already at hand (default:
        ``lqg.predictor_gain(available)``).
    out : (runs, n) array, optional
        Where to write xh(k+1) when every channel arrived (not ``xh`` itself): a simulation's step
        loop alternates two arrays. A step with a dropout returns a new array.

    Returns
    -------
    (runs, n) array, xh(k+1). Cost O(runs n) instead of O(runs n^2).
    """
    system = lqg.system
    if available is None:
        arrived = plausible(y, measurement_limits(lqg))
        if not arrived.all():
            new = np.empty_like(xh)
            for pattern in np.unique(arrived, axis=0):
                runs = (arrived == pattern).all(axis=1)
                new[runs] = predict_step(xh[runs], u[runs], np.where(pattern, y[runs], 0.0), lqg, pattern)
            return new
    if available is None or available.all():
        innovation = y - system.outputs(xh, u, out=np.empty_like(y))
        # xh(k+1) = Ke (ya - Ca xh - Dy u) + (Fa xh + Ga u), summed in place of the gain term.
        return system.transition(xh, u, add_to=np.matmul(innovation, lqg.Ke.T, out=out))
    new = system.transition(xh, u)
    if not available.any():
        return new
    innovation = y - system.outputs(xh, u)
    gain = lqg.predictor_gain(available) if gain is None else gain
    return new + innovation[:, available] @ gain.T


def one_matrix_step(system, Kc, gain, channels):
    """``W`` of ``[xh(k+1); u(k+1)] = W [xh(k); ys(k)]`` for the measured ``channels`` (bool, (m,)) and their
    predictor ``gain`` (n, k): ``M = Fa - Ga Kc - K (Cs - Ds Kc)`` and ``W = [[M, K], [-Kc M, -Kc K]]``."""
    s = system
    M = s.Fa - np.outer(s.Ga, Kc) - gain @ (s.Ca[channels] - np.outer(s.Dy[channels], Kc))
    return np.vstack([np.hstack([M, gain]), np.hstack([-Kc @ M, -Kc @ gain])[None, :]])


class PreviewController:
    """A running delay-aware preview LQG controller.

    With every measurement present the whole step is one matrix-vector product:
    ``u = -Kc xh`` and the innovation ``ya - Ca xh - Dy u`` are linear in ``xh``, so
    ``xh(k+1) = M xh(k) + Ke ya(k)`` with ``M = Fa - Ga Kc - Ke (Ca - Dy Kc)``, and the next command
    is ``-Kc xh(k+1)``; stacking both gives ``[xh(k+1); u(k+1)] = W [xh(k); ya(k)]``. A step with a
    dropout is one product too, with the ``W`` of the channels that arrived (built at its first use).

    A reading beyond its plausible range (:attr:`limits`, the scenario's
    ``controller.measurement_range``) or not finite is a dropout. A command that would not be finite
    raises :class:`~suspension_preview.errors.EstimateError` and leaves the controller as it was:
    every element of ``xh`` enters the command, so a non-finite estimate shows there at the latest one
    step after it appears, and no non-finite command is ever shown.

    Parameters
    ----------
    lqg : Design
        The designed controller (see :func:`suspension_preview.design`), kept as :attr:`design`.
    """

    def __init__(self, lqg):
        self.design = lqg
        self.limits = tuple(measurement_limits(lqg).tolist())  # by channel of :attr:`channels`
        n = lqg.system.dimension
        self._W = one_matrix_step(lqg.system, lqg.Kc, lqg.Ke, np.ones(len(self.limits), dtype=bool))
        self._n = n
        # Two buffers [xh; ya] used in turn: the product of one is written into the head of the
        # other, [xh(k+1); u(k+1)], so no copy is made per step.
        self._lookahead = lqg.system.lookahead
        self.channels = lqg.system.channels  # the measured channels, in the order of ya
        self._z = np.zeros(n + len(self.channels))
        self._spare = np.zeros(n + len(self.channels))
        self._heads = {id(self._z): self._z[:n + 1], id(self._spare): self._spare[:n + 1]}
        self._product = self._W.dot
        self._partial = {}  # channels that arrived -> their W, for the steps with a dropout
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
        Returns the names of the channels dropped this step (not finite, or beyond their plausible
        range), usually ``()``. Raises :class:`~suspension_preview.errors.EstimateError` if the
        command would not be finite.
        """
        n, z, lookahead = self._n, self._z, self._lookahead
        travel, acceleration = self.limits[:2]
        if abs(measured_suspension_travel) <= travel and abs(measured_body_acceleration) <= acceleration \
                and (not lookahead or abs(preview_measurement) <= self.limits[2]):  # False for NaN
            z[n] = measured_suspension_travel
            z[n + 1] = measured_body_acceleration
            if lookahead:
                z[n + 2] = preview_measurement
            spare = self._spare
            self._product(z, out=self._heads[id(spare)])
            command = float(spare[n])
            if not isfinite(command):
                raise EstimateError(self._diverged(command))
            self.command = command
            self.step_count += 1
            self._z, self._spare = spare, z
            return ()
        y = np.array((measured_suspension_travel, measured_body_acceleration, preview_measurement)[:len(self.channels)],
                     dtype=float)
        available = plausible(y, self.limits)
        key = tuple(available.tolist())
        if key not in self._partial:
            lqg = self.design
            self._partial[key] = one_matrix_step(lqg.system, lqg.Kc, lqg.predictor_gain(available), available)
        head = self._partial[key] @ np.concatenate([z[:n], y[available]])
        xh, command = head[:n], float(head[n])
        if not (isfinite(command) and np.isfinite(xh).all()):
            raise EstimateError(self._diverged(command))
        z[:n] = xh
        self.command = command
        self.step_count += 1
        for i, ok in enumerate(available):
            self.dropouts[i] += not ok
        return tuple(name for name, ok in zip(self.channels, available) if not ok)

    def _diverged(self, command):
        return (f"the state estimate is no longer finite at step {self.step_count} (the next command would be "
                f"{command!r} N); the controller must be reset")

    def get_state(self):
        """Everything that evolves, as plain Python data (JSON-able)."""
        return {"estimate": self._z[:self._n].tolist(), "command": self.command, "step_count": self.step_count,
                "dropouts": list(self.dropouts)}

    def set_state(self, state):
        """Restore what :meth:`get_state` returned. Every field is checked first (ParameterError
        naming it): the estimate's size, the step count within 0..scenario.MAX_STEPS, each dropout
        count within 0..step_count; a refused state leaves the controller as it was."""
        from .scenario import MAX_STEPS

        check_record("controller state", state, ("estimate", "command", "step_count", "dropouts"))
        estimate = check_reals("controller state estimate", state["estimate"], self._n)
        command = float(check_reals("controller state command", [state["command"]], 1)[0])
        step_count = check_count("controller state step_count", state["step_count"], 0, MAX_STEPS)
        counts = state["dropouts"]
        if not isinstance(counts, list) or len(counts) != len(self.channels):
            raise ParameterError(f"controller state dropouts must be a list of {len(self.channels)} counts, "
                                 f"got {shown(counts)}")
        dropouts = [check_count(f"controller state dropouts of {c}", n, 0, step_count)
                    for c, n in zip(self.channels, counts)]
        self._z[:self._n] = estimate
        self.command = command
        self.step_count = step_count
        self.dropouts = dropouts
