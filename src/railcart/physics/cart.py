"""The cart model at run time: state derivatives with stick-slip friction.

State vector y (15 entries, SI units):
  0-2  twists th1 = q1 - q2, th2 = q2 - q3, th3 = q3 - q4/r (rad)
  3-5  q4 (m), q5 (rad), q6 (rad)
  6-11 velocities dq1 .. dq6 (rad/s, m/s)
  12   dissipated energy E_diss (J): viscous + friction
  13   work of M1 (J), 14 work of M2 (J)
Integrating twists rather than q1..q3 lets the error control act on what loads
the shafts; q1..q3 grow with travel, their difference stays small.

Friction elements, each a stick-slip pair with a limit force or moment:
  0 brake on q1 (limit M1st), 1 travel resistance on q4 (limit W),
  2 hoist brake on q5 (limit M2st).
Mode per element: +1 / -1 sliding in that direction (force -limit * mode),
0 stuck (velocity held at 0, force is the constraint force, |force| <= limit).
A stuck element never moves and a sliding one only opposes motion, so
friction never creates energy and never drives the cart backwards.

A sliding element whose limit is IMPULSE_RATIO (1e6) times the forces on its
coordinate (a brake of about 1e10 N.m and more with the default parameters), or
that would stop within the time resolution of the steppers
(``time_resolution``: 1e-14 max(1, |t|) s, their minimum step and event
tolerance), is stopped at once by a plastic impulse on its coordinate
(``impulse_stop``): the velocities follow from the mass matrix, the kinetic
energy lost goes to E_diss. The same impulse removes the velocity an element
has left at its located velocity-zero event when its deceleration is so
large that the event time's tolerance leaves more than V_REST.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from . import generated as gen
from .parameters import parameter_tuple

N_STATE = 15
I_V = 6  # first velocity index
I_EDISS, I_WM1, I_WM2 = 12, 13, 14
FRICTION_COORDS = (0, 3, 4)
FRICTION_NAMES = ("brake M1st on q1", "travel resistance W on q4", "hoist brake M2st on q5")
STUCK = 0
V_REST = 1e-9  # |velocity| below which an element counts as at rest (rad/s, m/s)
T_RESOLUTION = 1e-14  # time resolution of the steppers, relative to max(1, |t|) (1)
IMPULSE_RATIO = 1e6  # a limit this many times the other forces stops its element at once (1)


def time_resolution(t: float) -> float:
    """Shortest time the steppers resolve at time t (s): their minimum step, the event tolerance."""
    return T_RESOLUTION * max(1.0, abs(t))


class Inputs(NamedTuple):
    """Inputs held over a communication step (N·m, reduced as in the paper)."""

    M1: float = 0.0
    M2: float = 0.0
    M1st: float = 0.0
    M2st: float = 0.0


class ModelError(Exception):
    """The model cannot go on from this state (message names the cause)."""


class Cart:
    """Equations of the 6-DOF cart for one parameter set and model variant."""

    def __init__(self, values: dict[str, float], small_angle: bool = False):
        self.values = dict(values)
        self.p = parameter_tuple(values)
        self.small_angle = bool(small_angle)
        self.r = float(values["r"])
        self.L, self.R = float(values["L"]), float(values["R"])
        self.W = float(values["W"])
        self.l_min, self.l_max = float(values["l_min"]), float(values["l_max"])
        if self.small_angle:
            self._mass, self._forces = gen.mass_small_angle, gen.forces_small_angle
        else:
            self._mass, self._forces = gen.mass_nonlinear, gen.forces_nonlinear
        self._A = np.zeros((6, 6))
        self._f = np.zeros(6)
        #: per friction-mode pattern: free and stuck coordinates, and the free block's np.ix_
        self._index_cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray, tuple]] = {}

    # ---- coordinates --------------------------------------------------------
    def q_of(self, y) -> np.ndarray:
        """Generalized coordinates q1..q6 from the state."""
        th1, th2, th3, q4, q5, q6 = y[:6]
        q3 = th3 + q4 / self.r
        q2 = th2 + q3
        return np.array([th1 + q2, q2, q3, q4, q5, q6])

    def state_of(self, q, dq) -> np.ndarray:
        """State vector with zero energy accumulators."""
        q = np.asarray(q, float)
        y = np.zeros(N_STATE)
        y[0], y[1], y[2] = q[0] - q[1], q[1] - q[2], q[2] - q[3] / self.r
        y[3:6] = q[3:6]
        y[I_V:I_V + 6] = dq
        return y

    def limits(self, u: Inputs) -> tuple[float, float, float]:
        return (u.M1st, self.W, u.M2st)

    # ---- dynamics -----------------------------------------------------------
    def _indices(self, modes) -> tuple[np.ndarray, np.ndarray, tuple]:
        key = (modes[0] == STUCK, modes[1] == STUCK, modes[2] == STUCK)
        found = self._index_cache.get(key)
        if found is None:
            stuck = [FRICTION_COORDS[k] for k in range(3) if key[k]]
            free = np.array([i for i in range(6) if i not in stuck])
            found = self._index_cache[key] = (free, np.array(stuck, dtype=int), np.ix_(free, free))
        return found

    def dynamics(self, y, u: Inputs, modes) -> tuple[np.ndarray, list[float]]:
        """Accelerations q'' and the friction forces of the three elements."""
        q = self.q_of(y)
        v = y[I_V:I_V + 6]
        A, f = self._A, self._f
        self._mass(q, self.p, A)
        self._forces(q, v, u.M1, u.M2, self.p, f)
        lim = self.limits(u)
        F = [0.0, 0.0, 0.0]
        for k in range(3):
            if modes[k] != STUCK:
                F[k] = -lim[k] * modes[k]
                f[FRICTION_COORDS[k]] += F[k]
        free, stuck, block = self._indices(modes)
        a = np.zeros(6)
        if len(stuck) == 0:
            a[:] = np.linalg.solve(A, f)
        else:
            a[free] = np.linalg.solve(A[block], f[free])
            lam = A[stuck] @ a - f[stuck]
            j = 0
            for k in range(3):
                if modes[k] == STUCK:
                    F[k] = float(lam[j])
                    j += 1
        return a, F

    def rhs(self, y, u: Inputs, modes) -> np.ndarray:
        """dy/dt for fixed friction modes and inputs."""
        a, F = self.dynamics(y, u, modes)
        v = y[I_V:I_V + 6]
        dy = np.empty(N_STATE)
        dy[0] = v[0] - v[1]
        dy[1] = v[1] - v[2]
        dy[2] = v[2] - v[3] / self.r
        dy[3:6] = v[3:6]
        dy[I_V:I_V + 6] = a
        friction_power = F[0] * v[0] + F[1] * v[3] + F[2] * v[4]
        dy[I_EDISS] = gen.loss_power(v, self.p) - friction_power
        dy[I_WM1] = u.M1 * v[0]
        dy[I_WM2] = u.M2 * v[4]
        return dy

    # ---- events -------------------------------------------------------------
    def rope_length(self, y) -> float:
        return self.L - self.R * y[4]

    def events(self, y, u: Inputs, modes) -> np.ndarray:
        """Event functions; each is positive while the current mode holds.

        0-2: friction elements (sliding: mode * velocity; stuck: limit - |force|;
        +1 when the element has no limit), 3: l - l_min, 4: l_max - l,
        5: rope tension S (N).
        """
        a, F = self.dynamics(y, u, modes)
        lim = self.limits(u)
        g = np.empty(6)
        v = y[I_V:I_V + 6]
        for k in range(3):
            if lim[k] <= 0.0:
                g[k] = 1.0
            elif modes[k] == STUCK:
                g[k] = lim[k] - abs(F[k])
            else:
                g[k] = modes[k] * v[FRICTION_COORDS[k]]
        l = self.rope_length(y)
        g[3] = l - self.l_min
        g[4] = self.l_max - l
        g[5] = gen.payload(self.q_of(y), v, a, self.p)[0]
        return g

    def event_message(self, k: int, t: float, y) -> str:
        if k == 3:
            return f"rope length reached l_min = {self.l_min:g} m at t = {t:.6g} s: drum fully wound"
        if k == 4:
            return f"rope length reached l_max = {self.l_max:g} m at t = {t:.6g} s: rope run out"
        if k == 5:
            return (f"rope tension fell to zero at t = {t:.6g} s (swing angle "
                    f"{math.degrees(y[5]):.1f} deg): the rope goes slack, outside the model")
        return f"friction event of {FRICTION_NAMES[k]} at t = {t:.6g} s"

    # ---- stick-slip transitions --------------------------------------------
    def resolve_modes(self, y, u: Inputs, modes, must_slip=None) -> tuple[list[int], np.ndarray]:
        """Consistent friction modes for state y; returns them and y projected.

        Elements at rest (|v| <= V_REST) may stick or start sliding; sticking
        is preferred when its force is within the limit. ``must_slip`` maps
        elements whose stuck force just exceeded the limit to the direction
        they break away in.
        """
        must_slip = must_slip or {}
        lim = self.limits(u)
        v = y[I_V:I_V + 6]
        base = list(modes)
        candidates = []
        for k in range(3):
            vk = v[FRICTION_COORDS[k]]
            if lim[k] <= 0.0:
                base[k] = 1 if vk >= 0 else -1  # no friction: never stuck
            elif k in must_slip:
                base[k] = must_slip[k]
            elif abs(vk) > V_REST:
                base[k] = 1 if vk > 0 else -1
            else:
                candidates.append(k)
        if not candidates and not must_slip:
            return base, y
        y = y.copy()
        for k in list(candidates) + list(must_slip):
            y[I_V + FRICTION_COORDS[k]] = 0.0
        if not candidates:
            return base, y
        for combo in itertools.product(*[(STUCK, 1, -1)] * len(candidates)):
            trial = list(base)
            for k, m in zip(candidates, combo):
                trial[k] = m
            a, F = self.dynamics(y, u, trial)
            ok = True
            for k, m in zip(candidates, combo):
                if m == STUCK:
                    ok = abs(F[k]) <= lim[k] * (1 + 1e-12)
                else:
                    ok = a[FRICTION_COORDS[k]] * m > 0
                if not ok:
                    break
            if ok:
                return trial, y
        # borderline (force equal to the limit within rounding): decide each
        # element by its stuck force alone
        trial = list(base)
        for k in candidates:
            trial[k] = STUCK
        a, F = self.dynamics(y, u, trial)
        for k in candidates:
            if abs(F[k]) > lim[k]:
                trial[k] = -1 if F[k] > 0 else 1
        return trial, y

    def breakaway_direction(self, y, u: Inputs, modes, k: int) -> int:
        """Direction element k moves in when its stuck force exceeds the limit."""
        a, F = self.dynamics(y, u, modes)
        return -1 if F[k] > 0 else 1

    # ---- stops at once -------------------------------------------------------
    def fast_stop_element(self, y, u: Inputs, modes, t: float) -> int | None:
        """The first sliding friction element (order 0, 1, 2) to stop at once, or None.

        An element stops at once (``impulse_stop``) when its limit is at least
        IMPULSE_RATIO times the other generalized forces on its coordinate and the
        model's torque scale max(W r, m2 g R, 1 N.m) (per r for the cart): it stops
        within (kinetic energy) / limit, and the impulse is exact to 1 / IMPULSE_RATIO
        of that energy; or when its deceleration D = -sign(v) a would stop it within
        time_resolution(t), which no stepper resolves.
        """
        lim = self.limits(u)
        v = y[I_V:I_V + 6]
        sliding = [k for k in range(3) if modes[k] != STUCK and lim[k] > 0.0
                   and abs(v[FRICTION_COORDS[k]]) > V_REST]
        if not sliding:
            return None
        a, F = self.dynamics(y, u, modes)
        f = self._f
        torque = max(self.W * self.r, self.values["m2"] * self.values["g"] * self.R, 1.0)
        for k in sliding:
            c = FRICTION_COORDS[k]
            scale = torque / self.r if k == 1 else torque
            if lim[k] / IMPULSE_RATIO >= max(scale, abs(f[c] - F[k])):
                return k
        tau = time_resolution(t)
        for k in sliding:
            c = FRICTION_COORDS[k]
            D = -a[c] if v[c] > 0 else a[c]
            if D > 0.0 and abs(v[c]) <= tau * D:
                return k
        return None

    def _unit_response(self, y, modes, k) -> tuple[np.ndarray, float]:
        """x = A_ff^-1 e_c (0 on the coordinates of stuck elements other than k), w = x_c."""
        A = np.zeros((6, 6))
        self._mass(self.q_of(y), self.p, A)
        c = FRICTION_COORDS[k]
        free = [i for i in range(6)
                if not any(modes[j] == STUCK and FRICTION_COORDS[j] == i for j in range(3) if j != k)]
        e = np.zeros(len(free))
        e[free.index(c)] = 1.0
        x = np.zeros(6)
        x[free] = np.linalg.solve(A[np.ix_(free, free)], e)
        return x, float(x[c])

    def impulse_stop(self, y, u: Inputs, modes, k: int) -> tuple[np.ndarray, float]:
        """y after a plastic impulse on element k's coordinate c that brings its velocity to 0.

        Elements held through the impulse: those stuck with a limit at least element k's
        (a smaller, finite friction force passes no impulse in no time). The free
        velocities change by -v_c A_ff^-1 e_c / w, w = (A_ff^-1)_cc; the kinetic energy
        lost, v_c^2 / (2 w), is added to E_diss and returned (J).
        """
        lim = self.limits(u)
        held = [STUCK if (j != k and modes[j] == STUCK and lim[j] >= lim[k]) else 1 for j in range(3)]
        x, w = self._unit_response(y, held, k)
        if not (w > 0.0 and math.isfinite(w)):
            raise ModelError(f"mass matrix not positive definite for the stop of {FRICTION_NAMES[k]}")
        y = y.copy()
        c = FRICTION_COORDS[k]
        vc = float(y[I_V + c])
        y[I_V:I_V + 6] -= vc / w * x
        y[I_V + c] = 0.0
        dE = 0.5 * vc * vc / w
        y[I_EDISS] += dE
        return y, dE

    # ---- outputs ------------------------------------------------------------
    def energy(self, y) -> tuple[float, float, float]:
        """Kinetic, elastic and gravity potential energy (J)."""
        return gen.energies(self.q_of(y), y[I_V:I_V + 6], self.p)

    def outputs(self, y, u: Inputs, modes, E0: float = 0.0) -> dict[str, float]:
        """Everything an engineer reads off the model, by name (see OUTPUTS).

        E0 is the total energy T + U at the start, for the energy residual.
        """
        v = self.values
        q = self.q_of(y)
        dq = y[I_V:I_V + 6]
        a, F = self.dynamics(y, u, modes)
        S, xp, yp = gen.payload(q, dq, a, self.p)
        T, U_el, U_gr = gen.energies(q, dq, self.p)
        M_c = v["c1"] * y[0] + v["b1"] * (dq[0] - dq[1])
        M_s2 = v["c2"] * y[1] + v["b2"] * (dq[1] - dq[2])
        M_s3 = v["c3"] * y[2] + v["b3"] * (dq[2] - dq[3] / self.r)
        W_in = y[I_WM1] + y[I_WM2]
        out = {f"q[{i + 1}]": q[i] for i in range(6)}
        out.update({f"dq[{i + 1}]": dq[i] for i in range(6)})
        out.update({
            "M_coupling": M_c,
            "M_shaft2": M_s2,
            "M_shaft3": M_s3,
            "F_traction": M_s3 / self.r,
            "M_brake": F[0],
            "F_resistance": F[1],
            "M_hoist_brake": F[2],
            "v_cart": dq[3],
            "a_cart": a[3],
            "swing_deg": math.degrees(q[5]),
            "rope_length": self.rope_length(y),
            "v_hoist": self.R * dq[4],
            "x_payload": xp,
            "y_payload": yp,
            "rope_tension": S,
            "n_motor": dq[0] * v["i1"] * v["i2"] * 30.0 / math.pi,
            "E_kin": T,
            "E_pot": U_el + U_gr,
            "E_diss": y[I_EDISS],
            "W_in": W_in,
            "E_residual": T + U_el + U_gr + y[I_EDISS] - W_in - E0,
            "brake_holding": float(modes[0] == STUCK and self.limits(u)[0] > 0),
            "cart_standstill": float(modes[1] == STUCK and self.W > 0),
            "hoist_brake_holding": float(modes[2] == STUCK and self.limits(u)[2] > 0),
        })
        return out


#: derived outputs: name, unit, description (q[i], dq[i] come first)
OUTPUTS = (
    ("M_coupling", "N.m", "torque in the elastic coupling c1 (q1 - q2) + b1 (dq1 - dq2)"),
    ("M_shaft2", "N.m", "torque in shaft L1: c2 (q2 - q3) + b2 (dq2 - dq3)"),
    ("M_shaft3", "N.m", "torque in the slow-speed shaft: c3 (q3 - q4/r) + b3 (dq3 - dq4/r)"),
    ("F_traction", "N", "wheel-rail traction force M_shaft3 / r"),
    ("M_brake", "N.m", "brake moment acting on q1 (|M_brake| <= M1st)"),
    ("F_resistance", "N", "travel resistance acting on the cart (|F_resistance| <= W)"),
    ("M_hoist_brake", "N.m", "hoist brake moment acting on q5 (|M_hoist_brake| <= M2st)"),
    ("v_cart", "m/s", "cart velocity dq4"),
    ("a_cart", "m/s2", "cart acceleration ddq4"),
    ("swing_deg", "deg", "payload swing angle q6 in degrees"),
    ("rope_length", "m", "rope length l = L - R q5"),
    ("v_hoist", "m/s", "hoisting speed R dq5 (> 0 lifting)"),
    ("x_payload", "m", "payload position along the track, q4 + l sin q6"),
    ("y_payload", "m", "payload height relative to the rope suspension point, -l cos q6"),
    ("rope_tension", "N", "rope force S"),
    ("n_motor", "rpm", "travel motor speed dq1 i1 i2"),
    ("E_kin", "J", "kinetic energy T"),
    ("E_pot", "J", "potential energy U (elastic + gravity)"),
    ("E_diss", "J", "energy dissipated by dampers, brakes and travel resistance since start"),
    ("W_in", "J", "work done by M1 and M2 since start"),
    ("E_residual", "J", "energy balance error T + U + E_diss - W_in - (T + U at start)"),
    ("brake_holding", "1", "1 while the brake holds q1 at rest"),
    ("cart_standstill", "1", "1 while the travel resistance holds the cart at rest"),
    ("hoist_brake_holding", "1", "1 while the hoist brake holds the drum"),
)
