"""The motor characteristic in C (``motor_c/motor.c``): ``motor.Drive.evaluate_scalar``
without the interpreter, for the MotorCharacteristic FMU's native hot path.

The library ``railcart_motor_<hash>.so`` is compiled and loaded by
``railcart.physics.native`` (beside ``motor_c/``, else a trusted cache folder; see
there). ``motor.py`` stays the one definition: ``config_array`` hands the C side the
numbers of a ``motor.Drive`` (Kloss data already resolved from a nameplate, table
slopes and limit as ``motor.Table`` computed them, ``motor.N_SMOOTH``), in the order
``CFG_LAYOUT``, which is checked field by field against ``rc_motor_layout`` at load.

C API (all return codes: 0 ok, 3 invalid input with the message set and ``out``
untouched): ``rc_motor_new(cfg, in, out)`` (NULL for an unusable configuration),
``rc_motor_free``, ``rc_motor_update`` (out from in), ``rc_motor_step(handle, t, h)`` (the
inputs and t, h checked, out refreshed), ``rc_motor_message``, ``rc_motor_layout``.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import numpy as np

from . import motor, native

log = logging.getLogger("railcart")

SOURCE_DIR = Path(__file__).with_name("motor_c")
SOURCES = ("motor.c",)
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

_lib = None
_reason: str | None = None


def library() -> native.Library:
    return native.Library("railcart_motor", SOURCE_DIR, SOURCES, cflags=CFLAGS)


def source_hash() -> str:
    return library().source_hash()


def library_name() -> str:
    return library().name()


def compile_library(dest: Path, cc: str | None = None) -> Path:
    """Compile motor.c into dest/railcart_motor_<hash>.so (atomically); returns its path."""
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
    vp = ctypes.c_void_p
    lib.rc_motor_layout.argtypes = []
    lib.rc_motor_layout.restype = ctypes.c_char_p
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


class NativeMotor:
    """A motor.Drive evaluated in C. The C side reads ``inp`` (w in rad/s, direction) and
    writes ``out`` (motor.DriveOutput's fields: M N.m, M_motor N.m, n_motor rpm, slip 1,
    P W); ``handle`` is the address for the rc_motor_* functions of ``lib``."""

    def __init__(self, drive: motor.Drive, lib: ctypes.CDLL | None = None):
        lib = lib or load()
        if lib is None:
            raise RuntimeError(_reason or "native motor characteristic unavailable")
        self.lib = lib
        self.drive = drive
        self.cfg = config_array(drive)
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
