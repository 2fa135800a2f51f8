"""The master's step loop in compiled code: the planned FMI calls of a block of steps made in C.

The :class:`~.master.Master` plans the exchange in Python (which value references each
fmi2GetReal reads from which instance, which values each fmi2SetReal writes into which, in what
order, the logged values); :class:`CompiledLoop` hands that same plan, the FMUs' own function
pointers (from fmpy's loaded libraries) and their components to ``stepper.c``, which makes the
calls of up to :data:`BLOCK` steps, writing one row per step into the master's numpy chunk. The
calls, their order and their arguments are those of the Python loop, so the rows are the same to
the bit.

``stepper.c`` is compiled with gcc at first use into the per-user cache
(``$XDG_CACHE_HOME/suspension-preview/stepper``, :func:`.clib.cache_dir`), under a name that
changes with its source and flags, and loaded with ctypes. Where it cannot be (no gcc, a failed
compilation, no writable cache), :func:`library` says why in one line on stderr, once per process,
and the master steps in Python.
"""

import ctypes
import time
from ctypes import POINTER, Structure, c_double, c_int, c_int64, c_size_t, c_void_p
from pathlib import Path

from ..common import clib
from ..common.clib import STRICT_CFLAGS

SOURCE = Path(__file__).with_name("stepper.c")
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


def library_path():
    """Where the compiled ``stepper.c`` of :data:`CFLAGS` and this machine is kept (:func:`.clib.library_path`)."""
    return clib.library_path(SOURCE, CFLAGS)


def library(progress=False):
    """The compiled ``sp_run`` (compiled first if missing; ``progress`` announces that on stderr), or
    None where it is unavailable: the reason is then printed on stderr, once per process."""
    return clib.compiled(SOURCE, CFLAGS, "sp_run", _SP_RUN, "the compiled step loop", "the master steps in Python",
                         progress)


_SP_RUN = ((POINTER(Plan), c_int64, c_int64, c_double, c_double, c_void_p, c_void_p, POINTER(Outcome)), c_int)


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
