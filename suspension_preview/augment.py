"""The augmented system of eqs. 40-42: delay and preview folded into a standard LQG problem.

``xa(k) = [x(k); u(k-l) ... u(k-1); w1(k) ... w1(k+Np)]``, dimension ``4 + l + Np + 1``:

.. math::  x_a(k+1) = F_a x_a(k) + G_a u(k) + w_a(k), \\qquad
           y_a(k) = C_a x_a(k) + D_y u(k) + v_a(k)

with ``ya = [y; yw]``, ``yw(k) = w1(k+Np) + eta``. The force in effect on ``[t_k, t_k+1]`` is
``u(k-l)``. For ``l = 0`` there is no command block, the input acts at once, and ``D_y`` carries
the direct term ``D u(k)`` of the body-acceleration sensor (zero for ``l > 0``).
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentedSystem:
    """Matrices of the augmented model, for ``delay_steps = l`` and ``preview_steps = Np``.

    Attributes
    ----------
    Fa : (n, n), Ga : (n,)      state transition and command input
    Ca : (3, n), Dy : (3,)      outputs [suspension travel, body acceleration, look-ahead]
    road_index : int            index of w1(k) in xa
    Wa : float                  variance (m^2/s^2) of the newest preview element, Rw/Ts (eq. 49)
    Va : (3, 3)                 measurement noise covariance diag(Rv, R_eta)/Ts (eq. 50)
    Qa : (n, n), Ra : float, Na : (n,)   per-step cost xa'Qa xa + 2 xa'Na u + Ra u^2
    force_row : (n,), force_direct : float   the force in effect, ``u(k-l) = force_row xa + force_direct u``
    delay_steps, preview_steps : int         l and Np
    sample_time : float                      Ts (s)
    """

    Fa: np.ndarray
    Ga: np.ndarray
    Ca: np.ndarray
    Dy: np.ndarray
    Wa: float
    Va: np.ndarray
    Qa: np.ndarray
    Ra: float
    Na: np.ndarray
    force_row: np.ndarray
    force_direct: float
    delay_steps: int
    preview_steps: int
    sample_time: float

    @property
    def dimension(self):
        """``n = 4 + l + Np + 1``."""
        return self.Fa.shape[0]

    @property
    def road_index(self):
        """Index of ``w1(k)`` in ``xa``; the preview block runs from here to the end."""
        return 4 + self.delay_steps

    @property
    def process_noise(self):
        """Full process-noise covariance ``Wa`` (n, n), nonzero on the newest preview element."""
        W = np.zeros((self.dimension, self.dimension))
        W[-1, -1] = self.Wa
        return W


def augment(disc, delay_steps, preview_steps, road_intensity, sensor_intensity, preview_intensity,
            body_acceleration_row, sprung_mass):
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
        R_eta (m^2/s).
    body_acceleration_row : (4,) array
        ``ca`` of ``zs'' = ca x + u / ms``.
    sprung_mass : float
        ms (kg).
    """
    l, Np, Ts = delay_steps, preview_steps, disc.sample_time
    n = 4 + l + Np + 1
    iu, iw = 4, 4 + l  # first command, first road element

    Fa = np.zeros((n, n))
    Fa[:4, :4] = disc.F
    Fa[:4, iw] = disc.H
    Ga = np.zeros(n)
    force_row = np.zeros(n)
    if l:
        Fa[:4, iu] = disc.G
        Fa[iu:iw - 1, iu + 1:iw] = np.eye(l - 1)
        Ga[iw - 1] = 1.0
        force_row[iu] = 1.0
    else:
        Ga[:4] = disc.G
    Fa[iw:n - 1, iw + 1:n] = np.eye(Np)

    Ca = np.zeros((3, n))
    Ca[0, 0] = 1.0
    Ca[1, :4] = body_acceleration_row
    Ca[2, n - 1] = 1.0
    Dy = np.zeros(3)
    if l:
        Ca[1, iu] = 1.0 / sprung_mass
    else:
        Dy[1] = 1.0 / sprung_mass

    Qa = np.zeros((n, n))
    Qa[:4, :4] = disc.Q1
    Na = np.zeros(n)
    if l:
        Qa[:4, iu] = Qa[iu, :4] = disc.Q12
        Qa[iu, iu] = disc.Q21
        Ra = disc.Q22
    else:
        Na[:4] = disc.Q12
        Ra = disc.Q22 + disc.Q21

    Va = np.diag(np.append(np.asarray(sensor_intensity, dtype=float), preview_intensity)) / Ts
    return AugmentedSystem(Fa=Fa, Ga=Ga, Ca=Ca, Dy=Dy, Wa=road_intensity / Ts, Va=Va, Qa=Qa, Ra=Ra, Na=Na,
                           force_row=force_row, force_direct=0.0 if l else 1.0,
                           delay_steps=l, preview_steps=Np, sample_time=Ts)
