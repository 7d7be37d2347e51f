"""The paper's equations transcribed as printed, typos included.

Nothing here is used to simulate: these are the reference the derivation is
compared with (see ``derivation.errata`` and docs/errata.md).
"""

import sympy as sp

from .symbols import J1, J2, J3, J4, L, R, b1, b2, b3, b6, c1, c2, c3, dq, g, m1, m2, q, r

q1, q2, q3, q4, q5, q6 = q
dq1, dq2, dq3, dq4, dq5, dq6 = dq
_l = L - R * q5

#: Eq. (4) as printed
T_printed = (
    J1 * dq1**2 / 2 + J2 * dq2**2 / 2 + J3 * dq3**2 / 2 + J4 * dq4**2 / 2 + m1 * dq4**2 / 2
    + m2 / 2 * (dq6 * _l * sp.cos(q6) - dq5 * R * sp.sin(q6) + dq4) ** 2
    + m2 / 2 * (dq6 * _l * sp.sin(q6) - dq5 * R * sp.cos(q6)) ** 2
)

#: Eq. (5) as printed
U_printed = (
    c1 * (q1 - q2) ** 2 / 2 + c2 * (q2 - q3) ** 2 / 2 + c3 * (q3 - q4 / r) ** 2 / 2
    - m2 * g * _l * sp.cos(q6)
)

#: Eq. (6) as printed
Phi_printed = (
    b1 * (dq1 - dq2) ** 2 / 2 + b2 * (dq2 - dq3) ** 2 / 2 + b3 * (dq3 - dq4 / r) ** 2 / 2
    + b6 * dq6
)


def _sym(entries):
    m = sp.zeros(6, 6)
    for (i, j), v in entries.items():
        m[i - 1, j - 1] = v
        m[j - 1, i - 1] = v
    return m


#: Eq. (8) as printed (A1 = diag(J1, J2, J3), A2 block on q4, q5, q6)
A_printed = _sym({
    (1, 1): J1, (2, 2): J2, (3, 3): J3,
    (4, 4): m1 + m2, (5, 4): -m2 * R * sp.sin(q6), (5, 5): J4 + m2 * R**2,
    (6, 4): m2 * _l * sp.cos(q6), (6, 5): 0, (6, 6): m2 * _l**2,
})

#: Eq. (9) as printed
C_printed = _sym({
    (1, 1): c1, (2, 1): -c1, (2, 2): c1 + c2, (3, 2): -c2, (3, 3): c2 + c3,
    (4, 3): -c3 / r, (4, 4): c3 / r**2,
})

#: Eq. (10) as printed
B_printed = _sym({
    (1, 1): b1, (2, 1): -b1, (2, 2): b1 + b2, (3, 2): -b2, (3, 3): b2 + b3,
    (4, 3): -b3 / r, (4, 4): c3 / r**2, (6, 6): b6,
})

#: Eq. (11) as printed
N_printed = sp.Matrix([
    0, 0, 0,
    m2 * dq6**2 * _l * sp.sin(q6) - 2 * m2 * R * dq6 * dq5 * sp.cos(q6),
    m2 * dq6**2 * R * _l,
    -2 * m2 * dq6 * dq5 * R * _l,
])

M1_, M2_, W_ = sp.symbols("M1 M2 W", real=True)
#: Eq. (12) as printed, starting period (Q1 = M1; stopping: Q1 = -M1st)
Q_printed = sp.Matrix([
    M1_, 0, 0, -W_,
    M2_ - m2 * g * R * sp.cos(q6),
    m2 * g * _l * sp.sin(q6),
])

#: Eq. (13), the classical linearised 2-DOF model, as printed:
#: (m1 + m2) x'' + m2 L phi'' = F - W;  x'' + L phi'' = -g phi
