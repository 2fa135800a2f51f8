"""Baseline FMU: the road's outputs, no computation."""

from empty_fmus import EmptySlave


class EmptyRoad(EmptySlave):
    OUTPUTS = (("road_height", "m"), ("road_rate", "m/s"), ("preview_measurement", "m/s"))
    DEPENDENCIES = {"road_height": [], "road_rate": [], "preview_measurement": []}

    def do_step(self, current_time, step_size):
        return True
