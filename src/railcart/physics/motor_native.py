"""The motor characteristic in C (``motor_c/``): ``motor.Drive.evaluate_scalar`` without the
interpreter, for the MotorCharacteristic FMU's native hot path, and its configuration from the
FMU's parameters (``motor.problems`` + ``motor.drive``), which a standalone FMU does in C.

The library ``railcart_motor_<hash>.so`` (``motor.c`` and ``setup.c``; API in ``motor.h``) is
compiled and loaded by ``LIBRARY`` (a ``railcart.physics.native.Library``: beside ``motor_c/``,
else a trusted cache folder; see there). ``motor.py`` stays the one definition and the reference:

* ``configure(values)`` builds rc_motor_new's cfg array in C (``rc_motor_configure``), from the
  parameter values in the order ``motor_layout.PARAMS``; ``problems(values)`` are its messages,
  which equal ``motor.problems``'s, and the cfg equals ``config_array(motor.drive(values))`` bit
  for bit (tests/test_motor_setup.py). ``NativeMotor.from_values`` is the FMU's path.
* ``config_array(drive)`` is the Python reference of that packing, for a ``motor.Drive`` built in
  Python (Kloss data already resolved from a nameplate, table slopes and limit as ``motor.Table``
  computed them, ``motor.N_SMOOTH``), in the order ``CFG_LAYOUT``.

What C shares with Python is declared here: the cfg fields (``CFG``), the converter's state
(``VFD_STATE``, ``VFD_QUEUE``) and the return codes (``RETURN_CODES``); ``python -m
railcart.physics.motor_native`` writes them into ``motor_c/layout.h``, which motor.h includes (a
test keeps it current). At load (``CHECKS``) the library's layouts are checked against Python's:
``CFG_LAYOUT`` field by field against ``rc_motor_layout``, and ``motor_layout.signature()``
(parameters, ranges, constants, the range of w; generated into ``motor_c/params.h``) against
``rc_motor_params_signature``; ``vfd`` checks the converter's state lengths.

C API (motor.h; return codes 0 ok, 3 invalid input with the message set and ``out`` untouched):
``rc_motor_new(cfg, in, out)`` (NULL for an unusable configuration), ``rc_motor_free``,
``rc_motor_update`` (out from in), ``rc_motor_step(handle, t, h)`` (the inputs and t, h checked,
out refreshed), ``rc_motor_message``, ``rc_motor_layout``, ``rc_motor_input_problem(w, d, msg,
len)``, ``rc_motor_configure``, ``rc_motor_cfg_capacity``, ``rc_motor_msg_capacity``,
``rc_motor_params_signature``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from . import contract, motor, motor_layout, native

SOURCE_DIR = Path(__file__).with_name("motor_c")
#: what the library is built from (hashed), relative to SOURCE_DIR; COMPILE: the files compiled
SOURCES = ("motor.c", "setup.c", "vfd.c", "motor.h", "layout.h", "gear.h", "params.h", "pyunicode.h",
           "../pyrepr.h")
COMPILE = ("motor.c", "setup.c", "vfd.c")
LAYOUT_HEADER = SOURCE_DIR / "layout.h"
#: rc_motor_new's cfg array: (field, what it holds) in order; the table's n_nodes speeds (rpm)
#: and n_nodes torques (N.m) follow (python -m railcart.physics.motor_native writes motor_c/layout.h)
CFG = (
    ("characteristic", "1 linear, 2 Kloss, 4 table (motor.LINEAR, KLOSS, TABLE)"),
    ("i", "gear ratio, motor / shaft speed (1)"),
    ("eta", "gear efficiency (1)"),
    ("n_ref", "speed the slip refers to (rpm)"),
    ("n_smooth", "efficiency band, motor.N_SMOOTH (rpm)"),
    ("M_start", "linear: torque at standstill (N.m)"),
    ("n_0", "linear: no-load speed (rpm)"),
    ("M_k", "Kloss: breakdown torque (N.m)"),
    ("s_k", "Kloss: breakdown slip (1)"),
    ("n_s", "Kloss: synchronous speed (rpm)"),
    ("slope_lo", "table: slope of the first segment (N.m/rpm)"),
    ("slope_hi", "table: slope of the last segment (N.m/rpm)"),
    ("M_max", "table: largest |M_j| (N.m)"),
    ("n_nodes", "table: number of nodes (0 otherwise)"),
)
#: the names rc_motor_layout returns, in order
CFG_LAYOUT = (*(name for name, _ in CFG), "table_n[n_nodes]", "table_M[n_nodes]")
CFG_HEADER = len(CFG)
#: the converter's state (vfd.c, what fmi2GetFMUstate saves): the integrator (N.m), base, target
#: (rad/s), the number of pending changes, their times (s) and sizes (rad/s); VFD_QUEUE at most
VFD_QUEUE = 16
VFD_STATE = contract.Layout("RC_VFD_", (("INTEGRATOR", 1), ("BASE", 1), ("TARGET", 1), ("COUNT", 1),
                                        ("TIMES", VFD_QUEUE), ("SIZES", VFD_QUEUE)), end="STATE_LEN")
#: entries of NativeMotor.inp: w (rad/s), direction (motor.c's RCM_IN_W, RCM_IN_DIRECTION)
N_IN = 2
#: entries of NativeMotor.out, in order (motor.DriveOutput, MotorCharacteristic.OUTPUTS)
OUTPUT_NAMES = motor.DriveOutput._fields
N_OUT = len(OUTPUT_NAMES)
#: return codes (RC_MOTOR_ prefixed in C): ok and error (= fmi2OK, fmi2Error); rc_motor_configure's
#: besides 0 and the number of problems: cfg too short, a misuse
RETURN_CODES = {"OK": 0, "ERROR": 3, "CFG_SHORT": -1, "USAGE": -2}
RC_OK, RC_ERROR, RC_CFG_SHORT, RC_USAGE = RETURN_CODES.values()

_vp, _size, _str = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_char_p
#: the library's functions: name -> (restype, argtypes)
FUNCTIONS = {
    "rc_motor_new": (_vp, [_vp] * 3), "rc_motor_free": (None, [_vp]),
    "rc_motor_update": (ctypes.c_int, [_vp]),
    "rc_motor_step": (ctypes.c_int, [_vp, ctypes.c_double, ctypes.c_double]),
    "rc_motor_message": (_str, [_vp]),
    "rc_motor_input_problem": (ctypes.c_int, [ctypes.c_double, ctypes.c_double, _str, _size]),
    "rc_motor_configure": (ctypes.c_int, [_vp, _str, _vp, _size, ctypes.POINTER(_size), _str, _size]),
    "rc_motor_cfg_capacity": (_size, [_str]), "rc_motor_msg_capacity": (_size, [_str]),
}
#: at load: the cfg layout (rc_motor_layout) against CFG_LAYOUT, field by field, and what
#: motor_c/params.h was generated from (rc_motor_params_signature) against motor_layout.signature()
CHECKS = (
    contract.Check("rc_motor_layout", lambda: ",".join(CFG_LAYOUT), ",",
                   "cfg layout of {path} does not match motor_native.CFG_LAYOUT: field {k} is {c!r} in "
                   "C, {py!r} in Python (C: {c_all})"),
    contract.Check("rc_motor_params_signature", motor_layout.signature, ";",
                   "motor parameters of {path} (motor_c/params.h) do not match railcart.physics.motor: "
                   "C has {c!r}, Python {py!r} (python -m railcart.physics.motor_layout writes params.h)"),
)


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    contract.declare(lib, FUNCTIONS)
    for check in CHECKS:
        check(lib)
    return lib


def layout_header() -> str:
    """motor_c/layout.h: the cfg fields as the X-macro RC_MOTOR_CFG, the converter's state, the
    return codes."""
    width = max(len(name) for name, _ in CFG) + 3
    return "\n".join([
        "/* generated by python -m railcart.physics.motor_native: do not edit */",
        "#ifndef RAILCART_MOTOR_LAYOUT_H", "#define RAILCART_MOTOR_LAYOUT_H", "",
        "/* rc_motor_new's cfg array: these fields in this order (motor_native.CFG, checked at load",
        " * by name through rc_motor_layout), then the table's n_nodes speeds (rpm) and n_nodes",
        " * torques (N.m) */",
        "#define RC_MOTOR_CFG(X) \\",
        *(f"    {f'X({name})':<{width}} /* {what} */ \\" for name, what in CFG[:-1]),
        f"    {f'X({CFG[-1][0]})':<{width}} /* {CFG[-1][1]} */", "",
        "/* the converter's state (motor_native.VFD_STATE); RC_VFD_QUEUE: pending changes of the speed",
        " * reference at most */",
        f"#define RC_VFD_QUEUE {VFD_QUEUE}", VFD_STATE.enum(), "",
        "/* return codes (motor_native.RETURN_CODES): RC_MOTOR_OK, RC_MOTOR_ERROR = fmi2OK, fmi2Error;",
        " * rc_motor_configure's besides 0 and n > 0 problems */",
        contract.c_enum("RC_MOTOR_", RETURN_CODES), "", "#endif", ""])


HEADERS = (contract.Header(LAYOUT_HEADER, layout_header),)

#: the motor characteristic's native library
LIBRARY = native.Library("railcart_motor", SOURCE_DIR, SOURCES, compile=COMPILE, configure=_configure,
                         what="native motor characteristic",
                         fallback="the motor characteristic is computed in Python",
                         built_fallback="computes in Python")


def copy_sources(root: Path) -> Path:
    """Copy the sources under root as they lie in the package (``physics/motor_c/...``,
    ``physics/pyrepr.h``); returns the copy of motor_c/ (for a Library or SOURCE_DIR elsewhere)."""
    dest = Path(root) / "physics" / "motor_c"
    for name in SOURCES:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((SOURCE_DIR / name).read_bytes())
    return dest


def config_array(drive: motor.Drive) -> np.ndarray:
    """The cfg array of rc_motor_new for a Drive (CFG_LAYOUT order, then the table)."""
    ch = drive.characteristic
    head = dict.fromkeys(CFG_LAYOUT[:CFG_HEADER], 0.0)
    head.update(i=drive.i, eta=drive.eta, n_ref=ch.n_ref, n_smooth=motor.N_SMOOTH)
    table: list[float] = []
    if isinstance(ch, motor.Linear):
        head.update(characteristic=motor.LINEAR, M_start=ch.M_start, n_0=ch.n_0)
    elif isinstance(ch, motor.Kloss):
        head.update(characteristic=motor.KLOSS, M_k=ch.M_k, s_k=ch.s_k, n_s=ch.n_s)
    elif isinstance(ch, motor.Table):
        _, _, slope_lo, slope_hi, M_max = ch._arrays  # the numbers Table.torque_scalar uses
        head.update(characteristic=motor.TABLE, slope_lo=slope_lo, slope_hi=slope_hi, M_max=M_max,
                    n_nodes=len(ch.n))
        table = [*ch.n, *ch.M]
    else:
        raise TypeError(f"unknown characteristic {ch!r}")
    return np.array([float(head[k]) for k in CFG_LAYOUT[:CFG_HEADER]] + [float(x) for x in table])


def params_array(values: dict) -> np.ndarray | None:
    """rc_motor_configure's params (``motor_layout.PARAMS`` order) from parameter values (missing
    ones: ``motor.DEFAULTS``), or None for what only a Python dict can hold and only
    ``motor.problems`` judges: an unknown name, a value that is no number, a characteristic that is
    neither an int of the int32 range (an FMI Integer) nor a float."""
    if set(values) - set(motor.DEFAULTS):
        return None
    v = {**motor.DEFAULTS, **values}
    c = v["characteristic"]
    if isinstance(c, bool) or not (isinstance(c, float) or (isinstance(c, (int, np.integer))
                                                            and -2**31 <= c < 2**31)):
        return None
    try:
        return np.array([float(v[name]) for name in motor_layout.PARAMS])
    except (TypeError, ValueError):
        return None


def _table_bytes(values: dict) -> bytes | None:
    table = {**motor.DEFAULTS, **values}["table"]
    if not isinstance(table, str) or "\0" in table:
        return None
    try:
        return table.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate: no FMI string
        return None


def configure_c(lib: ctypes.CDLL, params: np.ndarray, table: bytes) -> tuple[np.ndarray, list[str]]:
    """rc_motor_configure: (cfg, []) or (empty array, the problems); RuntimeError for a misuse."""
    params = np.ascontiguousarray(params, float)
    cap, msg_cap = lib.rc_motor_cfg_capacity(table), lib.rc_motor_msg_capacity(table)
    cfg = np.zeros(cap)
    used = ctypes.c_size_t()
    msg = ctypes.create_string_buffer(msg_cap)
    rc = lib.rc_motor_configure(params.ctypes.data, table, cfg.ctypes.data, cap, ctypes.byref(used),
                                msg, msg_cap)
    if rc < 0:
        raise RuntimeError(f"rc_motor_configure returned {rc}: {msg.value.decode()}")
    if rc:
        found = msg.value.decode().split("\n")
        assert len(found) == rc, (rc, found)
        return np.zeros(0), found
    return cfg[:used.value].copy(), []


def problems(values: dict, lib: ctypes.CDLL | None = None) -> list[str]:
    """motor.problems(values), found by the C code (rc_motor_configure) when the library loads and
    the values are what an FMU holds (else by motor.problems itself)."""
    lib = lib or LIBRARY.get(quiet=True)
    params, table = params_array(values), _table_bytes(values)
    if lib is None or params is None or table is None:
        return motor.problems(values)
    return configure_c(lib, params, table)[1]


def configure(values: dict, lib: ctypes.CDLL | None = None) -> np.ndarray:
    """rc_motor_new's cfg array for parameter values (missing ones: motor.DEFAULTS), built in C:
    bit for bit config_array(motor.drive(values)); ValueError naming the problems as motor.drive
    does; RuntimeError without the library or for values no FMU holds (params_array)."""
    lib = lib or LIBRARY.get()
    if lib is None:
        raise RuntimeError(LIBRARY.unavailable_reason())
    params, table = params_array(values), _table_bytes(values)
    if params is None or table is None:
        raise RuntimeError(f"motor parameters no FMU holds: {values!r}")
    cfg, found = configure_c(lib, params, table)
    if found:
        raise ValueError("; ".join(found))
    return cfg


def input_problem(w: float, direction: float, lib: ctypes.CDLL | None = None) -> str | None:
    """rc_motor_input_problem: MotorCharacteristic.input_problem's message, or None."""
    lib = lib or LIBRARY.get()
    msg = ctypes.create_string_buffer(256)
    return msg.value.decode() if lib.rc_motor_input_problem(w, direction, msg, len(msg)) else None


class NativeMotor:
    """A motor.Drive evaluated in C. The C side reads ``inp`` (w in rad/s, direction) and
    writes ``out`` (motor.DriveOutput's fields: M N.m, M_motor N.m, n_motor rpm, slip 1,
    P W); ``handle`` is the address for the rc_motor_* functions of ``lib``. The cfg is
    ``config_array(drive)`` unless given (``from_values``: built in C)."""

    def __init__(self, drive: motor.Drive, lib: ctypes.CDLL | None = None, cfg: np.ndarray | None = None):
        lib = lib or LIBRARY.get()
        if lib is None:
            raise RuntimeError(LIBRARY.unavailable_reason())
        self.lib = lib
        self.drive = drive
        self.cfg = config_array(drive) if cfg is None else np.ascontiguousarray(cfg, float)
        self.inp = np.zeros(N_IN)
        self.out = np.zeros(N_OUT)
        handle = lib.rc_motor_new(self.cfg.ctypes.data, self.inp.ctypes.data, self.out.ctypes.data)
        if not handle:
            head = dict(zip(CFG_LAYOUT, self.cfg[:CFG_HEADER].tolist()))
            raise ValueError(f"rc_motor_new refused the configuration {head} (unknown "
                             "characteristic, a zero divisor, a non-finite value, or a table with "
                             "fewer than 2 nodes or speeds not increasing), or out of memory")
        self.handle = int(handle)
        self._h = ctypes.c_void_p(self.handle)
        self._free = lib.rc_motor_free
        self._update = lib.rc_motor_update
        self._w = ctypes.c_double.from_address(self.inp.ctypes.data)
        self._d = ctypes.c_double.from_address(self.inp.ctypes.data + 8)

    @classmethod
    def from_values(cls, values: dict, drive: motor.Drive | None = None,
                    lib: ctypes.CDLL | None = None) -> NativeMotor:
        """The FMU's path: the configuration built in C from the parameter values (configure),
        drive (default motor.drive(values)) for the Python side; ValueError for bad values."""
        lib = lib or LIBRARY.get()
        cfg = configure(values, lib)
        return cls(drive if drive is not None else motor.drive(values), lib, cfg)

    def __del__(self):
        h = getattr(self, "handle", None)
        if h:
            self._free(h)
            self.handle = None

    def message(self) -> str:
        return self.lib.rc_motor_message(self._h).decode()

    def update(self) -> int:
        """out from inp: 0, or 3 (invalid input; message(), out untouched)."""
        return self._update(self._h)

    def step(self, t: float, h: float) -> int:
        """rc_motor_step: 0 with out refreshed, or 3 (message())."""
        return self.lib.rc_motor_step(self._h, t, h)

    def evaluate(self, w: float, direction: int) -> motor.DriveOutput:
        """All outputs at shaft speed w (rad/s) and direction; ValueError for invalid input."""
        self._w.value = w
        self._d.value = direction
        if self._update(self._h):
            raise ValueError(self.message())
        return motor.DriveOutput(*self.out.tolist())


if __name__ == "__main__":
    for h in HEADERS:
        h.write()
