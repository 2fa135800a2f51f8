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

from ..common.errors import (MAX_STEPS, EstimateError, ParameterError, check_count, check_reals, check_record,
                             shown)
from .augment import CHANNELS
from .structured_step import Window, applies, step_rows

#: How :class:`PreviewController` computes a step: through the shift structure (default) or the dense reference.
METHODS = ("structured", "dense")


def measurement_limits(design):
    """Largest plausible ``|reading|`` of each channel of ``design.system.channels``, shape (m,) (SI units).

    From the scenario's ``controller.measurement_range`` (given in the order of :data:`CHANNELS`).
    """
    by_channel = dict(zip(CHANNELS, design.scenario.controller.measurement_range.limits))
    return np.array([by_channel[name] for name in design.system.channels])


def plausible(y, limits):
    """Which readings count as measurements: finite and within ``+-limits`` (NaN compares false).

    ``y`` (..., m) and ``limits`` (m,); returns a bool array shaped like ``y``.
    """
    return np.abs(y) <= limits


def predict_step(xh, u, y, design, available=None, gain=None, out=None):
    """One step of eq. 46 for a batch of estimates, using the shift structure of ``Fa``.

    Parameters
    ----------
    xh : (runs, n) array      estimates xh(k)
    u : (runs,) array         commands u(k) (N)
    y : (runs, m) array       measurements ya(k) of the channels of ``design.system.channels``:
                              travel (m), body acceleration (m/s^2)(, look-ahead (m/s))
    design : Design
    available : (m,) bool array, optional
        Channels that arrived in every run. Default: in each run, the channels whose readings are
        :func:`plausible` (a run with a dropout is updated with the gain of the channels it has).
    gain : (n, k) array, optional
        Predictor gain of the ``k`` available channels, if already at hand (default:
        ``design.predictor_gain(available)``).
    out : (runs, n) array, optional
        Where to write xh(k+1) when every channel arrived (not ``xh`` itself): a simulation's step
        loop alternates two arrays. A step with a dropout returns a new array.

    Returns
    -------
    (runs, n) array, xh(k+1). Cost O(runs n) instead of O(runs n^2).
    """
    system = design.system
    if available is None:
        arrived = plausible(y, measurement_limits(design))
        if not arrived.all():
            new = np.empty_like(xh)
            for pattern in np.unique(arrived, axis=0):
                runs = (arrived == pattern).all(axis=1)
                new[runs] = predict_step(xh[runs], u[runs], np.where(pattern, y[runs], 0.0), design, pattern)
            return new
    if available is None or available.all():
        innovation = y - system.outputs(xh, u, out=np.empty_like(y))
        # xh(k+1) = Ke (ya - Ca xh - Dy u) + (Fa xh + Ga u), summed in place of the gain term.
        return system.transition(xh, u, add_to=np.matmul(innovation, design.Ke.T, out=out))
    new = system.transition(xh, u)
    if not available.any():
        return new
    innovation = y - system.outputs(xh, u)
    gain = design.predictor_gain(available) if gain is None else gain
    return new + innovation[:, available] @ gain.T


def one_matrix_step(system, Kc, gain, channels):
    """``W`` of ``[xh(k+1); u(k+1)] = W [xh(k); ys(k)]`` for the measured ``channels`` (bool, (m,)) and their
    predictor ``gain`` (n, k): ``M = Fa - Ga Kc - K (Cs - Ds Kc)`` and ``W = [[M, K], [-Kc M, -Kc K]]``."""
    s = system
    M = s.Fa - np.outer(s.Ga, Kc) - gain @ (s.Ca[channels] - np.outer(s.Dy[channels], Kc))
    return np.vstack([np.hstack([M, gain]), np.hstack([-Kc @ M, -Kc @ gain])[None, :]])


class PreviewController:
    """A running delay-aware preview LQG controller.

    ``u = -Kc xh`` and the innovation ``ya - Ca xh - Dy u`` are linear in ``xh``, so
    ``xh(k+1) = M xh(k) + Ke ya(k)`` with ``M = Fa - Ga Kc - Ke (Ca - Dy Kc)``, and the next command
    is ``-Kc xh(k+1)``; stacking both gives ``[xh(k+1); u(k+1)] = W [xh(k); ya(k)]``.
    ``method="dense"`` (the reference) computes that (n + 1) x (n + m) product. ``method="structured"``
    (the default) computes only the rows of ``W`` that are not a chain's shift, about 8 (see
    :mod:`.structured_step`): ``[xh; ya]`` is a window sliding along a buffer and a step moves its start by
    one, which shifts the command and road chains, so a step is O(8 n) with a constant of a few numpy
    calls instead of O(n^2). The two agree to rounding (1e-12 of the command's peak over 10,000 steps with
    dropouts, tested). An augmented system without :func:`~.augment.augment`'s layout is stepped dense
    either way; :attr:`method` says which is used. A step with a dropout is computed the same way, with
    the ``W`` of the channels that arrived (built at its first use).

    A reading beyond its plausible range (:attr:`limits`, the scenario's
    ``controller.measurement_range``) or not finite is a dropout. A command that would not be finite
    raises :class:`~suspension_preview.common.errors.EstimateError` and leaves the controller as it was:
    every element of ``xh`` enters the command, so a non-finite estimate shows there at the latest one
    step after it appears, and no non-finite command is ever shown.

    Parameters
    ----------
    design : Design
        The designed controller (see :func:`suspension_preview.design`), kept as :attr:`design`.
    method : {"structured", "dense"}
        How a step is computed (see above).
    """

    def __init__(self, design, method="structured"):
        if method not in METHODS:
            raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        self.design = design
        self.limits = tuple(measurement_limits(design).tolist())  # by channel of :attr:`channels`
        system = design.system
        n = system.dimension
        self._n = n
        self._lookahead = system.lookahead
        self.channels = system.channels  # the measured channels, in the order of ya
        everything = np.ones(len(self.channels), dtype=bool)
        self.method = method if applies(system) else "dense"
        self._partial = {}  # channels that arrived -> their step, for the steps with a dropout
        W = one_matrix_step(system, design.Kc, design.Ke, everything)
        if self.method == "structured":
            self._window = Window(n, len(self.channels))
            self._views = [self._window.buffer[head:head + n + len(self.channels)]  # [xh; ya] at each start
                           for head in range(self._window.slack + 1)]
            self._full = self._rows_of(W)
        else:
            # Two buffers [xh; ya] used in turn: the product of one is written into the head of the
            # other, [xh(k+1); u(k+1)], so no copy is made per step.
            self._z = np.zeros(n + len(self.channels))
            self._spare = np.zeros(n + len(self.channels))
            self._heads = {id(self._z): self._z[:n + 1], id(self._spare): self._spare[:n + 1]}
            self._product = W.dot
        self.reset()

    def _rows_of(self, W):
        """What :meth:`_advance` uses of a step matrix: its rows' product, and for each start of the
        window after the step the buffer's indices to put the product's values at (the last, ``u(k+1)``,
        into a reading's slot, which the next step overwrites)."""
        rows = step_rows(self.design.system, W)
        window = self._window
        targets = np.append(rows.rows, window.n)
        return rows.W.dot, [head + targets for head in range(window.slack + 1)]

    def reset(self):
        """Back to the start: ``xh(0) = 0``, no dropouts counted."""
        if self.method == "structured":
            self._window.place(0.0, 0)
        else:
            self._z[:] = 0.0
        self.command = 0.0  # u(k) = -Kc xh(k) (N)
        self.step_count = 0
        self.dropouts = [0] * len(self.channels)  # per channel of :attr:`channels`

    @property
    def estimate(self):
        """``xh(k)``, shape (n,) (a copy)."""
        if self.method == "dense":
            return self._z[:self._n].copy()
        return self._window.estimate.copy()

    def step(self, measured_suspension_travel, measured_body_acceleration, preview_measurement):
        """Take ``ya(k)`` (m, m/s^2, m/s) and advance to ``k+1``; :attr:`command` is then ``u(k+1)`` (N).

        Without the look-ahead sensor ``preview_measurement`` is ignored (any value, NaN included).
        Returns the names of the channels dropped this step (not finite, or beyond their plausible
        range), usually ``()``. Raises :class:`~suspension_preview.common.errors.EstimateError` if the
        command would not be finite.
        """
        if self.method == "dense":
            return self._dense_step(measured_suspension_travel, measured_body_acceleration, preview_measurement)
        window = self._window
        head = window.head
        if head == window.slack:
            window.make_room()
            head = 0
        buffer, at = window.buffer, head + self._n
        travel, acceleration = self.limits[:2]
        if abs(measured_suspension_travel) <= travel and abs(measured_body_acceleration) <= acceleration \
                and (not self._lookahead or abs(preview_measurement) <= self.limits[2]):  # False for NaN
            buffer[at] = measured_suspension_travel
            buffer[at + 1] = measured_body_acceleration
            if self._lookahead:
                buffer[at + 2] = preview_measurement
            self._advance(self._full, head)
            return ()
        y, available, W = self._partial_step(measured_suspension_travel, measured_body_acceleration,
                                             preview_measurement)
        if not isinstance(W, tuple):
            full = np.zeros((self._n + 1, self._n + len(self.channels)))
            full[:, :self._n] = W[:, :self._n]
            full[:, self._n + np.flatnonzero(available)] = W[:, self._n:]  # a dropped channel's column is 0
            W = self._partial[tuple(available.tolist())] = self._rows_of(full)
        buffer[at:at + len(y)] = np.where(available, y, 0.0)
        self._advance(W, head, check_all=True)
        return self._count(available)

    def _advance(self, step, head, check_all=False):
        """One structured step with ``step`` (:meth:`_rows_of`) from the window at ``head``, the readings
        already in it."""
        product, targets = step
        window = self._window
        result = product(self._views[head])
        command = float(result[-1])
        if not (isfinite(command) and (not check_all or np.isfinite(result).all())):
            raise EstimateError(self._diverged(command))
        head += 1  # both chains shift
        window.buffer.put(targets[head], result)
        window.head = head
        self.command = command
        self.step_count += 1

    def _partial_step(self, *readings):
        """A step with a dropout: ``ya`` (m,), the channels that arrived, and what the step of those
        channels uses (at its first use the ``W`` of :func:`one_matrix_step`, for the method to keep)."""
        y = np.array(readings[:len(self.channels)], dtype=float)
        available = plausible(y, self.limits)
        key = tuple(available.tolist())
        if key not in self._partial:
            design = self.design
            self._partial[key] = one_matrix_step(design.system, design.Kc, design.predictor_gain(available), available)
        return y, available, self._partial[key]

    def _count(self, available):
        """Count this step's dropouts; their channels' names."""
        for i, ok in enumerate(available):
            self.dropouts[i] += not ok
        return tuple(name for name, ok in zip(self.channels, available) if not ok)

    def _dense_step(self, measured_suspension_travel, measured_body_acceleration, preview_measurement):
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
        y, available, W = self._partial_step(measured_suspension_travel, measured_body_acceleration,
                                             preview_measurement)
        head = W @ np.concatenate([z[:n], y[available]])
        xh, command = head[:n], float(head[n])
        if not (isfinite(command) and np.isfinite(xh).all()):
            raise EstimateError(self._diverged(command))
        z[:n] = xh
        self.command = command
        self.step_count += 1
        return self._count(available)

    def _diverged(self, command):
        return (f"the state estimate is no longer finite at step {self.step_count} (the next command would be "
                f"{command!r} N); the controller must be reset")

    def get_state(self):
        """Everything that evolves, as plain Python data (JSON-able).

        ``estimate`` is ``xh(k)``; ``head`` is where its window starts in the structured method's buffer
        (:class:`~.structured_step.Window`; 0 in the dense method), so that a restored controller keeps
        its buffer's layout.
        """
        head = 0 if self.method == "dense" else self._window.head
        return {"estimate": self.estimate.tolist(), "head": head, "command": self.command,
                "step_count": self.step_count, "dropouts": list(self.dropouts)}

    def set_state(self, state):
        """Restore what :meth:`get_state` returned (by a controller of either method). Every field is
        checked first (ParameterError naming it): the estimate's size, the head within 0..n + m
        (n the estimate's size, m the measured channels), the step count within
        0..MAX_STEPS, each dropout count within 0..step_count; a refused state leaves the
        controller as it was."""
        check_record("controller state", state,
                     ("estimate", "head", "command", "step_count", "dropouts"))
        estimate = check_reals("controller state estimate", state["estimate"], self._n)
        head = check_count("controller state head", state["head"], 0, self._n + len(self.channels))
        command = float(check_reals("controller state command", [state["command"]], 1)[0])
        step_count = check_count("controller state step_count", state["step_count"], 0, MAX_STEPS)
        counts = state["dropouts"]
        if not isinstance(counts, list) or len(counts) != len(self.channels):
            raise ParameterError(f"controller state dropouts must be a list of {len(self.channels)} counts, "
                                 f"got {shown(counts)}")
        dropouts = [check_count(f"controller state dropouts of {c}", n, 0, step_count)
                    for c, n in zip(self.channels, counts)]
        if self.method == "dense":
            self._z[:self._n] = estimate
        else:
            self._window.place(estimate, head)
        self.command = command
        self.step_count = step_count
        self.dropouts = dropouts
