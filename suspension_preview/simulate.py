"""Discrete-time closed-loop simulation of eqs. 40-46, many runs at once.

This is the reference a co-simulation of the FMUs is held against: it follows the co-simulation
timing contract step by step, and draws every noise from the same seeded streams as the FMUs.
At each ``t_k``: the controller commands ``u(k) = -Kc xh(k)`` (from measurements up to k-1),
the plant shows its truth and sensors with the force ``u(k - l_t)`` in effect on
``[t_k, t_k+1]``, the predictor takes ``ya(k)`` (without the look-ahead reading for a design
without the look-ahead sensor), and the plant advances with
``x(k+1) = F x + G u(k - l_t) + H w1(k)``.
"""

import math
from dataclasses import dataclass

import numpy as np

from .controller import predict_step
from .errors import ParameterError, steps_of
from .noise import PREVIEW_STREAM, SENSOR_STREAM, generator
from .road import RandomRoad, heights_from_rates
from .signals import SIMULATED

#: Logged signals, in the order of result files (units in :mod:`~suspension_preview.signals`).
SIGNALS = SIMULATED


@dataclass(frozen=True)
class Trajectories:
    """Simulated histories at ``t_k = k Ts``, ``k = 0 .. steps-1``.

    ``time`` has shape (steps,); every signal of :data:`SIGNALS` has shape (runs, steps).
    """

    time: np.ndarray
    signals: dict

    def __getitem__(self, name):
        return self.signals[name]

    def peak(self, name):
        """Largest absolute value of each run, shape (runs,)."""
        return np.max(np.abs(self.signals[name]), axis=-1)

    def rms(self, name):
        """Root mean square of each run, shape (runs,)."""
        return np.sqrt(np.mean(self.signals[name] ** 2, axis=-1))


def sensor_noise(scenario, seeds, steps):
    """Sensor noise samples of each noise seed: ``(runs, steps, 2)`` and look-ahead ``(runs, steps)``.

    Variances are ``Rv / Ts`` and ``R_eta / Ts``; each run draws from its own streams.
    """
    ts, n = scenario.controller.sample_time, scenario.noise
    scale = np.sqrt(np.array([n.suspension_travel, n.body_acceleration]) / ts)
    sensors = np.stack([generator(s, SENSOR_STREAM).standard_normal((steps, 2)) for s in seeds]) * scale
    preview = np.stack([generator(s, PREVIEW_STREAM).standard_normal(steps) for s in seeds])
    return sensors, preview * math.sqrt(n.preview / ts)


def road_samples(scenario, seeds, count):
    """Road heights ``(runs, count+1)`` and rates ``(runs, count)`` of the scenario's profile.

    A random road draws one realization per road seed; a bump or a measured profile is the
    same for every run.
    """
    ts = scenario.controller.sample_time
    road = scenario.road
    if road.profile == "random":
        rates = np.stack([RandomRoad(road.roughness_value, road.speed, s).rates(ts, count) for s in seeds])
        return heights_from_rates(rates, ts), rates
    heights, rates = scenario.road.make_profile().samples(ts, count)
    return np.tile(heights, (len(seeds), 1)), np.tile(rates, (len(seeds), 1))


def simulation_inputs(scenario, road_seeds, noise_seeds, steps, preview_steps):
    """What :func:`simulate` draws for its runs: ``(heights, rates, sensors, eta)``, read-only.

    Road heights ``(runs, steps+Np+1)`` and rates ``(runs, steps+Np)`` (:func:`road_samples`), sensor
    noise ``(runs, steps, 2)`` and look-ahead noise ``(runs, steps)`` (:func:`sensor_noise`). They
    depend on the road, the noise, the sample time, the seeds, ``steps`` and ``preview_steps`` Np only:
    designs that share these share them (the cells of a sweep that vary the delays or the weights).
    """
    heights, rates = road_samples(scenario, road_seeds, steps + preview_steps)
    sensors, eta = sensor_noise(scenario, noise_seeds, steps)
    for a in (heights, rates, sensors, eta):
        a.flags.writeable = False
    return heights, rates, sensors, eta


def simulate(lqg, steps=None, road_seeds=None, noise_seeds=None, plant_delay=None, passive=False, inputs=None):
    """Simulate runs of the design ``lqg``'s controller on its scenario's plant and road.

    Parameters
    ----------
    lqg : Design
    steps : int, optional
        Number of samples (default: the scenario's duration / Ts).
    road_seeds, noise_seeds : sequences of int, optional
        One per run (default: the scenario's ``road.seed`` and ``noise.seed``, one run).
    plant_delay : float, optional
        True actuator delay (s); default the scenario's ``plant.delay`` (or the design's delay).
    passive : bool
        Apply no force (u = 0): the passive car on the same road and noise.
    inputs : tuple, optional
        :func:`simulation_inputs` of these seeds, ``steps`` and the design's Np, already drawn
        (default: drawn here).

    Returns
    -------
    Trajectories
    """
    sc = lqg.scenario
    steps = sc.steps if steps is None else steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps must be an integer >= 1, got {steps!r}")
    road_seeds = [sc.road.seed] if road_seeds is None else list(road_seeds)
    noise_seeds = [sc.noise.seed] * len(road_seeds) if noise_seeds is None else list(noise_seeds)
    if len(noise_seeds) != len(road_seeds):
        raise ParameterError(f"noise_seeds must have one seed per road seed ({len(road_seeds)}), "
                             f"got {len(noise_seeds)}")
    ts = lqg.sample_time
    lt = steps_of("plant.delay", sc.true_delay if plant_delay is None else plant_delay, ts)
    Np = lqg.preview_steps
    if inputs is None:
        inputs = simulation_inputs(sc, road_seeds, noise_seeds, steps, Np)
    heights, rates, sensors, eta = inputs
    runs = len(road_seeds)
    if rates.shape != (runs, steps + Np) or sensors.shape != (runs, steps, 2):
        raise ParameterError(f"inputs must be simulation_inputs of {runs} runs, {steps} steps and {Np} preview "
                             f"steps (rates of shape {(runs, steps + Np)}), got rates of shape {rates.shape}")
    return _run(lqg, lt, heights, rates, sensors, eta, steps, passive)


def _run(lqg, lt, heights, rates, sensors, eta, steps, passive):
    disc, car = lqg.disc, lqg.scenario.vehicle
    F, G, H = disc.F, disc.G, disc.H
    Kc, Np, system = lqg.Kc, lqg.preview_steps, lqg.system
    runs = rates.shape[0]

    x = np.zeros((runs, 4))
    commands = np.zeros((runs, lt))      # u(k-lt) ... u(k-1) of the plant's actuator
    xh = np.zeros((runs, lqg.system.dimension))
    out = {name: np.empty((runs, steps)) for name in SIGNALS}
    preview = rates[:, Np:Np + steps] + eta
    for k in range(steps):
        u = np.zeros(runs) if passive else -(xh @ Kc)
        force = commands[:, 0] if lt else u
        truth = car.outputs(x, force)
        readings = truth + sensors[:, k]
        out["control_command"][:, k] = u
        out["control_force"][:, k] = force
        out["body_acceleration"][:, k] = truth[:, 1]
        out["suspension_travel"][:, k] = x[:, 0]
        out["tire_deflection"][:, k] = x[:, 1]
        out["measured_suspension_travel"][:, k] = readings[:, 0]
        out["measured_body_acceleration"][:, k] = readings[:, 1]

        if not passive:
            xh = predict_step(xh, u, system.measurements(readings, preview[:, k]), lqg)
        x = x @ F.T + np.outer(force, G) + np.outer(rates[:, k], H)
        if lt:
            commands[:, :-1] = commands[:, 1:]
            commands[:, -1] = u
    out["road_height"][:] = heights[:, :steps]
    out["road_rate"][:] = rates[:, :steps]
    out["preview_measurement"][:] = preview
    return Trajectories(time=lqg.sample_time * np.arange(steps), signals=out)
