"""The augmented system of eqs. 40-42: delay and preview folded into a standard LQG problem.

``xa(k) = [x(k); u(k-l) ... u(k-1); w1(k) ... w1(k+Np)]``, dimension ``4 + l + Np + 1``:

.. math::  x_a(k+1) = F_a x_a(k) + G_a u(k) + w_a(k), \\qquad
           y_a(k) = C_a x_a(k) + D_y u(k) + v_a(k)

with ``ya = [y; yw]``, ``yw(k) = w1(k+Np) + eta``. The force in effect on ``[t_k, t_k+1]`` is
``u(k-l)``. For ``l = 0`` there is no command block, the input acts at once, and ``D_y`` carries
the direct term ``D u(k)`` of the body-acceleration sensor (zero for ``l > 0``).

Without a look-ahead sensor (``lookahead = False``, ``Np = 0``) the layout is the same,
``xa = [x; u(k-l) ... u(k-1); w1(k)]``, but ``ya = y``: the look-ahead row leaves ``Ca``, ``Dy`` and
``Va``, and ``w1(k)`` is an unmeasured state driven by white noise (the road rate is process
noise to the controller).

:class:`AugmentedSystem` holds the one definition of this structure: the layout of ``xa``, the
measured channels, the force in effect (:meth:`~AugmentedSystem.force`) and the measurements
(:meth:`~AugmentedSystem.outputs`, :meth:`~AugmentedSystem.measurements`). The dense ``Ca, Dy``
are the matrices of ``outputs``, and the predictor, the simulator and the analysis read the same
methods.
"""

from dataclasses import dataclass, field

import numpy as np

from ..common.errors import ParameterError
from ..common.readonly import freeze_arrays
from .discretize import Discretization
from .vehicle import SENSORS, STATE_NAMES, QuarterCar

#: The measured outputs ``ya``, in the order of ``Ca``'s rows: the car's sensors (eq. 9), then
#: the look-ahead sensor (eq. 12). A controller without a look-ahead sensor measures the first two.
CHANNELS = tuple(f"measured_{name}" for name in SENSORS) + ("preview_measurement",)


_PLANT = len(STATE_NAMES)  # x heads xa


def _layout(delay_steps, preview_steps):
    """``(iu, iw, n)``: index of the first command u(k-l), of the first road element w1(k), dimension."""
    iu = _PLANT
    iw = iu + delay_steps
    return iu, iw, iw + preview_steps + 1


@dataclass(frozen=True)
class AugmentedSystem:
    """Matrices of the augmented model, for ``delay_steps = l`` and ``preview_steps = Np``.

    Attributes
    ----------
    Fa : (n, n), Ga : (n,)      state transition and command input
    Wa : float                  variance (m^2/s^2) of the newest preview element, Rw/Ts (eq. 49)
    Va : (m, m)                 measurement noise covariance diag(Rv, R_eta)/Ts (eq. 50); Rv/Ts
                                without the look-ahead sensor
    Qa : (n, n), Ra : float, Na : (n,)   per-step cost xa'Qa xa + 2 xa'Na u + Ra u^2
    delay_steps, preview_steps : int     l and Np
    sample_time : float                  Ts (s)
    lookahead : bool            whether ``ya`` has the look-ahead reading (m = 3) or not (m = 2, Np = 0)
    disc : Discretization       the sampled car, whose F, G, H are blocks of Fa and Ga
    car : QuarterCar            the car, whose sensors are the first channels of ya
    channels : tuple of str     names of the m measured channels of ya (:data:`CHANNELS`, or its
                                first two without the look-ahead sensor)
    Ca : (m, n), Dy : (m,)      outputs [suspension travel, body acceleration(, look-ahead)]: the
                                matrices of :meth:`outputs`
    force_row : (n,), force_direct : float   the force in effect, ``u(k-l) = force_row xa + force_direct u``:
                                             the matrices of :meth:`force`

    The arrays are read-only (copies of those given).
    """

    Fa: np.ndarray
    Ga: np.ndarray
    Wa: float
    Va: np.ndarray
    Qa: np.ndarray
    Ra: float
    Na: np.ndarray
    delay_steps: int
    preview_steps: int
    sample_time: float
    disc: Discretization
    car: QuarterCar
    lookahead: bool = True
    Ca: np.ndarray = field(init=False)
    Dy: np.ndarray = field(init=False)
    force_row: np.ndarray = field(init=False)
    force_direct: float = field(init=False)

    def __post_init__(self):
        if not self.lookahead and self.preview_steps:
            raise ParameterError(f"preview_steps must be 0 without a look-ahead sensor, got {self.preview_steps}")
        # Column i of a linear map's matrix is its value at the unit state e_i with u = 0, the
        # direct term its value at xa = 0 with u = 1. Exact: each entry is one product by 1.0
        # plus zeros (only the sign of a zero entry may differ from writing the matrix out).
        n = self.dimension
        unit_states, no_commands = np.eye(n), np.zeros(n)
        no_state, unit_command = np.zeros((1, n)), np.ones(1)
        object.__setattr__(self, "Ca", np.ascontiguousarray(self.outputs(unit_states, no_commands).T))
        object.__setattr__(self, "Dy", self.outputs(no_state, unit_command)[0])
        object.__setattr__(self, "force_row", np.ascontiguousarray(self.force(unit_states, no_commands)))
        object.__setattr__(self, "force_direct", float(self.force(no_state, unit_command)[0]))
        freeze_arrays(self)

    @property
    def channels(self):
        """Names of the measured channels of ``ya``, in the order of :meth:`outputs` and ``Ca``'s rows."""
        return CHANNELS if self.lookahead else CHANNELS[:len(SENSORS)]

    @property
    def dimension(self):
        """``n = 4 + l + Np + 1``."""
        return _layout(self.delay_steps, self.preview_steps)[2]

    @property
    def command_index(self):
        """Index of the oldest command ``u(k-l)`` in ``xa`` (the command block exists for l > 0 only)."""
        return _layout(self.delay_steps, self.preview_steps)[0]

    @property
    def road_index(self):
        """Index of ``w1(k)`` in ``xa``; the preview block runs from here to the end."""
        return _layout(self.delay_steps, self.preview_steps)[1]

    @property
    def lookahead_index(self):
        """Index of ``w1(k+Np)``, the newest preview element: the road's white noise enters there and
        the look-ahead sensor (when there is one) reads it."""
        return self.dimension - 1

    @property
    def process_noise(self):
        """Full process-noise covariance ``Wa`` (n, n), nonzero on the newest preview element (read-only)."""
        W = np.zeros((self.dimension, self.dimension))
        W[self.lookahead_index, self.lookahead_index] = self.Wa
        W.setflags(write=False)
        return W

    def force(self, xa, u):
        """Force in effect on ``[t_k, t_k+1]`` (N): the oldest command ``u(k-l)``, or ``u(k)`` when l = 0.

        Parameters
        ----------
        xa : (..., n) array     augmented states
        u : (...) array         commands u(k) (N)
        """
        return xa[..., self.command_index] if self.delay_steps else u

    def outputs(self, xa, u, out=None):
        """Noise-free measurements ``ya = Ca xa + Dy u``, shape (..., m), columns :attr:`channels`.

        The car's sensors at the plant part of ``xa`` with the force in effect, then (with the
        look-ahead sensor) the look-ahead reading ``w1(k+Np)``.

        Parameters
        ----------
        xa : (..., n) array     augmented states
        u : (...) array         commands u(k) (N)
        out : (..., m) array, optional   where to write them; returned
        """
        if out is None:
            sensors = self.car.outputs(xa[..., :_PLANT], self.force(xa, u))
            return self.measurements(sensors, xa[..., self.lookahead_index])
        self.car.outputs(xa[..., :_PLANT], self.force(xa, u), out=out[..., :len(SENSORS)])
        return self.measurements(out[..., :len(SENSORS)], xa[..., self.lookahead_index], out=out)

    def measurements(self, sensors, preview, out=None):
        """``ya`` of the readings, shape (..., m), columns :attr:`channels`.

        Parameters
        ----------
        sensors : (..., 2) array    the car's sensors: suspension travel (m), body acceleration (m/s^2)
        preview : (...) array       the look-ahead reading (m/s), left out without the look-ahead sensor
        out : (..., m) array, optional
            Where to write ``ya`` (``sensors`` may be its first two columns); returned.
        """
        if out is None:
            if not self.lookahead:
                return sensors
            return np.concatenate([sensors, np.asarray(preview)[..., None]], axis=-1)
        sensor_columns = out[..., :len(SENSORS)]
        if not np.shares_memory(sensors, sensor_columns):
            sensor_columns[...] = sensors
        if self.lookahead:
            out[..., len(SENSORS)] = preview
        return out

    def transition(self, xa, u, add_to=None):
        """``Fa xa + Ga u`` for a batch, through the shift structure of ``Fa``.

        Parameters
        ----------
        xa : (runs, n) array    augmented states xa(k)
        u : (runs,) array       commands u(k) (N)
        add_to : (runs, n) array, optional
            An array (not ``xa``) to add ``Fa xa + Ga u`` to, in place: the predictor's step is its
            gain term plus the transition, with no array of its own for the transition.

        Returns
        -------
        (runs, n) array, the noise-free xa(k+1) (``add_to`` plus it, when given). Cost O(runs n)
        instead of O(runs n^2).
        """
        disc = self.disc
        iu, iw, n = _layout(self.delay_steps, self.preview_steps)
        new = np.empty_like(xa) if add_to is None else add_to
        put = np.copyto if add_to is None else _add_into
        # Written on the transposes, (n, runs): the runs side by side in each term, whichever way
        # the batch is stored.
        x, to = xa.T, new.T
        put(to[:iu], disc.F @ x[:iu] + disc.G[:, None] * self.force(xa, u) + disc.H[:, None] * x[iw])
        if self.delay_steps:
            put(to[iu:iw - 1], x[iu + 1:iw])
            put(to[iw - 1], u)
        put(to[iw:n - 1], x[iw + 1:n])
        put(to[n - 1], 0.0)
        return new


def _add_into(target, value):
    """``target += value``: the same sum, bit for bit, as ``value + target`` (IEEE addition commutes)."""
    np.add(target, value, out=target)


def augment(disc, delay_steps, preview_steps, road_intensity, sensor_intensity, preview_intensity, car,
            lookahead=True):
    """Build the :class:`AugmentedSystem` of a :class:`~.discretize.Discretization`.

    Parameters
    ----------
    disc : Discretization
    delay_steps, preview_steps : int
        ``l = lambda / Ts`` and ``Np = Tp / Ts``, >= 0.
    road_intensity : float
        Rw (m^2/s).
    sensor_intensity : (2,) array
        Rv diagonal: suspension travel (m^2 s), body acceleration (m^2/s^3).
    preview_intensity : float
        R_eta (m^2/s); not used without the look-ahead sensor.
    car : QuarterCar
        The car ``disc`` samples; its sensors are the first channels of ``ya``.
    lookahead : bool
        Whether ``ya`` has the look-ahead reading; False needs ``preview_steps = 0``.
    """
    l, Np, Ts = delay_steps, preview_steps, disc.sample_time
    iu, iw, n = _layout(l, Np)

    Fa = np.zeros((n, n))
    Fa[:iu, :iu] = disc.F
    Fa[:iu, iw] = disc.H
    Ga = np.zeros(n)
    if l:
        Fa[:iu, iu] = disc.G
        Fa[iu:iw - 1, iu + 1:iw] = np.eye(l - 1)
        Ga[iw - 1] = 1.0
    else:
        Ga[:iu] = disc.G
    Fa[iw:n - 1, iw + 1:n] = np.eye(Np)

    Qa = np.zeros((n, n))
    Qa[:iu, :iu] = disc.Q1
    Na = np.zeros(n)
    if l:
        Qa[:iu, iu] = Qa[iu, :iu] = disc.Q12
        Qa[iu, iu] = disc.Q21
        Ra = disc.Q22
    else:
        Na[:iu] = disc.Q12
        Ra = disc.Q22 + disc.Q21

    intensities = np.asarray(sensor_intensity, dtype=float)
    Va = np.diag(np.append(intensities, preview_intensity) if lookahead else intensities) / Ts
    return AugmentedSystem(Fa=Fa, Ga=Ga, Wa=road_intensity / Ts, Va=Va, Qa=Qa, Ra=Ra, Na=Na,
                           delay_steps=l, preview_steps=Np, sample_time=Ts, disc=disc, car=car,
                           lookahead=lookahead)
