"""Input shapers for the speed reference: ZV, ZVD and EI (Singer & Seering 1990, Singhose 1994).

A shaper is a train of impulses (amplitudes A_i summing to 1 at times t_i, s). Convolving a
command r(t) with it gives the shaped command sum_i A_i r(t - t_i). For a pendulum of natural
frequency omega (rad/s) and damping ratio zeta whose suspension point follows the command, the
residual swing after the command has settled is the unshaped residual times the shaper's
residual vibration ratio (``residual``), because the Fourier transform of the shaped
acceleration is the unshaped one times sum_i A_i exp(j omega_d t_i):

    V(omega, zeta) = exp(-zeta omega t_n) |sum_i A_i exp(zeta omega t_i) exp(j omega_d t_i)|

with omega_d = omega sqrt(1 - zeta^2) and t_n the last impulse. With K = exp(-zeta pi /
sqrt(1 - zeta^2)) and the damped period T_d = 2 pi / omega_d:

* ZV:  A = (1, K)/(1 + K) at (0, T_d/2): V = 0 at the design frequency; undamped,
  V(r) = |cos(pi r/2)| at the frequency ratio r = omega/omega_0.
* ZVD: A = (1, 2K, K^2)/(1 + K)^2 at (0, T_d/2, T_d): V and dV/domega zero at the design
  frequency; undamped, V(r) = cos^2(pi r/2).
* EI (undamped design, tolerance V_tol): A = ((1 + V_tol)/4, (1 - V_tol)/2, (1 + V_tol)/4) at
  (0, T/2, T): V = V_tol at the design frequency and zero at two frequencies either side,
  so V <= V_tol over a wider band than ZVD with the same duration T.

For the cart the design frequency is the pendulum's, sqrt(g/l) with the rope length l (m):
a stiff speed loop prescribes the cart's motion, and a pendulum on a prescribed support swings
at sqrt(g/l) whatever the payload mass.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: shaper names and their codes (the FMU's Integer parameter ``shaper``)
SHAPERS = {"none": 0, "zv": 1, "zvd": 2, "ei": 3}
#: the EI shaper's residual vibration at its design frequency (5 %, Singhose's usual choice)
EI_TOLERANCE = 0.05


class Shaper(NamedTuple):
    """Impulse train: amplitudes (1, sum 1) at times (s, first 0)."""

    A: tuple[float, ...]
    t: tuple[float, ...]

    @property
    def duration(self) -> float:
        """Time (s) from the first to the last impulse: the delay the shaper adds."""
        return self.t[-1]


def design(kind: str | int, omega: float, zeta: float = 0.0, tolerance: float = EI_TOLERANCE) -> Shaper:
    """The shaper ``kind`` ('none', 'zv', 'zvd', 'ei' or its code) for omega (rad/s), zeta (1)."""
    code = SHAPERS.get(kind, kind) if isinstance(kind, str) else kind
    if isinstance(code, bool) or code not in SHAPERS.values():
        raise ValueError(f"shaper = {kind!r}: allowed are {', '.join(SHAPERS)}")
    if code == 0:
        return Shaper((1.0,), (0.0,))
    if not (math.isfinite(omega) and omega > 0.0):
        raise ValueError(f"shaper design frequency omega = {omega!r} rad/s: must be finite and > 0")
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"shaper damping ratio zeta = {zeta!r}: must be in [0, 1)")
    root = math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / root)
    half = math.pi / (omega * root)  # T_d/2
    if code == 1:
        return Shaper((1.0 / (1.0 + K), K / (1.0 + K)), (0.0, half))
    if code == 2:
        s = (1.0 + K) ** 2
        return Shaper((1.0 / s, 2.0 * K / s, K * K / s), (0.0, half, 2.0 * half))
    if zeta != 0.0:
        raise ValueError(f"shaper = 'ei' is designed for an undamped pendulum: zeta = {zeta!r} must be 0")
    if not (0.0 < tolerance < 1.0):
        raise ValueError(f"EI tolerance = {tolerance!r}: must be in (0, 1)")
    V = tolerance
    return Shaper(((1.0 + V) / 4.0, (1.0 - V) / 2.0, (1.0 + V) / 4.0), (0.0, half, 2.0 * half))


def residual(shaper: Shaper, omega, zeta: float = 0.0):
    """Residual vibration ratio V (1) of ``shaper`` on a mode omega (rad/s, float or array), zeta (1)."""
    w = np.asarray(omega, dtype=float)
    wd = w * math.sqrt(1.0 - zeta * zeta)
    tn = shaper.t[-1]
    re = sum(a * np.exp(zeta * w * (ti - tn)) * np.cos(wd * ti) for a, ti in zip(shaper.A, shaper.t))
    im = sum(a * np.exp(zeta * w * (ti - tn)) * np.sin(wd * ti) for a, ti in zip(shaper.A, shaper.t))
    out = np.hypot(re, im)
    return float(out) if out.ndim == 0 else out


def apply(shaper: Shaper, command, t: float) -> float:
    """The shaped command at time t (s): sum_i A_i command(t - t_i)."""
    return sum(a * command(t - ti) for a, ti in zip(shaper.A, shaper.t))


def pendulum_omega(rope_length: float, g: float = 9.81) -> float:
    """Swing frequency sqrt(g/l) (rad/s) of a pendulum of length l (m) on a prescribed support."""
    return math.sqrt(g / rope_length)
