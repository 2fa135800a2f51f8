"""The quarter-car model with a delayed actuator force (paper eqs. 1-3, 9-11).

State ``x = [zs - zu, zu - z0, zs', zu']``: suspension travel (m), tire deflection (m),
body and wheel velocity (m/s). The force ``u`` (N) pushes the body up and the wheel down and
acts ``lambda`` seconds after it was commanded:

.. math::  \\dot x = A x + B u(t - \\lambda) + E w_1, \\qquad w_1 = \\dot z_0

Measurements ``y = [zs - zu, zs''] + v = C x + D u(t - lambda) + v`` (:meth:`QuarterCar.outputs`,
the one definition of the sensors: ``C`` and ``D`` are its matrices).
"""

from dataclasses import dataclass

import numpy as np

from .errors import check_nonnegative, check_positive

#: Order of the plant state, for readers of index arithmetic.
STATE_NAMES = ("suspension_travel", "tire_deflection", "body_velocity", "wheel_velocity")

#: What the car's sensors measure (eq. 9), in the order of :meth:`QuarterCar.outputs` and of ``C``'s rows.
SENSORS = ("suspension_travel", "body_acceleration")


@dataclass(frozen=True)
class QuarterCar:
    """Quarter-car parameters in SI units; the defaults are the paper's.

    Parameters
    ----------
    sprung_mass : float
        Body mass ms (kg), > 0.
    unsprung_mass : float
        Wheel mass mu (kg), > 0.
    suspension_stiffness : float
        ks (N/m), > 0.
    suspension_damping : float
        cs (N s/m), >= 0.
    tire_stiffness : float
        kt (N/m), > 0.
    rattle_space : float
        Suspension travel available each way (m), > 0; used only to judge results.
    """

    sprung_mass: float = 250.0
    unsprung_mass: float = 30.0
    suspension_stiffness: float = 1.0e4
    suspension_damping: float = 1000.0
    tire_stiffness: float = 1.0e5
    rattle_space: float = 0.08

    def __post_init__(self):
        for name in ("sprung_mass", "unsprung_mass", "suspension_stiffness", "tire_stiffness",
                     "rattle_space"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        object.__setattr__(self, "suspension_damping",
                           check_nonnegative("suspension_damping", self.suspension_damping))

    @property
    def body_acceleration_row(self):
        """``ca``, the state part of the body acceleration (:meth:`body_acceleration`), shape (4,) (1/s^2, 1/s)."""
        ms, ks, cs = self.sprung_mass, self.suspension_stiffness, self.suspension_damping
        return np.array([-ks / ms, 0.0, -cs / ms, cs / ms])

    def body_acceleration(self, x, force):
        """``zs'' = ca x + force / ms`` (m/s^2) for states ``x`` (..., 4) and forces in effect (...) (N)."""
        return x @ self.body_acceleration_row + force / self.sprung_mass

    def outputs(self, x, force):
        """Noise-free sensor outputs ``y = C x + D force`` (eq. 11), shape (..., 2), columns :data:`SENSORS`.

        Parameters
        ----------
        x : (..., 4) array
            Plant states (m, m, m/s, m/s).
        force : float or (...) array
            Force in effect, ``u(t - lambda)`` (N).
        """
        return np.stack([x[..., 0], self.body_acceleration(x, force)], axis=-1)

    def matrices(self):
        """Continuous-time ``A (4, 4), B (4,), E (4,), C (2, 4), D (2,)`` of eqs. 3 and 11."""
        ms, mu = self.sprung_mass, self.unsprung_mass
        ks, cs, kt = self.suspension_stiffness, self.suspension_damping, self.tire_stiffness
        ca = self.body_acceleration_row
        A = np.array([
            [0.0, 0.0, 1.0, -1.0],
            [0.0, 0.0, 0.0, 1.0],
            ca,
            [ks / mu, -kt / mu, cs / mu, -cs / mu],
        ])
        B = np.array([0.0, 0.0, 1.0 / ms, -1.0 / mu])
        E = np.array([0.0, -1.0, 0.0, 0.0])
        # The matrices of outputs(): columns at the unit states, the direct term at a unit force.
        C = np.ascontiguousarray(self.outputs(np.eye(4), 0.0).T)
        D = self.outputs(np.zeros(4), 1.0)
        return A, B, E, C, D

    @property
    def static_tire_load(self):
        """Static wheel load ``(ms + mu) g`` (N), with g = 9.80665 m/s^2."""
        return (self.sprung_mass + self.unsprung_mass) * 9.80665
