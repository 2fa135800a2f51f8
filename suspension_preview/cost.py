"""The quadratic ride cost of eqs. 23-24 and its weights.

.. math::  J = \\lim \\frac{1}{T_f} E \\int \\rho_1 \\ddot z_s^2 + \\rho_2 (z_s - z_u)^2
           + \\rho_3 (z_u - z_0)^2 + \\rho_4 u(t)^2 \\, dt

rewritten on the state as ``x'Qx + 2 x'N u(t-lambda) + R21 u(t-lambda)^2 + R22 u(t)^2``.
"""

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, check_nonnegative


@dataclass(frozen=True)
class CostWeights:
    """Weights rho1..rho4 of eq. 23; the defaults are the paper's.

    Parameters
    ----------
    body_acceleration : float
        rho1, on zs''^2 (s^4/m^2 per cost unit), >= 0.
    suspension_travel : float
        rho2, on (zs - zu)^2 (1/m^2), >= 0.
    tire_deflection : float
        rho3, on (zu - z0)^2 (1/m^2), >= 0.
    control_force : float
        rho4, on u^2 (1/N^2), > 0 (a free force makes the regulator singular).
    """

    body_acceleration: float = 300.0
    suspension_travel: float = 2.0
    tire_deflection: float = 2.0
    control_force: float = 1.0e-4

    def __post_init__(self):
        for name in ("body_acceleration", "suspension_travel", "tire_deflection", "control_force"):
            value = check_nonnegative(f"weights.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        if self.control_force == 0.0:
            raise ParameterError("weights.control_force must be > 0, got 0.0")


def cost_matrices(car, weights):
    """Return ``Q (4, 4), N (4,), R21, R22`` of eq. 24 for a :class:`QuarterCar`.

    ``Q = rho1 ca' ca + diag(rho2, rho3, 0, 0)``, ``N = rho1 ca' / ms``, ``R21 = rho1 / ms^2``,
    ``R22 = rho4``. (The paper prints q34 as ``-rho1 cs / ms^2``; it is ``-rho1 cs^2 / ms^2``.)
    """
    ca = car.body_acceleration_row
    ms = car.sprung_mass
    rho1 = weights.body_acceleration
    Q = rho1 * np.outer(ca, ca) + np.diag([weights.suspension_travel, weights.tire_deflection, 0.0, 0.0])
    N = rho1 * ca / ms
    return Q, N, rho1 / ms**2, weights.control_force
