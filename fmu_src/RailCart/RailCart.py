"""RailCart: the paper's 6-DOF rail-guided cart with rope-suspended payload.

FMI 2.0 co-simulation slave. The interface is the table below; the physics is
in ``railcart.physics`` (equations: readme.md beside this file). Built by
``railcart build``, which bundles the physics under a versioned name.
"""

import dataclasses
import math

import numpy as np

from railcart.physics import compiled, layout
from railcart.physics import parameters as par
from railcart.physics.cart import N_STATE, OUTPUTS, Cart, Inputs
from railcart.physics.integrate import CartState, NeedsScipy, Stepper
from railcart.runtime.plan import Native, function_address
from railcart.runtime.slave import DISCARD, ERROR, OK, WARNING, Slave, SlaveError, Var

#: 0: the compiled stepper (RODAS4 in C, railcart.physics.compiled), the default;
#: 1..4: the scipy/Python reference stepper with that integrator
SOLVER_NAMES = par.SOLVERS
#: the compiled library loaded now, from the resources of the FMU this module is imported from:
#: a later instance of the same FMU (another extraction, whose modules are these) may start
#: after this extraction was deleted (fmpy's simulate_fmu deletes its folder), and would find
#: no sources to load it from then (the solver 0 instance after a solver 1 run)
compiled.LIBRARY.get(quiet=True)
_FAST_STATUS = {compiled.RC_OK_EVENTS: OK, compiled.RC_DISCARD: DISCARD, compiled.RC_ERROR: ERROR}
BOOLEAN_OUTPUTS = ("brake_holding", "cart_standstill", "hoist_brake_holding")

_COORD = (("rad", "motor rotor + coupling driving disk"), ("rad", "coupling driven disk + gear stage I"),
          ("rad", "gear stage II"), ("m", "cart travel"), ("rad", "hoisting drum (> 0 lifts)"),
          ("rad", "payload swing angle"))
_RATE = {"rad": "rad/s", "m": "m/s"}
#: the units a tool shows them in (a DisplayUnit of their unit: railcart.fmi.units.DISPLAY_UNITS)
DISPLAY = {"m1": "t", "m2": "t", "W": "kN", "M1": "kN.m", "M2": "kN.m", "M1st": "kN.m", "M2st": "kN.m",
           "q[6]": "deg", **{f"dq[{i}]": "rpm" for i in (1, 2, 3, 5)}, "dq[6]": "deg/s",
           "M_coupling": "kN.m", "M_shaft2": "kN.m", "M_shaft3": "kN.m", "M_brake": "kN.m",
           "M_hoist_brake": "kN.m", "F_traction": "kN", "F_resistance": "kN", "rope_tension": "kN"}


def _interface():
    out = [Var(p.name, causality="parameter", variability="fixed", initial="exact", start=p.default,
               unit=p.unit, description=p.description, min=p.min, max=p.max) for p in par.ALL]
    out += [
        Var("small_angle", "Boolean", "parameter", "fixed", "exact", False,
            description="true: the paper's small-angle model (sin q6 = q6, cos q6 = 1, N = 0)"),
        Var("solver", "Integer", "parameter", "fixed", "exact", 0, min=min(par.SOLVERS), max=max(par.SOLVERS),
            description="integrator inside doStep: 0 RODAS4 compiled to C (stiff, error-controlled; "
                        "the default, falls back to 1 without a C compiler), 1 Radau (scipy), "
                        "2 BDF, 3 LSODA, 4 fixed-step RK4 (the paper's method)"),
    ]
    out += [Var(p.name, causality="parameter", variability="fixed", initial="exact", start=p.default,
                unit=p.unit, description=p.description, min=p.min, max=p.max) for p in par.NUMERICS]
    out += [
        Var("M1", causality="input", variability="continuous", start=0.0, unit="N.m",
            description="travel motor torque, reduced to the slow-speed shaft"),
        Var("M2", causality="input", variability="continuous", start=0.0, unit="N.m",
            description="hoist motor torque at the drum (> 0 lifts)"),
        Var("M1st", causality="input", variability="continuous", start=0.0, unit="N.m", min=0.0,
            description="brake moment available on q1 (0: brake released)"),
        Var("M2st", causality="input", variability="continuous", start=0.0, unit="N.m", min=0.0,
            description="hoist brake moment available on the drum (0: released)"),
    ]
    for i, (unit, what) in enumerate(_COORD, start=1):
        out.append(Var(f"q[{i}]", causality="output", variability="continuous", initial="exact",
                       start=0.0, unit=unit, description=f"q{i}: {what}"))
    for i, (unit, what) in enumerate(_COORD, start=1):
        out.append(Var(f"dq[{i}]", causality="output", variability="continuous", initial="exact",
                       start=0.0, unit=_RATE[unit], description=f"dq{i}: velocity of {what}"))
    for name, unit, desc in OUTPUTS:
        if name in BOOLEAN_OUTPUTS:
            out.append(Var(name, "Boolean", "output", "discrete", "calculated", description=desc))
        else:
            out.append(Var(name, causality="output", variability="continuous", initial="calculated",
                           unit=unit, description=desc))
    return tuple(dataclasses.replace(v, display_unit=DISPLAY.get(v.name)) for v in out)


class RailCart(Slave):
    """Rail-guided cart with rope-suspended payload (6 DOF, Lagrangian model)."""

    VARIABLES = _interface()
    NATIVE_INPUTS = Inputs._fields  # the order of compiled.CompiledStepper.u
    NATIVE_OUTPUTS = layout.OUTPUT_NAMES  # the order of compiled.CompiledStepper.out
    NOTES = {p.name: p.why for p in par.ALL}
    DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 20.0, "stepSize": 0.01, "tolerance": 1e-6}
    description = "Rail-guided cart with rope-suspended payload (6-DOF Lagrangian model)"
    #: the standalone FMU (model.c beside this file): texts its config.h carries
    STANDALONE_DEFINES = {"RC_SOLVER_CHOICES": ", ".join(f"{k} ({n})" for k, n in par.SOLVERS.items())}

    @classmethod
    def standalone_tables(cls) -> dict[str, tuple[str, ...]]:
        """Value references in the order of the C core's arrays (model.c reads them)."""
        return {"rc_values_vr": layout.VALUES.names, "rc_in_vr": cls.NATIVE_INPUTS,
                "rc_out_vr": cls.NATIVE_OUTPUTS, "rc_q_vr": tuple(f"q[{i}]" for i in range(1, 7)),
                "rc_dq_vr": tuple(f"dq[{i}]" for i in range(1, 7))}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.cart = None
        self.stepper = None
        self.state = None
        self.fast = None  # compiled.CompiledStepper when solver = 0
        self.E0 = 0.0
        self._out_vrs = np.array([self.vr[n] for n in layout.OUTPUT_NAMES], int)

    def inputs(self) -> Inputs:
        return Inputs(*(self[name] for name in Inputs._fields))

    def setup(self):
        values = {p.name: float(self[p.name]) for p in par.ALL}
        numerics = {p.name: float(self[p.name]) for p in par.NUMERICS}
        solver = int(self["solver"])
        q0 = [float(self[f"q[{i}]"]) for i in range(1, 7)]
        dq0 = [float(self[f"dq[{i}]"]) for i in range(1, 7)]
        # solver 0: the C core's checks (cart_c/setup.c), as the standalone FMU makes them; the
        # Python ones (the same rules and texts: tests/test_standalone.py) for solvers 1-4 and
        # where no compiled library exists
        core = compiled if solver == 0 and compiled.LIBRARY.available() else par
        problems = core.problems({**values, **numerics})
        if (msg := par.solver_problem(solver)) is not None:
            problems.append(msg)
        tolerance = par.BY_NAME["default_tolerance"]
        if self.tolerance is not None and (msg := tolerance.problem(self.tolerance)):
            problems.append(msg.replace("parameter default_tolerance", "fmi2SetupExperiment's tolerance"))
        if not problems:
            problems = core.start_problems({**values, **numerics} if core is compiled else values, q0, dq0)
        if problems:
            return problems
        tol = self.tolerance if self.tolerance is not None else float(self["default_tolerance"])
        self.cart = Cart(values, small_angle=bool(self["small_angle"]))
        self._drop_native()
        self.fast = self.stepper = self.state = None
        if solver == 0:
            try:
                self.fast = compiled.CompiledStepper(self.cart, rtol=tol)
            except RuntimeError as exc:
                self._log(WARNING, f"solver = 0: {exc}; using solver = 1 (scipy Radau) instead")
                solver = 1
        if self.fast is not None:  # the start state of the C core (cart_c/setup.c), as standalone
            self.fast.start(q0, dq0, self.inputs(), t=self.start_time)
            self.E0 = float(self.fast.state[compiled.S_E0])
            self.fast.compute_outputs()
        else:
            state = CartState.start(self.cart, q0, dq0, self.inputs(), t=self.start_time)
            self.E0 = sum(self.cart.energy(state.y))
            try:
                self.stepper = Stepper(self.cart, SOLVER_NAMES[solver], rtol=tol,
                                       rk4_dt=float(self["rk4_dt"]))
            except NeedsScipy as exc:  # a clear message, not an internal error
                return [f"solver = {solver}: {exc}"]
            self.state = state
        return []

    def step(self, t, h):
        fast = self.fast
        if fast is not None:  # hot path: one C call does the whole step and the outputs
            fast.u[:] = self.u
            rc = fast.c_step(fast.handle, t, h)
            if rc == compiled.RC_OK:
                return OK, ""
            if rc == compiled.RC_TIME_MISMATCH:
                return ERROR, (f"fmi2DoStep: currentCommunicationPoint = {t!r} s but the FMU is at "
                               f"t = {float(fast.state[compiled.S_T])!r} s")
            return _FAST_STATUS[rc], fast.message()
        if abs(t - self.state.t) > 1e-9 * max(1.0, abs(t)):
            return ERROR, (f"fmi2DoStep: currentCommunicationPoint = {t!r} s but the FMU is at "
                           f"t = {self.state.t!r} s")
        self.state.t = t
        res = self.stepper.step(self.state, h, self.inputs())
        if res.status == "ok":
            return OK, "; ".join(res.transitions)
        return (DISCARD if res.status == "discard" else ERROR), res.message

    def update_outputs(self):
        if self.fast is not None:
            self.values[self._out_vrs] = self.fast.out
            return
        out = self.cart.outputs(self.state.y, self.inputs(), self.state.modes, self.E0)
        vr = self.vr
        for name, value in out.items():
            self.values[vr[name]] = value

    def native(self):
        f = self.fast
        if f is None:
            return None
        if self._attached is not None and self._attached.ctx == f._handle:
            return self._attached
        return Native(ctx=f._handle, step=function_address(f.lib.rc_step), update=None,
                      message=function_address(f.lib.rc_message), inp=f.u, out=f.out)

    def check_model_state(self, state, values):
        try:
            st = CartState.from_dict(state["cart"])
            E0 = float(state["E0"])
        except (KeyError, TypeError, ValueError) as exc:
            raise SlaveError(f"the saved cart state is incomplete ({exc!r})") from None
        if len(st.y) != N_STATE or not all(m in (-1, 0, 1) for m in st.modes) or len(st.modes) != 3:
            raise SlaveError("the saved cart state has the wrong shape")
        if not (math.isfinite(st.t) and math.isfinite(E0) and math.isfinite(st.h_next) and st.h_next > 0
                and np.all(np.isfinite(st.y))):
            raise SlaveError("the saved cart state has non-finite values")
        u = Inputs(*(float(values[n]) for n in self.NATIVE_INPUTS))
        if compiled.LIBRARY.available():  # the C core's check (cart_c/setup.c), as the standalone FMU's
            problems = compiled.state_problems({n: float(values[n]) for n in layout.VALUES.names}, st, u)
        else:  # the same rules in Python
            problems = st.problems({p.name: float(values[p.name]) for p in par.ALL}, u)  # as start values are
        if problems:
            raise SlaveError("the saved cart state is not one the cart can be in: " + "; ".join(problems))

    def model_state(self):
        st = self.fast.cart_state() if self.fast is not None else self.state
        return {"cart": st.to_dict(), "E0": self.E0}

    def load_model_state(self, state):
        st = CartState.from_dict(state["cart"])
        self.E0 = float(state["E0"])
        if self.fast is not None:
            self.fast.load_state(st, self.E0)
            self.fast.set_inputs(self.inputs())
            self.fast.compute_outputs()
        else:
            self.state = st
