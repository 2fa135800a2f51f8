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

from .schema import Number, Settings, parameter

#: Order of the plant state, for readers of index arithmetic.
STATE_NAMES = ("suspension_travel", "tire_deflection", "body_velocity", "wheel_velocity")


#: What the car's sensors measure (eq. 9), in the order of :meth:`QuarterCar.outputs` and of ``C``'s rows.
SENSORS = ("suspension_travel", "body_acceleration")


@dataclass(frozen=True)
class QuarterCar(Settings):
    """Quarter-car parameters in SI units; the defaults are the paper's (see the schema below)."""

    TABLE = "vehicle"

    # Physical bounds, wide enough for every shipped scenario and for real vehicles from a bicycle or
    # motorcycle corner (tens of kg of body on a wheel of a few kg, a soft tire) to a loaded truck
    # axle's wheel end (about 5 t of body on up to a tonne of axle and twin tires, a leaf or air spring
    # of 1e5-1e6 N/m, tires of 1e6-2e6 N/m), with a margin of about ten either way; the paper's car
    # (250 kg, 30 kg, 10 kN/m, 1 kN.s/m, 100 kN/m) sits well inside. Within them every design and run
    # stays finite (tests/test_parameter_bounds.py designs and simulates at the corners); a mass of
    # 1e-300 kg, which "> 0" let through, made the sampled model overflow. An undamped suspension
    # (cs = 0) is allowed: the controller damps it.
    sprung_mass: float = parameter(250.0, "kg", "Body (sprung) mass ms", Number(10.0, False, 1e4))
    unsprung_mass: float = parameter(30.0, "kg", "Wheel (unsprung) mass mu", Number(1.0, False, 2e3))
    suspension_stiffness: float = parameter(1.0e4, "N/m", "Suspension spring stiffness ks", Number(100.0, False, 1e7))
    suspension_damping: float = parameter(1000.0, "N.s/m", "Suspension damping cs", Number(0.0, False, 1e6))
    tire_stiffness: float = parameter(1.0e5, "N/m", "Tire stiffness kt", Number(1e4, False, 1e7))
    # From 1 mm (a judged fraction stays finite) to 1 m each way (beyond any road vehicle's travel).
    rattle_space: float = parameter(0.08, "m", "Suspension travel available each way; used only to judge results",
                                    Number(1e-3, False, 1.0))

    @property
    def body_acceleration_row(self):
        """``ca``, the state part of the body acceleration (:meth:`body_acceleration`), shape (4,) (1/s^2, 1/s)."""
        ms, ks, cs = self.sprung_mass, self.suspension_stiffness, self.suspension_damping
        return np.array([-ks / ms, 0.0, -cs / ms, cs / ms])

    def body_acceleration(self, x, force):
        """``zs'' = ca x + force / ms`` (m/s^2) for states ``x`` (..., 4) and forces in effect (...) (N)."""
        return x @ self.body_acceleration_row + force / self.sprung_mass

    def outputs(self, x, force, out=None):
        """Noise-free sensor outputs ``y = C x + D force`` (eq. 11), shape (..., 2), columns :data:`SENSORS`.

        Parameters
        ----------
        x : (..., 4) array
            Plant states (m, m, m/s, m/s).
        force : float or (...) array
            Force in effect, ``u(t - lambda)`` (N).
        out : (..., 2) array, optional
            Where to write them (a simulation's step loop reuses one array); returned.
        """
        if out is None:
            return np.stack([x[..., 0], self.body_acceleration(x, force)], axis=-1)
        out[..., 0] = x[..., 0]
        out[..., 1] = self.body_acceleration(x, force)
        return out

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
