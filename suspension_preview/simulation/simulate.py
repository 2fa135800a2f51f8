"""Discrete-time closed-loop simulation of eqs. 40-46, many runs at once.

This is the reference a co-simulation of the FMUs is held against: it follows the co-simulation
timing contract step by step, and draws every noise from the same seeded streams as the FMUs.
At each ``t_k``: the controller commands ``u(k) = -Kc xh(k)`` (from measurements up to k-1),
the plant shows its truth and sensors with the force ``u(k - l_t)`` in effect on
``[t_k, t_k+1]``, the predictor takes ``ya(k)`` (without the look-ahead reading for a design
without the look-ahead sensor), and the plant advances with
``x(k+1) = F x + G u(k - l_t) + H w1(k)``.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import ParameterError, steps_of
from ..common.readonly import freeze_arrays
from ..core.controller import measurement_limits, plausible, predict_step
from ..core.noise import PREVIEW_STREAM, ROAD_STREAM, SENSOR_STREAM, standard_normals_of_seeds
from ..core.road import RandomRoad, heights_from_rates
from ..core.signals import SIMULATED
from ..core.structured_step import applies
from . import structured_loop
from .structured_simulation import structured_run

#: Logged signals, in the order of result files (units in :mod:`~suspension_preview.core.signals`).
SIGNALS = SIMULATED
#: The signals the step loop writes (the road and the look-ahead reading are known beforehand).
_STEPPED = tuple(name for name in SIGNALS if name not in ("road_height", "road_rate", "preview_measurement"))
#: How :func:`simulate` steps the closed loop.
METHODS = ("structured", "structured-numpy", "dense")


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

    Variances are ``Rv / Ts`` and ``R_eta / Ts``; each run draws from the streams of its seed, step k
    from samples 2k, 2k + 1 (sensors) and k (look-ahead), as the FMUs.
    """
    ts, n = scenario.controller.sample_time, scenario.noise
    scale = np.sqrt(np.array([n.suspension_travel, n.body_acceleration]) / ts)
    sensors = np.empty((len(seeds), steps, 2))
    standard_normals_of_seeds(seeds, SENSOR_STREAM, 2 * steps, out=sensors.reshape(len(seeds), 2 * steps))
    preview = standard_normals_of_seeds(seeds, PREVIEW_STREAM, steps)
    sensors *= scale
    preview *= math.sqrt(n.preview / ts)
    return sensors, preview


def road_samples(scenario, seeds, count):
    """Road heights ``(runs, count+1)`` and rates ``(runs, count)`` of the scenario's profile.

    A random road draws one realization per road seed; a bump or a measured profile is the
    same for every run.
    """
    ts = scenario.controller.sample_time
    road = scenario.road
    if road.profile == "random":
        rates = standard_normals_of_seeds(seeds, ROAD_STREAM, count)
        rates *= RandomRoad(road.roughness_value, road.speed, road.seed).rate_scale(ts)  # as RandomRoad.rates
        return heights_from_rates(rates, ts), rates
    heights, rates = scenario.road.make_profile().samples(ts, count)
    return np.tile(heights, (len(seeds), 1)), np.tile(rates, (len(seeds), 1))


@dataclass(frozen=True)
class Draws:
    """The random samples of a batch of runs, drawn once for every design simulated on the same seeds.

    Every design simulated on the same road, noise settings and seeds sees the same samples (common
    random numbers), so a command that simulates many designs (``reproduce``) draws them once, for
    the longest preview among them: a shorter request is a prefix of a longer one (each stream is
    drawn in order).

    Attributes
    ----------
    key : tuple                     what they were drawn for (:func:`_draws_key`)
    heights : (runs, count + 1)     road heights z0 (m)
    rates : (runs, count)           road rates w1 (m/s)
    sensors : (runs, steps, 2)      sensor noise, variances Rv / Ts (m, m/s^2)
    preview_noise : (runs, steps)   look-ahead sensor noise eta, variance R_eta / Ts (m/s)
    rates_by_step : (count, runs)   the rates, step-major (the numpy step loops' layout; made on first use)
    sensors_by_step : (steps, 2, runs)   the sensor noise, step- and sensor-major (as rates_by_step)

    The arrays are read-only.
    """

    key: tuple
    heights: np.ndarray
    rates: np.ndarray
    sensors: np.ndarray
    preview_noise: np.ndarray

    def __post_init__(self):
        freeze_arrays(self)

    @functools.cached_property
    def rates_by_step(self):
        return _read_only(np.ascontiguousarray(self.rates.T))

    @functools.cached_property
    def sensors_by_step(self):
        return _read_only(np.ascontiguousarray(self.sensors.transpose(1, 2, 0)))

    @property
    def steps(self):
        """Samples of sensor noise per run."""
        return self.preview_noise.shape[1]

    @property
    def count(self):
        """Samples of road rate per run (steps plus the longest preview they serve)."""
        return self.rates.shape[1]


def draw(scenario, steps=None, road_seeds=None, noise_seeds=None, preview_steps=None):
    """The road and noise samples of ``simulate(..., steps, road_seeds, noise_seeds)``, for designs on
    ``scenario``'s road and noise settings with up to ``preview_steps`` (default the scenario's) of preview.

    Returns
    -------
    Draws, to give to :func:`simulate` for each of those designs.
    """
    steps, road_seeds, noise_seeds = _batch(scenario, steps, road_seeds, noise_seeds)
    preview_steps = scenario.controller.preview_steps if preview_steps is None else preview_steps
    heights, rates = road_samples(scenario, road_seeds, steps + preview_steps)
    sensors, eta = sensor_noise(scenario, noise_seeds, steps)
    arrays = {"heights": heights, "rates": rates, "sensors": sensors, "preview_noise": eta}
    for array in arrays.values():
        array.setflags(write=False)  # fresh arrays: read-only as they are, not copied
    return Draws(key=_draws_key(scenario, road_seeds, noise_seeds), **arrays)


def _read_only(array):
    array.setflags(write=False)
    return array


def _draws_key(scenario, road_seeds, noise_seeds):
    return (scenario.controller.sample_time, scenario.road, scenario.noise, tuple(road_seeds), tuple(noise_seeds))


def batch_seeds(scenario, runs):
    """Road and noise seeds of a batch of ``runs``: run i has ``road.seed + i`` and ``noise.seed + i``,
    so run i's samples are those of a co-simulation of the scenario with these two seeds."""
    return ([scenario.road.seed + i for i in range(runs)], [scenario.noise.seed + i for i in range(runs)])


def _batch(scenario, steps, road_seeds, noise_seeds):
    """``steps``, ``road_seeds``, ``noise_seeds`` with their defaults, checked."""
    steps = scenario.steps if steps is None else steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps must be an integer >= 1, got {steps!r}")
    road_seeds = [scenario.road.seed] if road_seeds is None else list(road_seeds)
    if noise_seeds is None:
        noise_seeds = batch_seeds(scenario, len(road_seeds))[1]
    noise_seeds = list(noise_seeds)
    if len(noise_seeds) != len(road_seeds):
        raise ParameterError(f"noise_seeds must have one seed per road seed ({len(road_seeds)}), "
                             f"got {len(noise_seeds)}")
    return steps, road_seeds, noise_seeds


def simulate(design, steps=None, road_seeds=None, noise_seeds=None, plant_delay=None, without_controller=False,
             draws=None, method="structured"):
    """Simulate runs of the controller of ``design`` on its scenario's plant and road.

    Parameters
    ----------
    design : Design
    steps : int, optional
        Number of samples (default: the scenario's duration / Ts).
    road_seeds, noise_seeds : sequences of int, optional
        One per run (default: one run, the scenario's ``road.seed`` and ``noise.seed``; road seeds
        alone: run i has ``noise.seed + i``, see :func:`batch_seeds`). A run equals a co-simulation
        with its two seeds (the same samples, :mod:`~suspension_preview.core.noise`).
    plant_delay : float, optional
        True actuator delay (s); default the scenario's ``plant.delay`` (or the design's delay).
    without_controller : bool
        Apply no force (u = 0): the passive car on the same road and noise.
    draws : Draws, optional
        The samples of these seeds, if already drawn (:func:`draw`) on this scenario's road and noise
        settings, for at least ``steps`` and this design's preview; the results are the same as
        without them.
    method : {"structured", "structured-numpy", "dense"}
        How the closed loop is stepped: through the shift structure (default,
        :mod:`.structured_simulation`: the plant, the sensors and the rows of the predictor that are
        not a chain's shift in one small product, the chains on a sliding window, the one O(n)
        product per step the next command), in compiled code (:mod:`.structured_loop`, compiled with
        gcc at first use; without it, one line on stderr and the numpy loop) or in numpy
        (``"structured-numpy"``); or every element of every estimate moved (the reference,
        :func:`_run`). They agree to 1e-12 of each signal's peak; an augmented system without
        :func:`~.augment.augment`'s layout, and the passive car, are stepped by the reference.

    Returns
    -------
    Trajectories
    """
    sc = design.scenario
    steps, road_seeds, noise_seeds = _batch(sc, steps, road_seeds, noise_seeds)
    ts = design.sample_time
    lt = steps_of("plant.delay", sc.true_delay if plant_delay is None else plant_delay, ts)
    Np = design.preview_steps
    if draws is None:
        draws = draw(sc, steps, road_seeds, noise_seeds, Np)
    elif draws.key != _draws_key(sc, road_seeds, noise_seeds) or draws.steps < steps or draws.count < steps + Np:
        raise ParameterError(f"draws were drawn for other settings or seeds, or too few samples ({draws.steps} "
                             f"steps, {draws.count} road samples) for {steps} steps and a preview of {Np}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method != "dense" and not without_controller and applies(design.system):
        run = structured_loop.library() if method == "structured" else None
        if run is not None:
            preview, rows = structured_loop.compiled_run(run, design, lt, draws, steps, _STEPPED)
        else:
            preview, rows = structured_run(design, lt, draws, steps, _STEPPED)
        return _trajectories(design, draws, steps, preview, rows)
    return _run(design, lt, draws, steps, without_controller)


def _run(design, lt, draws, steps, without_controller):
    """The step loop. It works step-major (one row of ``runs`` values per step, contiguous) and in
    arrays it reuses: the same operations as the row-by-row definitions, so the same numbers to
    rounding (a product may sum its terms in another order).

    The states, estimates and measurements are stored state-major, ``(n, runs)`` (a state's values
    of every run side by side), and handed on as their ``(runs, n)`` transposes: each operation of a
    step then runs along contiguous rows of ``runs`` values (the shift of the delay and preview
    blocks, the bulk of a step, among them)."""
    disc, car = design.disc, design.scenario.vehicle
    F, G, H = disc.F, disc.G, disc.H
    Kc, Np, system = design.Kc, design.preview_steps, design.system
    rates, sensors_by_step, rates_by_step = draws.rates, draws.sensors_by_step, draws.rates_by_step
    runs = rates.shape[0]
    limits = measurement_limits(design)
    everything = np.ones(len(system.channels), dtype=bool)

    preview = rates[:, Np:Np + steps] + draws.preview_noise[:, :steps]
    preview_by_step = np.ascontiguousarray(preview.T)
    rows = {name: np.empty((steps, runs)) for name in _STEPPED}

    x = np.zeros((4, runs))
    commands = np.zeros((lt, runs))      # u(k-lt) ... u(k-1) of the plant's actuator, a ring: u(j) in row j % lt
    xh, spare = np.zeros((system.dimension, runs)).T, np.empty((system.dimension, runs)).T
    truth = np.empty((2, runs)).T
    y = np.empty((len(system.channels), runs)).T
    readings = y[:, :2]
    no_command = np.zeros(runs)
    for k in range(steps):
        u = no_command if without_controller else -(xh @ Kc)
        force = commands[k % lt] if lt else u
        car.outputs(x.T, force, out=truth)
        np.add(truth, sensors_by_step[k].T, out=readings)
        rows["control_command"][k] = u
        rows["control_force"][k] = force
        rows["body_acceleration"][k] = truth[:, 1]
        rows["suspension_travel"][k] = x[0]
        rows["tire_deflection"][k] = x[1]
        rows["measured_suspension_travel"][k] = readings[:, 0]
        rows["measured_body_acceleration"][k] = readings[:, 1]

        if not without_controller:
            system.measurements(readings, preview_by_step[k], out=y)
            arrived = everything if plausible(y, limits).all() else None
            new = predict_step(xh, u, y, design, arrived, out=spare)
            xh, spare = new, (xh if new is spare else spare)
        x = F @ x + G[:, None] * force + H[:, None] * rates_by_step[k]
        if lt:
            commands[k % lt] = u
    return _trajectories(design, draws, steps, preview, rows)


def _trajectories(design, draws, steps, preview, rows):
    """The :class:`Trajectories` of a step loop's ``rows`` (name -> (steps, runs), emptied) and the road's
    (copied from ``draws`` unless the loop logged them in ``rows`` too)."""
    out = {"preview_measurement": preview}
    for name, drawn in (("road_height", draws.heights), ("road_rate", draws.rates)):
        if name not in rows:
            out[name] = np.array(drawn[:, :steps])
    for name in list(rows):  # one at a time, so that the rows and their transpose coexist for one signal only
        out[name] = np.ascontiguousarray(rows.pop(name).T)
    return Trajectories(time=design.sample_time * np.arange(steps), signals={name: out[name] for name in SIGNALS})
