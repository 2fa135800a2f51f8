"""Scenario files: TOML tables ``[vehicle] [road] [controller] [noise] [plant] [simulation]``.

Every key is optional and defaults to the paper's value; unknown keys and wrong types are
errors that name the file and the key. See README.md for the format.
"""

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from .cost import CostWeights
from .errors import ParameterError, ScenarioError, check_nonnegative, check_positive, steps_of
from .road import BumpRoad, MeasuredRoad, RandomRoad, roughness_of_class
from .vehicle import QuarterCar

PROFILES = ("random", "bump", "file")


@dataclass(frozen=True)
class RoadSettings:
    """The road: its profile and the speed and roughness the design assumes (SI units).

    ``roughness`` (Gd(n0), m^3) overrides ``iso_class`` when given.
    """

    profile: str = "random"
    speed: float = 20.0
    iso_class: str = "C"
    roughness: Optional[float] = None
    seed: int = 1
    bump_height: float = 0.1
    bump_length: float = 5.0
    bump_start: float = 1.0
    path: str = ""

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ParameterError(f"road.profile must be one of {', '.join(PROFILES)}, got {self.profile!r}")
        object.__setattr__(self, "speed", check_positive("road.speed", self.speed))
        roughness_of_class(self.iso_class)
        if self.roughness is not None:
            object.__setattr__(self, "roughness", check_positive("road.roughness", self.roughness))
        _check_seed("road.seed", self.seed)
        if self.profile == "bump":
            BumpRoad(self.bump_height, self.bump_length, self.speed, self.bump_start)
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
class ControllerSettings:
    """Sample time Ts, the delay and preview the design assumes (s), and the cost weights."""

    sample_time: float = 0.01
    delay: float = 0.05
    preview: float = 0.3
    weights: CostWeights = field(default_factory=CostWeights)

    def __post_init__(self):
        ts = check_positive("sample_time", self.sample_time)
        object.__setattr__(self, "sample_time", ts)
        object.__setattr__(self, "delay", check_nonnegative("delay", self.delay))
        object.__setattr__(self, "preview", check_nonnegative("preview", self.preview))
        steps_of("delay", self.delay, ts)
        steps_of("preview", self.preview, ts)

    @property
    def delay_steps(self):
        """``l = lambda / Ts``."""
        return steps_of("delay", self.delay, self.sample_time)

    @property
    def preview_steps(self):
        """``Np = Tp / Ts``."""
        return steps_of("preview", self.preview, self.sample_time)


@dataclass(frozen=True)
class NoiseSettings:
    """White-noise intensities of the sensors (two-sided; the design assumes the same).

    ``suspension_travel`` (m^2 s), ``body_acceleration`` (m^2/s^3), ``preview`` (m^2/s, the
    look-ahead sensor's eta); ``seed`` of the sensor noise streams.
    """

    suspension_travel: float = 4.76e-4
    body_acceleration: float = 0.25
    preview: float = 5.06e-4
    seed: int = 2

    def __post_init__(self):
        for name in ("suspension_travel", "body_acceleration", "preview"):
            object.__setattr__(self, name, check_positive(f"noise.{name}", getattr(self, name)))
        _check_seed("noise.seed", self.seed)


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; the defaults are the paper's random-road case (Tp = 0.3 s, lambda = 0.05 s).

    ``plant_delay`` (s) is the true actuator delay; None means the design's delay.
    ``duration`` (s) is the simulated time.
    """

    vehicle: QuarterCar = field(default_factory=QuarterCar)
    road: RoadSettings = field(default_factory=RoadSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    noise: NoiseSettings = field(default_factory=NoiseSettings)
    plant_delay: Optional[float] = None
    duration: float = 10.0
    name: str = "paper"

    def __post_init__(self):
        if self.plant_delay is not None:
            object.__setattr__(self, "plant_delay", check_nonnegative("plant.delay", self.plant_delay))
            steps_of("plant.delay", self.plant_delay, self.controller.sample_time)
        object.__setattr__(self, "duration", check_positive("simulation.duration", self.duration))
        steps_of("simulation.duration", self.duration, self.controller.sample_time)

    @property
    def true_delay(self):
        """The plant's actuator delay (s)."""
        return self.controller.delay if self.plant_delay is None else self.plant_delay

    @property
    def steps(self):
        """Number of samples in ``duration``."""
        return steps_of("simulation.duration", self.duration, self.controller.sample_time)

    def replace(self, **changes):
        """A copy with top-level fields or dotted fields changed, e.g. ``controller__delay=0.1``."""
        nested = {}
        for key, value in changes.items():
            if "__" in key:
                table, name = key.split("__", 1)
                nested.setdefault(table, {})[name] = value
        top = {k: v for k, v in changes.items() if "__" not in k}
        for table, values in nested.items():
            top[table] = dataclasses.replace(getattr(self, table), **values)
        return dataclasses.replace(self, **top)


# --- reading TOML ------------------------------------------------------------------------------

_FLOAT, _INT, _STR = "a number", "an integer", "a string"
_SCHEMA = {
    "vehicle": {f.name: _FLOAT for f in dataclasses.fields(QuarterCar)},
    "road": {"profile": _STR, "speed": _FLOAT, "iso_class": _STR, "roughness": _FLOAT, "seed": _INT,
             "bump_height": _FLOAT, "bump_length": _FLOAT, "bump_start": _FLOAT, "path": _STR},
    "controller": {"sample_time": _FLOAT, "delay": _FLOAT, "preview": _FLOAT, "weights": "table"},
    "weights": {f.name: _FLOAT for f in dataclasses.fields(CostWeights)},
    "noise": {"suspension_travel": _FLOAT, "body_acceleration": _FLOAT, "preview": _FLOAT, "seed": _INT},
    "plant": {"delay": _FLOAT},
    "simulation": {"duration": _FLOAT},
}


def load_scenario(path):
    """Read a scenario TOML file; relative profile paths are relative to the file.

    Raises
    ------
    ScenarioError
        If the file is missing or malformed, or a key is unknown, mistyped or out of range;
        the message names the file and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    return scenario_from_dict(data, source=str(path), base=path.parent, name=path.stem)


def scenario_from_dict(data, source="scenario", base=None, name="scenario"):
    """Build a :class:`Scenario` from nested dicts shaped like the TOML file."""
    tables = {}
    for table, values in data.items():
        if table not in _SCHEMA or table == "weights":
            known = ", ".join(t for t in _SCHEMA if t != "weights")
            raise ScenarioError(f"{source}: unknown table [{table}] (known: {known})")
        if not isinstance(values, dict):
            raise ScenarioError(f"{source}: {table} must be a table, got {values!r}")
        tables[table] = _typed(source, table, values)
    if "weights" in tables.get("controller", {}):
        tables["controller"]["weights"] = _typed(source, "controller.weights", tables["controller"]["weights"],
                                                 schema="weights")
    road = dict(tables.get("road", {}))
    if road.get("path") and base is not None and not Path(road["path"]).is_absolute():
        road["path"] = str(Path(base) / road["path"])
    controller = dict(tables.get("controller", {}))
    try:
        weights = CostWeights(**controller.pop("weights", {}))
        scenario = Scenario(
            vehicle=QuarterCar(**tables.get("vehicle", {})),
            road=RoadSettings(**road),
            controller=ControllerSettings(weights=weights, **controller),
            noise=NoiseSettings(**tables.get("noise", {})),
            plant_delay=tables.get("plant", {}).get("delay"),
            duration=tables.get("simulation", {}).get("duration", 10.0),
            name=name,
        )
        if scenario.road.profile == "file":
            scenario.road.make_profile()  # a missing or malformed file is an input error, now
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    return scenario


def _typed(source, table, values, schema=None):
    allowed = _SCHEMA[schema or table]
    for key, value in values.items():
        if key not in allowed:
            raise ScenarioError(f"{source}: unknown key {table}.{key} (known: {', '.join(allowed)})")
        kind = allowed[key]
        ok = {
            _FLOAT: isinstance(value, (int, float)) and not isinstance(value, bool),
            _INT: isinstance(value, int) and not isinstance(value, bool),
            _STR: isinstance(value, str),
            "table": isinstance(value, dict),
        }[kind]
        if not ok:
            raise ScenarioError(f"{source}: {table}.{key} must be {kind}, got {value!r}")
    return dict(values)


def _check_seed(name, seed):
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"{name} must be a non-negative integer, got {seed!r}")


def paper_bump():
    """The built-in default of ``run``: the paper's Figure 2 bump test.

    10 m/s over the bump of eq. 53 (Am = 0.1 m, L = 5 m) after 1 s of flat road, Tp = 0.1 s,
    lambda = 0.05 s, 5 s simulated; the design assumes the class-C road at 10 m/s.
    """
    return Scenario(road=RoadSettings(profile="bump", speed=10.0, bump_height=0.1, bump_length=5.0, bump_start=1.0),
                    controller=ControllerSettings(delay=0.05, preview=0.1), duration=5.0, name="paper_bump")
