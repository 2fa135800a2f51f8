"""The quadratic ride cost of eqs. 23-24 and its weights.

.. math::  J = \\lim \\frac{1}{T_f} E \\int \\rho_1 \\ddot z_s^2 + \\rho_2 (z_s - z_u)^2
           + \\rho_3 (z_u - z_0)^2 + \\rho_4 u(t)^2 \\, dt

rewritten on the state as ``x'Qx + 2 x'N u(t-lambda) + R21 u(t-lambda)^2 + R22 u(t)^2``.
"""

from dataclasses import dataclass

import numpy as np

from .schema import Number, Settings, parameter

#: The weights normalize each term (rho = 1 / reference^2): up to 1e12 (a reference of a micrometre, a
#: micro-g) keeps the Riccati equations in floating-point range. A force weight from 1e-12 (a reference
#: force of 1e6 N) keeps the regulator regular: a free force makes it singular.
_WEIGHT = Number(0.0, False, 1e12)


@dataclass(frozen=True)
class CostWeights(Settings):
    """Weights rho1..rho4 of eq. 23; the defaults are the paper's.

    ``control_force`` must be >= 1e-12 1/N2: a free force makes the regulator singular.
    """

    TABLE = "controller.weights"

    body_acceleration: float = parameter(300.0, "s4/m2", "Cost weight rho1 on the squared body acceleration",
                                         _WEIGHT)
    suspension_travel: float = parameter(2.0, "1/m2", "Cost weight rho2 on the squared suspension travel",
                                         _WEIGHT)
    tire_deflection: float = parameter(2.0, "1/m2", "Cost weight rho3 on the squared tire deflection",
                                       _WEIGHT)
    control_force: float = parameter(1.0e-4, "1/N2", "Cost weight rho4 on the squared control force",
                                     Number(1e-12, False, 1e12))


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
