"""The floor of the benchmarks: the cheapest useful pythonfmu FMU.

One state x, one input u, explicit update x += u h; outputs x and u. Built with
plain pythonfmu (no railcart plumbing), so stepping it from fmpy costs what the
pythonfmu call itself costs.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Floor(Fmi2Slave):
    description = "trivial FMU: x' = u, explicit Euler"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.x = 0.0
        self.y = 0.0
        cont = Fmi2Variability.continuous
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=cont))
        self.register_variable(Real("x", causality=Fmi2Causality.output, variability=cont))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=cont))

    def do_step(self, current_time, step_size):
        self.x += self.u * step_size
        self.y = self.u
        return True
