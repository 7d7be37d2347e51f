"""The motor characteristic in C (``motor_c/``): ``motor.Drive.evaluate_scalar`` without the
interpreter, for the MotorCharacteristic FMU's native hot path, and its configuration from the
FMU's parameters (``motor.problems`` + ``motor.drive``), which a standalone FMU does in C.

The library ``railcart_motor_<hash>.so`` (``motor.c`` and ``setup.c``; API in ``motor.h``) is
compiled and loaded by ``railcart.physics.native`` (beside ``motor_c/``, else a trusted cache
folder; see there). ``motor.py`` stays the one definition and the reference:

* ``configure(values)`` builds rc_motor_new's cfg array in C (``rc_motor_configure``), from the
  parameter values in the order ``motor_layout.PARAMS``; ``problems(values)`` are its messages,
  which equal ``motor.problems``'s, and the cfg equals ``config_array(motor.drive(values))`` bit
  for bit (tests/test_motor_setup.py). ``NativeMotor.from_values`` is the FMU's path.
* ``config_array(drive)`` is the Python reference of that packing, for a ``motor.Drive`` built in
  Python (Kloss data already resolved from a nameplate, table slopes and limit as ``motor.Table``
  computed them, ``motor.N_SMOOTH``), in the order ``CFG_LAYOUT``.

At load the library's layouts are checked against Python's: ``CFG_LAYOUT`` field by field against
``rc_motor_layout``, and ``motor_layout.signature()`` (parameters, ranges, constants, the range
of w; generated into ``motor_c/params.h``) against ``rc_motor_params_signature``.

C API (motor.h; return codes 0 ok, 3 invalid input with the message set and ``out`` untouched):
``rc_motor_new(cfg, in, out)`` (NULL for an unusable configuration), ``rc_motor_free``,
``rc_motor_update`` (out from in), ``rc_motor_step(handle, t, h)`` (the inputs and t, h checked,
out refreshed), ``rc_motor_message``, ``rc_motor_layout``, ``rc_motor_input_problem(w, d, msg,
len)``, ``rc_motor_configure``, ``rc_motor_cfg_capacity``, ``rc_motor_msg_capacity``,
``rc_motor_params_signature``.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import numpy as np

from . import motor, motor_layout, native

log = logging.getLogger("railcart")

SOURCE_DIR = Path(__file__).with_name("motor_c")
#: what the library is built from (hashed), relative to SOURCE_DIR; COMPILE: the files compiled
SOURCES = ("motor.c", "setup.c", "vfd.c", "motor.h", "gear.h", "params.h", "pyunicode.h", "../pyrepr.h")
COMPILE = ("motor.c", "setup.c", "vfd.c")
CFLAGS = native.CFLAGS

#: fields of rc_motor_new's cfg array, in order (motor.c's RC_MOTOR_CFG); the table's
#: n_nodes speeds (rpm) and n_nodes torques (N.m) follow the header
CFG_LAYOUT = ("characteristic", "i", "eta", "n_ref", "n_smooth", "M_start", "n_0", "M_k", "s_k",
              "n_s", "slope_lo", "slope_hi", "M_max", "n_nodes", "table_n[n_nodes]",
              "table_M[n_nodes]")
CFG_HEADER = len(CFG_LAYOUT) - 2
IN_W, IN_DIRECTION, N_IN = 0, 1, 2
#: entries of NativeMotor.out, in order (motor.DriveOutput, MotorCharacteristic.OUTPUTS)
OUTPUT_NAMES = motor.DriveOutput._fields
N_OUT = len(OUTPUT_NAMES)
RC_OK, RC_ERROR = 0, 3
RC_CFG_SHORT, RC_USAGE = -1, -2  # rc_motor_configure, besides 0 and the number of problems

_lib = None
_reason: str | None = None


def library() -> native.Library:
    return native.Library("railcart_motor", SOURCE_DIR, SOURCES, compile=COMPILE, cflags=CFLAGS)


def copy_sources(root: Path) -> Path:
    """Copy the sources under root as they lie in the package (``physics/motor_c/...``,
    ``physics/pyrepr.h``); returns the copy of motor_c/ (for a Library or SOURCE_DIR elsewhere)."""
    dest = Path(root) / "physics" / "motor_c"
    for name in SOURCES:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((SOURCE_DIR / name).read_bytes())
    return dest


def source_hash() -> str:
    return library().source_hash()


def library_name() -> str:
    return library().name()


def compile_library(dest: Path, cc: str | None = None) -> Path:
    """Compile motor.c, setup.c and vfd.c into dest/railcart_motor_<hash>.so (atomically); its path."""
    return library().compile_into(Path(dest), cc)


def build_into(folder: Path, log=print) -> Path | None:
    """For ``railcart build``: compile the library into folder (the FMU's copy of motor_c/)."""
    try:
        path = compile_library(Path(folder))
        log(f"compiled {path.name}")
        return path
    except (RuntimeError, OSError) as exc:
        log(f"warning: native motor characteristic not built ({exc}); the FMU compiles it on "
            "first use or computes in Python")
        return None


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    vp, size = ctypes.c_void_p, ctypes.c_size_t
    lib.rc_motor_layout.argtypes = []
    lib.rc_motor_layout.restype = ctypes.c_char_p
    lib.rc_motor_params_signature.argtypes = []
    lib.rc_motor_params_signature.restype = ctypes.c_char_p
    lib.rc_motor_new.argtypes = [vp, vp, vp]
    lib.rc_motor_new.restype = vp
    lib.rc_motor_free.argtypes = [vp]
    lib.rc_motor_free.restype = None
    lib.rc_motor_update.argtypes = [vp]
    lib.rc_motor_update.restype = ctypes.c_int
    lib.rc_motor_step.argtypes = [vp, ctypes.c_double, ctypes.c_double]
    lib.rc_motor_step.restype = ctypes.c_int
    lib.rc_motor_message.argtypes = [vp]
    lib.rc_motor_message.restype = ctypes.c_char_p
    lib.rc_motor_input_problem.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_char_p, size]
    lib.rc_motor_input_problem.restype = ctypes.c_int
    lib.rc_motor_configure.argtypes = [vp, ctypes.c_char_p, vp, size, ctypes.POINTER(size),
                                       ctypes.c_char_p, size]
    lib.rc_motor_configure.restype = ctypes.c_int
    lib.rc_motor_cfg_capacity.argtypes = [ctypes.c_char_p]
    lib.rc_motor_cfg_capacity.restype = size
    lib.rc_motor_msg_capacity.argtypes = [ctypes.c_char_p]
    lib.rc_motor_msg_capacity.restype = size
    names = tuple(lib.rc_motor_layout().decode().split(","))
    if names != CFG_LAYOUT:
        diff = next((k for k, (a, b) in enumerate(zip(names, CFG_LAYOUT)) if a != b),
                    min(len(names), len(CFG_LAYOUT)))
        c_name = names[diff] if diff < len(names) else "(end)"
        py_name = CFG_LAYOUT[diff] if diff < len(CFG_LAYOUT) else "(end)"
        raise RuntimeError(
            f"cfg layout of {getattr(lib, 'railcart_path', 'the library')} does not match "
            f"motor_native.CFG_LAYOUT: field {diff} is {c_name!r} in C, {py_name!r} in Python "
            f"(C: {','.join(names)})")
    c_sig, py_sig = lib.rc_motor_params_signature().decode(), motor_layout.signature()
    if c_sig != py_sig:
        c_items, py_items = c_sig.split(";"), py_sig.split(";")
        diff = next((k for k, (a, b) in enumerate(zip(c_items, py_items)) if a != b),
                    min(len(c_items), len(py_items)))
        raise RuntimeError(
            f"motor parameters of {getattr(lib, 'railcart_path', 'the library')} (motor_c/params.h) "
            f"do not match railcart.physics.motor: C has "
            f"{c_items[diff] if diff < len(c_items) else '(end)'!r}, Python "
            f"{py_items[diff] if diff < len(py_items) else '(end)'!r} (python -m "
            "railcart.physics.motor_layout writes params.h)")
    return lib


def open_library(path: Path) -> ctypes.CDLL:
    """A library file checked by the trust rule, loaded and configured (layout checked)."""
    return native.open_library(Path(path), _configure)


def load(quiet: bool = False) -> ctypes.CDLL | None:
    """The motor library, built on first use; None (with a warning) if unavailable."""
    global _lib, _reason
    if _lib is not None or _reason is not None:
        return _lib
    lib, why = library().load(_configure)
    if lib is not None:
        _lib = lib
        return _lib
    _reason = "native motor characteristic unavailable: " + why
    if not quiet:
        log.warning("%s; the motor characteristic is computed in Python", _reason)
    return None


def available() -> bool:
    return load(quiet=True) is not None


def unavailable_reason() -> str | None:
    load(quiet=True)
    return _reason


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
    lib = lib or load(quiet=True)
    params, table = params_array(values), _table_bytes(values)
    if lib is None or params is None or table is None:
        return motor.problems(values)
    return configure_c(lib, params, table)[1]


def configure(values: dict, lib: ctypes.CDLL | None = None) -> np.ndarray:
    """rc_motor_new's cfg array for parameter values (missing ones: motor.DEFAULTS), built in C:
    bit for bit config_array(motor.drive(values)); ValueError naming the problems as motor.drive
    does; RuntimeError without the library or for values no FMU holds (params_array)."""
    lib = lib or load()
    if lib is None:
        raise RuntimeError(_reason or "native motor characteristic unavailable")
    params, table = params_array(values), _table_bytes(values)
    if params is None or table is None:
        raise RuntimeError(f"motor parameters no FMU holds: {values!r}")
    cfg, found = configure_c(lib, params, table)
    if found:
        raise ValueError("; ".join(found))
    return cfg


def input_problem(w: float, direction: float, lib: ctypes.CDLL | None = None) -> str | None:
    """rc_motor_input_problem: MotorCharacteristic.input_problem's message, or None."""
    lib = lib or load()
    msg = ctypes.create_string_buffer(256)
    return msg.value.decode() if lib.rc_motor_input_problem(w, direction, msg, len(msg)) else None


class NativeMotor:
    """A motor.Drive evaluated in C. The C side reads ``inp`` (w in rad/s, direction) and
    writes ``out`` (motor.DriveOutput's fields: M N.m, M_motor N.m, n_motor rpm, slip 1,
    P W); ``handle`` is the address for the rc_motor_* functions of ``lib``. The cfg is
    ``config_array(drive)`` unless given (``from_values``: built in C)."""

    def __init__(self, drive: motor.Drive, lib: ctypes.CDLL | None = None, cfg: np.ndarray | None = None):
        lib = lib or load()
        if lib is None:
            raise RuntimeError(_reason or "native motor characteristic unavailable")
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
        lib = lib or load()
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
