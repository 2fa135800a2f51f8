"""The project's exceptions, all under :class:`SuspensionPreviewError`, and the shared input checks.

Built-in types are kept where they fit: a bad value is a :class:`ParameterError`, which is a
``ValueError``. Every message names the parameter, the value and the rule, a number with its
unit, e.g. ``vehicle.sprung_mass must be >= 10 kg, got -250 kg``.
"""

import numbers
from contextlib import contextmanager

import numpy as np


class SuspensionPreviewError(Exception):
    """Base class of the project's own errors."""


class ParameterError(SuspensionPreviewError, ValueError):
    """A parameter value breaks its rule."""


class DesignError(ParameterError):
    """Parameters that each keep their rule but together leave a Riccati equation of the design without
    a stabilizing solution in floating point (extreme corners of the accepted box)."""


class ScenarioError(ParameterError):
    """A scenario file is malformed, or one of its keys is unknown or of the wrong type."""


class ProfileEndError(SuspensionPreviewError):
    """A measured profile is shorter than the distance the run needs."""


class EstimateError(SuspensionPreviewError):
    """The controller's state estimate became non-finite (no finite command can follow from it)."""


class FmuBuildError(SuspensionPreviewError):
    """An FMU could not be built, or a built FMU fails validation."""


class FmuFolderError(FmuBuildError):
    """The folder for the FMUs cannot be used: it is a file, or it cannot be made."""


class FmuError(SuspensionPreviewError):
    """A user-facing failure inside an FMU: logged without a traceback."""


class CosimError(SuspensionPreviewError):
    """A co-simulation stopped.

    Attributes
    ----------
    result : Result or None   the rows computed before it stopped
    instance : str or None    the FMU instance that failed; None when no single one did (an exchange)
    phase : str or None       what was running: ``fmi2Instantiate``, ``initialization``, ``initial exchange``,
                              ``exitInitializationMode``, ``exchange``, ``doStep``, ``terminate``
    time : float or None      communication point of the failing exchange or step (s)
    interrupted : bool        the user interrupted the run (Ctrl-C)
    log : list of (instance, status, message)
                              the FMUs' own non-OK messages logged while the run failed
    """

    interrupted = False

    def __init__(self, message, result=None, instance=None, phase=None, time=None, log=()):
        super().__init__(message)
        self.result = result
        self.instance = instance
        self.phase = phase
        self.time = time
        self.log = list(log)


class CosimInterrupted(CosimError):
    """The user interrupted a co-simulation (SIGINT or SIGTERM, attribute ``signum``); ``result`` holds the
    completed rows."""

    interrupted = True

    def __init__(self, message, result=None, instance=None, phase=None, time=None, log=(), signum=2):
        super().__init__(message, result, instance, phase, time, log)
        self.signum = signum


class Interrupted(SuspensionPreviewError):
    """Work stopped by SIGINT (Ctrl-C) or SIGTERM (``signum``) after what was done was written."""

    def __init__(self, message, signum=2):
        super().__init__(message)
        self.signum = signum


class WorkerError(SuspensionPreviewError):
    """A worker process of a command ended before it returned its result (killed, out of memory)."""


class OutputError(SuspensionPreviewError):
    """An output folder that cannot take a result set: a file, or a folder holding other files."""


class OutputBusyError(OutputError):
    """Another run is writing into the same output folder (it holds the folder's lock)."""


class SweepError(SuspensionPreviewError):
    """A sweep cannot start: its output folder holds another sweep, or its cluster cannot be reached."""


class WiringError(SuspensionPreviewError):
    """A system's connections name an unknown instance or variable, or cannot be ordered."""


class AlgebraicLoopError(WiringError):
    """Outputs that depend on each other through direct feedthrough."""


class SspError(SuspensionPreviewError):
    """An SSP file that cannot be run: malformed, a missing FMU, a connection to an unknown variable, a type or
    unit mismatch, an algebraic loop; the message names the file and the element."""


class ArchiveError(SuspensionPreviewError):
    """A zip archive (an FMU, an SSP file) refused before anything is unpacked from it: a member name that
    would leave its folder, a link, a size or ratio over its limit, XML with a DTD; the message names the
    archive and the member (:mod:`.fmi.archive`)."""


class FmuLoadError(CosimError):
    """An FMU whose binary for this platform is missing or cannot be loaded (not a shared object, another
    architecture); the message names the FMU and the binary."""


def shown(value, limit=60):
    """``repr(value)``, shortened to about ``limit`` characters for messages (a value may be megabytes long)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit - 20]}...{text[-12:]} ({len(text)} characters)"


def shown_name(text, limit=60):
    """A name (a key, a path) as it stands, shortened to about ``limit`` characters for messages."""
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit - 20]}...{text[-12:]} ({len(text)} characters)"


@contextmanager
def naming(path):
    """Re-raise an ``OSError`` of the body that names no file (a write to a disk that filled up: ``No space
    left on device``) as one naming ``path``."""
    try:
        yield
    except OSError as exc:
        if exc.filename is not None:
            raise
        raise type(exc)(exc.errno, exc.strerror or str(exc), str(path)) from None


def number_text(value):
    """A real number as messages show it: Python's shortest ``repr`` without a trailing ".0"
    (``50.0`` -> ``50``, ``0.1`` -> ``0.1``, ``1e-300`` -> ``1e-300``), so that it reads as the
    user wrote it and still names the exact value."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def unit_suffix(unit):
    """What follows a number in messages: " " and the unit as in the FMU variables (" s", " N.s/m"),
    nothing for a dimensionless value (unit None, "" or "1")."""
    return f" {unit}" if unit not in (None, "", "1") else ""


def with_unit(value, unit):
    """``number_text(value)`` and its unit (``50 s``, ``10000 N.s/m``; ``0.5`` without one)."""
    return number_text(value) + unit_suffix(unit)


def check_positive(name, value, unit=None):
    """Return ``value`` as a float if it is finite and > 0, else raise :class:`ParameterError` (with ``unit``)."""
    value = real_number(name, value)
    if not value > 0.0:
        raise ParameterError(f"{name} must be > {with_unit(0.0, unit)}, got {with_unit(value, unit)}")
    return value


def check_nonnegative(name, value, unit=None):
    """Return ``value`` as a float if it is finite and >= 0, else raise :class:`ParameterError` (with ``unit``)."""
    value = real_number(name, value)
    if not value >= 0.0:
        raise ParameterError(f"{name} must be >= {with_unit(0.0, unit)}, got {with_unit(value, unit)}")
    return value


def real_number(name, value):
    """Return ``value`` as a float if it is a finite real number, else raise :class:`ParameterError`.

    A bool, a string (even ``"0.1"``: a scenario file refuses it too) or an array is not a real number.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)) or np.ndim(value) != 0:
        raise ParameterError(f"{name} must be a real number, got {shown(value)}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number, got {shown(value)}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise ParameterError(f"{name} must be finite, got {shown(value)}")
    return value


#: The largest seed. A seed is an FMU parameter, and an FMI 2.0 Integer is a 32-bit signed int: the
#: seeds both FMU families store exactly (and the Python core, which takes any size, too) are
#: 0 .. 2^31 - 1. A larger one would wrap around on its way into an FMU (2^32 + 1 would be 1).
MAX_SEED = 2**31 - 1
#: The most samples a run may take (simulation.duration / controller.sample_time); a saved state's step count is
#: checked against it.
MAX_STEPS = 100_000_000
SEED_RULE = f"a whole number from 0 to {MAX_SEED}"


def check_seed(name, seed):
    """Return ``seed`` as an int if it is a whole number from 0 to :data:`MAX_SEED` (an int, a numpy
    integer or a float without fraction; not a bool), else raise :class:`ParameterError`."""
    if isinstance(seed, float) and seed.is_integer():
        seed = int(seed)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or not 0 <= seed <= MAX_SEED:
        raise ParameterError(f"{name} must be {SEED_RULE}, got {shown(seed)}")
    return int(seed)


def check_record(name, value, keys):
    """Return ``value`` if it is a dict with exactly the string ``keys`` (a record of a saved state),
    else raise :class:`ParameterError` naming what is missing or extra."""
    if not isinstance(value, dict):
        raise ParameterError(f"{name} must be a record of {', '.join(keys)}, got {shown(value)}")
    missing, extra = [k for k in keys if k not in value], [k for k in value if k not in keys]
    if missing or extra:
        raise ParameterError(f"{name} must hold exactly {', '.join(keys)}; missing {missing}, extra "
                             f"{[shown_name(k) for k in extra[:5]]}")
    return value


def check_count(name, value, minimum, maximum):
    """Return ``value`` if it is an integer (not a bool) within ``minimum .. maximum``, else raise
    :class:`ParameterError` (a restored counter, ring head or flag)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not minimum <= value <= maximum:
        raise ParameterError(f"{name} must be an integer within {minimum}..{maximum}, got {shown(value)}")
    return int(value)


def check_reals(name, values, count):
    """Return ``values`` as a float array if it is a list of ``count`` real numbers (NaN and inf
    allowed: a restored signal), else raise :class:`ParameterError`."""
    if (not isinstance(values, list) or len(values) != count or
            any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values)):
        raise ParameterError(f"{name} must be a list of {count} numbers, got {shown(values)}")
    return np.array(values, dtype=float)


def steps_of(name, duration, sample_time):
    """Return ``duration / sample_time`` as a whole number of samples.

    Raises :class:`ParameterError` unless ``duration >= 0`` lies on the sample grid to 1e-9
    relative (relative to the duration, or to one sample for durations under one sample).
    """
    duration = check_nonnegative(name, duration, "s")
    ratio = duration / sample_time
    steps = round(ratio)
    if abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ParameterError(
            f"{name} must be a whole number of samples of sample_time={sample_time!r} s, "
            f"got {duration!r} s ({ratio!r} samples)"
        )
    return int(steps)
