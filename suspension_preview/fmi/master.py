"""A fixed-step co-simulation master on fmpy's ``FMU2Slave``.

* Time is an integer step count: ``t_k = t0 + k h``.
* Connections join an output to the input of the same name in another FMU (or are given).
* At every communication point the outputs are read in an order derived from the FMUs' declared
  output dependencies, and each value is set into the inputs it feeds before any output that
  depends on them is read; a cycle of direct dependencies (an algebraic loop) is an error that
  names the variables. The same exchange runs once in initialization mode. It is planned once,
  as a fixed list of fmi2GetReal/fmi2SetReal calls on preallocated buffers, made straight into the
  FMUs' functions. By default the steps run in compiled code (:mod:`.stepper`): the same planned
  calls, made by a small C loop for a block of steps at a time, the rows written into the
  recorder's numpy chunk; ``Master(..., stepper="python")`` makes them from Python, the master's
  fallback where the C loop cannot be compiled. Both give the same rows to the bit.
* ``run(real_time=FACTOR)`` paces the steps on the wall clock and measures their latencies
  (:mod:`.pacing`).
* SIGINT and SIGTERM are deferred while FMU code runs (:mod:`..interrupts`) and stop the run at
  the next step boundary, never inside an FMU call; in compiled code, at the end of the block
  under way (at most :data:`.stepper.BLOCK` steps; a paced run's block is one step).
* Rows are recorded at ``t_0 .. t_N`` (``steps + 1`` of them: the state at the stop time too, as
  fmpy's own results) and handed to a sink in chunks as the run goes, so that a long run need not
  hold them (:class:`Rows` keeps them in memory, the default).
* Any non-OK status stops the run with :class:`CosimError`, which says where it stopped (the
  instance, the phase and the communication point), carries the FMUs' logged reason and the rows
  computed so far, and whether the user interrupted the run.

With the project's FMUs, which follow the timing contract (docs/fmu_contract.md, docs/fmus.md), a co-simulation
equals the core's discrete simulator to rounding.
"""

import atexit
import gc
import math
import os
import shutil
import sys
import threading
from contextlib import contextmanager
from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field

import numpy as np

from ..errors import (AlgebraicLoopError, CosimError, CosimInterrupted, FmuLoadError, ParameterError,
                      SuspensionPreviewError, WiringError, shown_name)
from .. import interrupts
from ..progress import bar as progress_bar
from . import archive, exit_guard, stepper as compiled_stepper
from .pacing import Pacer
from .scheduling import scheduled, settings

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
#: How a master makes the calls of its steps unless told: "compiled" (:mod:`.stepper`) or "python".
STEPPER = "compiled"
STEPPERS = ("compiled", "python")


@dataclass
class Result:
    """Logged values at ``time[k] = t0 + k h`` for the rows that completed (SI units).

    ``complete`` is False when the run stopped early; ``reason`` then says why. ``rows`` counts the
    rows recorded; a run streamed into a sink of its own holds none of them here (``time`` empty).
    ``real_time``: a paced run's figures (:meth:`.pacing.Pacer.summary`), else None.
    """

    time: np.ndarray
    values: dict
    complete: bool = True
    reason: str = ""
    messages: list = field(default_factory=list)
    rows: int = None
    real_time: dict = None

    def __post_init__(self):
        if self.rows is None:
            self.rows = len(self.time)

    def __getitem__(self, name):
        return self.values[name]


class Rows:
    """The default sink: keeps every row in memory, for :class:`Result`."""

    def __init__(self):
        self.chunks = []

    def write(self, time, values):
        """Take the rows ``time`` (s, shape (m,)) and ``values`` (name -> array of shape (m,))."""
        self.chunks.append((time, values))

    def arrays(self, names):
        """``time`` and name -> 1-D array over every row written."""
        time = np.concatenate([t for t, _ in self.chunks]) if self.chunks else np.zeros(0)
        return time, {n: np.concatenate([v[n] for _, v in self.chunks]) if self.chunks else np.zeros(0)
                      for n in names}


class _Chunks:
    """Rows gathered into fixed-size chunks and handed to a sink as each fills (memory: one chunk)."""

    def __init__(self, sink, names, start_time, step_size, size=4096):
        self.sink, self.names, self.start_time, self.step_size = sink, names, start_time, step_size
        self.block = np.empty((size, len(names)))
        self.first = 0  # index k of the chunk's first row
        self.used = 0

    @property
    def rows(self):
        return self.first + self.used

    def add(self, row):
        self.block[self.used] = row
        self.added(1)

    def free(self):
        """The chunk's rows not yet written (a view, for rows written in place, then :meth:`added`)."""
        return self.block[self.used:]

    def added(self, count):
        """``count`` more rows were written into the chunk."""
        self.used += count
        if self.used == len(self.block):
            self.flush()

    def flush(self):
        if self.used:
            k = np.arange(self.first, self.first + self.used)
            block = self.block[:self.used].copy()
            self.sink.write(self.start_time + self.step_size * k, {n: block[:, j] for j, n in enumerate(self.names)})
            self.first += self.used
            self.used = 0


class FmuInstance:
    """One FMU instance: value references by name, FMU log captured in ``messages``."""

    def __init__(self, path, name, logging_on=True):
        import fmpy
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        exit_guard.install()
        self.name = name
        self.path = str(path)
        self._unpacked = unpack(self.path)
        self.md, self.unzip_dir = self._unpacked.model_description, self._unpacked.directory
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        self._callbacks = fmi2CallbackFunctions()  # referenced for as long as the instance lives
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._freed = True  # until instantiated
        try:
            self.slave = _load(self._unpacked, name)
        except BaseException:
            self._unpacked.release()
            raise
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception as exc:  # fmpy raises a bare Exception here
            self._unpacked.release()
            raise CosimError(f"{name}: fmi2Instantiate failed: {exc}{self.log_text()}", instance=name,
                             phase="fmi2Instantiate", log=self.log_lines()) from None
        self._freed = False

    def _log(self, env: c_void_p, instance, status, category, message):
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append((label, (category or b"").decode(), message.decode(errors="replace")))

    def log_lines(self, since=0):
        """The FMU's own non-OK messages (from index ``since``): a list of (instance, status, message)."""
        return [(self.name, s, m) for s, _, m in self.messages[since:] if s != "OK"]

    def log_text(self, since=0):
        """The FMU's own non-OK messages (from index ``since``), as an indented block."""
        return _log_text(self.log_lines(since))

    def vr(self, name):
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise CosimError(f"{self.name} has no variable {name!r}", instance=self.name) from None

    def set(self, values):
        """Set variables by name; the type follows the model description (an Enumeration is an Integer)."""
        by_type = {}
        for name, value in values.items():
            variable = self.variables.get(name)
            if variable is None:
                raise CosimError(f"{self.name} has no variable {name!r}", instance=self.name)
            kind = "Integer" if variable.type == "Enumeration" else variable.type
            vrs, vals = by_type.setdefault(kind, ([], []))
            vrs.append(variable.valueReference)
            vals.append(value)
        for kind, (vrs, vals) in by_type.items():
            getattr(self.slave, f"set{kind}")(vrs, vals)

    def free(self):
        if not self._freed:
            self._freed = True
            try:
                self.slave.freeInstance()
            finally:
                self._unpacked.release()


class _Unpacked:
    """An FMU file unpacked into a folder of this process, with its model description, shared by
    the instances made from it. The folder is removed when the file has changed and no instance
    uses it any more, or at the process's exit.

    The archive is read by :mod:`.archive` (an :class:`~..errors.ArchiveError` before anything is
    written for a member that would leave the folder, a link, sizes over the limits, a
    ``modelDescription.xml`` with a DTD); a model description that fmpy cannot read, or no
    loadable binary for this platform (its header checked, then the library loaded and its FMI
    functions looked up, as an instance will), is an :class:`~..errors.FmuLoadError`. ``label``
    names the FMU in messages (default: its path). The folder is removed if any of this fails.
    """

    def __init__(self, path, identity, label=None):
        self.identity, self.users, self.pid = identity, 0, os.getpid()
        self.label = label = label or shown_name(path, 120)
        self.directory = str(archive.extract(path, label, prefix="suspension_preview_fmu_"))
        try:
            self.model_description = _model_description(self.directory, label)
            check_binary(self.directory, self.model_description, label)
            _load(self, None)
        except BaseException:
            self.remove()
            raise
        self.stale = False

    def release(self):
        with _UNPACKING:
            self.users -= 1
            if self.stale and self.users == 0:
                self.remove()

    def remove(self):
        shutil.rmtree(self.directory, ignore_errors=True)


#: FMU path -> its :class:`_Unpacked` files, in this process. Unpacking a pythonfmu FMU (66 files)
#: and reading its model description take about 30 ms, a co-simulation of a few seconds makes
#: three instances, and a pythonfmu binary, once loaded, stays loaded: one folder per FMU file keeps
#: both the time and the process's mapped copies of the binary from growing with every run.
_UNPACKED = {}
_UNPACKING = threading.Lock()


def _load(unpacked, name):
    """fmpy's ``FMU2Slave`` of the :class:`_Unpacked` FMU for the instance ``name`` (the binary loaded,
    its functions looked up, not instantiated); :class:`~..errors.FmuLoadError` naming the FMU if that fails."""
    from fmpy.fmi2 import FMU2Slave

    md, cwd = unpacked.model_description, os.getcwd()
    try:
        return FMU2Slave(guid=md.guid, unzipDirectory=unpacked.directory,
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    except Exception as exc:  # fmpy raises a bare Exception when the binary does not load
        why = " ".join(str(exc).replace(unpacked.directory + os.sep, "").split())  # paths inside the FMU
        raise FmuLoadError(f"{f'{name}: ' if name else ''}{unpacked.label}: its binary cannot be loaded: {why}",
                           instance=name, phase="load") from None
    finally:
        os.chdir(cwd)  # fmpy changes into the binary's folder, and stays there if the loading fails


def _model_description(directory, label):
    """fmpy's model description of the FMU unpacked in ``directory``, its XML checked first."""
    import fmpy

    xml = os.path.join(directory, "modelDescription.xml")
    if not os.path.isfile(xml):
        raise FmuLoadError(f"{label}: no modelDescription.xml in the archive (not an FMU)")
    with open(xml, "rb") as f:
        archive.check_xml(f.read(), f"{label}: modelDescription.xml")
    try:
        md = fmpy.read_model_description(directory)
    except Exception as exc:  # fmpy and lxml raise plain exceptions of several kinds
        why = shown_name(" ".join(str(exc).split()), 160)
        raise FmuLoadError(f"{label}: modelDescription.xml cannot be read: {why}") from None
    if md.coSimulation is None:
        raise FmuLoadError(f"{label}: not a co-simulation FMU (its model description has no CoSimulation)")
    return md


#: ELF header fields (offset, size) that a binary must share with this Python to load: the class (1: 32-bit,
#: 2: 64-bit), the byte order (1: little-endian, 2: big-endian) and the machine (62: x86-64, 183: AArch64).
_ELF_FIELDS = {"class": (4, 1), "byte order": (5, 1), "machine": (18, 2)}
_ET_DYN = 3


def check_binary(directory, md, label):
    """Refuse (:class:`~..errors.FmuLoadError`, naming the FMU and the binary) an FMU unpacked in
    ``directory`` whose co-simulation binary for this platform is missing or, on Linux, is not an ELF
    shared object of this machine's class, byte order and architecture (read from its header, not loaded)."""
    import fmpy

    member = f"binaries/{fmpy.platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    binary = os.path.join(directory, *member.split("/"))
    if not os.path.isfile(binary):
        raise FmuLoadError(f"{label}: no binary for this platform ({member})")
    if not sys.platform.startswith("linux"):
        return
    with open(binary, "rb") as f:
        header = f.read(20)
    with open(sys.executable, "rb") as f:
        host = f.read(20)
    if header[:4] != b"\x7fELF" or len(header) < 20:
        raise FmuLoadError(f"{label}: {member} is not a shared library (not an ELF file)")
    order = "little" if header[5] == 1 else "big"
    if int.from_bytes(header[16:18], order) != _ET_DYN:
        raise FmuLoadError(f"{label}: {member} is an ELF file but not a shared object (ELF type "
                           f"{int.from_bytes(header[16:18], order)}, a shared object is {_ET_DYN})")
    for what, (offset, size) in _ELF_FIELDS.items():
        theirs, ours = (int.from_bytes(h[offset:offset + size], order) for h in (header, host))
        if host[:4] == b"\x7fELF" and theirs != ours:
            raise FmuLoadError(f"{label}: {member} is built for another machine (its ELF {what} is {theirs}, "
                               f"this machine's {ours})")


def _file_identity(path):
    st = os.stat(path)
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def unpack(path, label=None):
    """The :class:`_Unpacked` files of the FMU at ``path`` (unpacked now if this process has not
    yet unpacked this file as it is now), with one more user; :meth:`_Unpacked.release` when done.
    ``label`` names the FMU in the messages of a refused FMU (default: its path)."""
    key, identity = os.path.realpath(path), _file_identity(path)
    with _UNPACKING:
        entry = _UNPACKED.get(key)
        if entry is None or entry.identity != identity or entry.pid != os.getpid():
            if entry is not None and entry.pid == os.getpid():  # the file changed: a new folder
                entry.stale = True
                if entry.users == 0:
                    entry.remove()
            entry = _UNPACKED[key] = _Unpacked(path, identity, label)  # (a forked child unpacks its own)
        entry.users += 1
        return entry


def discard(path):
    """Remove the folder unpacked from the FMU at ``path`` as soon as no instance uses it (for an FMU
    file that is itself about to be removed)."""
    key = os.path.realpath(path)
    with _UNPACKING:
        entry = _UNPACKED.get(key)
        if entry is not None and entry.pid == os.getpid():
            entry.stale = True
            if entry.users == 0:
                entry.remove()
                del _UNPACKED[key]


@atexit.register
def _remove_unpacked():
    for entry in _UNPACKED.values():
        if entry.pid == os.getpid():
            entry.remove()


class _Call:
    """One fmi2GetReal or fmi2SetReal of an instance on fixed value references and a fixed buffer.

    A set copies its ``sources`` (``(buffer, index)`` of the values read before it) into its buffer
    first. The call goes straight to the FMU's function with arguments converted once, not through
    fmpy's wrapper, which builds the arrays anew on every call; a status above Warning raises
    fmpy's :class:`FMICallException`, as the wrapper does.
    """

    __slots__ = ("function", "name", "arguments", "values", "sources")

    def __init__(self, instance, name, vrs, sources=()):
        self.function, self.name = _function(instance.slave, name), name
        self.values = (c_double * len(vrs))()
        self.arguments = (c_void_p(instance.slave.component), (c_uint * len(vrs))(*vrs), c_size_t(len(vrs)),
                          self.values)
        self.sources = tuple(sources)

    def __call__(self):
        values = self.values
        for j, (buffer, i) in enumerate(self.sources):
            values[j] = buffer[i]
        status = self.function(*self.arguments)
        if status > 1:
            raise _call_error(self.name, status)


def _function(slave, name):
    """The FMU's function ``name`` as an object of its own (``dll[name]`` is new: fmpy's prototype is
    untouched), returning an int status; its arguments must be ctypes objects of the right types."""
    function = slave.dll[name]
    function.restype = c_int
    return function


def _call_error(name, status):
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=name, status=status)


class Master:
    """Fixed-step master for a set of FMUs.

    Parameters
    ----------
    fmus : dict
        Instance name -> path of the .fmu.
    step_size : float
        Communication step h (s).
    parameters : dict, optional
        Instance name -> {variable name: value}, set in initialization mode.
    connections : list of ((source instance, output), (target instance, input)), optional
        Default: every output feeds every other instance's input of the same name.
    log : list of (instance, variable), optional
        What to record at each communication point; default every Real output.
    stepper : {"compiled", "python"}, optional
        Who makes the planned calls of the steps: the C loop of :mod:`.stepper` (default,
        :data:`STEPPER`; the Python loop where it cannot be compiled) or the Python loop. The
        rows are the same; a deferred signal stops a compiled run at the end of its block.
    """

    def __init__(self, fmus, step_size, parameters=None, connections=None, log=None, logging_on=True,
                 stepper=None):
        if not (isinstance(step_size, (int, float)) and step_size > 0 and math.isfinite(step_size)):
            raise ParameterError(f"step_size must be a finite number > 0 (s), got {step_size!r}")
        self.stepper = STEPPER if stepper is None else stepper
        if self.stepper not in STEPPERS:
            raise ParameterError(f"stepper must be one of {', '.join(STEPPERS)}, got {stepper!r}")
        self.step_size = float(step_size)
        self.parameters = parameters or {}
        self.instances = {}
        try:
            for name, path in fmus.items():
                self.instances[name] = FmuInstance(path, name, logging_on)
            self.connections = self._connect(connections)
            self.log_variables = log or [(n, v.name) for n, inst in self.instances.items()
                                         for v in inst.md.modelVariables
                                         if v.causality == "output" and v.type == "Real"]
            self._plan()
        except BaseException:
            self.close()
            raise

    # --- wiring --------------------------------------------------------------------------------
    def _connect(self, connections):
        if connections is None:
            connections = connections_by_name({name: inst.md for name, inst in self.instances.items()})
        for (src, out), (dst, inp) in connections:
            if src not in self.instances or dst not in self.instances:
                raise WiringError(f"connection {src}.{out} -> {dst}.{inp} names an unknown instance")
            if self.instances[src].variables.get(out) is None or self.instances[dst].variables.get(inp) is None:
                raise WiringError(f"connection {src}.{out} -> {dst}.{inp} names an unknown variable")
        return list(connections)

    def _plan(self):
        """Order the outputs so that every output is read after the inputs it depends on are set."""
        depends = {}  # (instance, output) -> inputs it depends on (declared ModelStructure)
        for name, inst in self.instances.items():
            for unknown in inst.md.outputs:
                inputs = unknown.dependencies
                if inputs is None:  # not declared: depends on every input
                    inputs = [v for v in inst.md.modelVariables if v.causality == "input"]
                depends[(name, unknown.variable.name)] = [(name, v.name) for v in inputs]
        feeds = {}
        source_of = {}
        for src, dst in self.connections:
            feeds.setdefault(src, []).append(dst)
            source_of[dst] = src
        order, state = [], {}

        def visit(node, path):
            if state.get(node) == "done":
                return
            if state.get(node) == "active":
                loop = path[path.index(node):] + [node]
                raise AlgebraicLoopError("algebraic loop: " + " -> ".join(f"{i}.{v}" for i, v in loop))
            state[node] = "active"
            for inp in depends.get(node, []):
                if inp in source_of:
                    visit(source_of[inp], path + [node])
            state[node] = "done"
            order.append(node)

        for node in sorted(depends, key=lambda n: list(self.instances).index(n[0])):
            visit(node, [])
        # Group runs of one instance into one getReal; flush the sets each group's instance needs.
        self._schedule = []
        for name, out in order:
            inst = self.instances[name]
            if inst.variables[out].type != "Real":
                continue
            if self._schedule and self._schedule[-1][0] == name:
                self._schedule[-1][1].append(out)
            else:
                self._schedule.append((name, [out]))
        targets = {}
        for src, (dst, inp) in self.connections:
            if self.instances[src[0]].variables[src[1]].type == "Real":
                targets.setdefault(src, []).append((dst, self.instances[dst].vr(inp)))
        self._compile(self._schedule, targets)

    def _compile(self, schedule, targets):
        """The exchange as a fixed list of fmi2GetReal/fmi2SetReal calls on preallocated buffers.

        Each instance's inputs are set just before it is next read (or, at the end, before it is
        stepped); a value read lands in its call's buffer and is copied from there into the buffers
        of the sets it feeds. ``self._slots`` says where each output's latest value is.
        """
        self._calls, self._slots, pending = [], {}, {}
        for name, outs in schedule:
            if name in pending:
                self._calls.append(_Call(self.instances[name], "fmi2SetReal", *zip(*pending.pop(name))))
            call = _Call(self.instances[name], "fmi2GetReal", [self.instances[name].vr(o) for o in outs])
            self._calls.append(call)
            for i, out in enumerate(outs):
                self._slots[(name, out)] = (call.values, i)
                for dst, vr in targets.get((name, out), ()):
                    pending.setdefault(dst, []).append((vr, (call.values, i)))
        for name, sets in pending.items():
            self._calls.append(_Call(self.instances[name], "fmi2SetReal", *zip(*sets)))
        for key in self.log_variables:  # logged variables that feed nothing: read them last
            if key not in self._slots:
                call = _Call(self.instances[key[0]], "fmi2GetReal", [self.instances[key[0]].vr(key[1])])
                self._calls.append(call)
                self._slots[key] = (call.values, 0)

    def _exchange(self):
        """Read every output in dependency order, setting connected inputs on the way."""
        for call in self._calls:
            call()

    # --- running -------------------------------------------------------------------------------
    def run(self, steps, start_time=0.0, progress=False, sink=None, real_time=None):
        """Initialize, then record and step ``steps`` times and record the final row; returns a :class:`Result`.

        Rows at ``t_0 .. t_steps`` go to ``sink`` (an object with ``write(time, values)``, see
        :class:`Rows`) in chunks as the run goes; without one they are kept in the returned
        :class:`Result`. Raises :class:`CosimError` (with ``.result`` holding the completed rows) if
        an FMU returns a non-OK status, :class:`CosimInterrupted` at the first step boundary after a
        SIGINT or SIGTERM. ``progress``: True for a bar of its own, or a bar (``update(n)``) to advance.

        ``real_time``: a factor > 0, or a :class:`.scheduling.RealTime` (the factor, a SCHED_FIFO
        priority, a CPU), paces the steps on the wall clock, ``factor`` simulated seconds per second
        (:mod:`.pacing`), with the calling thread at that priority on that CPU and the memory locked
        where permitted, all restored when the run returns (:mod:`.scheduling`); the result's
        ``real_time`` then holds the achieved factor, the overruns and their causes, the wake-up
        lateness, the step latencies and how the thread was run.
        """
        pacer = None if real_time is None else Pacer(self.step_size, settings(real_time).factor, self.instances)
        with interrupts.deferred() as deferral, _collector_frozen(pacer is not None), scheduled(real_time) as how:
            if pacer is not None:
                pacer.deferral, pacer.scheduling = deferral, how
            return self._run(steps, start_time, progress, sink, deferral, pacer)

    def _run(self, steps, start_time, progress, sink, deferral, pacer):
        from fmpy.fmi1 import FMICallException

        h = self.step_size
        rows = _Chunks(Rows() if sink is None else sink, self._names(), start_time, h)
        slots = [self._slots[key] for key in self.log_variables]
        steppers = [(name, _function(inst.slave, "fmi2DoStep"), c_void_p(inst.slave.component))
                    for name, inst in self.instances.items()]
        step_size, no_earlier_state = c_double(h), c_int(1)  # noSetFMUStatePriorToCurrentPoint = fmi2True
        where = (None, "initialization", None)  # (instance, phase, time) of the call under way
        marks = {n: len(i.messages) for n, i in self.instances.items()}
        own_bar = progress is True
        bar = progress_bar(steps, "co-simulation") if own_bar else (progress or None)
        paced = pacer is not None
        loop = self._compiled_loop(steppers, slots, pacer, progress) if steps else None
        try:
            for name, inst in self.instances.items():
                where = (name, "initialization", None)
                stop = start_time + steps * h
                inst.slave.setupExperiment(startTime=start_time, stopTime=stop)
                inst.slave.enterInitializationMode()
                inst.set(self.parameters.get(name, {}))
            where = (None, "initial exchange", None)
            self._exchange()
            for name, inst in self.instances.items():
                where = (name, "exitInitializationMode", None)
                inst.slave.exitInitializationMode()
            for k in range(0 if loop is not None else steps):
                if deferral.signum is not None:  # a step boundary: act on a deferred signal here
                    raise KeyboardInterrupt
                if paced:
                    pacer.start(k)
                t = start_time + k * h
                where = (None, "exchange", t)
                if k:
                    self._exchange()
                rows.add([buffer[i] for buffer, i in slots])
                if paced:
                    pacer.mark()
                for name, do_step, component in steppers:
                    where = (name, "doStep", t)
                    status = do_step(component, c_double(t), step_size, no_earlier_state)
                    if status > 1:
                        raise _call_error("fmi2DoStep", status)
                    if paced:
                        pacer.mark()
                if paced:
                    pacer.finish(k)
                if bar is not None:
                    bar.update(1)
            k = 0
            while loop is not None and k < steps:
                if deferral.signum is not None:  # a block boundary: act on a deferred signal here
                    raise KeyboardInterrupt
                if paced:
                    pacer.start(k)
                block = rows.free()
                count = 1 if paced else min(compiled_stepper.BLOCK, steps - k, len(block))
                status = loop.run(k, count, start_time, h, block, marks=paced)
                rows.added(loop.outcome.rows)
                if bar is not None:
                    bar.update(loop.outcome.step - k)
                if status:
                    instance, phase, function = loop.failed_call()
                    where = (instance, phase, start_time + loop.outcome.step * h)
                    raise _call_error(function, status)
                k += count
                where = (steppers[-1][0], "doStep", start_time + (k - 1) * h)
                if paced:
                    pacer.marked(loop.marks)
                    pacer.finish(k - 1)
            if paced:
                pacer.end()
            if deferral.signum is not None:
                raise KeyboardInterrupt
            where = (None, "exchange", start_time + steps * h)
            if steps:
                self._exchange()
            rows.add([buffer[i] for buffer, i in slots])  # the state at the stop time
            for name, inst in self.instances.items():
                where = (name, "terminate", None)
                inst.slave.terminate()
        except (FMICallException, SuspensionPreviewError) as exc:
            # The row of the failing step was recorded before the step: keep it.
            instance, phase, time = where
            # A failing instance explains itself; a failed exchange may be any of them.
            log = [line for n, inst in self.instances.items() if instance in (None, n)
                   for line in inst.log_lines(marks[n])]
            reason = f"{_where_text(*where)}: {exc}{_log_text(log)}"
            raise CosimError(reason, self._result(rows, False, reason, pacer), instance, phase, time, log) from None
        except KeyboardInterrupt:
            signum = deferral.signum or interrupts.SIGNALS[0]
            reason = f"interrupted by {interrupts.by(signum)} (after {_where_text(*where)})"
            raise CosimInterrupted(reason, self._result(rows, False, reason, pacer), *where,
                                   signum=signum) from None
        finally:
            if own_bar:
                bar.close()
        return self._result(rows, True, "", pacer)

    def _compiled_loop(self, steppers, slots, pacer, progress):
        """The :class:`.stepper.CompiledLoop` of this plan, or None for the Python loop: when asked
        for, where the C loop is unavailable, or for a pacer on a clock other than the C loop's."""
        if self.stepper != "compiled" or (pacer is not None and not compiled_stepper.clock_matches(pacer.clock)):
            return None
        run = compiled_stepper.library(progress=bool(progress))
        return None if run is None else compiled_stepper.CompiledLoop(run, self._calls, steppers, slots)

    def _names(self):
        """Column names of the logged variables: the variable's name, or ``instance.name`` if two share it."""
        return [v if sum(1 for _, w in self.log_variables if w == v) == 1 else f"{i}.{v}"
                for i, v in self.log_variables]

    def _result(self, rows, complete, reason, pacer=None):
        rows.flush()
        messages = [(n, *m) for n, inst in self.instances.items() for m in inst.messages]
        real_time = None if pacer is None else pacer.summary(pacer.end())
        if isinstance(rows.sink, Rows):
            time, values = rows.sink.arrays(rows.names)
            return Result(time, values, complete, reason, messages, real_time=real_time)
        return Result(np.zeros(0), {}, complete, reason, messages, rows=rows.rows, real_time=real_time)

    def close(self):
        """Terminate and free every instance (safe to call twice)."""
        for inst in self.instances.values():
            inst.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextmanager
def _collector_frozen(frozen):
    """For a paced run: collect once, then keep the objects alive now out of the garbage collector's
    scans (:func:`gc.freeze`) until the run ends, so that a full collection over the whole heap (tens
    of ms with numpy, scipy and matplotlib loaded) cannot stall a step past its slot."""
    if not frozen:
        yield
        return
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def connections_by_name(models):
    """Every output feeding every other instance's input of the same name.

    ``models``: instance name -> fmpy model description. Returns ``[((source, output), (target,
    input)), ...]`` in the order of the instances and of their variables.
    """
    inputs = {name: {v.name for v in md.modelVariables if v.causality == "input"} for name, md in models.items()}
    return [((src, v.name), (dst, v.name)) for src, md in models.items() for v in md.modelVariables
            if v.causality == "output" for dst in models if dst != src and v.name in inputs[dst]]


def _where_text(instance, phase, time):
    """``plant: doStep at t=0.5 s``, ``exchange at t=0.01 s``, ``initial exchange``."""
    text = phase if time is None else f"{phase} at t={time!r} s"
    return text if instance is None else f"{instance}: {text}"


def _log_text(lines):
    """FMU log lines (instance, status, message) as an indented block, one line each."""
    return "".join(f"\n  [{status}] {message}" for _, status, message in lines)
