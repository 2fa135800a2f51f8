"""Road FMU: a random ISO 8608 road, the bump of eq. 53, or a measured profile, with a look-ahead sensor.

At ``t_k`` it shows the height ``z0(k)``, the mean rate ``w1(k)`` over ``[t_k, t_k+1]`` (so that
``z0(k+1) = z0(k) + Ts w1(k)``) and the look-ahead reading ``w1(k + Np) + eta(k)``.
"""

import os

from pythonfmu import DefaultExperiment

from suspension_preview.core.road import RoadWithLookahead
from suspension_preview.fmi.interfaces import INTERFACES
from suspension_preview.fmi.parameters import scenario_of
from suspension_preview.fmi.slave import ProjectSlave

_INTERFACE = INTERFACES["road"]


class SuspensionPreviewRoad(ProjectSlave):
    description = _INTERFACE.description
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = _INTERFACE.parameters
    INPUTS = _INTERFACE.inputs
    OUTPUTS = _INTERFACE.outputs
    DEPENDENCIES = _INTERFACE.dependencies

    def start(self):
        values, path = self.values, self.values.get("road.path", "")
        if path and not os.path.isabs(path) and self.resources:  # relative to the FMU's resources, as in C
            values = {**values, "road.path": os.path.join(self.resources, path)}
        sc = scenario_of(values, "road", f"road {self.instance_name}")
        self.road = RoadWithLookahead.from_scenario(sc)
        self._outputs = self.road.outputs()

    def advance(self, current_time, step_size):
        self.road.step()
        self._outputs = self.road.outputs()

    def output(self, name):
        return self._outputs[name]

    def capture(self):
        return self.road.get_state()

    def restore(self, state):
        self.road.set_state(state)
        self._outputs = self.road.outputs()
