"""A fixed-step co-simulation master on fmpy's ``FMU2Slave`` (one :class:`~.instance.FmuInstance` per FMU).

* Time is an integer step count: ``t_k = t0 + k h``.
* Connections join an output to the input of the same name in another FMU (or are given).
* At every communication point the outputs are read in an order derived from the FMUs' declared
  output dependencies, and each value is set into the inputs it feeds before any output that
  depends on them is read; a cycle of direct dependencies (an algebraic loop) is an error that
  names the variables. The same exchange runs once in initialization mode. It is planned once
  (:mod:`.plan`), as a fixed list of fmi2GetReal/fmi2SetReal calls on preallocated buffers, made
  straight into the FMUs' functions. By default the steps run in compiled code (:mod:`.stepper`): the same planned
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

import gc
import math
from contextlib import contextmanager
from ctypes import c_double, c_int, c_void_p
from dataclasses import dataclass, field

import numpy as np
from fmpy.fmi1 import FMICallException

from ..common import interrupts
from ..common.errors import CosimError, CosimInterrupted, ParameterError, SuspensionPreviewError, WiringError
from ..common.progress import bar as progress_bar
from . import plan, stepper as compiled_stepper
from .instance import FmuInstance, format_log
from .pacing import Pacer
from .scheduling import scheduled, settings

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


class Chunks:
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
            self.plan = plan.plan(self.instances, self.connections, self.log_variables)
        except BaseException:
            self.close()
            raise

    # --- wiring --------------------------------------------------------------------------------
    def _connect(self, connections):
        if connections is None:
            connections = plan.connections_by_name({name: inst.md for name, inst in self.instances.items()})
        for (src, out), (dst, inp) in connections:
            if src not in self.instances or dst not in self.instances:
                raise WiringError(f"connection {src}.{out} -> {dst}.{inp} names an unknown instance")
            if self.instances[src].variables.get(out) is None or self.instances[dst].variables.get(inp) is None:
                raise WiringError(f"connection {src}.{out} -> {dst}.{inp} names an unknown variable")
        return list(connections)

    def exchange(self):
        """Read every output in dependency order, setting connected inputs on the way."""
        for call in self.plan.calls:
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
        with interrupts.deferred() as deferral, collector_frozen(pacer is not None), scheduled(real_time) as how:
            if pacer is not None:
                pacer.deferral, pacer.scheduling = deferral, how
            return self._run(steps, start_time, progress, sink, deferral, pacer)

    def _run(self, steps, start_time, progress, sink, deferral, pacer):
        rows = Chunks(Rows() if sink is None else sink, self._names(), start_time, self.step_size)
        slots = [self.plan.slots[key] for key in self.log_variables]
        steppers = [(name, plan.fmi_function(inst.slave, "fmi2DoStep"), c_void_p(inst.slave.component))
                    for name, inst in self.instances.items()]
        marks = {n: len(i.messages) for n, i in self.instances.items()}
        own_bar = progress is True
        bar = progress_bar(steps, "co-simulation") if own_bar else (progress or None)
        loop = self._compiled_loop(steppers, slots, pacer, progress) if steps else None
        run = _Run(rows, slots, steppers, start_time, deferral, pacer, bar)
        try:
            self._initialize(run, start_time + steps * self.step_size)
            if loop is None:
                self._python_steps(run, steps)
            else:
                self._compiled_steps(run, loop, steps)
            self._finish(run, steps)
        except (FMICallException, SuspensionPreviewError) as exc:
            # The row of the failing step was recorded before the step: keep it.
            instance, phase, time = run.where
            # A failing instance explains itself; a failed exchange may be any of them.
            log = [line for n, inst in self.instances.items() if instance in (None, n)
                   for line in inst.log_lines(marks[n])]
            reason = f"{where_text(*run.where)}: {exc}{format_log(log)}"
            raise CosimError(reason, self._result(rows, False, reason, pacer), instance, phase, time, log) from None
        except KeyboardInterrupt:
            signum = deferral.signum or interrupts.SIGNALS[0]
            reason = f"interrupted by {interrupts.by(signum)} (after {where_text(*run.where)})"
            raise CosimInterrupted(reason, self._result(rows, False, reason, pacer), *run.where,
                                   signum=signum) from None
        finally:
            if own_bar:
                bar.close()
        return self._result(rows, True, "", pacer)

    def _initialize(self, run, stop_time):
        """Set up the experiment, set the parameters in initialization mode, exchange once, exit it."""
        for name, inst in self.instances.items():
            run.where = (name, "initialization", None)
            inst.slave.setupExperiment(startTime=run.start_time, stopTime=stop_time)
            inst.slave.enterInitializationMode()
            inst.set(self.parameters.get(name, {}))
        run.where = (None, "initial exchange", None)
        self.exchange()
        for name, inst in self.instances.items():
            run.where = (name, "exitInitializationMode", None)
            inst.slave.exitInitializationMode()

    def _python_steps(self, run, steps):
        """Steps ``0 .. steps - 1`` from Python: exchange (after the first), record, step each instance."""
        h, pacer, paced = self.step_size, run.pacer, run.pacer is not None
        step_size, no_earlier_state = c_double(h), c_int(1)  # noSetFMUStatePriorToCurrentPoint = fmi2True
        for k in range(steps):
            if run.deferral.signum is not None:  # a step boundary: act on a deferred signal here
                raise KeyboardInterrupt
            if paced:
                pacer.start(k)
            t = run.start_time + k * h
            run.where = (None, "exchange", t)
            if k:
                self.exchange()
            run.rows.add([buffer[i] for buffer, i in run.slots])
            if paced:
                pacer.mark()
            for name, do_step, component in run.steppers:
                run.where = (name, "doStep", t)
                status = do_step(component, c_double(t), step_size, no_earlier_state)
                if status > 1:
                    raise plan.call_error("fmi2DoStep", status)
                if paced:
                    pacer.mark()
            if paced:
                pacer.finish(k)
            if run.bar is not None:
                run.bar.update(1)

    def _compiled_steps(self, run, loop, steps):
        """Steps ``0 .. steps - 1`` in blocks made by the compiled ``loop`` (one step per block when paced)."""
        h, pacer, paced = self.step_size, run.pacer, run.pacer is not None
        k = 0
        while k < steps:
            if run.deferral.signum is not None:  # a block boundary: act on a deferred signal here
                raise KeyboardInterrupt
            if paced:
                pacer.start(k)
            block = run.rows.free()
            count = 1 if paced else min(compiled_stepper.BLOCK, steps - k, len(block))
            status = loop.run(k, count, run.start_time, h, block, marks=paced)
            run.rows.added(loop.outcome.rows)
            if run.bar is not None:
                run.bar.update(loop.outcome.step - k)
            if status:
                instance, phase, function = loop.failed_call()
                run.where = (instance, phase, run.start_time + loop.outcome.step * h)
                raise plan.call_error(function, status)
            k += count
            run.where = (run.steppers[-1][0], "doStep", run.start_time + (k - 1) * h)
            if paced:
                pacer.marked(loop.marks)
                pacer.finish(k - 1)

    def _finish(self, run, steps):
        """After the last step: the exchange and the row at the stop time, then terminate every instance."""
        if run.pacer is not None:
            run.pacer.end()
        if run.deferral.signum is not None:
            raise KeyboardInterrupt
        run.where = (None, "exchange", run.start_time + steps * self.step_size)
        if steps:
            self.exchange()
        run.rows.add([buffer[i] for buffer, i in run.slots])  # the state at the stop time
        for name, inst in self.instances.items():
            run.where = (name, "terminate", None)
            inst.slave.terminate()

    def _compiled_loop(self, steppers, slots, pacer, progress):
        """The :class:`.stepper.CompiledLoop` of this plan, or None for the Python loop: when asked
        for, where the C loop is unavailable, or for a pacer on a clock other than the C loop's."""
        if self.stepper != "compiled" or (pacer is not None and not compiled_stepper.clock_matches(pacer.clock)):
            return None
        run = compiled_stepper.library(progress=bool(progress))
        return None if run is None else compiled_stepper.CompiledLoop(run, self.plan.calls, steppers, slots)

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



@dataclass
class _Run:
    """What the steps of one :meth:`Master.run` share: the rows, the logged slots, the instances' fmi2DoStep,
    and ``where``, the (instance, phase, time) of the call under way, for the message if it fails."""

    rows: Chunks
    slots: list
    steppers: list
    start_time: float
    deferral: object
    pacer: object
    bar: object
    where: tuple = (None, "initialization", None)


@contextmanager
def collector_frozen(frozen):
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


def where_text(instance, phase, time):
    """``plant: doStep at t=0.5 s``, ``exchange at t=0.01 s``, ``initial exchange``."""
    text = phase if time is None else f"{phase} at t={time!r} s"
    return text if instance is None else f"{instance}: {text}"

