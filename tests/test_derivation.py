"""The derivation against the paper: every erratum claimed is checked here.

Independent truths: the payload velocity from sympy.physics.mechanics
kinematics (not Eq. 4), Lagrange's equations applied symbolically, and the
generated runtime code evaluated against the sympy expressions at random states.
"""

import random

import numpy as np
import pytest
import sympy as sp
from conftest import random_point

from railcart.physics import derivation as d
from railcart.physics import generated as gen
from railcart.physics import paper
from railcart.physics.symbols import F1, F4, F5, M1, M2, PARAM_NAMES, P, ddq, dq, q, t

q1, q2, q3, q4, q5, q6 = q
J1, J2, J3, J4, m1, m2, L, R, r = (P[n] for n in PARAM_NAMES[:9])
c1, c2, c3, b1, b2, b3, b6, g = (P[n] for n in PARAM_NAMES[9:])


def zero(expr) -> bool:
    return sp.simplify(sp.expand(expr)) == 0


@pytest.fixture(scope="module")
def mf():
    return d.matrix_form()


def test_kinetic_energy_from_kinematics_equals_corrected_eq4():
    N, pos, vel, acc = d.payload_kinematics()
    T_kin = (J1 * dq[0] ** 2 + J2 * dq[1] ** 2 + J3 * dq[2] ** 2 + J4 * dq[4] ** 2
             + m1 * dq[3] ** 2 + m2 * vel.dot(vel)) / 2
    assert zero(T_kin - d.T)
    assert not zero(T_kin - paper.T_printed)


def test_lagrange_equations_reproduce_matrix_form(mf):
    E = d.lagrange_equations()
    assert all(zero(e) for e in E - (mf.A * ddq + mf.B * dq + mf.C * q + mf.N - mf.Q))


def test_printed_A_and_C_are_right(mf):
    assert all(zero(e) for e in mf.A - paper.A_printed)
    assert all(zero(e) for e in mf.C - paper.C_printed)


def test_erratum_J4_on_q4_and_sign_of_vertical_velocity():
    H = sp.hessian(paper.T_printed, dq)
    assert J4 in H[3, 3].free_symbols  # printed: J4 on the cart travel
    assert not zero(H[4, 5])  # printed sign: a23 would not be 0
    Hc = sp.hessian(d.T, dq)
    assert zero(Hc[4, 5]) and J4 in Hc[4, 4].free_symbols and J4 not in Hc[3, 3].free_symbols
    assert zero(H[4, 5] + 2 * m2 * R * (L - R * q5) * sp.sin(q6) * sp.cos(q6))


def test_erratum_linear_phi_gives_no_damping():
    assert zero(sp.diff(paper.Phi_printed, dq[5], 2))  # printed b6 q6' has no b66
    assert sp.diff(d.Phi, dq[5], 2) == b6


def test_erratum_b44(mf):
    diff = mf.B - paper.B_printed
    nonzero = [(i, j) for i in range(6) for j in range(6) if not zero(diff[i, j])]
    assert nonzero == [(3, 3)]
    assert zero(mf.B[3, 3] - b3 / r**2)


def test_erratum_n4_sign(mf):
    diff = mf.N - paper.N_printed
    assert [i for i in range(6) if not zero(diff[i])] == [3]
    l = L - R * q5
    assert zero(mf.N[3] - (-m2 * dq[5] ** 2 * l * sp.sin(q6) - 2 * m2 * R * dq[5] * dq[4] * sp.cos(q6)))


def test_erratum_Q6_sign_and_friction_in_Q4(mf):
    W = sp.Symbol("W", real=True)
    Q = mf.Q.subs({F1: 0, F4: -W, F5: 0})  # sliding forward: Q4 = -W
    diff = Q - paper.Q_printed
    assert [i for i in range(6) if not zero(diff[i])] == [5]
    assert zero(Q[5] + paper.Q_printed[5])


def test_erratum_gravity_counted_twice_in_printed_U_and_Q():
    """Eq. (1) with the printed U and the printed Q5: the drum would need 2 m2 g R."""
    E5 = (sp.diff(sp.diff(d.T, dq[4]), t) - sp.diff(d.T, q5) + sp.diff(paper.U_printed, q5)
          - paper.Q_printed[4])
    at_rest = E5.subs({ddq[i]: 0 for i in range(6)}).subs({dq[i]: 0 for i in range(6)}).subs(q6, 0)
    assert zero(sp.solve(at_rest, M2)[0] - 2 * m2 * g * R)
    E5c = d.lagrange_equations()[4].subs(F5, 0)
    at_rest_c = E5c.subs({ddq[i]: 0 for i in range(6)}).subs({dq[i]: 0 for i in range(6)}).subs(q6, 0)
    assert zero(sp.solve(at_rest_c, M2)[0] - m2 * g * R)


def test_every_erratum_is_documented():
    wheres = " ".join(e.where for e in d.ERRATA)
    for key in ("Eq. (4)", "Eq. (6)", "Eq. (10)", "Eq. (11)", "Q6", "gravity", "Q4", "stopping"):
        assert key in wheres


def test_small_angle_form_has_no_trig_and_no_N():
    sa = d.small_angle_form()
    assert not sa.A.has(sp.sin) and not sa.A.has(sp.cos)
    assert sa.N == sp.zeros(6, 1)
    assert not sa.Q.has(sp.sin) and not sa.Q.has(sp.cos)


def test_rope_tension_balances_the_drum():
    """J4 q5'' = M2 - S R: the drum equation read as a free body."""
    E5 = d.lagrange_equations()[4].subs(F5, 0)
    S = d.rope_tension()
    assert zero(E5 - (J4 * ddq[4] - M2 + S * R))


def test_generated_file_is_up_to_date():
    from pathlib import Path

    assert Path(gen.__file__).read_text() == d.generate_python()


@pytest.mark.parametrize("points", [1, pytest.param(20, marks=pytest.mark.slow)])
@pytest.mark.parametrize("small_angle", [False, True])
def test_generated_code_equals_derivation_at_random_states(small_angle, points):
    form = d.small_angle_form() if small_angle else d.matrix_form()
    f = d.accelerations_free(form)
    mass = gen.mass_small_angle if small_angle else gen.mass_nonlinear
    forces = gen.forces_small_angle if small_angle else gen.forces_nonlinear
    rope_tension = d.rope_tension()
    rng = random.Random(1)
    for _ in range(points):  # 1 in the fast loop, 20 in the full suite (xreplace: subs is 10x slower)
        p, qv, vv, av, m1v, m2v = random_point(rng)
        subs = {P[n]: p[n] for n in PARAM_NAMES}
        subs.update({ddq[i]: av[i] for i in range(6)})
        subs.update({dq[i]: vv[i] for i in range(6)})
        subs.update({q[i]: qv[i] for i in range(6)})
        subs.update({M1: m1v, M2: m2v})
        ptuple = tuple(p[n] for n in PARAM_NAMES)
        A = np.zeros((6, 6))
        mass(qv, ptuple, A)
        fv = np.zeros(6)
        forces(qv, vv, m1v, m2v, ptuple, fv)
        A_ref = np.array(form.A.xreplace(subs).evalf(), float)
        f_ref = np.array(f.xreplace(subs).evalf(), float).ravel()
        np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fv, f_ref, rtol=1e-12, atol=1e-9)
        if not small_angle:
            T, U_el, U_gr = gen.energies(qv, vv, ptuple)
            assert T == pytest.approx(float(d.T.xreplace(subs)), rel=1e-12)
            assert U_el == pytest.approx(float(d.U_elastic.xreplace(subs)), rel=1e-12)
            assert U_gr == pytest.approx(float(d.U_gravity.xreplace(subs)), rel=1e-12)
            assert gen.loss_power(vv, ptuple) == pytest.approx(float((2 * d.Phi).xreplace(subs)), rel=1e-12)
            S, x, y = gen.payload(qv, vv, av, ptuple)
            assert S == pytest.approx(float(rope_tension.xreplace(subs)), rel=1e-12)
