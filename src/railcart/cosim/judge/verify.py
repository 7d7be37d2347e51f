"""The paper's verification: the 6-DOF model against the classical linearised 2-DOF model (Eq. 13).

Eq. 13, cart x with a pendulum phi of constant length L, driving force F, resistance W:
    (m1 + m2) x'' + m2 L phi'' = F - W,    x'' + L phi'' = -g phi
From rest, with w^2 = (m1 + m2) g / (m1 L) and a = (F - W)/(m1 + m2):
    v(t)   = a (t + m2/(m1 w) sin w t)
    phi(t) = -a/g (1 - cos w t)
The 6-DOF model runs through RailCart.fmu with a constant torque M1 = F r (no
motor: Eq. 13 has a constant force), the drum held by the hoist brake (constant
rope length), no swing damping (b6 = 0, Eq. 13 has none), and either negligible
inertias J1..J4 = 1e-3 kg.m2 (the paper's check) or the real ones (what they change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from railcart.cosim.engine.master import run
from railcart.cosim.results.report import swing_period
from railcart.cosim.results.result import Result
from railcart.cosim.scenarios.scenario import Action, DriveSetting, Entry, Scenario
from railcart.physics.parameters import DEFAULTS

NEGLIGIBLE = {"J1": 1e-3, "J2": 1e-3, "J3": 1e-3, "J4": 1e-3}
HOLD = 1e6  # N.m, hoist brake: holds the drum against any rope force of the model
F_DEFAULT = 5000.0  # N: 1.6 W, accelerates the loaded cart at 0.12 m/s2


def classical_2dof(t, F: float, W: float, m1: float, m2: float, L: float, g: float) -> dict[str, np.ndarray]:
    """Closed-form solution of Eq. 13 from rest: x (m), v (m/s), phi (rad), and w (rad/s)."""
    t = np.asarray(t, float)
    w = math.sqrt((m1 + m2) * g / (m1 * L))
    a = (F - W) / (m1 + m2)
    v = a * (t + m2 / (m1 * w) * np.sin(w * t))
    x = a * (t**2 / 2 + m2 / (m1 * w**2) * (1 - np.cos(w * t)))
    phi = -a / g * (1 - np.cos(w * t))
    return {"x": x, "v": v, "phi": phi, "w": w}


def scenario(F: float = F_DEFAULT, negligible: bool = True, stop_time: float = 20.0, step: float = 0.01,
             values: dict | None = None) -> Scenario:
    """The verification run as a scenario: constant M1 = F r, drum held, b6 = 0."""
    cart = {"b6": 0.0, **(values or {})}
    if negligible:
        cart.update(NEGLIGIBLE)
    r = {**DEFAULTS, **cart}["r"]
    name = "verify_" + ("negligible_inertias" if negligible else "real_inertias")
    return Scenario(name=name, stop_time=stop_time, step=step, cart=cart,
                    travel=DriveSetting("travel", torque=F * r),
                    schedule=(Entry("start", Action(travel=1, hoist_brake=HOLD), at=0.0),),
                    description=f"constant driving force F = {F:g} N (M1 = F r), drum held, b6 = 0")


@dataclass
class Agreement:
    """6-DOF run against Eq. 13: errors relative to the 2-DOF peak values, and swing periods."""

    v_error: float  # max |v - v_2dof| / max v_2dof
    phi_error: float  # max |phi - phi_2dof| / max |phi_2dof|
    period: float  # s, measured swing period of the 6-DOF run
    period_2dof: float  # s, 2 pi / w
    v_end: float  # m/s at the end
    v_end_2dof: float
    phi_max: float  # deg
    phi_max_2dof: float  # deg

    def line(self) -> str:
        return (f"velocity differs from Eq. 13 by at most {self.v_error:.2%} of its peak, swing angle by "
                f"{self.phi_error:.2%}; "
                f"period {self.period:.3f} s (Eq. 13: {self.period_2dof:.3f} s), "
                f"swing max {self.phi_max:.3f} deg (Eq. 13: {self.phi_max_2dof:.3f}), "
                f"v at the end {self.v_end:.4f} m/s (Eq. 13: {self.v_end_2dof:.4f})")


@dataclass
class Verification:
    F: float
    closed: dict[str, np.ndarray]  # Eq. 13 on the time grid of the runs
    runs: dict[str, Result] = field(default_factory=dict)  # "negligible", "real"
    agreement: dict[str, Agreement] = field(default_factory=dict)

    def lines(self) -> list[str]:
        out = [f"driving force F = {self.F:g} N (M1 = F r), drum held by the hoist brake, b6 = 0"]
        for key, label in (("negligible", "negligible inertias J1..J4 = 1e-3 kg.m2"),
                           ("real", "real inertias (defaults)")):
            if key in self.agreement:
                out.append(f"6-DOF, {label}: {self.agreement[key].line()}")
            elif key in self.runs:
                out.append(f"6-DOF, {label}: {self.runs[key].describe()}")
        return out


def agreement(res: Result, closed: dict[str, np.ndarray]) -> Agreement:
    v, phi = res["v_cart"], np.radians(res["swing_deg"])
    n = len(v)
    cv, cphi = closed["v"][:n], closed["phi"][:n]
    return Agreement(
        float(np.max(np.abs(v - cv)) / np.max(np.abs(cv))),
        float(np.max(np.abs(phi - cphi)) / np.max(np.abs(cphi))),
        swing_period(res.time, res["swing_deg"]), 2 * math.pi / closed["w"],
        float(v[-1]), float(cv[-1]), float(np.degrees(np.max(np.abs(phi)))),
        float(np.degrees(np.max(np.abs(cphi)))))


def verify(F: float = F_DEFAULT, stop_time: float = 20.0, step: float = 0.01, fmu_dir=None,
           progress=None, real: bool = True) -> Verification:
    """Both runs through RailCart.fmu and their agreement with Eq. 13."""
    d = DEFAULTS
    grid = np.arange(int(round(stop_time / step)) + 1) * step
    closed = classical_2dof(grid, F, d["W"], d["m1"], d["m2"], d["L"], d["g"])
    ver = Verification(F, closed)
    for key, negligible in (("negligible", True), ("real", False)):
        if key == "real" and not real:
            continue
        res = run(scenario(F, negligible, stop_time, step), fmu_dir=fmu_dir, progress=progress)
        ver.runs[key] = res
        if res.ok:
            ver.agreement[key] = agreement(res, closed)
    return ver
