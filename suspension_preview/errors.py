"""The project's exceptions, all under :class:`SuspensionPreviewError`, and the shared input checks.

Built-in types are kept where they fit: a bad value is a :class:`ParameterError`, which is a
``ValueError``. Every message names the parameter, the value and the rule, e.g.
``vehicle.sprung_mass must be > 0, got -250.0``.
"""

import numbers

import numpy as np


class SuspensionPreviewError(Exception):
    """Base class of the project's own errors."""


class ParameterError(SuspensionPreviewError, ValueError):
    """A parameter value breaks its rule."""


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


def check_positive(name, value):
    """Return ``value`` as a float if it is finite and > 0, else raise :class:`ParameterError`."""
    value = real_number(name, value)
    if not value > 0.0:
        raise ParameterError(f"{name} must be > 0, got {shown(value)}")
    return value


def check_nonnegative(name, value):
    """Return ``value`` as a float if it is finite and >= 0, else raise :class:`ParameterError`."""
    value = real_number(name, value)
    if not value >= 0.0:
        raise ParameterError(f"{name} must be >= 0, got {shown(value)}")
    return value


def real_number(name, value):
    """Return ``value`` as a float if it is a finite real number, else raise :class:`ParameterError`."""
    if isinstance(value, (bool, np.bool_)) or np.ndim(value) != 0:
        raise ParameterError(f"{name} must be a real number, got {shown(value)}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number, got {shown(value)}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise ParameterError(f"{name} must be finite, got {shown(value)}")
    return value


def check_seed(name, seed):
    """Return ``seed`` if it is a non-negative integer (not a bool), else raise :class:`ParameterError`."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ParameterError(f"{name} must be a non-negative integer, got {shown(seed)}")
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
    duration = check_nonnegative(name, duration)
    ratio = duration / sample_time
    steps = round(ratio)
    if abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ParameterError(
            f"{name} must be a whole number of samples of sample_time={sample_time!r} s, "
            f"got {duration!r} s ({ratio!r} samples)"
        )
    return int(steps)
