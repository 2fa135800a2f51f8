"""Empty pythonfmu FMUs with the inputs, outputs and output dependencies of the project's three.

``do_step`` does nothing but return True, so stepping them measures the FMI, pythonfmu and master
cost alone. Built by the benchmarks into a temporary folder.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class EmptySlave(Fmi2Slave):
    INPUTS = ()
    OUTPUTS = ()
    CALCULATED = ()  # no calculated parameters (the build reads the attribute of every FMU class)
    DEPENDENCIES = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # What the build's model-description step reads (units, descriptions, dependencies).
        self.values = {"controller.sample_time": 0.01}
        self.units, self.descriptions = {}, {}
        for name in self.INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name, _ in self.OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        for name in self.INPUTS:
            self.units[name], self.descriptions[name] = "1", "input"
        for name, unit in self.OUTPUTS:
            self.units[name], self.descriptions[name] = unit, "output"

    def do_step(self, current_time, step_size):
        return True
