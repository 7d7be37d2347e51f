"""The C interpreter of the master's step programs (``program.Program``; ``stream_c/stream.c``):
many communication steps per ctypes call, on the grid and with the reasons of ``program``.

The structures C shares with Python (``OP``: rc_op, ``STREAM``: rc_stream) and the codes of the
ops, comparisons and reasons (``program``) are declared here once and generated into
``stream_c/layout.h`` (``python -m railcart.cosim.engine.cstream``; a test keeps it current); at load the
library's field list and sizes are checked against them. ``Runner`` holds the loop's state
(``rc_stream``) and runs the programs.

The library ``railcart_stream_<hash>.so`` is compiled and loaded by ``railcart.physics.native``
under its trust rule (beside ``stream_c/``, else a trusted cache folder). Without it (no
compiler, a refused folder) ``load()`` returns None and logs why once: the master then runs
every stretch with ``program.Interpreter``.
"""

from __future__ import annotations

import ctypes
from ctypes import addressof, c_double, c_int64, c_void_p
from pathlib import Path

from railcart.cosim.engine import program
from railcart.cosim.engine.fmus import _ARRAY_IO, _DO_STEP
from railcart.cosim.engine.program import OP_STEP, Program
from railcart.physics import contract, native
from railcart.physics.contract import Field

SOURCE_DIR = Path(__file__).with_name("stream_c")
SOURCES = ("stream.c", "layout.h")
HEADER = SOURCE_DIR / "layout.h"

#: rc_op: one op of a program; every field 8 bytes
OP = contract.Struct("rc_op", (
    Field("code", "int64_t", comment="OP_*"),
    Field("arg", "int64_t", comment="OP_CALL: number of values; OP_COND: CMP_*"),
    Field("fn", "void *", comment="OP_CALL: fmi2Get/Set*; OP_STEP: fmi2DoStep"),
    Field("comp", "void *", comment="OP_CALL, OP_STEP: the fmi2Component"),
    Field("a", "void *", comment="OP_CALL: vr[]; OP_COPY*: destination (double); OP_COND: value (NULL: t)"),
    Field("b", "void *", comment="OP_CALL: value[]; OP_COPY: source (double); OP_COPY_INT: source (int)"),
    Field("value", "double", comment="OP_COND: the threshold"),
))
#: rc_stream: the plan, the loop's state and what happened
STREAM = contract.Struct("rc_stream", (
    Field("plain", "const rc_op *", comment="the program of a step that does not record"),
    Field("n_plain", "int64_t"),
    Field("recording", "const rc_op *", comment="... of a step that records (k % every == 0)"),
    Field("n_recording", "int64_t"),
    Field("h", "double", comment="s, communication step"),
    Field("t_end", "double", comment="s, stop time"),
    Field("due", "double", comment="s, the first armed time entry (inf: none)"),
    Field("eps", "double", comment="s, schedule.TIME_EPS"),
    Field("times", "const double *", comment="s, the time entries not fired, sorted (Schedule.next_time's)"),
    Field("n_times", "int64_t"),
    Field("every", "int64_t", comment="record at k % every == 0"),
    Field("state", "double *", comment="the row being assembled (the master's columns)", address=True),
    Field("n_cols", "int64_t"),
    Field("data", "double *", comment="the run's row buffer (recorder.Rows.data), capacity x n_cols",
          address=True),
    Field("capacity", "int64_t"),
    Field("rows", "int64_t", comment="rows in data (in and out)"),
    Field("log_count", "const volatile int64_t *", comment="messages the FMUs logged so far (fmus' logger)"),
    Field("k", "int64_t", comment="in and out: grid point, t = k h"),
    Field("max_steps", "int64_t", comment="return after this many steps (CHUNK)"),
    Field("nt", "double", comment="s, the next time entry after t (-inf: not known yet)"),
    Field("steps", "int64_t", comment="out: steps done by this call"),
    Field("reason", "int64_t", comment="out: STOP, HIT, FAIL, FULL, CHUNK"),
    Field("rec", "int64_t", comment="the last step begun recorded (in and out)"),
    Field("recorded", "int64_t", comment="out: rows written by this call"),
    Field("failed_op", "int64_t", comment="FAIL: index of the op in its program"),
    Field("status", "int64_t", comment="FAIL: the status it returned"),
    Field("log_mark", "int64_t", comment="FAIL: *log_count before the call"),
    Field("stepping", "int64_t", comment="FAIL: in a doStep (the exchange at t was done)"),
))
Op, Stream = OP.ctypes(), STREAM.ctypes()
#: the C side of program's codes (OP_HOOK is Python's only)
OPS = {name: getattr(program, name)
       for name in ("OP_CALL", "OP_COPY", "OP_COPY_INT", "OP_COND", "OP_ROW", "OP_STEP")}
COMPARISONS = {f"CMP_{n}": program.CMP[op]
               for n, op in (("LE", "<="), ("GE", ">="), ("LT", "<"), ("GT", ">"))}
REASONS = {r.upper(): i for i, r in enumerate(program.REASONS)}


def signature() -> str:
    """What the library must say it was built from: the fields of rc_stream, then the sizes."""
    return ",".join(f.name for f in STREAM.fields)


def header() -> str:
    """stream_c/layout.h as python -m railcart.cosim.engine.cstream writes it."""
    return "\n".join([
        "/* generated by python -m railcart.cosim.engine.cstream: do not edit */",
        "#ifndef RAILCART_STREAM_LAYOUT_H", "#define RAILCART_STREAM_LAYOUT_H", "",
        "#include <stdint.h>", "",
        contract.c_enum("", OPS), contract.c_enum("", COMPARISONS), contract.c_enum("", REASONS), "",
        "/* one op; every field 8 bytes */", OP.typedef(), "",
        STREAM.typedef(), "",
        f"#define RC_STREAM_SIGNATURE {contract.c_string(signature())}", "",
        "#endif", ""])


HEADERS = (contract.Header(HEADER, header),)


def _check_sizes(lib: ctypes.CDLL) -> None:
    sizes = (c_int64 * 2)()
    lib.rc_stream_sizes(sizes)
    ours = (ctypes.sizeof(Op), ctypes.sizeof(Stream))
    if tuple(sizes) != ours:
        raise RuntimeError(f"{getattr(lib, 'railcart_path', 'the library')}: sizeof rc_op, rc_stream "
                           f"{tuple(sizes)} in C, {ours} in cstream")


_CHECK = contract.Check("rc_stream_layout", signature, ",",
                        "{path}: rc_stream does not match cstream.Stream: field {k} is {c} in C, {py} in "
                        "Python (C fields {c_all})")


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    contract.declare(lib, {"rc_stream_sizes": (None, [ctypes.c_void_p]),
                           "rc_stream_run": (c_int64, [ctypes.c_void_p])})
    _CHECK(lib)
    _check_sizes(lib)
    return lib


LIBRARY = native.Library(
    "railcart_stream", SOURCE_DIR, SOURCES, compile=("stream.c",), configure=_configure,
    what="the master's C stream", unavailable="the master's C stream is unavailable",
    fallback="the co-simulation runs its plain stretches in Python (same results, slower)")


def load() -> ctypes.CDLL | None:
    """The library, compiled on first use; None if unavailable (logged once: why, and that the
    master runs its stretches in Python)."""
    return LIBRARY.get()


def unavailable_reason() -> str | None:
    return LIBRARY.unavailable_reason()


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


if __name__ == "__main__":
    for h in HEADERS:
        h.write()
