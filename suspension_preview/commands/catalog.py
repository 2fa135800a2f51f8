"""The scenarios a command knows by name, and how a command's scenario argument is read.

``run``, ``design`` and ``export`` take one scenario: a TOML file, or a name. Without one they all
use the built-in default :data:`DEFAULT`, ``paper_bump``, the paper's Figure 2 bump test (10 m/s,
Tp = 0.1 s, lambda = 0.05 s, 5 s). A name is a built-in scenario (:data:`BUILT_IN`) or a file
shipped in the ``scenarios/`` folder (``scenarios/paper_table1.toml`` is ``paper_table1``); a file
of that name in the current folder comes first. ``suspension-preview --list-scenarios`` lists the
names with a line each (:func:`listing`). A sweep file given where a scenario is expected is
refused in one line that names the ``sweep`` command.
"""

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..common.errors import ScenarioError, shown_name
from ..core.scenario import Scenario, load_scenario, paper_bump
from ..sweeps.sweep_file import is_sweep_data

#: The scenario of every command that takes one and is given none.
DEFAULT = "paper_bump"
#: Name -> (the scenario, a line that says what it is).
BUILT_IN = {
    "paper_bump": (paper_bump, "Figure 2 of the paper: the bump of eq. 53 (Am = 0.1 m, L = 5 m) at 10 m/s, "
                               "Tp = 0.1 s, lambda = 0.05 s, 5 s"),
}
SOURCE_BUILT_IN = "built-in"


@dataclass(frozen=True)
class Chosen:
    """A command's scenario and where it came from: ``built-in``, or the path of its file."""

    scenario: Scenario
    source: str

    @property
    def line(self):
        """``scenario: NAME (built-in)`` or ``scenario: NAME (PATH)``, the first line a command prints."""
        return f"scenario: {self.scenario.name} ({shown_name(self.source, 120)})"


def scenarios_dir():
    """The folder of the shipped scenario files: installed beside the package, or ``scenarios/`` of a
    checkout; None if neither is there."""
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "scenarios", package.parent / "scenarios"):
        if candidate.is_dir():
            return candidate
    return None


def shipped(folder=""):
    """``(name, path, description)`` of every ``*.toml`` in ``folder`` of :func:`scenarios_dir`, by name.

    The description is the first line of the file's leading comment.
    """
    root = scenarios_dir()
    if root is None or not (root / folder).is_dir():
        return []
    return [(path.stem, path, _description(path)) for path in sorted((root / folder).glob("*.toml"))]


def _description(path):
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            return ""
        if line.strip("# "):
            return line.lstrip("#").strip()
    return ""


def choose(text):
    """The scenario a command is given: ``text`` is None (the default), a file, or a name.

    Raises
    ------
    ScenarioError
        If the file cannot be read as a scenario (a sweep file: in one line that names the
        ``sweep`` command), or ``text`` is neither a file nor a known name.
    """
    if text is None:
        return _built_in(DEFAULT)
    if Path(text).exists():
        return Chosen(load(text), str(text))
    if text in BUILT_IN:
        return _built_in(text)
    named = {name: path for name, path, _ in shipped()}
    if text in named:
        return Chosen(load(named[text]), str(named[text]))
    sweeps = {name: path for name, path, _ in shipped("sweeps")}
    if text in sweeps:
        raise ScenarioError(f"{text} is a sweep, not a scenario: run it with `suspension-preview sweep "
                            f"{sweeps[text]}`")
    if not text.endswith(".toml") and "/" not in text:
        raise ScenarioError(f"{shown_name(text)}: no such scenario file, and no scenario of that name "
                            f"(`suspension-preview --list-scenarios` lists them)")
    return Chosen(load(text), str(text))


def _built_in(name):
    return Chosen(BUILT_IN[name][0](), SOURCE_BUILT_IN)


def load(path):
    """:func:`~.scenario.load_scenario`, but a sweep file is refused in one line that says to use ``sweep``."""
    try:
        return load_scenario(path)
    except ScenarioError:
        if _is_sweep_file(path):
            label = shown_name(path, 120)
            raise ScenarioError(f"{label} is a sweep file, not a scenario: run it with `suspension-preview sweep "
                                f"{label}`") from None
        raise


def _is_sweep_file(path):
    try:
        return is_sweep_data(tomllib.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, ValueError, RecursionError):  # unreadable, not UTF-8, not TOML: load_scenario said so
        return False


def listing():
    """The lines of ``--list-scenarios``: the built-in scenarios, the shipped scenario files, the shipped sweeps."""
    width = max([len(n) for n in BUILT_IN] + [len(n) for n, _, _ in shipped() + shipped("sweeps")]) + 2
    lines = ["built-in (the default of run, design and export when no scenario is given: "
             f"{DEFAULT}):"]
    lines += [f"  {name:<{width}}{description}" for name, (_, description) in BUILT_IN.items()]
    files = shipped()
    if files:
        lines.append(f"shipped in {scenarios_dir()} (give the name or the file):")
        lines += [f"  {name:<{width}}{description}" for name, _, description in files]
    sweeps = shipped("sweeps")
    if sweeps:
        lines.append(f"sweeps shipped in {scenarios_dir() / 'sweeps'} (suspension-preview sweep FILE):")
        lines += [f"  {name:<{width}}{description}" for name, _, description in sweeps]
    return lines
