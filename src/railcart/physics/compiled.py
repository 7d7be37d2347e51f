"""Compiled stepper: a whole communication step of the cart in C, one ctypes call.

The C sources are in ``cart_c/``: ``generated.c`` (printed from the sympy
derivation by ``python -m railcart.physics.derivation``) and ``stepper.c``
(friction modes, events and the RODAS4 integrator; see its header comment).
The library ``railcart_cart_<hash>.so`` (hash of the sources and flags) is
compiled and loaded by ``LIBRARY`` (a ``railcart.physics.native.Library``): beside the sources, in
``cart_c/`` (``railcart build`` puts one there, in the FMU's
``resources/railcart_<tag>/physics/cart_c/``), else from or into a cache folder
owned by the current user that group and others cannot write
(``$RAILCART_CACHE_DIR``, else ``$XDG_CACHE_HOME/railcart``, else
``~/.cache/railcart``, else ``<tempdir>/railcart-<uid>``), compiled there with
``$CC`` (default gcc) on first use. A folder or file the trust rule refuses is
named in a warning.

Without a compiler the stepper is unavailable: ``LIBRARY.get()`` returns None, logs
a warning once, and callers fall back to the scipy reference (Radau).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from . import contract, layout, native
from .cart import I_V, N_STATE, STUCK, Cart, Inputs
from .integrate import CartState, StepResult

SOURCE_DIR = Path(__file__).with_name("cart_c")
SOURCES = ("cart.c", "stepper.c", "friction.c", "rodas4.c", "setup.c", "generated.c", "layout.h", "checks.h",
           "rc_math.h", "../pyrepr.h")
# the arrays' layouts (railcart.physics.layout, whose header stepper.c includes; the library's
# rc_layout_names is compared with layout.signature() at load)
C_LEN, S_LEN, U_LEN, N_OUT = layout.CFG.length, layout.STATE.length, layout.INPUTS.length, layout.OUT.length
S_T, S_Y, S_MODES, S_HNEXT, S_E0 = (layout.STATE.offset(n) for n in ("t", "y", "modes", "h_next", "E0"))
RC_OK, RC_OK_EVENTS, RC_DISCARD, RC_ERROR, RC_TIME_MISMATCH = layout.RETURN_CODES.values()

_vp, _dp, _int, _dbl = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.c_double
_problems_fn = (_int, [_dp, ctypes.c_char_p, ctypes.c_size_t])
_state_problems_fn = (_int, [_dp, _dp, _dp, ctypes.c_char_p, ctypes.c_size_t])
#: the library's functions: name -> (restype, argtypes); the generated ones (rc_mass_nonlinear ...)
#: are compared with generated.py by tests
FUNCTIONS = {
    "rc_layout": (_int, [ctypes.POINTER(_int)]), "rc_new": (_vp, [_vp] * 4), "rc_free": (None, [_vp]),
    "rc_message": (ctypes.c_char_p, [_vp]), "rc_stats": (None, [_vp, ctypes.POINTER(ctypes.c_long)]),
    "rc_last_event": (None, [_vp, _dp]), "rc_step": (_int, [_vp, _dbl, _dbl]),
    "rc_outputs": (_int, [_vp]), "rc_resolve": (_int, [_vp]),
    **dict.fromkeys(("rc_eval_rhs", "rc_eval_events", "rc_eval_resolve"), (_int, [_vp] * 4)),
    "rc_eval_dynamics": (_int, [_vp] * 5),
    **{name: fn for tag in ("nonlinear", "small_angle") for name, fn in (
        (f"rc_mass_{tag}", (None, [_dp] * 3)), (f"rc_forces_{tag}", (None, [_dp, _dp, _dbl, _dbl, _dp, _dp])),
        (f"rc_model_{tag}", (None, [_dp, _dp, _dbl, _dbl, _dp, _dp, _dp])),
        (f"rc_jacobian_{tag}", (None, [_dp] * 6)))},
    "rc_energies": (None, [_dp] * 4), "rc_loss_power": (_dbl, [_dp, _dp]), "rc_payload": (None, [_dp] * 5),
    "rc_cart_config": (None, [_dp, _int, _dbl, _dp]), "rc_start": (_int, [_vp, _dp, _dp, _dbl]),
    "rc_cart_problems": _problems_fn, "rc_cart_start_problems": _state_problems_fn,
    "rc_cart_state_problems": _state_problems_fn,
}
#: the library's layouts (rc_layout_names) against railcart.physics.layout
LAYOUT_CHECK = contract.Check("rc_layout_names", layout.signature, ";",
                              "library layout differs from railcart.physics.layout: {c} != {py}")


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    contract.declare(lib, FUNCTIONS)
    LAYOUT_CHECK(lib)
    return lib


#: the stepper's native library (cart.c includes the other .c files)
LIBRARY = native.Library("railcart_cart", SOURCE_DIR, SOURCES, compile=("cart.c",), configure=_configure,
                         what="compiled stepper",
                         fallback="falling back to the scipy reference stepper",
                         built_fallback="falls back to scipy Radau")


def setup_values(values: dict[str, float]) -> np.ndarray:
    """The cart's setup values in the order of the V_ layout (every real parameter)."""
    return np.array([float(values[n]) for n in layout.VALUES.names])


def config_array(cart: Cart, rtol: float, lib: ctypes.CDLL | None = None) -> np.ndarray:
    """The configuration array of rc_new: parameters, tolerances (stepper.c layout), made by
    the C core (cart_c/setup.c rc_cart_config, as the standalone FMU makes it)."""
    lib = lib or LIBRARY.get()
    if lib is None:
        raise RuntimeError(LIBRARY.unavailable_reason())
    v = setup_values({**cart.values, "W": cart.W, "l_min": cart.l_min, "l_max": cart.l_max,
                      **{p: 0.0 for p in ("rk4_dt", "default_tolerance")}})
    cfg = np.zeros(C_LEN)
    dp = ctypes.POINTER(ctypes.c_double)
    lib.rc_cart_config(v.ctypes.data_as(dp), int(bool(cart.small_angle)), float(rtol), cfg.ctypes.data_as(dp))
    return cfg


def _problems(fn, *arrays) -> list[str]:
    buf = ctypes.create_string_buffer(16384)
    dp = ctypes.POINTER(ctypes.c_double)
    fn(*[np.ascontiguousarray(a, float).ctypes.data_as(dp) for a in arrays], buf, len(buf))
    return [line for line in buf.value.decode().split("\n") if line]


def problems(values: dict[str, float]) -> list[str]:
    """parameters.problems as the C core finds them (every V_ name must be in values)."""
    return _problems(LIBRARY.get().rc_cart_problems, setup_values(values))


def start_problems(values: dict[str, float], q0, dq0) -> list[str]:
    """parameters.start_problems as the C core finds them."""
    return _problems(LIBRARY.get().rc_cart_start_problems, setup_values(values), q0, dq0)


def state_problems(values: dict[str, float], st: CartState, u: Inputs) -> list[str]:
    """integrate.CartState.problems as the C core finds them (the standalone FMU's check of a
    restored state)."""
    state = np.zeros(S_LEN)
    state[S_T], state[S_HNEXT] = st.t, st.h_next
    state[S_Y:S_Y + N_STATE] = st.y
    state[S_MODES:S_MODES + 3] = st.modes
    inputs = np.array(u, float)  # cart.Inputs, in the order of layout.INPUTS
    return _problems(LIBRARY.get().rc_cart_state_problems, setup_values(values), state, inputs)


class CompiledStepper:
    """RODAS4 in C over a communication step: same physics and interface as Stepper.

    The C side works on three arrays owned here: ``state`` (t, y, modes,
    h_next, E0), ``u`` (``cart.Inputs``) and ``out`` (the values of
    ``Cart.outputs`` in the order of ``layout.OUTPUT_NAMES``).
    """

    solver = "compiled"

    def __init__(self, cart: Cart, rtol: float = 1e-6, lib: ctypes.CDLL | None = None):
        lib = lib or LIBRARY.get()
        if lib is None:
            raise RuntimeError(LIBRARY.unavailable_reason())
        self.lib = lib
        self.cart = cart
        self.rtol = float(rtol)
        self.cfg = config_array(cart, self.rtol, lib)
        self.state = np.zeros(S_LEN)
        self.u = np.zeros(U_LEN)
        self.out = np.zeros(N_OUT)
        self._handle = lib.rc_new(self.cfg.ctypes.data, self.state.ctypes.data,
                                  self.u.ctypes.data, self.out.ctypes.data)
        if not self._handle:
            raise RuntimeError("rc_new refused the model: out of memory, or the generated mass "
                               "matrix is not diagonal on q1..q3 (stepper.c assumes it)")
        self.handle = ctypes.c_void_p(self._handle)
        self._free = lib.rc_free
        self.c_step = lib.rc_step  # (handle, t, h) -> status

    def __del__(self):
        h = getattr(self, "_handle", None)
        if h:
            self._free(h)
            self._handle = None

    # -- state ------------------------------------------------------------------
    def start(self, q0, dq0, u: Inputs, t: float = 0.0) -> None:
        """integrate.CartState.start and E0 = T + U in C (cart_c/setup.c rc_start): the start
        state of both FMU builds."""
        self.set_inputs(u)
        q0 = np.ascontiguousarray(q0, float)
        dq0 = np.ascontiguousarray(dq0, float)
        dp = ctypes.POINTER(ctypes.c_double)
        if self.lib.rc_start(self.handle, q0.ctypes.data_as(dp), dq0.ctypes.data_as(dp), float(t)) != 0:
            raise RuntimeError("the friction modes of the start state cannot be resolved")

    def load_state(self, st: CartState, E0: float | None = None) -> None:
        s = self.state
        s[S_T] = st.t
        s[S_Y:S_Y + N_STATE] = st.y
        s[S_MODES:S_MODES + 3] = st.modes
        s[S_HNEXT] = st.h_next
        if E0 is not None:
            s[S_E0] = E0

    def cart_state(self) -> CartState:
        s = self.state
        return CartState(float(s[S_T]), s[S_Y:S_Y + N_STATE].copy(),
                         [int(m) for m in s[S_MODES:S_MODES + 3]], float(s[S_HNEXT]))

    def set_inputs(self, u: Inputs) -> None:
        self.u[:] = u  # cart.Inputs, in the order of layout.INPUTS

    def message(self) -> str:
        return self.lib.rc_message(self.handle).decode()

    def stats(self) -> dict[str, int]:
        """Internal steps, rejected steps and Jacobians since construction."""
        out = (ctypes.c_long * 3)()
        self.lib.rc_stats(self.handle, out)
        return {"steps": out[0], "rejected": out[1], "jacobians": out[2]}

    def last_event(self) -> tuple[float, int, float]:
        """The last event located: time (s), index (cart.Cart.events), event function there."""
        out = (ctypes.c_double * 3)()
        self.lib.rc_last_event(self.handle, out)
        return out[0], int(out[1]), out[2]

    def compute_outputs(self) -> np.ndarray:
        """Outputs of the current state and inputs (the array ``out``)."""
        self.lib.rc_outputs(self.handle)
        return self.out

    # -- the Stepper interface ----------------------------------------------------
    def step(self, st: CartState, h: float, u: Inputs) -> StepResult:
        """Advance st by h in place with u held (as Stepper.step); st unchanged on failure."""
        if callable(u):
            raise TypeError("the compiled stepper holds inputs over a step: pass Inputs")
        self.load_state(st)
        self.set_inputs(u)
        rc = self.c_step(self.handle, st.t, h)
        if rc in (RC_OK, RC_OK_EVENTS):
            new = self.cart_state()
            st.t, st.y, st.modes, st.h_next = new.t, new.y, new.modes, new.h_next
            return StepResult("ok", transitions=self.message().split("; ") if rc else [])
        if rc == RC_DISCARD:
            return StepResult("discard", self.message())
        if rc == RC_TIME_MISMATCH:
            return StepResult("error", f"time {st.t!r} s does not match the stepper state")
        return StepResult("error", self.message())


assert I_V == 6 and STUCK == 0 and layout.STATE.offset("y") + I_V == S_Y + 6
