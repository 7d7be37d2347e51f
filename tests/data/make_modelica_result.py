"""Writes modelica_result.mat, the test fixture of a result file as OpenModelica and OMSimulator
write it (`python tests/data/make_modelica_result.py`), byte by byte with struct, not through
railcart's or scipy's writer, following the documented layout ("Atrajectory" 1.1, binTrans;
OpenModelica's simulation_result_mat4.cpp, read by DyMat and OMPython's DymolaReader):

MATLAB v4 matrices, each a header of five little-endian int32 (type = 0 doubles, 20 int32,
51 text; rows; columns; imaginary 0; name length with its NUL), the name, the data column by
column: Aclass (4 x 11 text), name and description (text, one column per variable),
dataInfo (int32 4 x n: block, signed column, 0, -1), data_1 (parameters: first and last time,
each value twice), data_2 (the time series, one column per time point).

What it holds (names as OMSimulator gives them): time 0 .. 1 s in 6 rows, two signals of the
system's cart (v_cart, q[4]), an alias with a negated column (as OpenModelica writes a = -b),
der(q[4]), and two parameters (m2 [kg], L [m|cm]: a display unit after the bar, as Dymola
writes it).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FILE = HERE / "modelica_result.mat"

TIME = np.linspace(0.0, 1.0, 6)
V = 0.25 * TIME  # m/s
Q4 = 0.125 * TIME**2  # m
PARAMETERS = {"RailCartSystem.cart.m2": (10000.0, "payload mass [kg]"),
              "RailCartSystem.cart.L": (6.0, "initial rope length [m|cm]")}
#: name, description, block, signed column of the block
VARIABLES = [("time", "Simulation time [s]", 0, 1),
             *[(n, d, 1, k + 2) for k, (n, (_, d)) in enumerate(PARAMETERS.items())],
             ("RailCartSystem.cart.v_cart", "cart velocity dq4 [m/s]", 2, 2),
             ("RailCartSystem.cart.q[4]", "q4: cart travel [m]", 2, 3),
             ("RailCartSystem.cart.v_back", "cart velocity, backwards [m/s]", 2, -2),
             ("der(RailCartSystem.cart.q[4])", "der(q4: cart travel) [m/s]", 2, 4)]


def matrix(name: str, kind: int, a: np.ndarray) -> bytes:
    """One v4 matrix: kind 0 double, 20 int32, 51 text; a as (rows, columns), written column by column."""
    a = np.atleast_2d(a)
    rows, cols = a.shape
    head = struct.pack("<5i", kind, rows, cols, 0, len(name) + 1) + name.encode() + b"\0"
    dtype = {0: "<f8", 20: "<i4", 51: "u1"}[kind]  # text: one byte per character (type 51)
    return head + np.asarray(a, dtype=dtype).tobytes(order="F")


def text(strings: list[str], transposed: bool = True) -> np.ndarray:
    width = max(len(s) for s in strings)
    codes = np.array([[ord(c) for c in s.ljust(width)] for s in strings], dtype=np.uint8)
    return codes.T if transposed else codes


def build() -> bytes:
    info = np.array([[b, c, 0, -1 if b != 1 else 0] for _, _, b, c in VARIABLES], dtype=np.int32).T
    data_1 = np.array([[TIME[0], TIME[-1]], *[[v, v] for v, _ in PARAMETERS.values()]])
    data_2 = np.vstack([TIME, V, Q4, 0.25 * TIME])
    return b"".join([matrix("Aclass", 51, text(["Atrajectory", "1.1", "", "binTrans"], transposed=False)),
                     matrix("name", 51, text([n for n, *_ in VARIABLES])),
                     matrix("description", 51, text([d for _, d, *_ in VARIABLES])),
                     matrix("dataInfo", 20, info), matrix("data_1", 0, data_1), matrix("data_2", 0, data_2)])


if __name__ == "__main__":
    FILE.write_bytes(build())
    print(f"wrote {FILE}")
