"""Baseline FMU: the plant's inputs and outputs, no computation."""

from empty_fmus import EmptySlave


class EmptyPlant(EmptySlave):
    INPUTS = ("control_command", "road_height", "road_rate")
    OUTPUTS = (("body_acceleration", "m/s2"), ("suspension_travel", "m"), ("tire_deflection", "m"),
               ("control_force", "N"), ("measured_suspension_travel", "m"), ("measured_body_acceleration", "m/s2"),
               ("body_displacement", "m"), ("wheel_displacement", "m"))
    DEPENDENCIES = {"body_acceleration": ["control_command"], "suspension_travel": [], "tire_deflection": [],
                    "control_force": ["control_command"], "measured_suspension_travel": [],
                    "measured_body_acceleration": ["control_command"], "body_displacement": ["road_height"],
                    "wheel_displacement": ["road_height"]}

    def do_step(self, current_time, step_size):
        return True
