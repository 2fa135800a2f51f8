"""Baseline FMU: the plant's inputs and outputs, no computation."""

from empty_fmus import _Empty


class EmptyPlant(_Empty):
    INPUTS = ("control_command", "road_height", "road_rate")
    OUTPUTS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force",
               "measured_suspension_travel", "measured_body_acceleration", "body_displacement",
               "wheel_displacement")

    def do_step(self, current_time, step_size):
        return True
