"""The frequency converter: with speed control (MotorCharacteristic with control = 1) or open-loop
V/f (control = 2: the reference sets the synchronous speed, Kloss's curve shifted with it).

The program is ``motor_c/vfd.c`` (both FMU builds); ``NativeConverter`` runs it through ctypes
from the motor library. ``Converter`` interprets the same equations in Python, operation for
operation, for an FMU without a compiler; tests/test_vfd.py runs both on the same input
sequences and compares the doubles. Equations: fmu_src/MotorCharacteristic/readme.md.

Units: w shaft speed (rad/s), direction -1/0/+1, time and step (s); outputs M (N·m at the
shaft), M_motor (N·m), n_motor (rpm), slip (speed error per rated speed, 1; V/f: the slip
(n_syn - n)/n_s), P (W).
The state (``STATE_LEN`` floats): integrator I (N·m), base (rad/s), target (rad/s), the number
of pending changes, their times (s) and sizes (rad/s).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from . import contract, motor, motor_native, shaping

QUEUE = motor_native.VFD_QUEUE  # pending changes of the reference at most (RC_VFD_QUEUE)
#: the state's fields (motor_native.VFD_STATE, generated into motor_c/layout.h)
_STATE = motor_native.VFD_STATE
INTEGRATOR, BASE, TARGET, COUNT, TIMES, SIZES = map(_STATE.offset, _STATE.names)
STATE_LEN = _STATE.length


def queue_full(time: float) -> str:
    return (f"input direction changed at t = {time!r} s while {QUEUE} changes of the speed reference "
            f"are still ramping (the converter holds at most {QUEUE}; wait ramp_time plus the shaper's "
            "duration)")


class Converter:
    """The converter in Python (vfd.c's equations, the same operations in the same order)."""

    def __init__(self, values: dict):
        v = {**motor.DEFAULTS, **values}
        self.i, self.eta = float(v["i"]), float(v["eta"])
        self.w_n = float(v["n_n"]) * motor.RPM
        self.T_j = float(v["jerk_time"])
        self.T_a = float(v["ramp_time"]) - self.T_j
        self.K_p = float(v["K_p"])
        self.K_i = self.K_p / float(v["T_i"])
        self.M_max = float(v["M_max"])
        self.vf = int(v["control"]) == motor.VF
        if self.vf:  # the Kloss data of the motor (motor.drive, as setup.c computes them)
            ch = motor.drive(values).characteristic
            self.M_k, self.s_k = ch.M_k, ch.s_k
            self.w_n = ch.n_s * motor.RPM
        sh = shaping.design(int(v["shaper"]), float(v["shaper_omega"]))
        self.A, self.t = sh.A, sh.t
        self.span = self.t[-1] + self.T_a + self.T_j
        self.state = [0.0] * STATE_LEN

    def ramp(self, x: float) -> float:
        """The unit ramp S(x) (1) at x (s) after a change."""
        if self.T_j == 0.0:
            r = x / self.T_a
            return 0.0 if r < 0.0 else (1.0 if r > 1.0 else r)
        Tj = self.T_j
        y = x - self.T_a
        q0 = Tj * x - 0.5 * Tj * Tj if x > Tj else (0.5 * x * x if x > 0.0 else 0.0)
        q1 = Tj * y - 0.5 * Tj * Tj if y > Tj else (0.5 * y * y if y > 0.0 else 0.0)
        return (q0 - q1) / (self.T_a * Tj)

    def reference(self, time: float) -> float:
        """The shaped speed reference at the motor (rad/s) at time (s)."""
        s = self.state
        w = s[BASE]
        for j in range(int(s[COUNT])):
            r = 0.0
            for a, tk in zip(self.A, self.t):
                r += a * self.ramp(time - s[TIMES + j] - tk)
            w += s[SIZES + j] * r
        return w

    def output(self, time: float, w: float, direction: float) -> tuple[float, ...]:
        e = self.reference(time) - self.i * w
        if self.vf:  # Kloss of the slip to the synchronous speed
            sl = e / self.w_n
            M_motor = 2.0 * self.M_k * sl * self.s_k / (sl * sl + self.s_k * self.s_k)
        else:
            M_motor = self.K_p * e + self.state[INTEGRATOR]
            if M_motor > self.M_max:
                M_motor = self.M_max
            if M_motor < -self.M_max:
                M_motor = -self.M_max
        n = self.i * w / motor.RPM
        M = motor.gear_reduce(self.i, self.eta, M_motor, n)
        return (M, M_motor, n, e / self.w_n, M * w)

    def step(self, time: float, h: float, w: float, direction: float) -> str | None:
        s = self.state
        target = direction * self.w_n
        n = int(s[COUNT])
        if target != s[TARGET]:
            if n >= QUEUE:
                return queue_full(time)
            s[TIMES + n] = time
            s[SIZES + n] = target - s[TARGET]
            n += 1
            s[COUNT] = float(n)
            s[TARGET] = target
        e = self.reference(time) - self.i * w
        u = self.K_p * e + s[INTEGRATOR]
        if not self.vf and not ((u >= self.M_max and e > 0.0) or (u <= -self.M_max and e < 0.0)):
            integ = s[INTEGRATOR] + self.K_i * e * h
            if integ > self.M_max:
                integ = self.M_max
            if integ < -self.M_max:
                integ = -self.M_max
            s[INTEGRATOR] = integ
        end = time + h
        kept = 0
        for j in range(n):
            if end - s[TIMES + j] >= self.span:
                s[BASE] += s[SIZES + j]
            else:
                s[TIMES + kept], s[SIZES + kept] = s[TIMES + j], s[SIZES + j]
                kept += 1
        for j in range(kept, n):
            s[TIMES + j] = s[SIZES + j] = 0.0
        s[COUNT] = float(kept)
        return None

    def get_state(self) -> list[float]:
        return list(self.state)

    def set_state(self, state) -> None:
        self.state = [float(x) for x in state]

    def state_problem(self, state) -> str | None:
        return state_problem(state)


def state_problem(state) -> str | None:
    """Why a saved converter state cannot be continued from (vfd.c's rc_vfd_state_problem), or None."""
    if len(state) != STATE_LEN:
        return f"the converter's saved state has {len(state)} values, not {STATE_LEN}"
    if not all(math.isfinite(x) for x in state):
        return "the converter's saved state is not finite"
    c = state[COUNT]
    if not (0.0 <= c <= QUEUE and c == math.floor(c)):
        return f"the converter's saved number of pending changes is not in 0..{QUEUE}"
    return None


_vp, _d, _int, _size = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_size_t
#: vfd.c's functions in the motor library: name -> (restype, argtypes)
FUNCTIONS = {
    "rc_vfd_size": (_size, []), "rc_vfd_init": (_int, [_vp, _vp]), "rc_vfd_reference": (_d, [_vp, _d]),
    "rc_vfd_output": (None, [_vp, _d, _d, _d, _vp]),
    "rc_vfd_step": (_int, [_vp, _d, _d, _d, _d, ctypes.c_char_p, _size]),
    "rc_vfd_state_problem": (_int, [_vp, _vp, ctypes.c_char_p, _size]), "rc_vfd_state": (_vp, [_vp]),
    "rc_vfd_shaper": (_int, [_int, _d, _d, _vp, _vp]), "rc_vfd_queue": (_int, []),
    "rc_vfd_state_len": (_int, []), "rc_vfd_plan_size": (_size, []), "rc_vfd_bind": (None, [_vp, _vp, _vp]),
    "rc_vfd_set_time": (None, [_vp, _d]),
}


def _configure(lib: ctypes.CDLL) -> None:
    contract.declare(lib, FUNCTIONS)
    if (lib.rc_vfd_queue(), lib.rc_vfd_state_len()) != (QUEUE, STATE_LEN):
        raise RuntimeError(f"vfd.c holds {lib.rc_vfd_queue()} changes and {lib.rc_vfd_state_len()} state "
                           f"values, railcart.physics.vfd {QUEUE} and {STATE_LEN}")


def library() -> ctypes.CDLL | None:
    """The motor library with the rc_vfd_* functions declared, or None."""
    lib = motor_native.LIBRARY.get(quiet=True)
    if lib is not None and not hasattr(lib, "_railcart_vfd"):
        _configure(lib)
        lib._railcart_vfd = True
    return lib


def shaper_c(kind: int, omega: float, zeta: float = 0.0) -> shaping.Shaper | None:
    """vfd.c's rc_vfd_shaper (None for what it refuses); equals shaping.design (tests)."""
    lib = library()
    A, t = np.zeros(3), np.zeros(3)
    n = lib.rc_vfd_shaper(kind, omega, zeta, A.ctypes.data, t.ctypes.data)
    return shaping.Shaper(tuple(A[:n].tolist()), tuple(t[:n].tolist())) if n else None


class NativeConverter:
    """The converter run by vfd.c (the same interface as Converter)."""

    def __init__(self, values: dict, lib: ctypes.CDLL | None = None):
        self.lib = lib or library()
        if self.lib is None:
            raise RuntimeError(motor_native.LIBRARY.unavailable_reason())
        params = motor_native.params_array(values)
        if params is None or motor.problems(values):
            raise ValueError(f"converter parameters refused: {motor.problems(values)}")
        self._params = np.ascontiguousarray(params, float)
        # an rc_vfd_plan_t: the converter, then what the wrapper's native path needs (inp, out, time)
        self._buf = ctypes.create_string_buffer(self.lib.rc_vfd_plan_size())
        self._h = self.handle = ctypes.addressof(self._buf)
        if self.lib.rc_vfd_init(self._h, self._params.ctypes.data):
            raise ValueError("rc_vfd_init refused the converter's parameters")
        self.inp = np.zeros(motor_native.N_IN)  # w (rad/s), direction: what the native path reads
        self.out = np.zeros(motor_native.N_OUT)  # the outputs it writes
        self.lib.rc_vfd_bind(self._h, self.inp.ctypes.data, self.out.ctypes.data)
        self._state = np.ctypeslib.as_array((ctypes.c_double * STATE_LEN).from_address(
            self.lib.rc_vfd_state(self._h)))
        self._out = np.zeros(5)
        self._msg = ctypes.create_string_buffer(512)

    @property
    def state(self) -> list[float]:
        return self._state.tolist()

    def set_time(self, time: float) -> None:
        """The FMU's time (s) for the native path's outputs (rc_vfd_plan_update)."""
        self.lib.rc_vfd_set_time(self._h, time)

    def reference(self, time: float) -> float:
        return self.lib.rc_vfd_reference(self._h, time)

    def output(self, time: float, w: float, direction: float) -> tuple[float, ...]:
        self.lib.rc_vfd_output(self._h, time, w, float(direction), self._out.ctypes.data)
        return tuple(self._out.tolist())

    def step(self, time: float, h: float, w: float, direction: float) -> str | None:
        if self.lib.rc_vfd_step(self._h, time, h, w, float(direction), self._msg, len(self._msg)):
            return self._msg.value.decode()
        return None

    def get_state(self) -> list[float]:
        return self._state.tolist()

    def set_state(self, state) -> None:
        self._state[:] = np.asarray(state, float)

    def state_problem(self, state) -> str | None:
        if len(state) != STATE_LEN:
            return f"the converter's saved state has {len(state)} values, not {STATE_LEN}"
        arr = np.ascontiguousarray(state, float)
        if self.lib.rc_vfd_state_problem(self._h, arr.ctypes.data, self._msg, len(self._msg)):
            return self._msg.value.decode()
        return None


def converter(values: dict, native: bool | None = None) -> Converter | NativeConverter:
    """The converter of the parameter values: in C when the library loads (native None or True),
    else in Python."""
    if native is False or (native is None and library() is None):
        return Converter(values)
    return NativeConverter(values)
