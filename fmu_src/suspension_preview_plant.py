"""Plant FMU: the quarter car with its true actuator delay, exact sampling and noisy sensors.

At ``t_k`` the outputs use the force in effect on ``[t_k, t_k+1]``, ``u(k - l)``; for a zero delay
that is the ``control_command`` input set at ``t_k`` (declared as a dependency), so a master must
set the command before reading the plant. The dynamics follow ``control_command`` and ``road_rate``
only; ``road_height`` only offsets the absolute displacements, and a warning is logged (once) when
it moves in a way ``road_rate`` does not explain.
"""

from pythonfmu import DefaultExperiment

from suspension_preview.common.errors import ParameterError, check_reals, check_record, shown
from suspension_preview.core.plant import QuarterCarPlant, unexplained_height_change
from suspension_preview.fmi.interfaces import INTERFACES
from suspension_preview.fmi.parameters import scenario_of
from suspension_preview.fmi.slave import ProjectSlave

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
        self._road = None  # (road_height, road_rate) of the previous step
        self._road_warned = False

    def advance(self, current_time, step_size):
        values = self.values
        height, rate = values["road_height"], values["road_rate"]
        if self._road is not None and not self._road_warned:
            gap = unexplained_height_change(*self._road, height, self.sample_time)
            if gap:
                self._road_warned = True
                self.warn(f"t={current_time!r} s: road_height moved by {float(height - self._road[0])!r} m over "
                          f"the last step, road_rate explains {float(self.sample_time * self._road[1])!r} m: the "
                          f"dynamics follow road_rate only, road_height only offsets body_displacement and "
                          f"wheel_displacement (not logged again)")
        self._road = (height, rate)
        self.plant.step(values["control_command"], rate)
        self.inputs_changed = True

    def output(self, name):
        if self.inputs_changed:  # the outputs at t_k depend on the command (l = 0) and the road height
            self._outputs = self.plant.outputs(self.values["control_command"], self.values["road_height"])
            self.inputs_changed = False
        return self._outputs[name]

    def capture(self):
        return {"plant": self.plant.get_state(), "road": self._road, "road_warned": self._road_warned}

    def restore(self, state):
        check_record("plant FMU state", state, ("plant", "road", "road_warned"))
        road = None if state["road"] is None else tuple(check_reals("plant FMU state road", state["road"], 2).tolist())
        if not isinstance(state["road_warned"], bool):
            raise ParameterError(f"plant FMU state road_warned must be true or false, "
                                 f"got {shown(state['road_warned'])}")
        self.plant.set_state(state["plant"])
        self._road = road
        self._road_warned = state["road_warned"]
