"""Controller FMU: the delay-aware stochastic optimal preview LQG (Kalman predictor inside).

At ``t_k`` it shows ``control_command = u(k) = -Kc xh(k)`` from measurements up to ``k-1``;
``doStep`` takes the measurements of ``t_k`` and advances one sample. The design is computed when
leaving initialization mode (cached per parameter set); its performance index J (eq. 51) is shown
from then on as the calculated parameter ``performance_index``.
"""

from math import isfinite

from pythonfmu import DefaultExperiment

from suspension_preview.common.errors import ParameterError, check_record, shown
from suspension_preview.core.controller import CHANNELS, PreviewController
from suspension_preview.core.lqg import design
from suspension_preview.core.signals import SIGNALS
from suspension_preview.fmi.interfaces import INTERFACES, RANGE_KEYS
from suspension_preview.fmi.parameters import scenario_of
from suspension_preview.fmi.slave import ProjectSlave

_INTERFACE = INTERFACES["controller"]


class SuspensionPreviewController(ProjectSlave):
    description = _INTERFACE.description
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = _INTERFACE.parameters
    INPUTS = _INTERFACE.inputs
    OUTPUTS = _INTERFACE.outputs
    DEPENDENCIES = _INTERFACE.dependencies
    CALCULATED = _INTERFACE.calculated

    def start(self):
        scenario = scenario_of(self.values, "controller", f"controller {self.instance_name}")
        self.controller = PreviewController(design(scenario))
        self._step = self.controller.step
        self._limits = dict(zip(CHANNELS, self.controller.limits))
        self._warned = set()

    def advance(self, current_time, step_size):
        values = self.values
        dropped = self._step(values["measured_suspension_travel"], values["measured_body_acceleration"],
                             values["preview_measurement"])
        for name in dropped:
            if name not in self._warned:
                self._warned.add(name)
                value = float(values[name])
                why = ("is not finite" if not isfinite(value) else
                       f"is beyond its plausible range +-{self._limits[name]!r} {SIGNALS[name].label} "
                       f"({RANGE_KEYS[name]})")
                self.warn(f"t={current_time!r} s: {name} {why} ({value!r}); that channel is left out of the "
                          f"update (further dropouts are counted, not logged)")

    def output(self, name):
        if name == "control_command":
            return self.controller.command
        if name == "performance_index":
            return self.controller.design.performance_index
        return int(sum(self.controller.dropouts))

    def capture(self):
        return {"controller": self.controller.get_state(), "warned": sorted(self._warned)}

    def restore(self, state):
        check_record("controller FMU state", state, ("controller", "warned"))
        warned = state["warned"]
        if not isinstance(warned, list) or not set(warned) <= set(CHANNELS):
            raise ParameterError(f"controller FMU state warned must list channels of {CHANNELS}, got {shown(warned)}")
        self.controller.set_state(state["controller"])
        self._warned = set(warned)

    def finish(self):
        counts = {n: int(c) for n, c in zip(CHANNELS, self.controller.dropouts) if c}
        if counts:
            self.warn(f"dropped measurements over the run: {counts}")
