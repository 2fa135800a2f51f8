"""Scenarios: the settings tables ``[vehicle] [road] [controller] [noise] [plant] [simulation]``.

Every parameter is declared once in its settings class (see :mod:`.schema`); its key is its
dotted path (``controller.weights.control_force``). From the declarations come the TOML reading
(every key optional, defaulting to the paper's value; unknown keys and wrong types are errors
that name the file and the key) and :func:`flatten` / :func:`unflatten` between a Scenario and its
keys. Which FMU has which of them is :mod:`.fmi.parameters`' table. The file format is described in
docs/formats.md.
"""

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..common.errors import MAX_STEPS, ParameterError, ScenarioError, shown, shown_name, steps_of  # noqa: F401
from ..common.memory import design_bytes
from .cost import CostWeights
from .road import ISO_8608_ROUGHNESS, BumpRoad, MeasuredRoad, RandomRoad, roughness_of_class
from .schema import (Choice, Flag, Number, Same, Seed, Settings, Text, parameter, parameter_of, register,
                     table, walk)
from .vehicle import QuarterCar

PROFILES = ("random", "bump", "file")

#: Limits that keep a design and a run within this machine's reach (checked before any work).
MAX_AUGMENTED_DIMENSION = 1000   # 5 + l + Np: the design's cost grows as its cube
MAX_DURATION = 1.0e6             # s, simulated time

#: The communication-step rules of both FMU families (see ``docs/fmu_contract.md``). An FMU's time is
#: ``t_k = startTime + k Ts`` after ``k`` samples, never a sum. A step within STEP_TOLERANCE of
#: ``Ts`` (relative) is one sample, and the host's currentCommunicationPoint must be within
#: STEP_TOLERANCE of ``max(|t_k|, Ts)`` of ``t_k`` (a host that adds ``Ts`` up drifts in proportion
#: to ``t``). A step ``0 < h < REMAINDER_FRACTION Ts`` is the remainder such a host leaves before its
#: stop time: accepted with no new sample; any other step is refused.
STEP_TOLERANCE = 1e-9
REMAINDER_FRACTION = 1e-6

#: White-noise intensities of the sensors: from sensors far better than any real one (1e-12: 30 um RMS
#: per sample of a travel sensor at 1 kHz, 3e-5 m/s2 of an accelerometer) to ones far worse (1e6), the
#: paper's in between.
_INTENSITY = Number(1e-12, False, 1e6)



@dataclass(frozen=True)
class RoadSettings(Settings):
    """The road: its profile and the speed and roughness the design assumes (SI units).

    ``roughness`` (Gd(n0), m^3) overrides ``iso_class`` when given.
    """

    TABLE = "road"

    profile: str = parameter("random", None, "Road profile: random (ISO 8608), bump (eq. 53) or file (CSV of "
                             "distance, height)", Choice(PROFILES))
    speed: float = parameter(20.0, "m/s", "Vehicle speed (the design assumes it too)",
                             Number(0.1, False, 100.0))  # from walking pace to 360 km/h
    iso_class: str = parameter("C", None, "ISO 8608 class A-H of the random road (used when roughness is unset)",
                               Choice(tuple(ISO_8608_ROUGHNESS), fold_case=True, shown="A-H"))
    roughness: Optional[float] = parameter(None, "m3", "Road roughness Gd(n0) at n0 = 0.1 cycle/m; unset (in an "
                                           "FMU: 0) means the iso_class value", Number(1e-7, False, 1.0),
                                           fmu_none=0.0)  # ISO 8608 spans 1.6e-5 (A) to 0.26 (H)
    seed: int = parameter(1, None, "Seed of the random road", Seed())
    bump_height: float = parameter(0.1, "m", "Bump height Am (profile = bump)",
                                   Number(0.0, False, 1.0))  # a speed bump is 0.1 m, a kerb 0.15 m
    bump_length: float = parameter(5.0, "m", "Bump length L (profile = bump)",
                                   Number(0.1, False, 1e3))  # a pothole edge to a long swell
    bump_start: float = parameter(1.0, "s", "Time of flat road before the bump (profile = bump)",
                                  Number(0.0, False, MAX_DURATION))
    path: str = parameter("", None, "CSV file of distance (m), height (m) for profile = file (relative to the "
                          "scenario file; in an FMU, to its resources)", Text(path=True))

    def __post_init__(self):
        super().__post_init__()
        if self.profile == "file" and not self.path:
            raise ParameterError("road.path must name a CSV file when road.profile = 'file', got ''")

    @property
    def roughness_value(self):
        """Gd(n0) (m^3) the design assumes."""
        return self.roughness if self.roughness is not None else roughness_of_class(self.iso_class)

    def make_profile(self):
        """The road profile object this setting describes (random, bump or measured)."""
        if self.profile == "random":
            return RandomRoad(self.roughness_value, self.speed, self.seed)
        if self.profile == "bump":
            return BumpRoad(self.bump_height, self.bump_length, self.speed, self.bump_start)
        return MeasuredRoad.from_csv(self.path, self.speed)


@dataclass(frozen=True)
class MeasurementRange(Settings):
    """The plausible range of each measured channel: a reading beyond +-range is a dropout (SI units).

    The defaults lie far beyond anything a real sensor reports, noise included (the paper's travel
    sensor alone has a per-sample standard deviation of about 0.22 m at Ts = 0.01 s).
    """

    TABLE = "controller.measurement_range"

    suspension_travel: float = parameter(100.0, "m", "Largest plausible |measured_suspension_travel|; a reading "
                                         "beyond it is a dropout", Number(0.0, True))
    body_acceleration: float = parameter(1.0e4, "m/s2", "Largest plausible |measured_body_acceleration|; a "
                                         "reading beyond it is a dropout", Number(0.0, True))
    preview: float = parameter(1.0e3, "m/s", "Largest plausible |preview_measurement|; a reading beyond it is a "
                               "dropout", Number(0.0, True))

    @property
    def limits(self):
        """The ranges in the order of the measured channels (travel, acceleration, look-ahead)."""
        return (self.suspension_travel, self.body_acceleration, self.preview)


@dataclass(frozen=True)
class ControllerSettings(Settings):
    """Sample time Ts, the delay and preview the design assumes (s), whether there is a look-ahead
    sensor, the cost weights and the plausible range of each measurement.

    ``lookahead = false`` is the controller without a look-ahead sensor (the usual "no preview"
    baseline): the same delay-aware LQG on the two measured outputs, the road rate as unmeasured
    process noise; its ``preview`` must be 0.
    """

    TABLE = "controller"

    # From 0.1 ms (a 10 kHz controller, beyond any suspension's) to 1 s (slower than a body mode): at both,
    # the fastest and the slowest car of the vehicle bounds design and run finite.
    sample_time: float = parameter(0.01, "s", "Sample time Ts; the communication step must equal it",
                                   Number(1e-4, False, 1.0))
    delay: float = parameter(0.05, "s", "Actuator delay the design assumes (a whole number of samples)",
                             Number(0.0, False, 10.0), on_grid=True)
    preview: float = parameter(0.3, "s", "Preview time Tp of the look-ahead sensor (a whole number of samples); "
                               "the road's and the controller's must be equal", Number(0.0, False, 10.0), on_grid=True)
    lookahead: bool = parameter(True, None, "Whether the controller has the look-ahead sensor; false: an LQG on "
                                "the two measured outputs with the road rate as unmeasured process noise (the "
                                "controller then ignores preview_measurement, and preview must be 0)", Flag())
    weights: CostWeights = table(CostWeights)
    measurement_range: MeasurementRange = table(MeasurementRange)

    def __post_init__(self):
        super().__post_init__()
        _check_grid(self, "controller.", self.sample_time)
        if not self.lookahead and self.preview != 0.0:
            raise ParameterError(f"controller.preview must be 0 when controller.lookahead = false (no look-ahead "
                                 f"sensor), got {shown(self.preview)} s")

    @property
    def delay_steps(self):
        """``l = lambda / Ts``."""
        return steps_of("controller.delay", self.delay, self.sample_time)

    @property
    def preview_steps(self):
        """``Np = Tp / Ts``."""
        return steps_of("controller.preview", self.preview, self.sample_time)


@dataclass(frozen=True)
class NoiseSettings(Settings):
    """White-noise intensities of the sensors (two-sided; the design assumes the same) and their seed."""

    TABLE = "noise"

    suspension_travel: float = parameter(4.76e-4, "m2.s", "White-noise intensity of the suspension travel sensor",
                                         _INTENSITY)
    body_acceleration: float = parameter(0.25, "m2/s3", "White-noise intensity of the body acceleration sensor",
                                         _INTENSITY)
    preview: float = parameter(5.06e-4, "m2/s", "White-noise intensity of the look-ahead sensor", _INTENSITY)
    seed: int = parameter(2, None, "Seed of the sensor noise streams (the plant's sensors and the look-ahead "
                          "sensor)", Seed())


@dataclass(frozen=True)
class PlantSettings(Settings):
    """The plant's true actuator delay (s); unset means the delay the design assumes."""

    TABLE = "plant"

    delay: Optional[float] = parameter(None, "s", "True actuator delay lambda of the plant (a whole number of "
                                       "samples); the controller's delay is the one its design assumes",
                                       Number(0.0, False, 10.0), on_grid=True,
                                       fmu_none=Same("controller.delay"))


@dataclass(frozen=True)
class SimulationSettings(Settings):
    """The simulated time (s)."""

    TABLE = "simulation"

    duration: float = parameter(10.0, "s", "Simulated time (a whole number of samples)",
                                Number(0.0, True, MAX_DURATION), on_grid=True)


@dataclass(frozen=True)
class Scenario:
    """A whole scenario: one table per TOML table; the defaults are the paper's random-road case
    (Tp = 0.3 s, lambda = 0.05 s, 10 s)."""

    vehicle: QuarterCar = table(QuarterCar)
    road: RoadSettings = table(RoadSettings)
    controller: ControllerSettings = table(ControllerSettings)
    noise: NoiseSettings = table(NoiseSettings)
    plant: PlantSettings = table(PlantSettings)
    simulation: SimulationSettings = table(SimulationSettings)
    name: str = "paper"

    def __post_init__(self):
        for name in ("plant", "simulation"):
            _check_grid(getattr(self, name), f"{name}.", self.controller.sample_time)
        c = self.controller
        n = 5 + c.delay_steps + c.preview_steps
        if n > MAX_AUGMENTED_DIMENSION:
            megabytes = design_bytes(n) / 1e6
            raise ParameterError(
                f"controller.delay + controller.preview = {c.delay!r} s + {c.preview!r} s "
                f"({c.delay_steps} + {c.preview_steps} samples of {c.sample_time!r} s) make an augmented state of "
                f"{n}, over the limit of {MAX_AUGMENTED_DIMENSION} (the design would need about {megabytes:.0f} MB "
                f"and a time growing as its cube)")
        steps = self.steps
        if steps > MAX_STEPS:
            raise ParameterError(f"simulation.duration / controller.sample_time = {steps} samples, over the limit "
                                 f"of {MAX_STEPS}")

    @property
    def true_delay(self):
        """The plant's actuator delay (s)."""
        return self.controller.delay if self.plant.delay is None else self.plant.delay

    @property
    def duration(self):
        """Simulated time (s)."""
        return self.simulation.duration

    @property
    def steps(self):
        """Number of samples in ``duration``."""
        return steps_of("simulation.duration", self.simulation.duration, self.controller.sample_time)

    def replace(self, values=None, *, name=None):
        """A copy with parameters changed by key, e.g. ``sc.replace({"controller.delay": 0.1})``."""
        return unflatten({**flatten(self), **(values or {})}, name=self.name if name is None else name)


def _check_grid(settings, prefix, sample_time):
    for path, f, spec, _ in walk(type(settings), prefix):
        value = getattr(settings, f.name)
        if spec is not None and spec["on_grid"] and value is not None:
            steps_of(path, value, sample_time)


#: Every parameter of a Scenario, by key.
PARAMETERS = register(Scenario)


# --- keys: flatten and unflatten -----------------------------------------------------------------

def flatten(scenario):
    """Key -> value of every parameter of ``scenario`` (None for an unset optional one)."""
    out = {}

    def visit(obj, prefix):
        for path, f, spec, sub in walk(type(obj), prefix):
            if sub is not None:
                visit(getattr(obj, f.name), path + ".")
            else:
                out[path] = getattr(obj, f.name)
    visit(scenario, "")
    return out


def unflatten(values, name="scenario"):
    """The :class:`Scenario` of key -> value pairs; missing keys take their defaults.

    Raises :class:`ParameterError` for an unknown key or a value that breaks its rule.
    """
    for key in values:
        parameter_of(key)

    def build(cls, prefix):
        kwargs = {}
        for path, f, spec, sub in walk(cls, prefix):
            if sub is not None:
                kwargs[f.name] = build(sub, path + ".")
            elif path in values:
                kwargs[f.name] = values[path]
        return cls(**kwargs) if cls is not Scenario else cls(name=name, **kwargs)
    return build(Scenario, "")


# --- reading TOML ------------------------------------------------------------------------------

_KINDS = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def load_scenario(path):
    """Read a scenario TOML file; a relative profile path is relative to the file (made absolute).

    Raises
    ------
    ScenarioError
        If the file is missing or malformed, or a key is unknown, mistyped or out of range;
        the message names the file and the key.
    """
    path = Path(path)
    label = shown_name(path, 120)  # a path may be megabytes long
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read the scenario file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{label}: a scenario file must be UTF-8 text (TOML), byte {exc.start} is not") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: malformed TOML: arrays or tables nested too deeply") from None
    return scenario_from_dict(data, source=label, base=path.parent, name=path.stem)


def scenario_from_dict(data, source="scenario", base=None, name="scenario"):
    """Build a :class:`Scenario` from nested dicts shaped like the TOML file."""
    values = {}
    _read_table(data, Scenario, "", source, values)
    if "road.roughness" in values and "road.iso_class" in values:
        raise ScenarioError(f"{source}: road.roughness and road.iso_class are both given: give one "
                            f"(roughness = {values['road.roughness']!r} m^3 would override class "
                            f"{values['road.iso_class']!r})")
    path = values.get("road.path")
    if path and base is not None and not Path(path).is_absolute():  # absolute: an FMU sees it from anywhere
        values["road.path"] = str(Path(base).absolute() / path)
    try:
        scenario = unflatten(values, name=name)
        if scenario.road.profile == "file":
            scenario.road.make_profile()  # read while loading: a missing or malformed file is an error of the scenario
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    return scenario


def _read_table(data, cls, prefix, source, values):
    """Check the keys and types of one TOML table against the schema; collect values by key."""
    fields = {f.name: (path, spec, sub) for path, f, spec, sub in walk(cls, prefix)}
    for key, value in data.items():
        if key not in fields:
            if not prefix:
                raise ScenarioError(f"{source}: unknown table [{shown_name(key)}] (known: {', '.join(fields)})")
            raise ScenarioError(f"{source}: unknown key {prefix}{shown_name(key)} (known: {', '.join(fields)})")
        path, spec, sub = fields[key]
        if sub is not None:
            if not isinstance(value, dict):
                raise ScenarioError(f"{source}: {path} must be a table, got {shown(value)}")
            _read_table(value, sub, path + ".", source, values)
            continue
        try:
            check_kind(path, spec["rule"].type, value)
        except ParameterError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
        values[path] = value


def check_kind(key, kind, value):
    """Raise :class:`ParameterError` unless ``value``, read from a file (TOML), has the type ``kind`` of
    parameter ``key``: a real takes an integer or a float (not a numeric string such as "0.1", not a
    bool), an integer only an integer, a string a string, a flag true or false."""
    ok = isinstance(value, kind) and not (isinstance(value, bool) and kind is not bool)
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok:
        raise ParameterError(f"{key} must be {_KINDS[kind]}, got {shown(value)}")


def paper_bump():
    """The built-in default of ``run``: the paper's Figure 2 bump test.

    10 m/s over the bump of eq. 53 (Am = 0.1 m, L = 5 m) after 1 s of flat road, Tp = 0.1 s,
    lambda = 0.05 s, 5 s simulated; the design assumes the class-C road at 10 m/s.
    """
    return unflatten({"road.profile": "bump", "road.speed": 10.0, "road.bump_height": 0.1, "road.bump_length": 5.0,
                      "road.bump_start": 1.0, "controller.delay": 0.05, "controller.preview": 0.1,
                      "simulation.duration": 5.0}, name="paper_bump")
