"""The master's plain stretches in C (``stream_c/stream.c``): what ``Master.stream`` runs in
Python, for many communication steps per ctypes call.

The master builds, per recording mode, a ``Program``: the ops of one step in the order the
Python stream makes them (FMI calls through the FMUs' own function pointers with the
components and arrays as addresses, copies between arrays, waiting conditions, the row into
the run's buffer, the doSteps). ``Runner`` holds the loop's state (``rc_stream``) and runs it
until C returns with a reason: ``STOP`` (a step the caller must make), ``HIT`` (a condition
holds after the read), ``FAIL`` (a call returned worse than fmi2Warning: which, its status,
the log count before it), ``FULL`` (the row buffer) or ``CHUNK`` (max_steps done).

The library ``railcart_stream_<hash>.so`` is compiled and loaded by ``railcart.physics.native``
under its trust rule (beside ``stream_c/``, else a trusted cache folder). Without it (no
compiler, a refused folder) ``load()`` returns None and logs why once: the master then runs
every stretch in Python. The C side's structures are checked at load (field names, sizes).
"""

from __future__ import annotations

import ctypes
import logging
from ctypes import Structure, addressof, c_double, c_int64, c_void_p
from pathlib import Path

from railcart.physics import native

from .fmus import _ARRAY_IO, _DO_STEP

log = logging.getLogger("railcart")

SOURCE_DIR = Path(__file__).with_name("stream_c")
SOURCES = ("stream.c",)

OP_CALL, OP_COPY, OP_COPY_INT, OP_COND, OP_ROW, OP_STEP = range(6)
CMP = {"<=": 0, ">=": 1, "<": 2, ">": 3}  # scenario._OPS, in C
STOP, HIT, FAIL, FULL, CHUNK = range(5)  # why rc_stream_run returned
REASONS = ("stop", "hit", "fail", "full", "chunk")


class Op(Structure):
    """rc_op: one op of a program (stream.c)."""

    _fields_ = [("code", c_int64), ("arg", c_int64), ("fn", c_void_p), ("comp", c_void_p),
                ("a", c_void_p), ("b", c_void_p), ("value", c_double)]


class Stream(Structure):
    """rc_stream: the plan, the loop's state and what happened (stream.c; same field order)."""

    _fields_ = [("plain", c_void_p), ("n_plain", c_int64), ("recording", c_void_p),
                ("n_recording", c_int64), ("h", c_double), ("t_end", c_double), ("due", c_double),
                ("eps", c_double), ("times", c_void_p), ("n_times", c_int64), ("every", c_int64),
                ("state", c_void_p), ("n_cols", c_int64), ("data", c_void_p), ("capacity", c_int64),
                ("rows", c_int64), ("log_count", c_void_p), ("k", c_int64), ("max_steps", c_int64),
                ("nt", c_double), ("steps", c_int64), ("reason", c_int64), ("rec", c_int64),
                ("recorded", c_int64), ("failed_op", c_int64), ("status", c_int64),
                ("log_mark", c_int64), ("stepping", c_int64)]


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


def address(arr, j: int = 0) -> int:
    """The address of arr[j] (a ctypes array)."""
    return addressof(arr) + ctypes.sizeof(arr._type_) * j


class Program:
    """The ops of one step (one recording mode) and, per op, what reports its failure:
    (instance, FMI function name, whether it is a doStep)."""

    def __init__(self):
        self.ops: list[tuple] = []
        self.who: list[tuple | None] = []
        self._keep: list = []

    def _add(self, op: tuple, who=None) -> None:
        self.ops.append(op)
        self.who.append(who)

    def call(self, fn, args: tuple, inst, function: str) -> None:
        """An fmi2Get*/fmi2Set* call fn(component, vr[], n, value[]) with int addresses."""
        comp, vr, n, values = args
        a, keep = function_address(fn, function)
        self._keep.append(keep)
        self._add((OP_CALL, int(n), a, comp, vr, values, 0.0), (inst, function, False))

    def step(self, fn, comp, inst) -> None:
        a, keep = function_address(fn, "fmi2DoStep")
        self._keep.append(keep)
        self._add((OP_STEP, 0, a, comp, None, None, 0.0), (inst, "fmi2DoStep", True))

    def copy(self, dst: int, src: int, integer: bool = False) -> None:
        """*dst = *src (doubles; integer: src an int)."""
        self._add((OP_COPY_INT if integer else OP_COPY, 0, None, None, dst, src, 0.0))

    def cond(self, where: int | None, op: str, value: float) -> None:
        """Return HIT when (the double at where, None: the time) op value holds."""
        self._add((OP_COND, CMP[op], None, None, where, None, float(value)))

    def row(self) -> None:
        """state[0] = t; the state appended to the row buffer."""
        self._add((OP_ROW, 0, None, None, None, None, 0.0))

    def array(self):
        arr = (Op * max(1, len(self.ops)))()
        for i, op in enumerate(self.ops):
            arr[i] = Op(*op)
        self._keep.append(arr)
        return arr


def exact(value) -> bool:
    """Whether a condition's threshold compares in C as in Python (a float, or an int a double
    holds exactly)."""
    try:
        return float(value) == value
    except (TypeError, ValueError, OverflowError):
        return False


class Runner:
    """The C loop of one stream plan: the programs (plain, recording), the grid, the schedule's
    times; ``run(k, rows, max_steps)`` from grid point k into the row buffer."""

    def __init__(self, lib, plain: Program, recording: Program, h: float, t_end: float, due: float,
                 eps: float, times: list[float], every: int, state, log_count):
        self.lib, self.plain, self.recording = lib, plain, recording
        s = self.s = Stream()
        a_plain, a_rec = plain.array(), recording.array()
        self._times = (c_double * max(1, len(times)))(*times)
        self._keep = (a_plain, a_rec, state, log_count)
        s.plain, s.n_plain = addressof(a_plain), len(plain.ops)
        s.recording, s.n_recording = addressof(a_rec), len(recording.ops)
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


__all__ = ["CHUNK", "FAIL", "FULL", "HIT", "STOP", "Program", "Runner", "exact", "load", "log_counter",
           "unavailable_reason"]
