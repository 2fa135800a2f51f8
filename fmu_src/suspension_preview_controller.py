"""Controller FMU: the delay-aware stochastic optimal preview LQG (Kalman predictor inside).

At ``t_k`` it shows ``control_command = u(k) = -Kc xh(k)`` from measurements up to ``k-1``;
``doStep`` takes the measurements of ``t_k`` and advances one sample. The design is computed when
leaving initialization mode (cached per parameter set).
"""

from pythonfmu import DefaultExperiment

from suspension_preview.controller import CHANNELS, PreviewController
from suspension_preview.lqg import design
from suspension_preview.fmi.parameters import CONTROLLER_PARAMETERS, scenario_of
from suspension_preview.fmi.slave import ProjectSlave


class SuspensionPreviewController(ProjectSlave):
    description = "Delay-aware stochastic optimal preview LQG controller of an active quarter-car suspension"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = CONTROLLER_PARAMETERS
    INPUTS = (
        ("measured_suspension_travel", 0.0, "m", "Measured suspension travel zs - zu at t_k (NaN: dropout)"),
        ("measured_body_acceleration", 0.0, "m/s2", "Measured body acceleration zs'' at t_k (NaN: dropout)"),
        ("preview_measurement", 0.0, "m/s", "Look-ahead road-rate reading w1(k + Np) + eta at t_k (NaN: dropout)"),
    )
    OUTPUTS = (
        ("control_command", "N", "Commanded actuator force u(k) = -Kc xh(k); acts after the plant's delay"),
        ("dropped_measurements", None, "Number of measurements skipped so far because they were not finite"),
    )
    DEPENDENCIES = {"control_command": [], "dropped_measurements": []}

    def start(self):
        self.controller = PreviewController(design(scenario_of(self.values, f"controller {self.instance_name}")))
        self._step = self.controller.step
        self._warned = set()

    def advance(self, current_time, step_size):
        values = self.values
        dropped = self._step(values["measured_suspension_travel"], values["measured_body_acceleration"],
                             values["preview_measurement"])
        for name in dropped:
            if name not in self._warned:
                self._warned.add(name)
                self.warn(f"t={current_time!r} s: {name} is not finite ({self.values[name]!r}); that channel "
                          f"is left out of the update (further dropouts are counted, not logged)")

    def output(self, name):
        if name == "control_command":
            return self.controller.command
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
