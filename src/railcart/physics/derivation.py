"""Equations of motion from the paper's Lagrangian: the single source of truth.

Lagrange's equations of the second kind, Eq. (1),

    d/dt dT/dq'_i - dT/dq_i + dU/dq_i + dPhi/dq'_i = Q_i,

are applied to the corrected T (Eq. 4), U (Eq. 5) and Phi (Eq. 6) and put in the
paper's matrix form A q'' + B q' + C q + N = Q (Eq. 7). The runtime code in
``generated.py`` is printed from these expressions by ``python -m
railcart.physics.derivation``; tests check it against them at random states.
Every difference from the printed equations is listed in ``ERRATA``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame

from .symbols import (
    F1,
    F4,
    F5,
    J1,
    J2,
    J3,
    J4,
    M1,
    M2,
    PARAM_NAMES,
    R,
    b1,
    b2,
    b3,
    b6,
    c1,
    c2,
    c3,
    ddq,
    dq,
    g,
    l,
    m1,
    m2,
    q,
    r,
    t,
)

q1, q2, q3, q4, q5, q6 = q
dq1, dq2, dq3, dq4, dq5, dq6 = dq

#: kinetic energy, Eq. (4) corrected (J4 on the drum speed q5'; sign in the
#: vertical payload velocity)
T = (
    J1 * dq1**2 / 2 + J2 * dq2**2 / 2 + J3 * dq3**2 / 2 + J4 * dq5**2 / 2 + m1 * dq4**2 / 2
    + m2 / 2 * (dq6 * l * sp.cos(q6) - dq5 * R * sp.sin(q6) + dq4) ** 2
    + m2 / 2 * (dq6 * l * sp.sin(q6) + dq5 * R * sp.cos(q6)) ** 2
)

#: elastic part of the potential energy, Eq. (5)
U_elastic = c1 * (q1 - q2) ** 2 / 2 + c2 * (q2 - q3) ** 2 / 2 + c3 * (q3 - q4 / r) ** 2 / 2
#: gravity part of the potential energy, Eq. (5) (payload height -l cos q6)
U_gravity = -m2 * g * l * sp.cos(q6)
U = U_elastic + U_gravity

#: Rayleigh dissipation function, Eq. (6) corrected (b6 q6'^2 / 2)
Phi = b1 * (dq1 - dq2) ** 2 / 2 + b2 * (dq2 - dq3) ** 2 / 2 + b3 * (dq3 - dq4 / r) ** 2 / 2 + b6 * dq6**2 / 2

#: non-conservative generalized forces (gravity is in U): motor moments and the
#: friction forces F1 (brake), F4 (travel resistance), F5 (hoist brake)
Q_nc = sp.Matrix([M1 + F1, 0, 0, F4, M2 + F5, 0])


def payload_kinematics():
    """Payload position, velocity and acceleration from sympy.physics.mechanics.

    Independent of Eq. (4): the payload hangs on a rope of length l from the cart
    point at q4; x to the right, y upwards.
    """
    N = ReferenceFrame("N")
    origin = Point("O")
    cart = origin.locatenew("C", q4 * N.x)
    payload = cart.locatenew("P", l * sp.sin(q6) * N.x - l * sp.cos(q6) * N.y)
    pos = payload.pos_from(origin)
    vel = pos.dt(N)
    acc = vel.dt(N)
    return N, pos, vel, acc


@functools.cache
def lagrange_equations() -> sp.Matrix:
    """Residuals E_i of Lagrange's equations; E = 0 is the model."""
    eqs = []
    for qi, dqi in zip(q, dq):
        eqs.append(
            sp.diff(sp.diff(T, dqi), t) - sp.diff(T, qi) + sp.diff(U, qi) + sp.diff(Phi, dqi)
        )
    return sp.Matrix(eqs) - Q_nc


@dataclass(frozen=True)
class MatrixForm:
    """A q'' + B q' + C q + N = Q, Eq. (7), with gravity in Q as in the paper."""

    A: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix
    N: sp.Matrix
    Q: sp.Matrix


@functools.cache
def matrix_form() -> MatrixForm:
    """Split the derived equations into the paper's matrices."""
    E = lagrange_equations()
    A = E.jacobian(ddq)
    B = sp.hessian(Phi, dq)
    C = sp.hessian(U_elastic, q)
    Q = Q_nc - sp.Matrix([sp.diff(U_gravity, qi) for qi in q])
    N = sp.simplify(E - A * ddq - B * dq - C * q + Q)
    return MatrixForm(A=sp.simplify(A), B=B, C=C, N=N, Q=Q)


_SMALL = {sp.sin(q6): q6, sp.cos(q6): 1}


@functools.cache
def small_angle_form() -> MatrixForm:
    """The paper's simplification: sin q6 = q6, cos q6 = 1, N dropped."""
    mf = matrix_form()
    return MatrixForm(
        A=mf.A.subs(_SMALL), B=mf.B, C=mf.C, N=sp.zeros(6, 1), Q=mf.Q.subs(_SMALL)
    )


def accelerations_free(form: MatrixForm) -> sp.Matrix:
    """Right-hand side f with A q'' = f; friction forces F1, F4, F5 set to zero."""
    f = form.Q - form.B * dq - form.C * q - form.N
    return f.subs({F1: 0, F4: 0, F5: 0})


@functools.cache
def rope_tension() -> sp.Expr:
    """Rope force S (N) from Newton's law for the payload: m2 a = S e - m2 g y."""
    N, pos, vel, acc = payload_kinematics()
    e = (-sp.sin(q6) * N.x + sp.cos(q6) * N.y)  # unit vector payload -> cart
    return sp.simplify(m2 * (acc.dot(e) + g * N.y.dot(e)))


def payload_position():
    """Payload position (x forward, y up, from the cart point at rest) (m)."""
    N, pos, vel, acc = payload_kinematics()
    return pos.dot(N.x), pos.dot(N.y)


# --------------------------------------------------------------------------
# Errata: each entry says what the paper prints, what follows from the
# Lagrangian, and why. ``tests/test_derivation.py`` checks every claim.
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Erratum:
    where: str
    printed: str
    correct: str
    why: str


ERRATA = (
    Erratum(
        "Eq. (4), T",
        "J4 q4'^2 / 2",
        "J4 q5'^2 / 2",
        "J4 is the inertia of the hoisting mechanism reduced to the drum, whose "
        "coordinate is q5; the paper's own a22 = J4 + m2 R^2 confirms it.",
    ),
    Erratum(
        "Eq. (4), T, second bracket",
        "[q6' (L - R q5) sin q6 - q5' R cos q6]",
        "[q6' (L - R q5) sin q6 + q5' R cos q6]",
        "The payload height is -(L - R q5) cos q6, whose rate is "
        "+R q5' cos q6 + (L - R q5) q6' sin q6. With the printed sign the cross "
        "terms would not cancel and a23 would be -2 m2 R (L - R q5) sin q6 cos q6, "
        "not the printed 0.",
    ),
    Erratum(
        "Eq. (6), Phi",
        "b6 q6'",
        "b6 q6'^2 / 2",
        "A Rayleigh function is quadratic in the velocities; only the quadratic "
        "form gives the printed b66 = b6 and a damping moment b6 q6'.",
    ),
    Erratum(
        "Eq. (10), B",
        "b44 = c3 / r^2",
        "b44 = b3 / r^2",
        "Second derivative of Phi's term b3 (q3' - q4'/r)^2 / 2 with respect to q4'.",
    ),
    Erratum(
        "Eq. (11), N",
        "n4 = +m2 q6'^2 (L - R q5) sin q6 - 2 m2 R q6' q5' cos q6",
        "n4 = -m2 q6'^2 (L - R q5) sin q6 - 2 m2 R q6' q5' cos q6",
        "d/dt of m2 (L - R q5) cos q6 q6' gives -m2 (L - R q5) sin q6 q6'^2: the "
        "centrifugal force of the swinging payload pulls the cart toward the payload.",
    ),
    Erratum(
        "Eq. (12), Q6",
        "Q6 = +m2 g (L - R q5) sin q6",
        "Q6 = -m2 g (L - R q5) sin q6",
        "Gravity restores the pendulum: -dU/dq6 of U = -m2 g (L - R q5) cos q6. "
        "With the printed sign the hanging position would be unstable.",
    ),
    Erratum(
        "Eqs. (5) and (12), gravity",
        "gravity both in U (Eq. 5) and in Q5, Q6 (Eq. 12)",
        "gravity counted once",
        "Eq. (1) with the printed U already yields m2 g R cos q6 and "
        "m2 g (L - R q5) sin q6; Eq. (12) repeats them as forces. The matrix form "
        "(7) is right only with C holding the elastic part of U alone, which is "
        "what the printed C does; we keep gravity in Q and out of C.",
    ),
    Erratum(
        "Eq. (12), Q4",
        "Q4 = -W",
        "Q4 = -W sign(q4') while moving; at rest any force within [-W, W] that holds the cart",
        "A travel resistance opposes motion and does no work at rest; a constant "
        "-W would drive a standing cart backwards.",
    ),
    Erratum(
        "Eq. (12), stopping period",
        "Q1 = -M1st",
        "Q1 = -M1st sign(q1') while slipping; at rest any moment within [-M1st, M1st] that holds q1",
        "A brake opposes the rotation and holds the stopped driveline; a constant "
        "-M1st would reverse the cart after standstill.",
    ),
)


# --------------------------------------------------------------------------
# Code generation
# --------------------------------------------------------------------------

_HEADER = '''"""GENERATED by ``python -m railcart.physics.derivation``; do not edit.

Scalar code printed from the sympy derivation. p is the parameter tuple in the
order of ``PARAM_NAMES``; q, v are the coordinates and velocities (SI units).
"""

from math import cos, sin

PARAM_NAMES = {names!r}
'''


def _unpack_lines(indent: str, exprs) -> list[str]:
    used = set().union(*(sp.sympify(e).free_symbols for e in exprs))
    lines = []
    names = [n for n in PARAM_NAMES]
    if any(sp.Symbol(n, positive=True) in used for n in names):
        lines.append(indent + ", ".join(names) + " = p")
    return lines


def _plain(expr):
    """Replace q_i(t), q_i'(t), q_i''(t) and forces by plain symbols."""
    rep = {}
    for i in range(6):
        rep[ddq[i]] = sp.Symbol(f"a{i + 1}")
        rep[dq[i]] = sp.Symbol(f"v{i + 1}")
    expr = sp.sympify(expr).subs(rep)
    rep = {q[i]: sp.Symbol(f"q{i + 1}") for i in range(6)}
    return expr.subs(rep)


def _function(name: str, args: str, doc: str, targets: list[tuple[str, sp.Expr]], ret: str | None):
    exprs = [_plain(e) for _, e in targets]
    subexprs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"))
    lines = [f"def {name}({args}):", f'    """{doc}"""']
    lines += _unpack_lines("    ", exprs)
    unpack = {
        "q": "q1, q2, q3, q4, q5, q6 = q",
        "v": "v1, v2, v3, v4, v5, v6 = v",
        "a": "a1, a2, a3, a4, a5, a6 = a",
    }
    free = {s.name for e in exprs for s in e.free_symbols}
    for key, line in unpack.items():
        if key in args.split(", ") and any(n.startswith(key) and n[1:].isdigit() for n in free):
            lines.append("    " + line)
    lines += _body_lines(subexprs, targets, reduced, ret,
                         lambda e: sp.pycode(e, fully_qualified_modules=False))
    return "\n".join(lines) + "\n"


def _body_lines(subexprs, targets, reduced, ret: str | None, show, decl: str = "",
                end: str = "") -> list[str]:
    """A generated function's statements: the common subexpressions (declared with decl), the targets,
    the return; show prints an expression, end closes a statement."""
    lines = [f"    {decl}{sym} = {show(sub)}{end}" for sym, sub in subexprs]
    lines += [f"    {target} = {show(e)}{end}" for (target, _), e in zip(targets, reduced)]
    if ret:
        lines.append(f"    return {ret}{end}")
    return lines


def _mass_targets(form: MatrixForm):
    targets = []
    for i in range(6):
        for j in range(6):
            e = form.A[i, j]
            if e != 0 and j >= i:
                targets.append((f"A[{i}, {j}]", e))
                if j != i:
                    targets.append((f"A[{j}, {i}]", e))
    return targets


def generate_python() -> str:
    """Text of ``generated.py``."""
    nl, sa = matrix_form(), small_angle_form()
    parts = [_HEADER.format(names=PARAM_NAMES)]
    for tag, form in (("nonlinear", nl), ("small_angle", sa)):
        parts.append(_function(
            f"mass_{tag}", "q, p, A",
            f"Write the {tag} mass matrix A(q) into the zeroed 6x6 array A.",
            _mass_targets(form), None,
        ))
        f = accelerations_free(form)
        parts.append(_function(
            f"forces_{tag}", "q, v, M1, M2, p, f",
            f"Write f = Q - B v - C q - N ({tag}, no friction) into the array f.",
            [(f"f[{i}]", f[i]) for i in range(6)], None,
        ))
    parts.append(_function(
        "energies", "q, v, p",
        "Kinetic, elastic and gravity potential energy (J).",
        [("T", T), ("U_el", U_elastic), ("U_gr", U_gravity)],
        "T, U_el, U_gr",
    ))
    parts.append(_function(
        "loss_power", "v, p",
        "Viscous loss power 2 Phi = v' B v (W).",
        [("P", 2 * Phi)],
        "P",
    ))
    xp, yp = payload_position()
    parts.append(_function(
        "payload", "q, v, a, p",
        "Rope tension (N), payload x and y (m) from q, v and accelerations a.",
        [("S", rope_tension()), ("x", xp), ("y", yp)],
        "S, x, y",
    ))
    return "\n\n".join(parts)


def main() -> None:
    from pathlib import Path

    target = Path(__file__).with_name("generated.py")
    target.write_text(generate_python())
    print(f"wrote {target}")


# --------------------------------------------------------------------------
# C code generation: the same expressions as generated.py, for the compiled
# stepper (``cart_c/stepper.c`` includes ``cart_c/generated.c``)
# --------------------------------------------------------------------------

_C_HEADER = """/* GENERATED by ``python -m railcart.physics.derivation``; do not edit.
 *
 * C code printed from the sympy derivation (sympy cse + ccode): the same
 * expressions as generated.py. p is the parameter array in the order of
 * PARAM_NAMES: {names}.
 * q, v, a are the coordinates, velocities and accelerations (SI units).
 * Matrices are 6x6, row-major. sin and cos are rc_sin and rc_cos (rc_math.h: the same doubles
 * on every platform).
 */

#include <math.h>

#include "rc_math.h"

#ifndef RC_API
#define RC_API __attribute__((visibility("default")))
#endif
"""


def _c_printer():
    from sympy.printing.c import C99CodePrinter

    class _Printer(C99CodePrinter):
        """C99 printer writing small integer powers as products (no pow calls), sin and cos as
        rc_sin and rc_cos (rc_math.h)."""

        def _print_sin(self, expr):
            return f"rc_sin({self._print(expr.args[0])})"

        def _print_cos(self, expr):
            return f"rc_cos({self._print(expr.args[0])})"

        def _print_Pow(self, expr):
            b, e = expr.as_base_exp()
            if e.is_Integer and 1 < abs(int(e)) <= 4:
                base = self.parenthesize(b, 100)
                prod = "*".join([base] * abs(int(e)))
                return f"({prod})" if e > 0 else f"(1.0/({prod}))"
            return super()._print_Pow(expr)

    return _Printer()


def _c_function(name: str, args: str, doc: str, targets: list[tuple[str, sp.Expr]],
                ret: str | None = None) -> str:
    printer = _c_printer()
    exprs = [_plain(e) for _, e in targets]
    subexprs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"))
    used = set().union(*(sp.sympify(e).free_symbols for e in exprs))
    used_names = {s.name for s in used}
    rtype = "double" if ret else "void"
    lines = [f"/* {doc} */", f"RC_API {rtype} {name}({args})", "{"]
    for i, n in enumerate(PARAM_NAMES):
        if n in used_names:
            lines.append(f"    const double {n} = p[{i}];")
    for key in ("q", "v", "a"):
        if f"const double *{key}" in args:
            names = [f"{key}{i + 1}" for i in range(6) if f"{key}{i + 1}" in used_names]
            for n in names:
                lines.append(f"    const double {n} = {key}[{int(n[1:]) - 1}];")
            if not names:
                lines.append(f"    (void){key};")
    for arr in ("A", "Dq", "Dv"):
        if f"double *{arr}" in args:
            lines.append(f"    for (int i = 0; i < 36; i++) {arr}[i] = 0.0;")
    lines += _body_lines(subexprs, targets, reduced, ret, printer.doprint, "const double ", ";")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _c_mass_targets(form: MatrixForm):
    targets = []
    for i in range(6):
        for j in range(i, 6):
            e = form.A[i, j]
            if e != 0:
                targets.append((f"A[{6 * i + j}]", e))
                if j != i:
                    targets.append((f"A[{6 * j + i}]", e))
    return targets


def _c_jacobian_targets(form: MatrixForm):
    """d(f - A a)/dq and d(f - A a)/dv at fixed accelerations a (6x6 each)."""
    res = (accelerations_free(form) - form.A * ddq).applyfunc(_plain)
    qs = [sp.Symbol(f"q{i + 1}") for i in range(6)]
    vs = [sp.Symbol(f"v{i + 1}") for i in range(6)]
    targets = []
    for name, xs in (("Dq", qs), ("Dv", vs)):
        J = res.jacobian(xs)
        targets += [(f"{name}[{6 * i + j}]", J[i, j]) for i in range(6) for j in range(6)
                    if J[i, j] != 0]
    return targets


def generate_c() -> str:
    """Text of ``cart_c/generated.c``."""
    nl, sa = matrix_form(), small_angle_form()
    parts = [_C_HEADER.format(names=", ".join(PARAM_NAMES))]
    for tag, form in (("nonlinear", nl), ("small_angle", sa)):
        parts.append(_c_function(
            f"rc_mass_{tag}", "const double *q, const double *p, double *A",
            f"Write the {tag} mass matrix A(q) (6x6, row-major) into A.",
            _c_mass_targets(form),
        ))
        f = accelerations_free(form)
        parts.append(_c_function(
            f"rc_forces_{tag}",
            "const double *q, const double *v, double M1, double M2, const double *p, double *f",
            f"Write f = Q - B v - C q - N ({tag}, no friction) into f[6].",
            [(f"f[{i}]", f[i]) for i in range(6)],
        ))
        parts.append(_c_function(
            f"rc_model_{tag}",
            "const double *q, const double *v, double M1, double M2, const double *p, double *A, "
            "double *f",
            f"rc_mass_{tag} and rc_forces_{tag} in one pass (shared subexpressions).",
            _c_mass_targets(form) + [(f"f[{i}]", f[i]) for i in range(6)],
        ))
        parts.append(_c_function(
            f"rc_jacobian_{tag}",
            "const double *q, const double *v, const double *a, const double *p, double *Dq, "
            "double *Dv",
            f"Partial derivatives of f - A a ({tag}) with respect to q and v at fixed a "
            "(6x6, row-major).",
            _c_jacobian_targets(form),
        ))
    parts.append(_c_function(
        "rc_energies", "const double *q, const double *v, const double *p, double *E",
        "Kinetic, elastic and gravity potential energy (J) into E[3].",
        [("E[0]", T), ("E[1]", U_elastic), ("E[2]", U_gravity)],
    ))
    parts.append(_c_function(
        "rc_loss_power", "const double *v, const double *p",
        "Viscous loss power 2 Phi = v' B v (W).",
        [("const double P", 2 * Phi)], "P",
    ))
    parts.append(_c_function(
        "rc_loss_power_grad", "const double *v, const double *p, double *G",
        "Gradient of the loss power 2 Phi with respect to v into G[6] (W.s/rad, W.s/m).",
        [(f"G[{i}]", _plain(sp.diff(2 * Phi, dq[i]))) for i in range(6)],
    ))
    xp, yp = payload_position()
    parts.append(_c_function(
        "rc_payload", "const double *q, const double *v, const double *a, const double *p, double *S",
        "Rope tension (N), payload x and y (m) from q, v and accelerations a into S[3].",
        [("S[0]", rope_tension()), ("S[1]", xp), ("S[2]", yp)],
    ))
    return "\n\n".join(parts)


def c_source_path():
    """Where ``generate_c`` is written: ``cart_c/generated.c`` beside this file."""
    from pathlib import Path

    return Path(__file__).with_name("cart_c") / "generated.c"


def main_c() -> None:
    target = c_source_path()
    target.parent.mkdir(exist_ok=True)
    target.write_text(generate_c())
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
    main_c()
