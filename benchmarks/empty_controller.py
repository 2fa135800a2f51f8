"""Baseline FMU: the controller's inputs and output, no computation."""

from empty_fmus import EmptySlave


class EmptyController(EmptySlave):
    INPUTS = ("measured_suspension_travel", "measured_body_acceleration", "preview_measurement")
    OUTPUTS = (("control_command", "N"),)
    DEPENDENCIES = {"control_command": []}

    def do_step(self, current_time, step_size):
        return True
