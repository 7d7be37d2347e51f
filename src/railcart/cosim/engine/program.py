"""One communication step of the master's plain stretches as data, and its Python interpreter.

The master (``stretch.Stretch``) builds, per recording mode, a ``Program``: the ops of one step in
order (FMI calls through the FMUs' own function pointers with the components and arrays as
addresses, copies between arrays, waiting conditions, the override's call, the row into the run's
buffer, the doSteps). Two interpreters run the same programs on the same grid: ``cstream.Runner``
(``stream_c/stream.c``, many steps per ctypes call) and ``Interpreter`` below, in Python, used
when the library is not available, RAILCART_STREAM=python or a program holds an op only Python
runs (an override's call, a condition C would not compare as Python does). Both stop with a
reason: ``STOP`` (a step the caller must make), ``HIT`` (a condition or the override holds after
the read), ``FAIL`` (a call returned worse than fmi2Warning: which op, its status, the log count
before it), ``FULL`` (the row buffer, before a step that records) or ``CHUNK`` (max_steps done).
``execute`` runs a program's ops once: the Interpreter's step, and the master's general exchange.
"""

from __future__ import annotations

import bisect
import ctypes
import math
from ctypes import addressof

import numpy as np

from railcart.cosim.engine.fmus import WARNING
from railcart.cosim.scenarios.scenario import _OPS

OP_CALL, OP_COPY, OP_COPY_INT, OP_COND, OP_ROW, OP_STEP, OP_HOOK = range(7)  # OP_HOOK: Python only
CMP = {"<=": 0, ">=": 1, "<": 2, ">": 3}  # the comparisons C makes (scenario._OPS)
STOP, HIT, FAIL, FULL, CHUNK = range(5)  # why a run of a program returned
REASONS = ("stop", "hit", "fail", "full", "chunk")


def address(arr, j: int = 0) -> int:
    """The address of arr[j] (a ctypes array)."""
    return addressof(arr) + ctypes.sizeof(arr._type_) * j


def exact(value) -> bool:
    """Whether a condition's threshold compares in C as in Python (a float, or an int a double
    holds exactly)."""
    try:
        return float(value) == value
    except (TypeError, ValueError, OverflowError):
        return False


class Program:
    """The ops of one step (one recording mode). Per op: ``ops`` (what Python runs), ``c_ops`` (the
    same for C: code, arg, function, component, a, b, value, with addresses; None: not for C) and
    ``who`` (what reports its failure: instance, FMI function name, whether it is a doStep)."""

    def __init__(self):
        self.ops: list[tuple] = []
        self.c_ops: list[tuple | None] = []
        self.who: list[tuple | None] = []

    @property
    def in_c(self) -> bool:
        """Whether C can run every op."""
        return None not in self.c_ops

    def _add(self, op: tuple, c_op: tuple | None, who=None) -> None:
        self.ops.append(op)
        self.c_ops.append(c_op)
        self.who.append(who)

    def call(self, fn, args: tuple, inst, function: str) -> None:
        """An fmi2Get*/fmi2Set* call fn(component, vr[], n, value[]) with int addresses."""
        comp, vr, n, values = args
        self._add((OP_CALL, fn, args), (OP_CALL, int(n), fn, comp, vr, values, 0.0), (inst, function, False))

    def step(self, fn, comp, inst) -> None:
        """fmi2DoStep(comp, t, step, fmi2True)."""
        self._add((OP_STEP, fn, comp), (OP_STEP, 0, fn, comp, None, None, 0.0), (inst, "fmi2DoStep", True))

    def copy(self, dst, i: int, src, j: int) -> None:
        """dst[i] = src[j] (ctypes arrays; dst of doubles, src of doubles or ints)."""
        code = OP_COPY if src._type_ is ctypes.c_double else OP_COPY_INT
        self._add((OP_COPY, dst, i, src, j), (code, 0, None, None, address(dst, i), address(src, j), 0.0))

    def cond(self, arr, j: int, op: str, value) -> None:
        """HIT when (arr[j], None: the time) op value holds; for C only with a comparison of CMP and
        a threshold that compares there as here (``exact``)."""
        c_op = (OP_COND, CMP[op], None, None, None if arr is None else address(arr, j), None, float(value)) \
            if op in CMP and exact(value) else None
        self._add((OP_COND, arr, j, _OPS[op], value), c_op)

    def hook(self, fn) -> None:
        """HIT when fn(t) is true (Python only: the override's call)."""
        self._add((OP_HOOK, fn), None)

    def extend(self, other: Program) -> None:
        """other's ops after these."""
        self.ops += other.ops
        self.c_ops += other.c_ops
        self.who += other.who

    def row(self) -> None:
        """state[0] = t; the state appended to the row buffer."""
        self._add((OP_ROW,), (OP_ROW, 0, None, None, None, None, 0.0))


class State:
    """The loop's state and what happened, as the C stream's ``rc_stream`` keeps them."""

    __slots__ = ("k", "nt", "steps", "rec", "recorded", "failed_op", "status", "log_mark", "stepping")

    def __init__(self):
        self.k = self.steps = self.rec = self.recorded = self.failed_op = self.status = 0
        self.log_mark = self.stepping = 0
        self.nt = -math.inf


class Interpreter:
    """The programs (plain, recording) run in Python on run()'s grid from grid point k:
    ``run(k, rows, max_steps)`` as ``cstream.Runner.run`` (same loop as ``stream_c/stream.c``)."""

    def __init__(self, plain: Program, recording: Program, h: float, t_end: float, due: float,
                 eps: float, times: list[float], every: int, state, log_count):
        self.plain, self.recording = plain, recording
        self.h, self.t_end, self.due, self.eps, self.times, self.every = h, t_end, due, eps, times, every
        self.state, self.view, self.log_count = state, np.frombuffer(state, float), log_count
        self.s = State()

    def run(self, k: int, rows, max_steps: int) -> int:
        """Steps from grid point k into rows (result.Rows; its n kept up to date); the reason. Any
        exception of a call leaves the state as far as it got (its ``stepping``: in a doStep)."""
        s = self.s
        h, eps, t_end, every, times = self.h, self.eps, self.t_end, self.every, self.times
        count = self.log_count
        t_stop, t_fire = t_end - eps, self.due - eps
        state, view = self.state, self.view
        plain, recording = self.plain.ops, self.recording.ops
        nt, steps, rec = s.nt, 0, s.rec
        s.recorded = s.stepping = 0
        reason = None
        k_check, k_last = k, k + max_steps  # below k_check every check of the grid passes
        try:
            while True:
                t = k * h
                if k < k_check:
                    step = (k + 1) * h - t
                else:
                    if t >= t_stop or t >= t_fire:
                        reason = STOP
                        break
                    t_next = (k + 1) * h
                    if t_next > t_end:
                        t_next = t_end
                    if nt <= t + eps:
                        i = bisect.bisect_right(times, t + eps)
                        nt = times[i] if i < len(times) else math.inf
                    if nt < t_next - eps or abs(t_next - (k + 1) * h) > eps:
                        reason = STOP
                        break
                    if k >= k_last:
                        reason = CHUNK
                        break
                    step = t_next - t
                    # up to k_check the steps end on the grid 2 steps or more before the stop time,
                    # the next time entry and the first armed one (a margin against rounding)
                    k_check = max(k + 1, min(int((min(t_end, self.due, nt) - 4 * eps) / h) - 2, k_last))
                if k % every == 0 and rows.n >= len(rows.data):
                    reason = FULL
                    break
                rec = k % every == 0
                reason = execute(recording if rec else plain, t, step, count, s, state, view, rows)
                if reason is not None:
                    break
                steps += 1
                k += 1
        finally:
            s.k, s.nt, s.steps, s.rec = k, nt, steps, int(rec)
        return reason


def execute(ops: list, t: float, step: float, count, s: State, state=None, view=None,
            rows=None) -> int | None:
    """The ops of one step once at time t (step: the doSteps' step, s); None when they all ran, else
    the reason (HIT, FAIL with ``s.failed_op``, ``s.status`` and ``s.log_mark``); s.stepping is 1
    while a doStep runs (and when it failed), s.recorded counts the rows (state into rows)."""
    for i, op in enumerate(ops):
        code = op[0]
        if code == OP_CALL:
            mark = count[0]
            status = op[1](*op[2])
            if status > WARNING:
                s.failed_op, s.status, s.log_mark = i, int(status), mark
                return FAIL
        elif code == OP_COPY:
            op[1][op[2]] = op[3][op[4]]
        elif code == OP_STEP:
            mark = count[0]
            s.stepping = 1
            status = op[1](op[2], t, step, 1)
            if status > WARNING:
                s.failed_op, s.status, s.log_mark = i, int(status), mark
                return FAIL
            s.stepping = 0
        elif code == OP_COND:
            if op[3](t if op[1] is None else op[1][op[2]], op[4]):
                return HIT
        elif code == OP_ROW:
            state[0] = t
            rows.data[rows.n] = view
            rows.n += 1
            s.recorded += 1
        elif op[1](t):  # OP_HOOK
            return HIT
    return None
