"""Plant FMU: the quarter car with its true actuator delay, exact sampling and noisy sensors.

At ``t_k`` the outputs use the force in effect on ``[t_k, t_k+1]``, ``u(k - l)``; for a zero delay
that is the ``control_command`` input set at ``t_k`` (declared as a dependency), so a master must
set the command before reading the plant.
"""

from pythonfmu import DefaultExperiment

from suspension_preview.fmi.interfaces import INTERFACES
from suspension_preview.fmi.parameters import scenario_of
from suspension_preview.fmi.slave import ProjectSlave
from suspension_preview.plant import QuarterCarPlant

_INTERFACE = INTERFACES["plant"]


class SuspensionPreviewPlant(ProjectSlave):
    description = _INTERFACE.description
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = _INTERFACE.parameters
    INPUTS = _INTERFACE.inputs
    OUTPUTS = _INTERFACE.outputs
    DEPENDENCIES = _INTERFACE.dependencies

    def start(self):
        sc = scenario_of(self.values, "plant", f"plant {self.instance_name}")
        self.plant = QuarterCarPlant.from_scenario(sc)

    def advance(self, current_time, step_size):
        self.plant.step(self.values["control_command"], self.values["road_rate"])
        self.inputs_changed = True

    def output(self, name):
        if self.inputs_changed:  # the outputs at t_k depend on the command (l = 0) and the road height
            self._outputs = self.plant.outputs(self.values["control_command"], self.values["road_height"])
            self.inputs_changed = False
        return self._outputs[name]

    def capture(self):
        return self.plant.get_state()

    def restore(self, state):
        self.plant.set_state(state)
