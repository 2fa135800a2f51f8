"""The parameter schema: every parameter's default, unit, description and rule, written once.

A parameter is a field of one of the settings dataclasses (``QuarterCar``, ``CostWeights``,
``RoadSettings``, ...), declared with :func:`parameter`; a nested table with :func:`table`.
Its key is its dotted path in a :class:`~suspension_preview.core.scenario.Scenario`
(``vehicle.sprung_mass``, ``controller.weights.control_force``). From these declarations come:

* the validation of every settings object (:class:`Settings`), with messages that name the key,
  the value and the rule;
* the TOML reading (types and keys) and the flatten/unflatten pair of :mod:`.scenario`;
* the FMUs' parameters: names (the keys), start values, units, descriptions and causality, for
  the keys that :data:`suspension_preview.fmi.parameters.FMUS_OF` gives to an FMU.

Adding a parameter is a field with :func:`parameter`, and, for an FMU to have it, its line in
that table.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar, Optional

from ..common.errors import MAX_SEED, SEED_RULE, ParameterError, check_seed, real_number, shown, with_unit

_SPEC = "suspension_preview.parameter"
_TABLE = "suspension_preview.table"


# --- rules ---------------------------------------------------------------------------------------

class Rule:
    """What a value must be. ``check(key, value, unit)`` returns the value in its canonical type or
    raises :class:`ParameterError` naming the key, the value and the rule (numbers with ``unit``, the
    parameter's FMI unit); ``describe(unit)`` completes "must be ..." (``text``: without a unit) and
    ``type`` is the Python type of the checked value."""

    type = object

    @property
    def text(self):
        return self.describe(None)

    def describe(self, unit):
        raise NotImplementedError

    def check(self, key, value, unit=None):
        raise NotImplementedError


@dataclass(frozen=True)
class Number(Rule):
    """A finite real number within ``[minimum, maximum]`` (``minimum`` itself excluded if ``strict``).

    Its messages name the bound that is broken, both numbers with the unit:
    ``controller.delay must be <= 10 s, got 50 s``.
    """

    minimum: float = -math.inf
    strict: bool = False
    maximum: float = math.inf

    type = float

    def minimum_text(self, unit):
        """``">= 10 kg"``: the lower bound as a message completes "must be"."""
        return f"{'>' if self.strict else '>='} {with_unit(self.minimum, unit)}"

    def maximum_text(self, unit):
        """``"<= 10000 kg"``: the upper bound as a message completes "must be"."""
        return f"<= {with_unit(self.maximum, unit)}"

    def describe(self, unit):
        parts = []
        if self.minimum > -math.inf:
            parts.append(self.minimum_text(unit))
        if self.maximum < math.inf:
            parts.append(self.maximum_text(unit))
        return " and ".join(parts) or "a finite real number"

    def check(self, key, value, unit=None):
        value = real_number(key, value)
        if not (value > self.minimum if self.strict else value >= self.minimum):
            raise ParameterError(f"{key} must be {self.minimum_text(unit)}, got {with_unit(value, unit)}")
        if not value <= self.maximum:
            raise ParameterError(f"{key} must be {self.maximum_text(unit)}, got {with_unit(value, unit)}")
        return value


@dataclass(frozen=True)
class Seed(Rule):
    """A seed of the random streams: a whole number from 0 to :data:`~.errors.MAX_SEED` (2^31 - 1, the
    largest FMI 2.0 Integer: every seed accepted is stored exactly by both FMU families)."""

    minimum: ClassVar[int] = 0
    maximum: ClassVar[int] = MAX_SEED  # the bounds of check_seed, for the native FMUs' tables

    type = int

    def describe(self, unit):
        return SEED_RULE

    def check(self, key, value, unit=None):
        return check_seed(key, value)


@dataclass(frozen=True)
class Choice(Rule):
    """One of a few strings (compared without case when ``fold_case``; stored as listed)."""

    options: tuple
    fold_case: bool = False
    shown: str = ""  # how the options are named in messages (default: listed)

    type = str

    def describe(self, unit):
        return f"one of {self.shown or ', '.join(self.options)}"

    def check(self, key, value, unit=None):
        if isinstance(value, str):
            for option in self.options:
                if value == option or (self.fold_case and value.upper() == option.upper()):
                    return option
        raise ParameterError(f"{key} must be {self.text}, got {shown(value)}")


@dataclass(frozen=True)
class Text(Rule):
    """Any string (``path``: a file name, relative to the scenario file it is read from)."""

    path: bool = False

    type = str

    def describe(self, unit):
        return "a string"

    def check(self, key, value, unit=None):
        if not isinstance(value, str):
            raise ParameterError(f"{key} must be a string, got {shown(value)}")
        return value


@dataclass(frozen=True)
class Flag(Rule):
    """True or false."""

    type = bool

    def describe(self, unit):
        return "true or false"

    def check(self, key, value, unit=None):
        if not isinstance(value, bool):
            raise ParameterError(f"{key} must be true or false, got {shown(value)}")
        return value


# --- declarations --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Same:
    """In an FMU, an unset optional parameter takes the value of the parameter ``key``."""

    key: str


@dataclass(frozen=True)
class Parameter:
    """One parameter of the schema.

    Attributes
    ----------
    key : str               dotted path in a Scenario, also the FMU variable name
    default : object        the paper's value (None: unset, see ``optional``)
    unit : str or None      FMI unit string of a real parameter
    description : str
    rule : Rule
    on_grid : bool          a length of time that must be a whole number of samples
    optional : bool         None is allowed (and is the default)
    fmu_none : object       what an FMU shows for None: a value, or :class:`Same`
    """

    key: str
    default: object
    unit: Optional[str]
    description: str
    rule: Rule
    on_grid: bool = False
    optional: bool = False
    fmu_none: object = None

    @property
    def type(self):
        """Python type of a value: float, int, str or bool."""
        return self.rule.type

    @property
    def name(self):
        """The field name: the last part of the key."""
        return self.key.rpartition(".")[2]

    def fmu_start(self):
        """Start value in an FMU (the default, with None encoded as ``fmu_none``)."""
        if self.default is not None:
            return self.default
        if isinstance(self.fmu_none, Same):
            return parameter_of(self.fmu_none.key).fmu_start()
        return self.fmu_none


def parameter(default, unit, description, rule, *, on_grid=False, fmu_none=None):
    """A dataclass field that is a parameter of the schema (see :class:`Parameter`)."""
    spec = dict(unit=unit, description=description, rule=rule, on_grid=on_grid,
                optional=default is None, fmu_none=fmu_none)
    return field(default=default, metadata={_SPEC: spec})


def table(cls):
    """A dataclass field holding a nested settings table of class ``cls``."""
    return field(default_factory=cls, metadata={_TABLE: cls})


class Settings:
    """Base of the settings dataclasses: validates every parameter field on construction.

    Subclasses set ``TABLE``, the dotted path of the table in a Scenario, so that messages
    name the full key and the unit (``vehicle.sprung_mass must be >= 10 kg, got -250 kg``).
    """

    TABLE: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            spec = f.metadata.get(_SPEC)
            value = getattr(self, f.name)
            if spec is None or (value is None and spec["optional"]):
                continue
            object.__setattr__(self, f.name, spec["rule"].check(f"{self.TABLE}.{f.name}", value, spec["unit"]))


# --- the tree ------------------------------------------------------------------------------------

def walk(cls, prefix=""):
    """Yield ``(path, field, spec or None, table class or None)`` over the fields of ``cls``."""
    for f in dataclasses.fields(cls):
        if _TABLE in f.metadata:
            yield prefix + f.name, f, None, f.metadata[_TABLE]
        elif _SPEC in f.metadata:
            yield prefix + f.name, f, f.metadata[_SPEC], None


def collect(cls, prefix=""):
    """Every :class:`Parameter` below settings class ``cls``, in declaration order."""
    out = []
    for path, f, spec, sub in walk(cls, prefix):
        if sub is not None:
            if sub.TABLE != path:
                raise TypeError(f"{sub.__name__}.TABLE is {sub.TABLE!r} but the table sits at {path!r}")
            out.extend(collect(sub, path + "."))
        else:
            out.append(Parameter(key=path, default=f.default, **spec))
    return out


_REGISTRY = {}


def register(root):
    """Record the parameters of the root settings class (the Scenario); returns them by key."""
    _REGISTRY.clear()
    _REGISTRY.update({p.key: p for p in collect(root)})
    return dict(_REGISTRY)


def check(key, value):
    """``value`` checked against the rule of parameter ``key`` (for code outside the settings classes)."""
    p = parameter_of(key)
    return p.rule.check(key, value, p.unit)


def parameter_of(key):
    """The :class:`Parameter` of ``key``; raises ParameterError for an unknown key."""
    try:
        return _REGISTRY[key]
    except KeyError:
        raise ParameterError(f"unknown parameter {shown(key)}") from None
