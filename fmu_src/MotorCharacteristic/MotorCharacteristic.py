"""MotorCharacteristic: static torque-speed characteristic of a drive motor behind a gear.

FMI 2.0 co-simulation slave. With control = 0 (a contactor) it has no state: the outputs
follow directly from the inputs (direct feedthrough) and are recomputed whenever an input is
set after initialization, so a Gauss-Seidel master can read M right after setting w. With
control = 1 (a frequency converter, physics.vfd) the outputs are a function of the inputs and
of the converter's state, which fmi2DoStep advances and the FMU state saves.
Equations: readme.md beside this file; physics in ``railcart.physics.motor``.
"""

import dataclasses
import math

from railcart.physics import motor, motor_layout, motor_native, vfd
from railcart.runtime.plan import Native, function_address
from railcart.runtime.slave import ERROR, OK, WARNING, Slave, SlaveError, Var

#: loaded now, from this FMU's resources (see RailCart.py: a later extraction may be gone by then)
motor_native.LIBRARY.get(quiet=True)
#: the units a tool shows them in (a DisplayUnit of their unit: railcart.fmi.units.DISPLAY_UNITS)
DISPLAY = {"P_n": "kW", "w": "rpm", "P": "kW"}


def _interface():
    out = [Var("characteristic", "Integer", "parameter", "fixed", "exact", motor.DEFAULT_CHARACTERISTIC,
               description=motor.NON_REAL["characteristic"][0], min=min(motor.CHARACTERISTICS),
               max=max(motor.CHARACTERISTICS)),
           Var("control", "Integer", "parameter", "fixed", "exact", motor.CONTACTOR,
               description=motor.NON_REAL["control"][0], min=min(motor.CONTROLS), max=max(motor.CONTROLS)),
           Var("shaper", "Integer", "parameter", "fixed", "exact", 0,
               description=motor.NON_REAL["shaper"][0], min=0, max=3)]
    out += [Var(p.name, causality="parameter", variability="fixed", initial="exact", start=p.default,
                unit=p.unit, description=p.description, min=p.min, max=p.max)
            for p in motor.REAL_PARAMETERS]
    out += [
        Var("table", "String", "parameter", "fixed", "exact", motor.TRAVEL_TABLE,
            description=motor.NON_REAL["table"][0]),
        Var("w", causality="input", variability="continuous", start=0.0, unit="rad/s",
            min=-motor.W_MAX, max=motor.W_MAX,
            description="angular velocity of the driven shaft (travel: dq[1]; hoist: dq[5])"),
        Var("direction", "Integer", "input", "discrete", start=motor.DEFAULT_DIRECTION, min=-1, max=1,
            description="contactor state: +1 forward, -1 reverse (characteristic mirrored), 0 off"),
        Var("M", initial="calculated", unit="N.m", depends=("w", "direction"),
            description="motor torque reduced to the driven shaft (travel: M1; hoist: M2)"),
        Var("M_motor", initial="calculated", unit="N.m", depends=("w", "direction"),
            description="torque at the motor shaft"),
        Var("n_motor", initial="calculated", unit="rpm", depends=("w",), description="motor speed, i w"),
        Var("slip", initial="calculated", unit="1", depends=("w", "direction"),
            description="1 - d n_motor/n_ref (n_ref: n_0 linear, n_s otherwise; forward field when off); "
                        "converter: speed error per rated speed (n_ref - n_motor)/n_n"),
        Var("P", initial="calculated", unit="W", depends=("w", "direction"),
            description="power delivered to the driven shaft, M w (< 0: the shaft drives the motor)"),
    ]
    return tuple(dataclasses.replace(v, display_unit=DISPLAY.get(v.name)) for v in out)


class MotorCharacteristic(Slave):
    """Drive motor (linear, Kloss or tabulated characteristic) reduced to the driven shaft."""

    VARIABLES = _interface()
    NOTES = {
        **{p.name: p.why for p in motor.REAL_PARAMETERS},
        **{name: why for name, (_, why) in motor.NON_REAL.items()},
        "w": "the master connects the driven coordinate's velocity, already reduced to that shaft; "
             "the range (motor.W_MAX) is ten times the fastest synchronous shaft speed the parameter "
             "ranges admit, far beyond any real drive, and keeps every output finite",
        "direction": "a reversing contactor of a cage motor has exactly these three states; "
                     "start +1 so that the FMU alone shows the characteristic",
    }
    DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 17.0, "stepSize": 0.05}
    description = "Static torque-speed characteristic of a drive motor, reduced through a gear"

    OUTPUTS = ("M", "M_motor", "n_motor", "slip", "P")

    @classmethod
    def standalone_tables(cls) -> dict[str, tuple[str, ...]]:
        """Value references in the order of the C core's arrays (model.c beside this file)."""
        return {"rc_params_vr": motor_layout.PARAMS, "rc_in_vr": cls.NATIVE_INPUTS, "rc_out_vr": cls.OUTPUTS}
    NATIVE_INPUTS = ("w", "direction")  # the order of motor_native.NativeMotor.inp
    NATIVE_OUTPUTS = OUTPUTS  # the order of motor_native.NativeMotor.out

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.drive = None
        self.compiled = None  # motor_native.NativeMotor: the characteristic in C, for the hot path
        self._output_vrs = {self.vr[name] for name in self.OUTPUTS}
        self._out_list = [self.vr[name] for name in self.OUTPUTS]
        self._in_vrs = (self.vr["w"], self.vr["direction"])
        #: (w, sign of w, direction) the outputs were computed for, with self.drive (the sign: -0.0
        #: == 0.0, but n_motor and P follow the sign of a zero w, as on the hot path)
        self._evaluated = None
        self.converter = None  # vfd.Converter or vfd.NativeConverter when control = 1 or 2

    def parameter_values(self) -> dict:
        values = {p.name: float(self[p.name]) for p in motor.REAL_PARAMETERS}
        values["characteristic"] = int(self["characteristic"])
        values["control"] = int(self["control"])
        values["shaper"] = int(self["shaper"])
        values["table"] = self.string("table")
        return values

    def input_problem(self) -> str | None:
        """Why the inputs cannot be evaluated (w not finite or outside its declared range, a
        direction other than -1, 0, +1), or None; in C: motor_c's rc_motor_input_problem."""
        w, d = float(self["w"]), int(self["direction"])
        problem = self.spec["w"].range_problem(w, "input")
        if problem:
            return problem
        if d not in motor.DIRECTIONS:
            return f"input direction = {d!r} must be -1, 0 or +1"
        return None

    def setup(self):
        values = self.parameter_values()
        problems = motor.problems(values)
        problem = self.input_problem()
        if problem:
            problems.append("start value of " + problem)
        if problems:
            return problems
        self.drive = motor.drive(values)
        self._evaluated = None
        self._drop_native()
        self.compiled = None
        self.converter = None
        if values["control"] in motor.CONVERTERS:  # stateful: every call through Python, vfd.c's program
            self.converter = vfd.converter(values)
            kind = "in C" if isinstance(self.converter, vfd.NativeConverter) else "in Python"
            self._log(OK, f"{motor.CONTROLS[values['control']]} ({kind}), shaper "
                          f"{motor.SHAPER_NAMES[values['shaper']]}")
            return []
        if motor_native.LIBRARY.available():  # the configuration built in C, as a standalone FMU builds it
            self.compiled = motor_native.NativeMotor.from_values(values, self.drive)
        else:
            self._log(OK, f"characteristic evaluated in Python: {motor_native.LIBRARY.unavailable_reason()}")
        self._log(OK, f"{motor.CHARACTERISTICS[values['characteristic']]}: {motor.summary(self.drive)}")
        return []

    def native(self):
        if self.converter is not None:
            return self._native_converter()
        m = self.compiled
        if m is None:
            return None
        return self._plan(m.handle, m.lib, "rc_motor_", m.inp, m.out)

    def _native_converter(self):
        """The converter's plan: vfd.c's rc_vfd_plan_* on the same converter the Python calls use."""
        c = self.converter
        if not isinstance(c, vfd.NativeConverter):
            return None
        c.set_time(self.time)  # the plan's time follows the slave's (set, restored, stepped)
        return self._plan(c.handle, c.lib, "rc_vfd_plan_", c.inp, c.out)

    def _plan(self, ctx, lib, prefix: str, inp, out):
        """The plan of the native context ctx: lib's <prefix>step, update and message on inp, out
        (the one already attached if it is ctx's)."""
        if self._attached is not None and self._attached.ctx == ctx:
            return self._attached
        fn = {name: function_address(getattr(lib, prefix + name)) for name in ("step", "update", "message")}
        return Native(ctx=ctx, inp=inp, out=out, **fn)

    def pulled(self):
        self._evaluated = None  # the outputs came from the C code

    def step(self, t, h):
        problem = self.input_problem()
        if problem:
            return ERROR, f"fmi2DoStep: {problem}"
        if self.converter is not None:
            problem = self.converter.step(t, h, float(self["w"]), float(int(self["direction"])))
            if problem:
                return ERROR, f"fmi2DoStep: {problem}"
        return OK, ""

    def model_state(self) -> dict:
        return {"converter": self.converter.get_state()} if self.converter is not None else {}

    def check_model_state(self, state, values):
        if int(values["control"]) not in motor.CONVERTERS:
            return
        saved = state.get("converter")
        if not isinstance(saved, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                  for x in saved):
            raise SlaveError("the saved state lacks the converter's state")
        problem = vfd.state_problem([float(x) for x in saved])
        if problem:
            raise SlaveError(problem)

    def load_model_state(self, state):
        if self.converter is not None:
            self.converter.set_state(state["converter"])  # the saved outputs are the values restored

    def update_outputs(self):
        # called after every set and doStep: evaluate only when an input changed
        w, d = self.values.item(self._in_vrs[0]), int(self.values.item(self._in_vrs[1]))
        if self.converter is not None:  # a function of the state too: always evaluated
            for vr, value in zip(self._out_list, self.converter.output(self.time, w, float(d))):
                self.values[vr] = value
            return
        key = (w, math.copysign(1.0, w), d)
        if self._evaluated == key:
            return
        out = self.drive.evaluate(w, d)
        store = self.values
        for vr, value in zip(self._out_list, out):
            store[vr] = value
        self._evaluated = key

    # direct feedthrough: outputs follow an input as soon as it is set
    def _refresh(self):
        if not self.initialized:
            return
        problem = self.input_problem()
        if problem:
            self._log(WARNING, f"{problem}: outputs not updated, the next fmi2DoStep fails")
            return
        self.update_outputs()

    def get_real(self, vrs):
        if not self.initialized and self._output_vrs.intersection(vrs):
            self._preview()
        return super().get_real(vrs)

    def _preview(self):
        """Initialization mode: outputs from the current parameters and inputs, if they are valid."""
        values = self.parameter_values()
        if motor.problems(values) or self.input_problem():
            return  # exitInitializationMode reports them
        if values["control"] in motor.CONVERTERS:  # the converter at rest
            out = vfd.converter(values).output(self.time, float(self["w"]), float(int(self["direction"])))
        else:
            out = motor.drive(values).evaluate(float(self["w"]), int(self["direction"]))
        for name, value in zip(self.OUTPUTS, out):
            self[name] = value

    def set_real(self, vrs, values):
        super().set_real(vrs, values)
        self._refresh()

    def set_integer(self, vrs, values):
        super().set_integer(vrs, values)
        self._refresh()
