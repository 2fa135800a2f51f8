"""Sweep files: a base scenario, the axes varied over it, and what to compute in each cell.

A sweep file is TOML::

    mode = "analytic"                  # analytic | montecarlo | cosim | margin | paper
    base = "../paper_table1.toml"      # a scenario file (relative to this file), or [base] tables inline
    seeds = 200                        # montecarlo and paper only: runs per cell
    [axes]                             # the Cartesian product of these ...
    "controller.preview" = [0.0, 0.1, 0.3]
    "road.speed" = { start = 10.0, stop = 30.0, step = 5.0 }   # stop included
    "plant.delay" = { start = 0.0, stop = 0.5, num = 51 }      # num values, ends included
    [[zip]]                            # ... times each zip group, whose axes are varied together
    "controller.delay" = [0.0, 0.3]
    "plant.delay" = [0.3, 0.3]
    [[part]]                           # optional: the cells are the union of the parts' products
    name = "table1"
    axes = { "controller.preview" = [0.0, 0.1] }
    compute = "row"                    # paper only: what its cells compute, one of COMPUTES (default row)
An axis is any scenario key (see :mod:`.schema`). Everything is checked when the file is read,
before any work starts: unknown keys, empty axes, values that break a parameter's rule, and every
cell's scenario (a delay and a preview too long together, say); a sweep of more than
:data:`MAX_CELLS` cells needs ``allow_large``. Every message is one line that names the file, the
axis, the value and the rule.
"""

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..common.errors import MAX_SEED, SEED_RULE, ParameterError, ScenarioError, shown, shown_name
from ..core.scenario import PARAMETERS, Scenario, check_kind, flatten, load_scenario, scenario_from_dict

MODES = ("analytic", "montecarlo", "cosim", "margin", "paper")
SEEDED = ("montecarlo", "paper")  # the modes that take ``seeds``
#: What a part of a paper sweep may compute (:data:`.paper_cells.COMPUTE`).
COMPUTES = ("row", "passive", "bump", "passive_bump", "bump_seeds", "first_unstable")
MAX_CELLS = 1_000_000   # larger sweeps need --yes
MAX_SEEDS = 100_000     # montecarlo runs per cell
MAX_RANGE = 10_000_000  # values of one range axis
_TOP = ("mode", "base", "seeds", "axes", "zip", "part")
_PART = ("name", "axes", "zip", "compute")
_RANGE = ("start", "stop", "step", "num")
#: The tables whose values Scenario's own checks combine (the sample grid, the augmented size, the
#: step count); a cell's other tables are checked on their own.
_JOINT_TABLES = ("controller", "plant", "simulation")


@dataclass(frozen=True)
class Axis:
    """One axis of the product: one key, or several keys varied together (a zip group).

    ``keys`` are scenario keys; ``values`` holds one tuple per point, a value per key.
    """

    keys: tuple
    values: tuple

    @property
    def name(self):
        return " + ".join(self.keys)


@dataclass(frozen=True)
class Part:
    """A named product of axes (none: one cell, the base); ``compute`` is a paper sweep's (:data:`COMPUTES`)."""

    name: str
    axes: tuple
    compute: str = ""

    @property
    def size(self):
        return math.prod(len(a.values) for a in self.axes)

    def points(self):
        """Key -> value of each cell of this part, in product order (the last axis fastest)."""
        for combo in itertools.product(*(a.values for a in self.axes)):
            yield {k: v for axis, point in zip(self.axes, combo) for k, v in zip(axis.keys, point)}


@dataclass(frozen=True)
class Cell:
    """One cell: its index in the sweep, its part, the values of the swept keys and its part's ``compute``."""

    index: int
    part: str
    values: dict
    compute: str = ""


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: the base scenario, the parts, the mode and the seeds (montecarlo).

    ``source`` is the file it was read from (for messages).
    """

    base: Scenario
    parts: tuple
    mode: str = "analytic"
    seeds: int = 0
    source: str = "sweep"

    @property
    def size(self):
        """Number of cells."""
        return sum(p.size for p in self.parts)

    @property
    def keys(self):
        """The swept keys, in order of first appearance."""
        return tuple(dict.fromkeys(k for p in self.parts for a in p.axes for k in a.keys))

    @property
    def named_parts(self):
        """Whether the sweep has named parts (then results carry a ``part`` column)."""
        return len(self.parts) > 1 or self.parts[0].name != ""

    def cells(self):
        """Every :class:`Cell`, in order."""
        index = itertools.count()
        return [Cell(next(index), p.name, values, p.compute) for p in self.parts for values in p.points()]

    def scenario(self, cell, cache=None):
        """The scenario of ``cell`` (see :func:`cell_scenario`)."""
        return cell_scenario(self.base, cell.values, cache)

    def definition(self):
        """The sweep as plain data: the base's every key and the axes' values (what ``sweep.json`` shows)."""
        return {
            "mode": self.mode,
            "seeds": self.seeds if self.mode in SEEDED else None,
            "base": {"name": self.base.name, "values": flatten(self.base)},
            "parts": [{"name": p.name, "axes": [{"keys": list(a.keys), "values": [list(v) for v in a.values]}
                                                for a in p.axes], **({"compute": p.compute} if p.compute else {})}
                      for p in self.parts],
        }

    def digest(self):
        """SHA-256 of :meth:`definition`: two sweeps with the same cells and mode have the same digest."""
        text = json.dumps(self.definition(), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


def is_sweep_data(data):
    """Whether ``data`` (a TOML file read) has a top-level key of a sweep file (``mode``, ``base``, ``axes``,
    ...), which no scenario file has."""
    return isinstance(data, dict) and any(key in data for key in _TOP)


def load_sweep(path, allow_large=False):
    """Read and check a sweep file.

    Raises
    ------
    ScenarioError
        If the file or its base scenario is malformed, a key is unknown, an axis is empty or holds
        a value that breaks its rule, a cell's scenario is invalid, or the sweep has more than
        :data:`MAX_CELLS` cells and ``allow_large`` is false. The message names the file, the
        axis, the value and the rule.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the sweep file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: a sweep file must be UTF-8 text (TOML), byte {exc.start} is not") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: malformed TOML: arrays or tables nested too deeply") from None
    tables = {f.name for f in dataclasses.fields(Scenario)} - {"name"}
    if data and not is_sweep_data(data) and set(data) <= tables:
        raise ScenarioError(f"{path} is a scenario file, not a sweep: run it with `suspension-preview run {path}`, or "
                            f"name it as a sweep's base")
    return sweep_from_dict(data, source=str(path), base_dir=path.parent, name=path.stem, allow_large=allow_large)


def sweep_from_dict(data, source="sweep", base_dir=None, name="sweep", allow_large=False):
    """Build and check a :class:`Sweep` from nested dicts shaped like the TOML file (see :func:`load_sweep`)."""
    def fail(message):
        raise ScenarioError(f"{source}: {message}")

    _known(data, _TOP, "", fail)
    mode = data.get("mode", "analytic")
    if mode not in MODES:
        fail(f"mode must be one of {', '.join(MODES)}, got {shown(mode)}")
    seeds = data.get("seeds")
    if mode in SEEDED:
        if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
            fail(f"seeds must be an integer from 1 to {MAX_SEEDS} (runs per cell) with mode = {mode!r}, "
                 f"got {shown(seeds)}")
    elif seeds is not None:
        fail(f"seeds is used only with mode = 'montecarlo' or 'paper', got it with mode = {mode!r}")
    base = _base(data.get("base"), source, base_dir, name, fail)

    shared = _axes(data.get("axes", {}), data.get("zip", []), "", fail)
    raw_parts = data.get("part", [])
    if not isinstance(raw_parts, list) or not all(isinstance(p, dict) for p in raw_parts):
        fail(f"part must be an array of tables ([[part]]), got {shown(raw_parts)}")
    parts = []
    for i, raw in enumerate(raw_parts):
        _known(raw, _PART, f"part[{i}].", fail)
        part_name = raw.get("name", f"part{i + 1}")
        if not isinstance(part_name, str) or not part_name or not part_name.replace("_", "").replace("-", "").isalnum():
            fail(f"part[{i}].name must be a non-empty name of letters, digits, '-' and '_', got {shown(part_name)}")
        if part_name in (p.name for p in parts):
            fail(f"part[{i}].name {part_name!r} is given twice")
        own = _axes(raw.get("axes", {}), raw.get("zip", []), f"part {part_name}: ", fail)
        _distinct(shared + own, f"part {part_name}: ", fail)
        parts.append(Part(part_name, tuple(shared + own), _compute(raw, mode, f"part[{i}]", fail)))
    if not parts:
        parts = [Part("", tuple(shared), "row" if mode == "paper" else "")]
    if mode != "paper" and not any(p.axes for p in parts):
        fail("no axes: give [axes], [[zip]] or [[part]] tables with at least one axis")

    sweep = Sweep(base=base, parts=tuple(parts), mode=mode, seeds=seeds or 0, source=source)
    if sweep.size > MAX_CELLS and not allow_large:
        sizes = " x ".join(f"{len(a.values)} ({a.name})" for a in max(sweep.parts, key=lambda p: p.size).axes)
        fail(f"{sweep.size} cells (largest part: {sizes}) is over {MAX_CELLS}; give --yes to run it")
    _check_cells(sweep, fail)
    if mode == "montecarlo":
        _check_run_seeds(sweep, fail)
    return sweep


def _compute(raw, mode, where, fail):
    """A part's ``compute``: one of :data:`COMPUTES` in a paper sweep (default ``row``), none in the others."""
    value = raw.get("compute", "row" if mode == "paper" else "")
    if mode != "paper" and value:
        fail(f"{where}.compute is used only with mode = 'paper', got it with mode = {mode!r}")
    if mode == "paper" and value not in COMPUTES:
        fail(f"{where}.compute must be one of {', '.join(COMPUTES)}, got {shown(value)}")
    return value


def _check_run_seeds(sweep, fail):
    """Run i of a montecarlo cell has the seeds road.seed + i and noise.seed + i: the last must be a seed too."""
    base = flatten(sweep.base)
    for key in ("road.seed", "noise.seed"):
        largest = max(max((point[a.keys.index(key)] for a in p.axes if key in a.keys for point in a.values),
                          default=base[key]) for p in sweep.parts)
        if largest + sweep.seeds - 1 > MAX_SEED:
            fail(f"{key} must be <= {MAX_SEED - sweep.seeds + 1} with seeds = {sweep.seeds} (run i uses {key} + i, "
                 f"{SEED_RULE}), got {largest}")


def _known(data, known, prefix, fail):
    if not isinstance(data, dict):
        fail(f"{prefix.rstrip('.') or 'the sweep'} must be a table, got {shown(data)}")
    for key in data:
        if key not in known:
            fail(f"unknown key {prefix}{shown_name(key)} (known: {', '.join(known)})")


def _base(raw, source, base_dir, name, fail):
    """The base scenario: a scenario file (relative to the sweep file) or inline scenario tables."""
    if raw is None:
        return Scenario(name=name)
    if isinstance(raw, str):
        path = Path(raw)
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        try:
            return load_scenario(path)
        except ScenarioError as exc:
            fail(f"base: {exc}")
    if isinstance(raw, dict):
        try:
            return scenario_from_dict(raw, source="base", base=base_dir, name=name)
        except ScenarioError as exc:
            fail(str(exc))
    fail(f"base must be a scenario file name or a table of scenario tables, got {shown(raw)}")


def _axes(raw_axes, raw_zips, where, fail):
    """The independent axes and the zip groups of one product."""
    if not isinstance(raw_axes, dict):
        fail(f"{where}axes must be a table of key = values, got {shown(raw_axes)}")
    if not isinstance(raw_zips, list) or not all(isinstance(z, dict) for z in raw_zips):
        fail(f"{where}zip must be an array of tables ([[zip]]), got {shown(raw_zips)}")
    axes = [Axis((key,), tuple((v,) for v in values)) for key, values in _columns(raw_axes, where, fail)]
    for i, raw in enumerate(raw_zips):
        columns = _columns(raw, f"{where}zip[{i}]: ", fail)
        if not columns:
            fail(f"{where}zip[{i}] is empty: give two or more axes varied together")
        lengths = {key: len(values) for key, values in columns}
        if len(set(lengths.values())) != 1:
            fail(f"{where}zip[{i}]: the axes of a zip group need the same number of values, got "
                 + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        axes.append(Axis(tuple(k for k, _ in columns), tuple(zip(*(v for _, v in columns)))))
    _distinct(axes, where, fail)
    for axis in axes:
        seen = set()
        for point in axis.values:
            if point in seen:
                fail(f"{where}axis {axis.name}: value {shown(point if len(point) > 1 else point[0])} is given "
                     f"twice")
            seen.add(point)
    return axes


def _distinct(axes, where, fail):
    seen = set()
    for axis in axes:
        for key in axis.keys:
            if key in seen:
                fail(f"{where}axis {key} is given twice (an axis may appear once, in [axes] or one zip group)")
            seen.add(key)


def _columns(table, where, fail):
    """``(key, values)`` of a table of axes; nested tables spell dotted keys (``controller.delay``)."""
    out = []

    def visit(node, prefix):
        for name, value in node.items():
            key = f"{prefix}{name}"
            if isinstance(value, dict) and not (value and set(value) <= set(_RANGE)):
                visit(value, key + ".")
            else:
                out.append((key, _values(key, value, where, fail)))
    visit(table, "")
    return out


def _values(key, raw, where, fail):
    """The checked values of axis ``key``: a list, or a range table."""
    if key not in PARAMETERS:
        fail(f"{where}unknown axis {shown_name(key)}: an axis is a scenario key such as controller.delay")
    if isinstance(raw, dict):
        raw = _range(key, raw, where, fail)
    if not isinstance(raw, list):
        fail(f"{where}axis {key} must be a list of values or a range table {{start, stop, step or num}}, "
             f"got {shown(raw)}")
    if not raw:
        fail(f"{where}axis {key} is empty: give at least one value")
    p = PARAMETERS[key]
    values = []
    for value in raw:
        try:
            check_kind(key, p.type, value)  # as in a scenario file: 0.1, not "0.1"
            values.append(p.rule.check(key, value, p.unit))
        except ParameterError as exc:
            fail(f"{where}axis {key}, value {shown(value)}: {exc}")
    return values


def _range(key, raw, where, fail):
    """``{start, stop, step}`` (stop included when on the grid) or ``{start, stop, num}``."""
    for name in ("start", "stop"):
        if name not in raw:
            fail(f"{where}axis {key}: a range needs start, stop and one of step or num; {name} is missing")
    if ("step" in raw) == ("num" in raw):
        fail(f"{where}axis {key}: a range needs exactly one of step or num, got {', '.join(raw)}")
    numbers = {}
    for name, value in raw.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            fail(f"{where}axis {key}: range {name} must be a finite number, got {shown(value)}")
        numbers[name] = value
    start, stop = numbers["start"], numbers["stop"]
    if stop < start:
        fail(f"{where}axis {key}: range stop must be >= start ({start!r}), got {stop!r}")
    if "num" in numbers:
        num = numbers["num"]
        if not isinstance(num, int) or not 1 <= num <= MAX_RANGE:
            fail(f"{where}axis {key}: range num must be an integer from 1 to {MAX_RANGE}, got {shown(num)}")
        if num == 1:
            return [start]
        step = (stop - start) / (num - 1)
    else:
        step = numbers["step"]
        if not step > 0:
            fail(f"{where}axis {key}: range step must be > 0, got {shown(step)}")
        count = math.floor((stop - start) / step * (1 + 1e-12) + 1e-9) + 1
        if count > MAX_RANGE:
            fail(f"{where}axis {key}: range of {count} values is over {MAX_RANGE}")
        num = count
    integral = all(isinstance(numbers[n], int) for n in numbers if n != "num") and "step" in numbers
    # start + k step, rounded to 12 digits: 0.1 * 3 is 0.3, not 0.30000000000000004
    return [start + k * step if integral else float(f"{start + k * step:.12g}") for k in range(num)]


def cell_scenario(base, values, cache=None):
    """``base`` with the key -> value pairs ``values`` (as ``base.replace(values)``, faster).

    ``cache`` (a dict kept between calls) holds the tables already built, so that cells that share
    a table's values share its object and its checks.
    """
    return dataclasses.replace(base, **{t: obj for t, (_, obj) in _tables(base, values, cache).items()})


def _tables(base, values, cache=None):
    """Table name -> (token, settings object) of the tables that ``values`` change."""
    cache = {} if cache is None else cache
    tables = {}
    for key, value in values.items():
        table, _, rest = key.partition(".")
        tables.setdefault(table, {})[rest] = value
    changed = {}
    for table, inner in tables.items():
        token = (table, tuple(inner.items()))
        if token not in cache:
            cache[token] = _replaced(getattr(base, table), inner)
        changed[table] = (token, cache[token])
    return changed


def _replaced(settings, values):
    """A copy of the settings table ``settings`` with ``values`` (dotted names inside it) changed."""
    fields, tables = {}, {}
    for name, value in values.items():
        head, _, rest = name.partition(".")
        if rest:
            tables.setdefault(head, {})[rest] = value
        else:
            fields[head] = value
    for head, inner in tables.items():
        fields[head] = _replaced(getattr(settings, head), inner)
    return dataclasses.replace(settings, **fields)


def _check_cells(sweep, fail):
    """Build every cell's scenario once: a combination can break a rule that each value keeps."""
    cache, checked = {}, set()
    for cell in sweep.cells():
        try:
            tables = _tables(sweep.base, cell.values, cache)
            joint = tuple(tables.get(t, (None,))[0] for t in _JOINT_TABLES)
            if joint not in checked:
                dataclasses.replace(sweep.base, **{t: obj for t, (_, obj) in tables.items()})
                checked.add(joint)
        except ParameterError as exc:
            key = str(exc).split(" ", 1)[0]  # messages start with the key they judge
            axis = f"axis {key}, value {shown(cell.values[key])} " if key in cell.values else ""
            fail(f"{axis}(cell {cell.index}: {_shown_values(cell.values)}): {exc}")
    if "road.iso_class" in sweep.keys and sweep.base.road.roughness is not None:
        fail(f"axis road.iso_class has no effect: the base sets road.roughness = {sweep.base.road.roughness!r} "
             f"m^3, which overrides it")


def _shown_values(values):
    return ", ".join(f"{k} = {shown(v)}" for k, v in values.items())
