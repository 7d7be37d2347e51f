"""Symbols of the cart model, in the paper's notation.

Generalized coordinates (all rotations reduced to the slow-speed shaft 6):
q1 motor rotor + coupling driving disk (rad), q2 coupling driven disk + first
gear stage (rad), q3 second gear stage (rad), q4 cart travel (m), q5 hoisting
drum rotation (rad, q5 > 0 lifts), q6 payload swing angle (rad).
"""

import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

t = sp.Symbol("t")

#: generalized coordinates q1..q6 as functions of time
q = sp.Matrix(dynamicsymbols("q1:7"))
#: generalized velocities and accelerations
dq = q.diff(t)
ddq = dq.diff(t)

#: model parameters, in the order the generated code takes them
PARAM_NAMES = (
    "J1", "J2", "J3", "J4", "m1", "m2", "L", "R", "r",
    "c1", "c2", "c3", "b1", "b2", "b3", "b6", "g",
)
P = {name: sp.Symbol(name, positive=True) for name in PARAM_NAMES}
J1, J2, J3, J4, m1, m2, L, R, r = (P[n] for n in PARAM_NAMES[:9])
c1, c2, c3, b1, b2, b3, b6, g = (P[n] for n in PARAM_NAMES[9:])

#: applied moments: travel motor M1 on q1, hoist motor M2 on q5 (N·m)
M1, M2 = sp.symbols("M1 M2", real=True)
#: friction forces found by the stick-slip logic: brake torque on q1 (N·m),
#: travel resistance on q4 (N), hoist brake torque on q5 (N·m)
F1, F4, F5 = sp.symbols("F1 F4 F5", real=True)

#: rope length (m)
l = L - R * q[4]
