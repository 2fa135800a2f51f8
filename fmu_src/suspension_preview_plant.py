"""Plant FMU: the quarter car with its true actuator delay, exact sampling and noisy sensors.

At ``t_k`` the outputs use the force in effect on ``[t_k, t_k+1]``, ``u(k - l)``; for a zero delay
that is the ``control_command`` input set at ``t_k`` (declared as a dependency), so a master must
set the command before reading the plant.
"""

from pythonfmu import DefaultExperiment

from suspension_preview.fmi.parameters import PLANT_PARAMETERS, scenario_of
from suspension_preview.fmi.slave import ProjectSlave
from suspension_preview.plant import QuarterCarPlant


class SuspensionPreviewPlant(ProjectSlave):
    description = "Quarter-car active suspension with actuator delay and noisy travel/acceleration sensors"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
    PARAMETERS = PLANT_PARAMETERS
    INPUTS = (
        ("control_command", 0.0, "N", "Commanded actuator force u(k), applied after the delay"),
        ("road_height", 0.0, "m", "Road height z0 under the wheel at t_k"),
        ("road_rate", 0.0, "m/s", "Mean road rate w1(k) over [t_k, t_k+1] (held over the step)"),
    )
    OUTPUTS = (
        ("body_acceleration", "m/s2", "Body acceleration zs'' at t_k (true)"),
        ("suspension_travel", "m", "Suspension travel zs - zu at t_k (true)"),
        ("tire_deflection", "m", "Tire deflection zu - z0 at t_k (true)"),
        ("control_force", "N", "Actuator force in effect on [t_k, t_k+1], u(k - l)"),
        ("measured_suspension_travel", "m", "Suspension travel sensor: truth plus white noise"),
        ("measured_body_acceleration", "m/s2", "Body acceleration sensor: truth plus white noise"),
        ("body_displacement", "m", "Absolute body displacement zs at t_k"),
        ("wheel_displacement", "m", "Absolute wheel displacement zu at t_k"),
    )
    DEPENDENCIES = {
        "body_acceleration": ["control_command"], "suspension_travel": [], "tire_deflection": [],
        "control_force": ["control_command"], "measured_suspension_travel": [],
        "measured_body_acceleration": ["control_command"], "body_displacement": ["road_height"],
        "wheel_displacement": ["road_height"],
    }

    def start(self):
        sc = scenario_of(self.values, f"plant {self.instance_name}")
        self.plant = QuarterCarPlant(sc.vehicle, sc.controller.sample_time, sc.controller.delay,
                                     (sc.noise.suspension_travel, sc.noise.body_acceleration), sc.noise.seed)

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
