"""The native hot path's plan: ctypes mirror of plan.h (read that header first).

A slave fills one ``Plan`` per instance; the wrapper serves step-mode calls on
inputs and outputs from it without entering Python while ``active`` is 1.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HEADER = Path(__file__).with_name("plan.h")
MAGIC = 0x52436E70
VERSION = 1
MAX_IN, MAX_OUT = 8, 64


class Plan(ctypes.Structure):
    """struct rc_plan of plan.h, field for field."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("version", ctypes.c_uint32),
        ("size", ctypes.c_uint32),
        ("active", ctypes.c_int32),
        ("dirty", ctypes.c_int32),
        ("n_in", ctypes.c_int32),
        ("n_out", ctypes.c_int32),
        ("reserved", ctypes.c_int32),
        ("t", ctypes.c_double),
        ("ctx", ctypes.c_void_p),
        ("step", ctypes.c_void_p),
        ("update", ctypes.c_void_p),
        ("message", ctypes.c_void_p),
        ("inp", ctypes.POINTER(ctypes.c_double)),  # "in" in C
        ("out", ctypes.POINTER(ctypes.c_double)),
        ("in_vr", ctypes.c_uint32 * MAX_IN),
        ("out_vr", ctypes.c_uint32 * MAX_OUT),
    ]


@dataclass(frozen=True)
class Native:
    """What a model hands the plan: its compiled context and functions, its value arrays.

    ``inp``/``out`` are float64 numpy arrays in the order of the model's
    NATIVE_INPUTS / NATIVE_OUTPUTS; they must live as long as ``ctx``.
    """

    ctx: int
    step: int
    update: int | None
    message: int | None
    inp: np.ndarray
    out: np.ndarray


def function_address(fn) -> int:
    """Address of a ctypes foreign function (for the plan's function fields)."""
    return ctypes.cast(fn, ctypes.c_void_p).value


def new_plan(in_vrs: list[int], out_vrs: list[int]) -> Plan:
    if len(in_vrs) > MAX_IN or len(out_vrs) > MAX_OUT:
        raise ValueError(f"plan.h holds {MAX_IN} inputs and {MAX_OUT} outputs")
    p = Plan()
    p.magic, p.version, p.size = MAGIC, VERSION, ctypes.sizeof(Plan)
    p.n_in, p.n_out = len(in_vrs), len(out_vrs)
    for i, vr in enumerate(in_vrs):
        p.in_vr[i] = vr
    for i, vr in enumerate(out_vrs):
        p.out_vr[i] = vr
    return p


def attach(p: Plan, native: Native) -> None:
    """Point the plan at the model's context, functions and arrays (does not activate it)."""
    for a in (native.inp, native.out):
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise TypeError("plan arrays must be contiguous float64")
    if len(native.inp) != p.n_in or len(native.out) != p.n_out:
        raise ValueError(f"plan expects {p.n_in} inputs and {p.n_out} outputs, "
                         f"got {len(native.inp)} and {len(native.out)}")
    p.ctx = native.ctx
    p.step = native.step
    p.update = native.update or None
    p.message = native.message or None
    p.inp = native.inp.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    p.out = native.out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def detach(p: Plan) -> None:
    p.active = 0
    p.ctx = p.step = p.update = p.message = None
    p.inp = p.out = None
