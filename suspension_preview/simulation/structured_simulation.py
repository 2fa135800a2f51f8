"""The closed loop of many runs through the shift structure in numpy (``simulate(..., method="structured-numpy")``;
:mod:`.structured_loop` makes the same steps in compiled code from this module's matrices, :class:`StepMatrices`).

The same loop as :func:`~.simulate._run` (the reference: the plant, its sensors, the predictor of eq. 46
and ``u = -Kc xh``, at each ``t_k`` in the co-simulation's order), computed differently. Everything of a
step that is not a chain's shift is linear in a few rows per run,

    ``z = [x (4); f; w1(k); sensor noise (2); yw(k); u(k); the ranges of xh that eq. 46 reads]``

(the plant's state and force in effect, the road rate, the noise, the look-ahead reading, the command,
and of the estimate the car's states, the force in effect, the oldest and the newest road element), so
one small product ``Q z`` gives the plant's next state, the body acceleration, the two readings and the
rows of ``xh(k+1)`` that are not a chain's shift (:func:`~.structured_step.predictor_rows`). The
estimates live on a :class:`~.structured_step.Window` that moves on by one per step, which shifts both
chains; the one product that reads all of every run's ``xh`` is the next command ``-Kc xh(k+1)``.
A run with a dropout (a reading beyond its plausible range) gets the rows of the channels that arrived.
Arrays are state-major, ``(rows, runs)``: each operation runs along contiguous rows of ``runs`` values;
the signals are logged so, step-major, and transposed into run-major results at the end.
"""

import numpy as np

from ..core.controller import measurement_limits, plausible
from ..core.structured_step import Window, column_ranges, predictor_rows

#: Rows of ``z``: plant state, force in effect, road rate, sensor noise, look-ahead reading, command; the
#: estimate's ranges follow from ``_ESTIMATE``.
_FORCE, _RATE, _NOISE, _PREVIEW, _COMMAND, _ESTIMATE = 4, 5, 6, 8, 9, 10
#: Rows of ``Q z``: plant's next state, body acceleration, the readings of ``ya`` (m); the predictor's rows follow.
_ACCELERATION, _READINGS = 4, 5
#: The signals the loop logs, in the order of its log's rows.
LOGGED = ("control_command", "suspension_travel", "tire_deflection", "body_acceleration",
           "measured_suspension_travel", "measured_body_acceleration")


def structured_run(design, lt, draws, steps, names):
    """Step ``draws``' runs of ``design``'s controller on a plant delayed by ``lt`` samples for ``steps`` samples.

    Returns the look-ahead readings (runs, steps) and the signals ``names`` (of
    :data:`~.simulate.SIGNALS` but the road's and the look-ahead reading) as rows, name -> (steps, runs)
    (transposed views of run-major arrays). The force in effect is the command ``lt`` samples before (0
    before the first), as the plant's actuator applies it.
    """
    system = design.system
    n, m, Np = system.dimension, len(system.channels), design.preview_steps
    rates_by_step, sensors_by_step = draws.rates_by_step, draws.sensors_by_step
    runs = draws.rates.shape[0]
    preview = draws.rates[:, Np:Np + steps] + draws.preview_noise[:, :steps]
    preview_by_step = np.ascontiguousarray(preview.T)
    limits = measurement_limits(design)

    step = StepMatrices(design)
    (rows_of_xh, Q), predictor = step.full, step.predictor
    width, height = Q.shape[1], Q.shape[0]
    # z of this step and of the next, used in turn: Q z is written into the next one's head, whose
    # rows are then the plant's next state and, until they are filled again, the step's outputs.
    z, following = np.zeros((max(width, height), runs)), np.zeros((max(width, height), runs))
    window = Window(n, 0, runs)
    later = [(predictor + j, int(i)) for j, i in enumerate(rows_of_xh)][4:]  # Q z's rows after the car's
    minus_Kc = -np.asarray(design.Kc)
    limit_list = limits.tolist()
    commands = np.zeros((lt, runs))  # u(k-lt) ... u(k-1) of the plant's actuator, a ring: u(j) in row j % lt
    logged = np.empty((steps, len(LOGGED), runs))  # step-major, rows of runs values
    for k in range(steps):
        window.make_room()
        buffer, head = window.buffer, window.head
        z[_FORCE] = commands[k % lt] if lt else z[_COMMAND]
        z[_RATE] = rates_by_step[k]
        z[_NOISE:_NOISE + 2] = sensors_by_step[k]
        z[_PREVIEW] = preview_by_step[k]
        at = _ESTIMATE
        for a, b in step.ranges:  # the ranges of xh that Q reads
            z[at:at + b - a] = buffer[head + a:head + b]
            at += b - a
        out = np.matmul(Q, z[:width], out=following[:height])
        row = logged[k]
        row[0] = z[_COMMAND]
        row[1:3] = z[:2]
        row[3:6] = out[_ACCELERATION:_READINGS + 2]
        readings = out[_READINGS:_READINGS + m]
        late = None
        if not all(e <= limit for e, limit in zip(np.abs(readings).max(axis=1).tolist(), limit_list)):  # NaN: False
            arrived = plausible(readings.T, limits)
            late = None if arrived.all() else step.with_dropouts(arrived, z[:width])
        head += 1  # both chains shift
        buffer[head:head + 4] = out[predictor:predictor + 4]
        for j, i in later:
            buffer[head + i] = out[j]
        for runs_, rows_, values in late or ():
            buffer[np.ix_(head + rows_, runs_)] = values
        window.head = head
        if lt:
            commands[k % lt] = z[_COMMAND]
        np.matmul(minus_Kc, buffer[head:head + n], out=following[_COMMAND])
        z, following = following, z
    signals = {name: np.ascontiguousarray(logged[:, i].T) for i, name in enumerate(LOGGED)}  # run-major
    del logged
    force = signals["control_force"] = np.zeros((runs, steps))  # the commands, lt samples later
    force[:, lt:] = signals["control_command"][:, :max(steps - lt, 0)]
    return preview, {name: signals[name].T for name in names}



class StepMatrices:
    """The matrix ``Q`` of ``Q z`` for the channels that arrived (all: :attr:`full`; others at first use)."""

    def __init__(self, design):
        self.design = design
        system, disc, car = design.system, design.disc, design.scenario.vehicle
        n, self.m = system.dimension, len(system.channels)
        self.n = n
        everything = np.ones(self.m, dtype=bool)
        rows, P = predictor_rows(system, design.Ke, everything)
        self.ranges = [(a, min(b, n)) for a, b in column_ranges(P[:, :n])]
        self.columns = np.concatenate([np.arange(a, b) for a, b in self.ranges]).astype(int)
        width = _ESTIMATE + len(self.columns)
        # The readings in z: travel x0 + noise, acceleration ca x + f / ms + noise, look-ahead yw.
        Y = np.zeros((3, width))
        Y[0, 0], Y[0, _NOISE] = 1.0, 1.0
        Y[1, :4], Y[1, _FORCE], Y[1, _NOISE + 1] = car.body_acceleration_row, 1.0 / car.sprung_mass, 1.0
        Y[2, _PREVIEW] = 1.0
        self.Y = Y[:self.m]
        self.predictor = _READINGS + self.m  # where the predictor's rows start in Q z
        plant = np.zeros((self.predictor, width))
        plant[:4, :4], plant[:4, _FORCE], plant[:4, _RATE] = disc.F, disc.G, disc.H
        plant[_ACCELERATION] = Y[1] - Y[1] * (np.arange(width) == _NOISE + 1)  # without the noise
        plant[_READINGS:] = self.Y
        self.full = (rows, np.vstack([plant, self._predictor(P)]))
        self.partial = {}  # channels that arrived -> (rows, their predictor's part of Q)

    def _predictor(self, P):
        """The predictor rows' part of ``Q``: ``P`` on the gathered estimate, the readings and the command."""
        n, m = self.n, self.m
        unread = np.setdiff1d(np.arange(n), self.columns)
        if P[:, unread].any():
            raise ArithmeticError("a dropout's predictor reads elements of the estimate the full one does not")
        Q = P[:, n:n + m] @ self.Y
        Q[:, _COMMAND] += P[:, n + m]
        Q[:, _ESTIMATE:] += P[:, self.columns]
        return Q

    def with_dropouts(self, arrived, z):
        """The predictor rows of the runs with a dropout, by pattern: [(runs, rows, (r, runs) values)]."""
        late = []
        for pattern in np.unique(arrived[~arrived.all(axis=1)], axis=0):
            runs = np.flatnonzero((arrived == pattern).all(axis=1))
            rows, Q = self.dropout(pattern)
            late.append((runs, rows, Q @ z[:, runs]))
        return late

    def dropout(self, pattern):
        """``(rows, Q)`` of the channels ``pattern`` (bool, (m,)) that arrived: the elements of ``xh(k+1)``
        (the full step's and those this pattern's gain changes) and their rows of ``Q``."""
        key = tuple(np.asarray(pattern, dtype=bool).tolist())
        if key not in self.partial:
            design, channels = self.design, np.array(key)
            rows, P = predictor_rows(design.system, design.predictor_gain(channels), channels, also=self.full[0])
            self.partial[key] = (rows, self._predictor(P))
        return self.partial[key]
