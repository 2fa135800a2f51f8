"""The master's step loop in compiled code: the planned FMI calls of a block of steps made in C.

The :class:`~.master.Master` plans the exchange in Python (which value references each
fmi2GetReal reads from which instance, which values each fmi2SetReal writes into which, in what
order, the logged values); :class:`CompiledLoop` hands that same plan, the FMUs' own function
pointers (from fmpy's loaded libraries) and their components to ``stepper.c``, which makes the
calls of up to :data:`BLOCK` steps, writing one row per step into the master's numpy chunk. The
calls, their order and their arguments are those of the Python loop, so the rows are the same to
the bit.

``stepper.c`` is compiled with gcc at first use into the per-user cache
(``$XDG_CACHE_HOME/suspension-preview/stepper``, :func:`~.build.cache_dir`), under a name that
changes with its source and flags, and loaded with ctypes. Where it cannot be (no gcc, a failed
compilation, no writable cache), :func:`library` says why in one line on stderr, once per process,
and the master steps in Python.
"""

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from ctypes import POINTER, Structure, c_double, c_int, c_int64, c_size_t, c_void_p
from pathlib import Path

from .build import announced, cache_dir
from .native import STRICT_CFLAGS

SOURCE = Path(__file__).with_name("stepper.c")
COMPILER = "gcc"
#: The project's flags (C99, warnings as errors, no fused multiply-add: t_k = start_time + k h rounds as
#: Python's does), for a shared library.
CFLAGS = (*STRICT_CFLAGS, "-fPIC", "-shared")
#: Steps per call into C when the run is not paced: a deferred Ctrl-C or SIGTERM is acted on between
#: two blocks, so at most this many steps after it arrives (a paced run calls C once per step).
BLOCK = 256


class Call(Structure):
    """``struct sp_call``: one fmi2GetReal (``set`` NULL) or fmi2SetReal (``get`` NULL)."""

    _fields_ = [("get", c_void_p), ("set", c_void_p), ("component", c_void_p), ("vrs", c_void_p),
                ("n", c_size_t), ("values", c_void_p), ("sources", c_void_p)]


class Plan(Structure):
    """``struct sp_plan``: the exchange's calls, the instances stepped, the logged values."""

    _fields_ = [("calls_count", c_size_t), ("calls", c_void_p), ("instances_count", c_size_t),
                ("do_steps", c_void_p), ("components", c_void_p), ("logged_count", c_size_t),
                ("logged", c_void_p)]


class Outcome(Structure):
    """``struct sp_outcome``: rows recorded, the step under way, the failing call."""

    _fields_ = [("rows", c_int64), ("step", c_int64), ("call", c_int64)]


def library_path(source=None, flags=CFLAGS):
    """Where the compiled ``source`` (default ``stepper.c``) of these flags and this machine is kept:
    ``<cache>/<stem>/<stem>-<digest>.so``."""
    source = SOURCE if source is None else source
    digest = hashlib.sha256(source.read_bytes())
    digest.update(" ".join((COMPILER, *flags, platform.machine(), sys.platform)).encode())
    return cache_dir() / source.stem / f"{source.stem}-{digest.hexdigest()[:16]}.so"


_LOADED = {}  # path -> the loaded function, or why it is unavailable (an _Unavailable)
_LOADING = threading.Lock()


def library(progress=False):
    """The compiled ``sp_run`` (compiled first if missing; ``progress`` announces that on stderr), or
    None where it is unavailable: the reason is then printed on stderr, once per process."""
    return compiled(SOURCE, CFLAGS, "sp_run", _SP_RUN, "the compiled step loop", "the master steps in Python",
                    progress)


_SP_RUN = ((POINTER(Plan), c_int64, c_int64, c_double, c_double, c_void_p, c_void_p, POINTER(Outcome)), c_int)


def compiled(source, flags, symbol, signature, what, otherwise, progress=False):
    """The function ``symbol`` of the C file ``source`` compiled with ``flags`` into the per-user cache
    (:func:`library_path`; compiled first if missing, ``progress`` announces that on stderr as ``what``),
    typed by ``signature`` ((argtypes, restype)); or None where it is unavailable: the reason is then
    printed on stderr in one line, with ``otherwise`` (what is done instead), once per process."""
    with _LOADING:
        try:
            path = library_path(source, flags)
        except (OSError, RuntimeError) as exc:  # the source unreadable; no home folder for the cache
            path = ("no file", source)
            _LOADED.setdefault(path, _Unavailable(f"no file for it: {getattr(exc, 'strerror', None) or exc}"))
        if path not in _LOADED:
            try:
                _LOADED[path] = _load(path, progress, source, flags, symbol, signature, what)
            except OSError as exc:
                _LOADED[path] = _Unavailable(f"{path}: {exc.strerror or exc}")
            except _Unavailable as exc:
                _LOADED[path] = exc
        found = _LOADED[path]
        if isinstance(found, _Unavailable):
            if not found.said:
                found.said = True
                print(f"suspension-preview: {what} is unavailable ({found}); {otherwise}", file=sys.stderr,
                      flush=True)
            return None
        return found


class _Unavailable(Exception):
    said = False


def _load(path, progress, source, flags, symbol, signature, what):
    """``symbol`` of the library at ``path``, compiled first if missing; a cached file that does not load
    (truncated, damaged) is compiled again, once."""
    for attempt in range(2):
        if not path.is_file():
            _compile(path, progress, source, flags, what)
        try:
            function = getattr(ctypes.CDLL(str(path)), symbol)
            break
        except (OSError, AttributeError) as exc:
            if attempt:
                raise _Unavailable(f"cannot load {path}: {exc}") from None
            path.unlink()
    function.argtypes, function.restype = signature
    return function


def _compile(path, progress, source, flags, what):
    """Compile ``source`` into ``path`` (written beside it, then renamed: concurrent first uses are safe)."""
    if shutil.which(COMPILER) is None:
        raise _Unavailable(f"{COMPILER} is not on PATH")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, part = tempfile.mkstemp(prefix=path.stem, suffix=".part", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise _Unavailable(f"cannot write into {path.parent}: {exc.strerror or exc}") from None
    try:
        with announced(what, path.parent, "about 1 s", progress):
            result = subprocess.run([COMPILER, *flags, str(source), "-o", part], capture_output=True, text=True)
            if result.returncode != 0:
                first = (result.stderr.strip().splitlines() or ["no message"])[0]
                raise _Unavailable(f"{COMPILER} failed on {source.name}: {first}")
        os.replace(part, path)
    except OSError as exc:
        raise _Unavailable(f"cannot compile {source.name}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(part):
            os.unlink(part)


def clock_matches(clock):
    """Whether ``clock`` (a ns clock, the pacer's) reads the clock the C loop marks with: CLOCK_MONOTONIC."""
    return clock is time.perf_counter_ns and "CLOCK_MONOTONIC" in time.get_clock_info("perf_counter").implementation


def _address(function):
    return ctypes.cast(function, c_void_p).value


class CompiledLoop:
    """The master's plan as ``stepper.c`` takes it.

    ``calls``: the exchange's :class:`~.plan.FmiCall` objects in order (their buffers are shared:
    the C loop reads into and sets from them, as the Python loop does); ``steppers``: (instance
    name, fmi2DoStep function, component) in the order they are stepped; ``logged``: the
    ``(buffer, index)`` of each logged value, in column order; ``run``: the loaded ``sp_run``.
    """

    def __init__(self, run, calls, steppers, logged):
        self._run = run
        self.calls, self.names = calls, [name for name, _, _ in steppers]
        size = ctypes.sizeof(c_double)
        self._sources = []  # kept alive with the plan
        table = (Call * len(calls))()
        for entry, call in zip(table, calls):
            component, vrs, n, values = call.arguments
            entry.component, entry.vrs, entry.n, entry.values = component.value, ctypes.addressof(vrs), n.value, \
                ctypes.addressof(values)
            if call.name == "fmi2SetReal":
                sources = (c_void_p * len(call.sources))(*(ctypes.addressof(b) + size * i for b, i in call.sources))
                self._sources.append(sources)
                entry.set, entry.sources = _address(call.function), ctypes.addressof(sources)
            else:
                entry.get = _address(call.function)
        self._table = table
        self._do_steps = (c_void_p * len(steppers))(*(_address(f) for _, f, _ in steppers))
        self._components = (c_void_p * len(steppers))(*(c.value for _, _, c in steppers))
        self._logged = (c_void_p * len(logged))(*(ctypes.addressof(b) + size * i for b, i in logged))
        self.plan = Plan(len(calls), ctypes.addressof(table), len(steppers), ctypes.addressof(self._do_steps),
                         ctypes.addressof(self._components), len(logged), ctypes.addressof(self._logged))
        self.outcome = Outcome()
        self.marks = (c_int64 * (1 + len(steppers)))()

    def run(self, first, count, start_time, step_size, rows, marks=False):
        """Steps ``first .. first + count - 1`` into ``rows`` (a C-contiguous float64 array of at least
        ``count`` rows); ``marks``: read the clock after the row and after each doStep (one step only),
        into :attr:`marks`. Returns the status: 0, or that of the failing call (:meth:`failed_call`);
        :attr:`outcome` holds the rows recorded and the step under way."""
        return self._run(self.plan, first, count, start_time, step_size, rows.ctypes.data,
                         ctypes.addressof(self.marks) if marks else None, self.outcome)

    def failed_call(self):
        """(instance name or None for the exchange, the phase, the FMI function) of the failing call."""
        i = self.outcome.call
        if i < len(self.calls):
            return None, "exchange", self.calls[i].name
        return self.names[i - len(self.calls)], "doStep", "fmi2DoStep"
