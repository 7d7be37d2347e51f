"""The C interpreter of the master's step programs (``program.Program``; ``stream_c/stream.c``):
many communication steps per ctypes call, on the grid and with the reasons of ``program``.

The structures C shares with Python are declared once below as lists of fields (``OP_FIELDS``:
rc_op, ``STREAM_FIELDS``: rc_stream) and checked at load against the C side (field names,
sizes). ``Runner`` holds the loop's state (``rc_stream``) and runs the programs.

The library ``railcart_stream_<hash>.so`` is compiled and loaded by ``railcart.physics.native``
under its trust rule (beside ``stream_c/``, else a trusted cache folder). Without it (no
compiler, a refused folder) ``load()`` returns None and logs why once: the master then runs
every stretch with ``program.Interpreter``.
"""

from __future__ import annotations

import ctypes
import logging
from ctypes import Structure, addressof, c_double, c_int64, c_void_p
from pathlib import Path

from railcart.physics import native

from .fmus import _ARRAY_IO, _DO_STEP
from .program import OP_STEP, Program

log = logging.getLogger("railcart")

SOURCE_DIR = Path(__file__).with_name("stream_c")
SOURCES = ("stream.c",)

#: rc_op: one op of a program (code, arg, function, component, a, b, value; stream.c)
OP_FIELDS = [("code", c_int64), ("arg", c_int64), ("fn", c_void_p), ("comp", c_void_p),
             ("a", c_void_p), ("b", c_void_p), ("value", c_double)]
#: rc_stream: the plan, the loop's state and what happened (stream.c, in this order)
_DOUBLES = ("h", "t_end", "due", "eps", "nt")
_POINTERS = ("plain", "recording", "times", "state", "data", "log_count")
STREAM_FIELDS = [(name, c_double if name in _DOUBLES else c_void_p if name in _POINTERS else c_int64)
                 for name in ("plain", "n_plain", "recording", "n_recording", "h", "t_end", "due", "eps",
                              "times", "n_times", "every", "state", "n_cols", "data", "capacity", "rows",
                              "log_count", "k", "max_steps", "nt", "steps", "reason", "rec", "recorded",
                              "failed_op", "status", "log_mark", "stepping")]


class Op(Structure):
    _fields_ = OP_FIELDS


class Stream(Structure):
    _fields_ = STREAM_FIELDS


_lib = None
_reason: str | None = None


def library() -> native.Library:
    return native.Library("railcart_stream", SOURCE_DIR, SOURCES, cflags=native.CFLAGS)


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    lib.rc_stream_layout.argtypes = []
    lib.rc_stream_layout.restype = ctypes.c_char_p
    lib.rc_stream_sizes.argtypes = [c_void_p]
    lib.rc_stream_sizes.restype = None
    lib.rc_stream_run.argtypes = [c_void_p]
    lib.rc_stream_run.restype = c_int64
    names = tuple(n for n in lib.rc_stream_layout().decode().split(",") if n)
    ours = tuple(name for name, _ in Stream._fields_)
    sizes = (c_int64 * 2)()
    lib.rc_stream_sizes(sizes)
    if names != ours or tuple(sizes) != (ctypes.sizeof(Op), ctypes.sizeof(Stream)):
        raise RuntimeError(f"{getattr(lib, 'railcart_path', 'the library')}: rc_stream does not match "
                           f"cstream.Stream (C fields {','.join(names)}, sizes {tuple(sizes)}; Python "
                           f"{','.join(ours)}, sizes {(ctypes.sizeof(Op), ctypes.sizeof(Stream))})")
    return lib


def load() -> ctypes.CDLL | None:
    """The library, compiled on first use; None if unavailable (logged once: why, and that the
    master runs its stretches in Python)."""
    global _lib, _reason
    if _lib is not None or _reason is not None:
        return _lib
    try:
        lib, why = library().load(_configure)
    except (OSError, RuntimeError) as exc:  # e.g. no cache folder can be made
        lib, why = None, str(exc)
    if lib is not None:
        _lib = lib
        return _lib
    _reason = "the master's C stream is unavailable: " + why
    log.warning("%s; the co-simulation runs its plain stretches in Python (same results, slower)", _reason)
    return None


def unavailable_reason() -> str | None:
    load()
    return _reason


def function_address(fn, function: str) -> tuple[int, object]:
    """The address C calls for an FMI function as ``Instance.raw`` gives it: a ctypes function
    pointer of the FMU's library as it is; anything else (a Python function standing in for it,
    e.g. a test's counter) wrapped as a C callback of the FMI type. Returns (address, what to keep
    alive)."""
    if isinstance(fn, ctypes._CFuncPtr):
        return ctypes.cast(fn, c_void_p).value, fn
    cb = (_DO_STEP if function == "fmi2DoStep" else _ARRAY_IO)(fn)
    return ctypes.cast(cb, c_void_p).value, cb


def _array(program: Program, keep: list):
    """The program's C ops as an rc_op array (its functions as addresses, kept alive in keep)."""
    arr = (Op * max(1, len(program.c_ops)))()
    for i, (code, arg, fn, *rest) in enumerate(program.c_ops):
        if fn is not None:
            fn, alive = function_address(fn, "fmi2DoStep" if code == OP_STEP else "")
            keep.append(alive)
        arr[i] = Op(code, arg, fn, *rest)
    return arr


class Runner:
    """The C loop of one stream plan: the programs (plain, recording; every op one C runs), the
    grid, the schedule's times; ``run(k, rows, max_steps)`` from grid point k into the row buffer,
    as ``program.Interpreter.run``."""

    def __init__(self, lib, plain: Program, recording: Program, h: float, t_end: float, due: float,
                 eps: float, times: list[float], every: int, state, log_count):
        self.lib, self.plain, self.recording = lib, plain, recording
        s = self.s = Stream()
        keep = [state, log_count]
        a_plain, a_rec = _array(plain, keep), _array(recording, keep)
        self._times = (c_double * max(1, len(times)))(*times)
        self._keep = (a_plain, a_rec, keep)
        s.plain, s.n_plain = addressof(a_plain), len(plain.c_ops)
        s.recording, s.n_recording = addressof(a_rec), len(recording.c_ops)
        s.h, s.t_end, s.due, s.eps = h, t_end, due, eps
        s.times, s.n_times = addressof(self._times), len(times)
        s.every = every
        s.state, s.n_cols = addressof(state), len(state)
        s.log_count = addressof(log_count)
        s.nt = -float("inf")
        self._run, self._ref = lib.rc_stream_run, addressof(s)

    def run(self, k: int, rows, max_steps: int) -> int:
        """Steps from grid point k into rows (result.Rows; its n kept up to date); the reason."""
        s, data = self.s, rows.data
        if data.dtype != float or not data.flags.c_contiguous or data.shape[1] != s.n_cols:
            raise ValueError("cstream: the row buffer must be C-contiguous float64 with the state's columns")
        s.k, s.max_steps = k, max_steps
        s.data, s.capacity, s.rows = data.ctypes.data, len(data), rows.n
        reason = self._run(self._ref)
        rows.n = s.rows
        return reason


def log_counter():
    """A counter the FMUs' logger increments per message (``fmus.Instance.count_messages``)."""
    return (c_int64 * 1)()
