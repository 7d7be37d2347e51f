"""Probe: a tiny model for the wrapper tests (messages with '%', logging categories, fmi2Fatal).

Built by tests/test_wrapper.py with the project's builder, like fmu_src/<Model>.
"""

from railcart.runtime.slave import ERROR, OK, Slave, Var


class Probe(Slave):
    VARIABLES = (
        Var("u", causality="input", variability="continuous", start=0.0, unit="1"),
        Var("k", causality="parameter", variability="tunable", initial="exact", start=1.0, unit="1"),
        Var("y", causality="output", variability="continuous", initial="calculated", unit="1"),
    )

    def step(self, t, h):
        if self["u"] == 1:
            return ERROR, "load at 100% of 5%s %d%%"
        if self["u"] == 3:
            return OK, "event: 50% done"
        return OK, ""

    def update_outputs(self):
        self["y"] = self["k"] * self["u"]

    def do_step(self, current_time, step_size):
        if self["u"] == 2:
            raise RuntimeError("escaped exception")  # reaches pythonfmu: fmi2Fatal
        return super().do_step(current_time, step_size)
