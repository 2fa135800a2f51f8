"""The pythonfmu base class shared by the project's FMUs: variable tables and error safety.

pythonfmu 0.7.0 hazards this class designs around (each verified on this project's machines):

* A Python exception escaping a callback becomes fmi2Fatal, and the wrapper then releases the
  instance, its class and its log queue, keeping the pointers: the next call (or freeInstance)
  releases them again and can crash the host. So every callback catches. ``do_step`` logs and
  returns False (fmi2Discard, the only non-fatal failure Python can signal); the instance then
  refuses every later step until ``reset``. Other callbacks log, add one reference to each object
  the wrapper is about to release (so its double release balances), and re-raise: fmi2Fatal, and
  the host survives.
* ``do_step`` returning anything falsy is fmi2Discard: return True on success, always.
* The default FMU-state hooks save registered variables only: subclasses save their whole
  state (estimates, buffers, generator states) through ``capture``/``restore``. The wrapper calls
  ``_fmu_state_to_bytes``/``_fmu_state_from_bytes`` on the class, where an exception has no
  instance to balance: here the FMU state is its serialized blob (:mod:`.slave_state`) and those
  two only pass bytes along, never raising; the blob is checked when it is set.
* The FMU's log reaches the host only when the host has turned debug logging on (fmpy's default
  is off), whatever its status: the first refusal of an instance (a bad parameter at
  initialization, a step size other than the sample time, a step before initialization, a bad
  value reference) is therefore also written to stderr, as
  ``[ERROR] <model> '<instance>': <where>: <reason> (<status>)``.
* The communication-step rules (:data:`~suspension_preview.core.scenario.STEP_TOLERANCE`,
  :data:`~suspension_preview.core.scenario.REMAINDER_FRACTION`, the same in the native family): the
  FMU's time is ``t_k = startTime + k Ts`` after ``k`` samples, never a sum. The host's
  currentCommunicationPoint must be within STEP_TOLERANCE of ``max(|t_k|, Ts)`` of ``t_k``; a step
  within STEP_TOLERANCE of ``Ts`` (relative) is one sample, whatever its rounding. A step
  ``0 < h < REMAINDER_FRACTION Ts`` is the remainder a host that adds ``Ts`` up leaves before its
  stop time (OMSimulator: ``1.7e-13 s`` at ``t = 9.99999999999983 s`` of a 10 s run at 0.01 s),
  whether or not the host declared a stop time: it is accepted with no new sample (outputs
  unchanged, ``t_k`` unchanged), logged once per instance as a warning. It ends the run in
  practice: a later step must start within the tolerance of ``t_k``. Any other step, or a
  currentCommunicationPoint off ``t_k``, is the host's error: fmi2Fatal (pythonfmu 0.7 cannot
  return fmi2Error), so that a host stops with an error instead of a quiet one-row result.
* Parameters are validated when the model is built (on leaving initialization mode, or at the
  first output read in it), not in ``__init__``, which also runs at build time; the Enumeration
  twins of the Choice parameters are applied first (:func:`.parameters.resolved`).

The get/set/step paths are kept lean: they run once per variable per step, and an FMU's own
cost is judged against an empty pythonfmu FMU.
"""

import ctypes
import os
import re
import sys
import traceback
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from ..common.errors import FmuError, SuspensionPreviewError
from ..core.scenario import REMAINDER_FRACTION, STEP_TOLERANCE
from . import exit_guard
from .interfaces import INTERFACES
from .parameters import resolved
from .slave_state import checked_body, decode_state, encode_state

_TYPES = {float: Real, int: Integer, str: String, bool: Boolean}
_KIND = {i.model_name: kind for kind, i in INTERFACES.items()}  # "road": the prefix of parameter messages

def _leave_sys_path(resources):
    """Take out the entry for ``resources`` that pythonfmu 0.7.0 put first in ``sys.path`` for this instance.

    pythonfmu inserts the resources folder at every instantiation, only to import the FMU's module,
    which is imported by the time the instance is built; the FMU's packages import their own
    modules relative to themselves. Left in, ``sys.path`` would grow by one entry per instance
    for the life of the host. Only an unpacked FMU's folder (it holds pythonfmu's
    ``slavemodule.txt``) is taken out: when the FMU is built, ``resources`` is the script's folder,
    which pythonfmu's builder takes out itself.
    """
    if resources and resources in sys.path and os.path.isfile(os.path.join(resources, "slavemodule.txt")):
        sys.path.remove(resources)


class ProjectSlave(Fmi2Slave):
    """Base of the project's FMUs.

    Subclasses set class attributes:

    ``PARAMETERS``: ``(name, start, unit, description)``; the type follows the start value;
    ``INPUTS``: ``(name, start, unit, description)``, Reals;
    ``OUTPUTS``: ``(name, unit, description)``; Reals (unit given) or Integers (unit None);
    ``CALCULATED``: ``(name, unit, description)``, Real calculated parameters (fixed once initialized);
    ``DEPENDENCIES``: ``{output: [inputs its value at t_k depends on]}``;

    and implement ``start()`` (validate parameters, build the core objects), ``advance()`` (one
    sample), ``output(name)`` (value at the current communication point), ``capture()`` and
    ``restore(state)`` (the whole evolving state as JSON-able data). ``inputs_changed`` is True
    after an input was set, until the subclass clears it.
    """

    PARAMETERS = ()
    INPUTS = ()
    OUTPUTS = ()
    CALCULATED = ()
    DEPENDENCIES = {}
    author = "suspension-preview"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        exit_guard.install_for_this_host()  # pythonfmu 0.7.0's exit-time use-after-free: see exit_guard
        _leave_sys_path(self.resources)
        self.values = {}
        self.units = {}
        self.descriptions = {}
        self.inputs_changed = True
        self._error = None
        self._started = False
        self._mode = "instantiated"  # then "initialization", then "stepping"
        self._setters = {Real: {}, Integer: {}, String: {}, Boolean: {}}
        self._getters = {Real: {}, Integer: {}, String: {}, Boolean: {}}
        for name, start, unit, description in self.PARAMETERS:
            self._declare(name, start, unit, description, Fmi2Causality.parameter, Fmi2Variability.fixed,
                          self._parameter_setter(name))
        for name, start, unit, description in self.INPUTS:
            self._declare(name, float(start), unit, description, Fmi2Causality.input,
                          Fmi2Variability.continuous, self._input_setter(name))
        for name, unit, description in self.OUTPUTS:
            kind = Real if unit is not None else Integer
            variability = Fmi2Variability.continuous if unit is not None else Fmi2Variability.discrete
            self._declare_computed(kind, name, unit, description, Fmi2Causality.output, variability)
        for name, unit, description in self.CALCULATED:
            self._declare_computed(Real, name, unit, description, Fmi2Causality.calculatedParameter,
                                   Fmi2Variability.fixed)
        self.sample_time = self.values.get("controller.sample_time", 0.0)
        self._refusal_shown = False
        self._start_time = 0.0  # s, the host's startTime
        self._steps = 0  # samples since exitInitializationMode: the FMU's time is start + steps * Ts
        self._remainder_logged = False

    def _declare_computed(self, kind, name, unit, description, causality, variability):
        self.units[name] = unit
        self.descriptions[name] = description
        variable = kind(name, causality=causality, variability=variability, getter=self._output_getter(name))
        self.register_variable(variable)
        self._getters[kind][variable.value_reference] = variable.getter

    def _declare(self, name, start, unit, description, causality, variability, setter):
        self.values[name] = start
        self.units[name] = unit
        self.descriptions[name] = description
        kind = _TYPES[type(start)]
        variable = kind(name, causality=causality, variability=variability,
                        getter=lambda: self.values[name], setter=setter)
        self.register_variable(variable)
        self._setters[kind][variable.value_reference] = setter
        self._getters[kind][variable.value_reference] = variable.getter

    def _parameter_setter(self, name):
        def setter(value):
            if self._mode == "stepping":
                raise FmuError(f"parameter {name} is fixed: it can be set only before "
                               f"exitInitializationMode (tried {value!r})")
            self.values[name] = value
            self._started = False  # the model is built again with the new value
        return setter

    def _input_setter(self, name):
        values = self.values

        def setter(value):
            values[name] = value
            self.inputs_changed = True
        return setter

    def _output_getter(self, name):
        def getter():
            if not self._started:
                if self._mode == "instantiated":
                    return 0  # not defined before initialization mode
                self._start()  # outputs are calculated in initialization mode too
            return self.output(name)
        return getter

    def _start(self):
        self.sample_time = self.values.get("controller.sample_time", 0.0)
        # The Enumeration twins decide their Strings first (the String shows the option in effect).
        self.values.update(resolved(self.values, f"{_KIND.get(self.modelName, self.modelName)} {self.instance_name}"))
        self.start()
        self._started = True
        self.inputs_changed = True

    # --- hooks ---------------------------------------------------------------------------------
    def start(self):
        raise NotImplementedError

    def advance(self, current_time, step_size):
        raise NotImplementedError

    def output(self, name):
        raise NotImplementedError

    def capture(self):
        raise NotImplementedError

    def restore(self, state):
        raise NotImplementedError

    def finish(self):
        """Called on terminate; subclasses may log a summary."""

    # --- errors ----------------------------------------------------------------------------------
    def _report(self, where, exc):
        if isinstance(exc, (FmuError, ValueError, SuspensionPreviewError)):
            text = f"{where}: {exc}"
        else:
            text = f"{where}: {type(exc).__name__}: {exc}\n{traceback.format_exc()}"
        self._error = self._error or text
        self.log(text, Fmi2Status.error, "logStatusError")
        return text

    def warn(self, text):
        """Log a warning through the FMU logger (seen when the importer turns logging on)."""
        self.log(text, Fmi2Status.warning, "logStatusWarning")

    def _fatal(self, where, exc, record=True):
        """Log, tell the host, then raise through the wrapper (fmi2Fatal) with the instance kept alive;
        ``record``: the instance is failed from now on (later steps refused)."""
        if record:
            text = self._report(where, exc)
        else:
            text = f"{where}: {exc}"
            self.log(text, Fmi2Status.error, "logStatusError")
        self._tell_host(text, "fmi2Fatal")
        # pythonfmu 0.7.0 releases these three once on the exception path and again later.
        for obj in (self, type(self), self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise FmuError(text) from None

    # --- FMI callbacks ---------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = float(start_time)

    def enter_initialization_mode(self):
        self._mode = "initialization"

    def exit_initialization_mode(self):
        try:
            if not self._started:
                self._start()
            self._mode = "stepping"
            self._steps = 0
        except Exception as exc:
            self._fatal("exit_initialization_mode", exc)

    def do_step(self, current_time, step_size):
        ts = self.sample_time
        now = self._start_time + self._steps * ts
        on_time = abs(current_time - now) <= STEP_TOLERANCE * max(abs(now), ts)
        if self._error is None and self._mode == "stepping" and on_time:
            if abs(step_size - ts) <= STEP_TOLERANCE * ts:
                try:
                    self.advance(current_time, step_size)
                    self._steps += 1
                    return True
                except Exception as exc:
                    self._report(f"do_step(t={current_time!r} s)", exc)
                    return False
            if 0.0 < step_size < REMAINDER_FRACTION * ts:
                if not self._remainder_logged:
                    self._remainder_logged = True
                    self.warn(f"do_step(t={current_time!r} s): a remainder step of {step_size!r} s (shorter than "
                              f"{REMAINDER_FRACTION!r} of sample_time={ts!r} s) is taken as the end of the run: "
                              f"no new sample, outputs unchanged (not logged again)")
                return True
        if self._error is not None:
            self.log(f"do_step refused: the instance failed earlier ({self._error.splitlines()[0]}); "
                     f"reset it", Fmi2Status.error, "logStatusError")
        elif self._mode != "stepping":
            self._refuse(f"do_step(t={current_time!r} s)", FmuError("do_step before exitInitializationMode"))
        elif not on_time:
            self._fatal(f"do_step(t={current_time!r} s)",
                        FmuError(f"currentCommunicationPoint must be this FMU's time startTime + k*sample_time = "
                                 f"{now!r} s (k={self._steps}, within {STEP_TOLERANCE!r} of max(|t|, sample_time)), "
                                 f"got {current_time!r} s"))
        else:  # an error of the host's, not a failure of the model: fmi2Fatal, so that no host goes on quietly
            self._fatal(f"do_step(t={current_time!r} s)",
                        FmuError(f"communication step must equal sample_time={ts!r} s, got {step_size!r} s"))
        return False

    def _refuse(self, where, exc):
        """Log a call the host should not have made (fmi2Discard), and write it to the host's stderr."""
        self._tell_host(self._report(where, exc), "fmi2Discard")

    def _tell_host(self, text, status):
        """Write the first line of ``text`` to the host's stderr, once per instance, with the status it gets.

        pythonfmu 0.7 hands the FMU's log to the host only when the host has turned debug logging on,
        which ``fmpy simulate`` does not by default: without this line a refused initialization (a bare
        "status 4 (fatal)") or a refused step (fmi2Discard, after which fmpy stops quietly) would
        reach nobody.
        """
        if self._refusal_shown or sys.stderr is None:
            return
        self._refusal_shown = True
        try:
            sys.stderr.write(f"[ERROR] {self.modelName} {self.instance_name!r}: {text.splitlines()[0]} ({status})\n")
            sys.stderr.flush()
        except (OSError, ValueError):  # a closed or broken stderr must not turn a refusal into a crash
            pass

    def terminate(self):
        try:
            self.finish()
        except Exception as exc:
            self._fatal("terminate", exc)

    def _set(self, kind, vrs, values):
        try:
            setters = self._setters[kind]
            for vr, value in zip(vrs, values):
                setters[vr](value)
        except KeyError as exc:
            self._fatal(f"set {kind.__name__}", FmuError(f"valueReference {exc} is not a settable {kind.__name__}"))
        except Exception as exc:
            self._fatal(f"set {kind.__name__}", exc)

    def _get(self, kind, vrs):
        try:
            getters = self._getters[kind]
            return [getters[vr]() for vr in vrs]
        except KeyError as exc:
            self._fatal(f"get {kind.__name__}", FmuError(f"valueReference {exc} is not a {kind.__name__}"))
        except Exception as exc:
            self._fatal(f"get {kind.__name__}", exc)

    def set_real(self, vrs, values):
        self._set(Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set(Integer, vrs, values)

    def set_string(self, vrs, values):
        self._set(String, vrs, values)

    def set_boolean(self, vrs, values):
        self._set(Boolean, vrs, values)

    def get_real(self, vrs):
        return self._get(Real, vrs)

    def get_integer(self, vrs):
        return self._get(Integer, vrs)

    def get_string(self, vrs):
        return self._get(String, vrs)

    def get_boolean(self, vrs):
        return self._get(Boolean, vrs)

    # --- FMU state -------------------------------------------------------------------------------
    def _guid(self):
        """The GUID of this FMU's model description (read once), or the class name without one."""
        if getattr(self, "_state_guid", None) is None:
            guid = None
            if self.resources:
                try:
                    head = (Path(self.resources).parent / "modelDescription.xml").read_text(errors="replace")[:4096]
                    found = re.search(r'\sguid="([^"]{1,256})"', head)
                    guid = found.group(1) if found else None
                except OSError:
                    guid = None
            self._state_guid = guid or type(self).__name__
        return self._state_guid

    def _get_fmu_state(self):
        try:
            return encode_state(self._guid(), {
                "values": dict(self.values), "error": self._error, "started": self._started, "mode": self._mode,
                "clock": [self._start_time, self._steps], "model": self.capture() if self._started else None})
        except Exception as exc:
            self._fatal("get_fmu_state", exc)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return state if isinstance(state, bytes) else b""

    @staticmethod
    def _fmu_state_from_bytes(data):
        return bytes(data) if isinstance(data, (bytes, bytearray)) else b""

    def _set_fmu_state(self, state):
        """Check the whole blob, then make it the instance's state; a refused blob changes nothing."""
        saved, saved_values = dict(self.__dict__), dict(self.values)
        try:
            body = checked_body(decode_state(state, self._guid()), self.values)
            values, error, started, mode, clock = (body[k] for k in ("values", "error", "started", "mode", "clock"))
            rebuild = any(self.values[name] != values[name] for name, *_ in self.PARAMETERS)
            self.values.update(values)
            if started:
                if rebuild or not self._started:
                    self._start()
                self.restore(body["model"])
            self._started = started
            self._error = error
            self._mode = mode
            self._start_time, self._steps = float(clock[0]), clock[1]
            self.inputs_changed = True
        except Exception as exc:
            self.__dict__.clear()
            self.__dict__.update(saved)
            self.values.clear()
            self.values.update(saved_values)
            self._fatal("set_fmu_state", f"state refused, the instance is unchanged: {exc}", record=False)
