"""Controller FMU: the delay-aware stochastic optimal preview LQG (Kalman predictor inside).

At ``t_k`` it shows ``control_command = u(k) = -Kc xh(k)`` from measurements up to ``k-1``;
``doStep`` takes the measurements of ``t_k`` and advances one sample. The design is computed when
leaving initialization mode (cached per parameter set); its performance index J (eq. 51) is shown
from then on as the calculated parameter ``performance_index``.
"""

from dataclasses import fields
from math import isfinite

from pythonfmu import DefaultExperiment

from suspension_preview.controller import CHANNELS, PreviewController
from suspension_preview.lqg import design
from suspension_preview.fmi.parameters import parameter_table, scenario_of
from suspension_preview.fmi.slave import ProjectSlave, signal_input, signal_output
from suspension_preview.scenario import MeasurementRange
from suspension_preview.signals import SIGNALS

#: Channel -> the parameter that bounds it (the fields of MeasurementRange follow CHANNELS).
_RANGE_KEYS = dict(zip(CHANNELS, (f"{MeasurementRange.TABLE}.{f.name}" for f in fields(MeasurementRange))))


class SuspensionPreviewController(ProjectSlave):
    description = "Delay-aware stochastic optimal preview LQG controller of an active quarter-car suspension"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = parameter_table("controller")
    INPUTS = tuple(signal_input(name, f" at t_k (NaN, or beyond {_RANGE_KEYS[name]}: dropout)") for name in CHANNELS)
    OUTPUTS = (
        signal_output("control_command"),
        ("dropped_measurements", None, "Number of measurements skipped so far because they were not finite or "
                                       "beyond their plausible range (controller.measurement_range.*)"),
    )
    CALCULATED = (
        ("performance_index", "1", "Performance index J of eq. 51 of the design: the steady-state mean of "
                                   "rho1 zs''^2 + rho2 (zs - zu)^2 + rho3 (zu - z0)^2 + rho4 u^2 with the weights "
                                   "controller.weights.* (dimensionless: each weight carries the inverse unit of "
                                   "its squared signal); fixed once initialization is done"),
    )
    DEPENDENCIES = {"control_command": [], "dropped_measurements": []}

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
                       f"({_RANGE_KEYS[name]})")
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
        self.controller.set_state(state["controller"])
        self._warned = set(state["warned"])

    def finish(self):
        counts = {n: int(c) for n, c in zip(CHANNELS, self.controller.dropouts) if c}
        if counts:
            self.warn(f"dropped measurements over the run: {counts}")
