"""The quarter car as a running plant: true actuator delay, exact sampling, noisy sensors.

The plant FMU's core. Between samples the force and the road rate are held (zero-order hold), so
``x(k+1) = F x + G u(k - l) + H w1(k)`` is exact; ``F, G, H`` come once from the precise integration.
At ``t_k`` the outputs use the force in effect on ``[t_k, t_k+1]``, ``u(k - l)``: for ``l = 0`` that
is the command given at ``t_k``, so the outputs depend on the command input.
"""

import math

import numpy as np

from ..common.errors import (MAX_STEPS, ParameterError, check_count, check_reals, check_record, check_seed,
                             steps_of)
from .cost import CostWeights
from .discretize import discretize
from .noise import SENSOR_STREAM, Stream, check_generator_state
from .schema import check

#: How far (m, plus the same fraction of the height) a road height may stray from ``z0(k) + Ts w1(k)``
#: before :func:`unexplained_height_change` reports it: rounding only, far below any real profile's detail.
ROAD_HEIGHT_TOLERANCE = 1e-9

OUTPUTS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force",
           "measured_suspension_travel", "measured_body_acceleration", "body_displacement",
           "wheel_displacement")


class QuarterCarPlant:
    """A running quarter car.

    Parameters
    ----------
    car : QuarterCar
    sample_time : float
        Ts (s), > 0.
    delay : float
        True actuator delay lambda (s), a whole number of samples.
    sensor_intensity : (float, float)
        White-noise intensities of the travel (m^2 s) and body-acceleration (m^2/s^3) sensors.
    noise_seed : int
        Seed of the sensor noise stream (samples of variance R / Ts, two per step).
    """

    def __init__(self, car, sample_time, delay, sensor_intensity, noise_seed):
        self.car = car
        self.sample_time = check("controller.sample_time", sample_time)
        self.delay_steps = steps_of("plant.delay", check("plant.delay", delay), self.sample_time)
        rv = [check(f"noise.{name}", value)
              for name, value in zip(("suspension_travel", "body_acceleration"), sensor_intensity)]
        self.noise_scale = np.sqrt(np.array(rv) / self.sample_time)
        self.noise_seed = check_seed("noise.seed", noise_seed)
        disc = discretize(car, CostWeights(), self.sample_time)
        self.F, self.G, self.H = disc.F, disc.G, disc.H
        self.reset()

    @classmethod
    def from_scenario(cls, scenario):
        """The plant of a :class:`~suspension_preview.core.scenario.Scenario`, with its true delay."""
        noise = scenario.noise
        return cls(scenario.vehicle, scenario.controller.sample_time, scenario.true_delay,
                   (noise.suspension_travel, noise.body_acceleration), noise.seed)

    def reset(self):
        """Back to rest at ``k = 0`` with the noise stream restarted."""
        self.state = np.zeros(4)
        self.commands = np.zeros(self.delay_steps)  # u(k-l) ... u(k-1)
        self.step_count = 0
        self._rng = Stream(self.noise_seed, SENSOR_STREAM)
        self.noise = self._rng.normals(2) * self.noise_scale

    def force(self, command):
        """Force in effect on ``[t_k, t_k+1]`` (N): ``u(k - l)``, or ``command`` when l = 0."""
        return float(self.commands[0]) if self.delay_steps else float(command)

    def outputs(self, command, road_height=0.0):
        """Truth and sensors at ``t_k`` (SI units), as a dict keyed by :data:`OUTPUTS`."""
        x = self.state
        force = self.force(command)
        truth = self.car.outputs(x, force)  # the sensors' readings without noise
        readings = truth + self.noise
        wheel = x[1] + road_height
        return {
            "body_acceleration": float(truth[1]),
            "suspension_travel": float(x[0]),
            "tire_deflection": float(x[1]),
            "control_force": force,
            "measured_suspension_travel": float(readings[0]),
            "measured_body_acceleration": float(readings[1]),
            "body_displacement": float(x[0] + wheel),
            "wheel_displacement": float(wheel),
        }

    def step(self, command, road_rate):
        """Advance from ``t_k`` to ``t_k+1`` with ``command`` u(k) (N) and road rate w1(k) (m/s)."""
        if not (math.isfinite(command) and math.isfinite(road_rate)):
            raise ParameterError(f"plant inputs must be finite, got control_command={command!r}, "
                                 f"road_rate={road_rate!r}")
        force = self.force(command)
        self.state = self.F @ self.state + self.G * force + self.H * road_rate
        if self.delay_steps:
            self.commands = np.append(self.commands[1:], command)
        self.step_count += 1
        self.noise = self._rng.normals(2) * self.noise_scale

    def get_state(self):
        """Everything that evolves, as plain Python data."""
        return {"state": self.state.tolist(), "commands": self.commands.tolist(), "step_count": self.step_count,
                "noise": self.noise.tolist(), "rng": self._rng.get_state()}

    def set_state(self, saved):
        """Restore what :meth:`get_state` returned. Every field is checked first (ParameterError
        naming it): 4 states, ``delay_steps`` commands, 2 noise samples, the step count within
        0..MAX_STEPS, the sensor stream at sample ``2 (step_count + 1)`` (the one after the
        noise's); a refused state leaves the plant as it was."""
        check_record("plant state", saved, ("state", "commands", "step_count", "noise", "rng"))
        state = check_reals("plant state state", saved["state"], 4)
        commands = check_reals("plant state commands", saved["commands"], self.delay_steps)
        step_count = check_count("plant state step_count", saved["step_count"], 0, MAX_STEPS)
        noise = check_reals("plant state noise", saved["noise"], 2)
        rng = check_generator_state("plant state rng", saved["rng"], SENSOR_STREAM, 2 * (step_count + 1))
        self._rng.index = rng["index"]
        self.state, self.commands, self.step_count, self.noise = state, commands, step_count, noise


def unexplained_height_change(height, rate, next_height, sample_time):
    """The part (m) of the road height's change over one sample that the road rate does not explain.

    The plant's dynamics follow the road rate only; a road height is consistent with it when
    ``z0(k+1) = z0(k) + Ts w1(k)`` (the co-simulation's timing contract). Returns
    ``z0(k+1) - z0(k) - Ts w1(k)``, or 0.0 when that is within :data:`ROAD_HEIGHT_TOLERANCE`
    ``* (1 m + max |z0|)``.
    """
    gap = next_height - height - sample_time * rate
    scale = 1.0 + max(abs(height), abs(next_height))
    return gap if abs(gap) > ROAD_HEIGHT_TOLERANCE * scale else 0.0
