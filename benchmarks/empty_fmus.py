"""Empty pythonfmu FMUs with the inputs and outputs of the project's three: the baselines.

``do_step`` does nothing but return True, so stepping them measures the FMI and pythonfmu cost
alone. Built by the benchmarks into a temporary folder.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class _Empty(Fmi2Slave):
    INPUTS = ()
    OUTPUTS = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in self.INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in self.OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
