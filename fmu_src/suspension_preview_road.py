"""Road FMU: a random ISO 8608 road, the bump of eq. 53, or a measured profile, with a look-ahead sensor.

At ``t_k`` it shows the height ``z0(k)``, the mean rate ``w1(k)`` over ``[t_k, t_k+1]`` (so that
``z0(k+1) = z0(k) + Ts w1(k)``) and the look-ahead reading ``w1(k + Np) + eta(k)``.
"""

from pythonfmu import DefaultExperiment

from suspension_preview.fmi.parameters import ROAD_PARAMETERS, scenario_of
from suspension_preview.fmi.slave import ProjectSlave
from suspension_preview.road import RoadWithLookahead


class SuspensionPreviewRoad(ProjectSlave):
    description = "Road profile under the wheel and its look-ahead (preview) sensor"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = ROAD_PARAMETERS
    OUTPUTS = (
        ("road_height", "m", "Road height z0 under the wheel at t_k"),
        ("road_rate", "m/s", "Mean road rate w1(k) over [t_k, t_k+1]"),
        ("preview_measurement", "m/s", "Look-ahead sensor: road rate w1(k + Np) preview seconds ahead, plus noise"),
    )
    DEPENDENCIES = {"road_height": [], "road_rate": [], "preview_measurement": []}

    def start(self):
        sc = scenario_of(self.values, f"road {self.instance_name}")
        self.road = RoadWithLookahead(sc.road.make_profile(), sc.controller.sample_time, sc.controller.preview,
                                      sc.noise.preview, sc.noise.seed)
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
