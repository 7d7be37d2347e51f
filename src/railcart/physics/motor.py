"""Static mechanical characteristic of a drive motor, reduced to the driven shaft.

Motor side (forward field): n motor speed (rpm), M motor torque (N·m).

* linear:  M = M_start (1 - n/n_0)
* Kloss:   M = 2 M_k s s_k / (s^2 + s_k^2),  s = (n_s - n)/n_s
  (= 2 M_k / (s/s_k + s_k/s), written without the pole at s = 0); M_k, s_k
  given, or from the nameplate: M_n = P_n/omega_n, s_n = (n_s - n_n)/n_s,
  M_k = lambda_k M_n, s_k = s_n (lambda_k + sqrt(lambda_k^2 - 1))
* table:   (n_j, M_j) linearly interpolated; outside the table the end segment
  is continued linearly and |M| limited to the largest |M_j| of the table.

Direction d (contactor state): +1 forward; -1 reverse, the characteristic
mirrored, M_d(n) = -M(-n); 0 off, M = 0.

Reduction to the driven shaft (w, rad/s): n = i w 30/pi and
  M_shaft = i eta M   when M n >= 0 (the motor drives the load, or standstill),
  M_shaft = i M / eta when M n < 0  (the load drives the motor: generator braking,
                                       plugging).
All functions take floats or numpy arrays.

control = 1 (CONVERTER) replaces the contactor by a frequency converter with speed control: a
stateful drive (ramp generator, input shaper, PI speed controller with the torque limit M_max);
its equations are in fmu_src/MotorCharacteristic/readme.md, its program in motor_c/vfd.c and its
Python interpretation in ``railcart.physics.vfd``. The parameters are here with the others.
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .parameters import Parameter

RPM = math.pi / 30.0  # rad/s per rpm

LINEAR, KLOSS, KLOSS_NAMEPLATE, TABLE = 1, 2, 3, 4
CHARACTERISTICS = {
    LINEAR: "linear characteristic M_start (1 - n/n_0)",
    KLOSS: "Kloss's formula from breakdown torque M_k, breakdown slip s_k, synchronous speed n_s",
    KLOSS_NAMEPLATE: "Kloss's formula from nameplate data P_n, n_n, n_s, lambda_k",
    TABLE: "tabulated torque-speed curve (table), linearly interpolated",
}
DIRECTIONS = (-1, 0, 1)
#: rpm at the motor over which the gear efficiency goes from eta (driving) to 1/eta (driven)
#: when the shaft back-drives the motor: a static gear model with losses jumps by 1/eta^2 at
#: zero speed, and a rotor whose load torque lies inside that jump sticks there in a sliding
#: mode that a co-simulation can only chatter around and an implicit integrator cannot pass
N_SMOOTH = 10.0
#: largest |speed| (rpm) and |torque| (N·m) of a table node (torques stay finite through the gear)
TABLE_MAX_SPEED, TABLE_MAX_TORQUE = 1e6, 1e9
#: largest |w| (rad/s) of the driven shaft: the declared range of the MotorCharacteristic FMU's
#: input w. Ten times the fastest synchronous shaft speed the parameter ranges admit (n_s = 1e5 rpm
#: through the step-up gear i = 0.01: 1.05e6 rad/s), so that every admissible drive is evaluated from
#: plugging to generator braking far above synchronous speed; far beyond any real drive (1e7 rad/s is
#: 7e9 rpm at the motor of the cart's i = 75). Inside it every output of every admissible drive stays
#: below 1e34 (the linear characteristic grows with the speed: |P| <= 9.6e33 W at M_start = 1e9 N.m,
#: n_0 = 1 rpm, i = 1e4, eta = 0.01); at w = 1e308 the speed i w/RPM overflowed to inf and the
#: outputs became NaN (issue 20, item 6)
W_MAX = 1e7


# ---- the characteristics (motor side, forward field) -----------------------------
class Nameplate(NamedTuple):
    """Kloss data following from the nameplate."""

    M_n: float  # rated torque (N·m)
    s_n: float  # rated slip (1)
    M_k: float  # breakdown torque (N·m)
    s_k: float  # breakdown slip (1)


def nameplate(P_n: float, n_n: float, n_s: float, lambda_k: float) -> Nameplate:
    """Rated and breakdown point from P_n (W), n_n, n_s (rpm), lambda_k = M_k/M_n."""
    M_n = P_n / (n_n * RPM)
    s_n = (n_s - n_n) / n_s
    return Nameplate(M_n, s_n, lambda_k * M_n, s_n * (lambda_k + math.sqrt(lambda_k**2 - 1.0)))


@dataclass(frozen=True)
class Linear:
    """M = M_start (1 - n/n_0): M_start (N·m) at standstill, no-load speed n_0 (rpm)."""

    M_start: float
    n_0: float

    @property
    def n_ref(self) -> float:
        """Speed the slip output refers to (rpm)."""
        return self.n_0

    def torque(self, n):
        return self.M_start * (1.0 - np.asarray(n, float) / self.n_0)

    def torque_scalar(self, n: float) -> float:
        """torque() for one float speed, in plain floats (the FMU's hot path)."""
        return self.M_start * (1.0 - n / self.n_0)


@dataclass(frozen=True)
class Kloss:
    """Kloss's formula: breakdown torque M_k (N·m) at slip s_k (1), synchronous speed n_s (rpm)."""

    M_k: float
    s_k: float
    n_s: float

    @classmethod
    def from_nameplate(cls, P_n: float, n_n: float, n_s: float, lambda_k: float) -> Kloss:
        npl = nameplate(P_n, n_n, n_s, lambda_k)
        return cls(npl.M_k, npl.s_k, n_s)

    @property
    def n_ref(self) -> float:
        return self.n_s

    @property
    def n_k(self) -> float:
        """Breakdown speed (rpm)."""
        return self.n_s * (1.0 - self.s_k)

    def slip(self, n):
        return (self.n_s - np.asarray(n, float)) / self.n_s

    def torque(self, n):
        s = self.slip(n)
        return 2.0 * self.M_k * s * self.s_k / (s * s + self.s_k * self.s_k)

    def torque_scalar(self, n: float) -> float:
        s = (self.n_s - n) / self.n_s
        return 2.0 * self.M_k * s * self.s_k / (s * s + self.s_k * self.s_k)


@dataclass(frozen=True)
class Table:
    """Tabulated curve: speeds n (rpm, strictly increasing), torques M (N·m).

    Outside [n[0], n[-1]] the first / last segment is continued linearly, with
    |M| limited to max |M_j|: beyond synchronous speed this gives a generator
    branch roughly mirroring the motor branch; below the first node (plugging)
    the torque stays bounded. n_ref (rpm) is the speed the slip output refers to.
    """

    n: tuple[float, ...]
    M: tuple[float, ...]
    n_ref: float = 1500.0
    _arrays: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        problem = table_problem(self.n, self.M)
        if problem:
            raise ValueError(problem)
        n, M = np.array(self.n, float), np.array(self.M, float)
        slope_lo = float((M[1] - M[0]) / (n[1] - n[0]))
        slope_hi = float((M[-1] - M[-2]) / (n[-1] - n[-2]))
        object.__setattr__(self, "_arrays", (n, M, slope_lo, slope_hi, float(np.max(np.abs(M)))))

    @classmethod
    def parse(cls, text: str, n_ref: float = 1500.0) -> Table:
        """From "n:M, n:M, ..." (rpm:N·m; pairs separated by commas, semicolons or newlines)."""
        n, M = parse_table(text)
        return cls(tuple(n), tuple(M), n_ref)

    def torque(self, n):
        nodes, M, slope_lo, slope_hi, M_max = self._arrays
        x = np.asarray(n, float)
        out = np.interp(x, nodes, M)
        out = np.where(x < nodes[0], M[0] + slope_lo * (x - nodes[0]), out)
        out = np.where(x > nodes[-1], M[-1] + slope_hi * (x - nodes[-1]), out)
        return np.clip(out, -M_max, M_max)

    def torque_scalar(self, n: float) -> float:
        _, _, slope_lo, slope_hi, M_max = self._arrays
        xs, Ms = self.n, self.M
        if n < xs[0]:
            out = Ms[0] + slope_lo * (n - xs[0])
        elif n >= xs[-1]:
            out = Ms[-1] + slope_hi * (n - xs[-1])
        else:  # as numpy.interp: slope of the segment times the distance from its start
            j = bisect.bisect_right(xs, n) - 1
            out = (Ms[j + 1] - Ms[j]) / (xs[j + 1] - xs[j]) * (n - xs[j]) + Ms[j]
        return min(max(out, -M_max), M_max)


_PAIR = re.compile(r"^\s*([^:\s]+)\s*:\s*([^:\s]+)\s*$")


def parse_table(text: str) -> tuple[list[float], list[float]]:
    """Speeds (rpm) and torques (N·m) of "n:M, n:M, ..."; ValueError names the bad entry."""
    pairs = [p for p in re.split(r"[,;\n]", str(text)) if p.strip()]
    n, M = [], []
    for k, pair in enumerate(pairs, start=1):
        m = _PAIR.match(pair)
        try:
            if not m:
                raise ValueError
            n.append(float(m.group(1)))
            M.append(float(m.group(2)))
        except ValueError:
            raise ValueError(f"entry {k} {pair.strip()!r} is not 'speed_rpm:torque_Nm'") from None
    problem = table_problem(n, M)
    if problem:
        raise ValueError(problem)
    return n, M


def table_problem(n, M) -> str | None:
    """Why (n, M) is not a usable table, or None."""
    if len(n) != len(M):
        return f"{len(n)} speeds but {len(M)} torques"
    if len(n) < 2:
        return f"{len(n)} node(s): at least 2 speed:torque pairs are needed"
    for k, (a, b) in enumerate(zip(n, M), start=1):
        if not (math.isfinite(a) and math.isfinite(b)):
            return f"node {k} ({a!r} rpm, {b!r} N.m) is not finite"
        if not (abs(a) <= TABLE_MAX_SPEED and abs(b) <= TABLE_MAX_TORQUE):
            return (f"node {k} ({a!r} rpm, {b!r} N.m) is outside |n| <= {TABLE_MAX_SPEED:g} rpm, "
                    f"|M| <= {TABLE_MAX_TORQUE:g} N.m")
    for k in range(1, len(n)):
        if not n[k] > n[k - 1]:
            return (f"speeds must increase strictly: node {k + 1} ({n[k]!r} rpm) "
                    f"follows {n[k - 1]!r} rpm")
    return None


# ---- direction and reduction to the driven shaft ---------------------------------------
class DriveOutput(NamedTuple):
    """Outputs of the drive at one shaft speed."""

    M: float  # torque at the driven shaft (N·m)
    M_motor: float  # motor torque (N·m)
    n_motor: float  # motor speed (rpm)
    slip: float  # 1 - d n/n_ref (forward field when off) (1)
    P: float  # power delivered to the driven shaft, M w (W)


def gear_reduce(i: float, eta: float, M_motor: float, n: float) -> float:
    """Drive.reduce of one float: the shaft torque (N·m) of M_motor (N·m) at motor speed n (rpm)
    through the gear i, eta (in C: motor_c/gear.h)."""
    x = n if M_motor > 0.0 else (-n if M_motor < 0.0 else 0.0)  # rpm, >= 0: the motor drives
    if x >= 0.0:
        return i * eta * M_motor
    if x <= -N_SMOOTH:
        return i * M_motor / eta
    share = 1.0 + x / N_SMOOTH
    return i * M_motor * (share * eta + (1.0 - share) / eta)


@dataclass(frozen=True)
class Drive:
    """A characteristic behind a gear of ratio i (motor/shaft speed) and efficiency eta."""

    characteristic: Linear | Kloss | Table
    i: float
    eta: float

    def motor_torque(self, n, direction: int):
        """M at motor speed n (rpm) for direction +1, -1 (mirrored) or 0 (off)."""
        d = int(direction)
        if d == 0:
            return np.zeros_like(np.asarray(n, float))
        if d not in DIRECTIONS:
            raise ValueError(f"direction = {direction!r} must be -1, 0 or +1")
        return d * self.characteristic.torque(d * np.asarray(n, float))

    def reduce(self, M_motor, n):
        """Torque at the driven shaft (N·m) of motor torque M_motor at motor speed n (rpm):
        i eta M_motor while the motor drives, i M_motor / eta while the shaft drives it, and
        in between over the first N_SMOOTH rpm of back-driving (see the readme)."""
        M_motor = np.asarray(M_motor, float)
        x = np.sign(M_motor) * np.asarray(n, float)  # rpm, >= 0: the motor drives
        share = np.clip(1.0 + x / N_SMOOTH, 0.0, 1.0)  # 1: driving, 0: driven
        blend = self.i * M_motor * (share * self.eta + (1.0 - share) / self.eta)
        return np.where(x >= 0.0, self.i * self.eta * M_motor,
                        np.where(x <= -N_SMOOTH, self.i * M_motor / self.eta, blend))

    def slip(self, n, direction: int):
        d = 1 if int(direction) == 0 else int(direction)
        return 1.0 - d * np.asarray(n, float) / self.characteristic.n_ref

    def evaluate(self, w, direction: int) -> DriveOutput:
        """All outputs at shaft speed w (rad/s); floats for a float w, else arrays."""
        if isinstance(w, float | int):
            return self.evaluate_scalar(float(w), direction)
        w = np.asarray(w, float)
        n = self.i * w / RPM
        M_motor = self.motor_torque(n, direction)
        M = self.reduce(M_motor, n)
        out = DriveOutput(M, M_motor, n, self.slip(n, direction), M * w)
        if w.ndim == 0:
            return DriveOutput(*(float(x) for x in out))
        return out

    def evaluate_scalar(self, w: float, direction: int) -> DriveOutput:
        """evaluate() for one float w, in plain floats: the same formulas without numpy's
        per-call cost (tests/test_motor.py checks both agree)."""
        n = self.i * w / RPM
        d = int(direction)
        if d == 0:
            M_motor = 0.0
        elif d == 1 or d == -1:
            M_motor = d * self.characteristic.torque_scalar(d * n)
        else:
            raise ValueError(f"direction = {direction!r} must be -1, 0 or +1")
        M = gear_reduce(self.i, self.eta, M_motor, n)
        slip = 1.0 - (1 if d == 0 else d) * n / self.characteristic.n_ref
        return DriveOutput(M, M_motor, n, slip, M * w)


# ---- parameters as the FMU and the scenarios name them ----------------------------------
_TRAVEL = nameplate(3000.0, 1430.0, 1500.0, 2.5)  # M_n 20.03, s_n 0.0467, M_k 50.08, s_k 0.2236
_HOIST = nameplate(15000.0, 1420.0, 1500.0, 2.8)  # M_n 100.9, s_n 0.0533, M_k 282.4, s_k 0.2888

#: Real parameters; defaults describe the travel drive (preset travel_kloss)
REAL_PARAMETERS = (
    Parameter("P_n", 3000.0, "W", "rated (shaft) power of the motor (nameplate)",
              "travel: W v/eta = 3100 N x 0.5 m/s / 0.94 = 1.65 kW steady; 3 kW is the next IEC size "
              "with reserve for accelerating 16 t (about 0.15 m/s2 at rated torque)",
              min=0.0, min_inclusive=False, max=1e8),
    Parameter("n_n", 1430.0, "rpm", "rated speed of the motor (nameplate), below n_s",
              "catalogue value of 4-pole 3 kW cage motors (1420-1440 rpm); with i = 75 and r = 0.25 m "
              "it gives the cart's 0.5 m/s", min=1.0, max=1e5),
    Parameter("n_s", 1500.0, "rpm",
              "synchronous speed 60 f/p (Kloss); speed the slip output of a table refers to",
              "4 poles (p = 2) at 50 Hz", min=1.0, max=1e5),
    Parameter("lambda_k", 2.5, "1", "breakdown-torque ratio M_k/M_n (nameplate), > 1",
              "catalogue range of 3 kW 4-pole cage motors 2.3-3.0",
              min=1.0, min_inclusive=False, max=100.0),
    Parameter("M_k", round(_TRAVEL.M_k, 2), "N.m", "breakdown torque (Kloss, characteristic 2)",
              "lambda_k M_n of the travel nameplate: 2.5 x 20.03 N.m",
              min=0.0, min_inclusive=False, max=1e9),
    Parameter("s_k", round(_TRAVEL.s_k, 4), "1", "breakdown slip (Kloss, characteristic 2)",
              "s_n (lambda_k + sqrt(lambda_k^2 - 1)) of the travel nameplate: 0.0467 x 4.79; "
              "breakdown at 1165 rpm", min=1e-6, max=10.0),
    Parameter("M_start", round(_TRAVEL.M_n / _TRAVEL.s_n, 1), "N.m",
              "torque at standstill of the linear characteristic (characteristic 1)",
              "line through the synchronous point and the rated point (working section of the "
              "cage motor): M_n n_s/(n_s - n_n) = 429 N.m; an extrapolation (21 M_n), not the real "
              "starting torque", min=0.0, min_inclusive=False, max=1e9),
    Parameter("n_0", 1500.0, "rpm", "no-load speed of the linear characteristic (characteristic 1)",
              "synchronous speed of the 4-pole motor", min=1.0, max=1e5),
    Parameter("i", 75.0, "1", "gear ratio: motor speed / driven-shaft speed",
              "travel gearbox i1 i2 = 7.5 x 10 of the cart parameters", min=0.01, max=1e4),
    Parameter("eta", 0.94, "1", "gear efficiency, in (0, 1]",
              "two-stage helical gearbox, 0.97 per stage", min=0.01, max=1.0),
    # ---- the frequency converter (control = 1) ----
    Parameter("ramp_time", 2.0, "s",
              "converter: time of the speed reference from standstill to rated speed n_n",
              "the converter's usual default acceleration time; 0.25 m/s2 for the cart's 0.5 m/s, within "
              "what 1.5 M_n accelerates (16 t x 0.25 m/s2 + W = 7.1 kN, 25 N.m at the motor)",
              min=0.0, min_inclusive=False, max=1e4),
    Parameter("jerk_time", 0.0, "s", "converter: S-curve rounding of the ramp (0: linear ramp; at most "
              "ramp_time/2); the acceleration rises and falls over jerk_time",
              "linear ramp by default, as the input-shaping theory assumes nothing about the command",
              min=0.0, max=1e4),
    Parameter("K_p", 4.0, "N.m.s/rad", "converter: proportional gain of the PI speed controller, motor "
              "torque per rad/s of motor speed error",
              "omega_c J = 20 rad/s x 0.19 kg.m2: J is the cart with payload, 1078 kg.m2 at the slow-speed "
              "shaft, / i^2; a speed-loop bandwidth of 20 rad/s is 16 x the swing frequency 1.28 rad/s, so "
              "the cart follows the reference (prescribed motion), and far below the driveline modes "
              "(> 100 rad/s)", min=0.0, min_inclusive=False, max=1e6),
    Parameter("T_i", 0.2, "s", "converter: integral time of the PI speed controller",
              "4/omega_c: the integrator acts below the loop bandwidth (a phase margin of about 75 deg) "
              "and removes the steady error that the travel resistance W leaves",
              min=1e-4, max=1e4),
    Parameter("M_max", 30.0, "N.m", "converter: torque limit at the motor shaft (the PI output is limited to "
              "+-M_max, the integrator stops there: anti-windup)",
              "1.5 M_n of the 3 kW motor: the usual heavy-duty overload of a converter (150 % for 60 s), "
              "below the breakdown torque 2.5 M_n that a vector-controlled motor could give",
              min=0.0, min_inclusive=False, max=1e9),
    Parameter("shaper_omega", round(math.sqrt(9.81 / 6.0), 6), "rad/s",
              "converter: design frequency of the input shaper (a scenario sets sqrt(g/L) of its cart)",
              "the swing frequency sqrt(g/l) of the default 6 m rope: with a stiff speed loop the cart's "
              "motion is prescribed and the payload is a pendulum on a moving support",
              min=1e-3, max=1e3),
)
REAL_BY_NAME = {p.name: p for p in REAL_PARAMETERS}

#: a catalogue-like curve of the travel motor (rpm:N.m): locked-rotor 2.2 M_n, pull-up 1.95 M_n,
#: breakdown and working section from Kloss (1165, 1300, 1400 rpm), rated point, synchronous speed
TRAVEL_TABLE = "0:44, 400:39, 800:42, 1165:50.1, 1300:44, 1400:27.4, 1430:20, 1500:0"
DEFAULT_CHARACTERISTIC = KLOSS_NAMEPLATE
DEFAULT_DIRECTION = 1
#: the drive's control (the Integer parameter control): a contactor on the static characteristic,
#: or a frequency converter with speed control (stateful; physics.vfd, motor_c/vfd.c)
CONTACTOR, CONVERTER, VF = 0, 1, 2
CONTROLS = {CONTACTOR: "contactor: the static characteristic, switched by direction",
            CONVERTER: "frequency converter: ramped (and shaped) speed reference, PI speed control "
                       "with the torque limit M_max",
            VF: "frequency converter, open-loop V/f: the ramped (and shaped) reference sets the stator "
                "frequency, Kloss's curve shifted with it (characteristic 2 or 3; no speed loop, no M_max)"}
#: the controls with a converter (stateful: physics.vfd)
CONVERTERS = (CONVERTER, VF)
#: input shapers of the converter's speed reference (physics.shaping.SHAPERS, the Integer shaper)
SHAPER_NAMES = {0: "none", 1: "zv", 2: "zvd", 3: "ei"}
#: the real parameters the converter uses (besides i and eta), in the order problems() checks them
CONVERTER_PARAMETERS = ("n_n", "ramp_time", "jerk_time", "K_p", "T_i", "M_max", "shaper_omega")
#: the real parameters the open-loop V/f mode (control = 2) uses besides the Kloss data, i and eta
VF_PARAMETERS = ("ramp_time", "jerk_time", "shaper_omega")
#: the characteristics the V/f mode shifts (Kloss data given or from the nameplate)
VF_CHARACTERISTICS = (KLOSS, KLOSS_NAMEPLATE)
NON_REAL = {
    "characteristic": ("which characteristic: " + "; ".join(f"{k} {v}" for k, v in CHARACTERISTICS.items()),
                       "the nameplate form needs only catalogue data and gives the breakdown point"),
    "table": ("torque-speed curve 'n:M, n:M, ...' (motor rpm : motor N.m, speeds increasing; "
              "characteristic 4)", "catalogue-like curve of the 3 kW travel motor: locked-rotor 2.2 M_n, "
                                    "pull-up 1.95 M_n, breakdown and working section by Kloss"),
    "control": ("drive control: " + "; ".join(f"{k} {v}" for k, v in CONTROLS.items()),
                "a contactor, as the paper's drive; the converter presets (travel_vfd, hoist_vfd) set 1, "
                "travel_vf sets 2"),
    "shaper": ("converter: input shaper of the speed reference: "
               + ", ".join(f"{k} {v}" for k, v in SHAPER_NAMES.items()) + " (designed for shaper_omega)",
               "none by default: shaping delays the reference by half a swing period (zv) or one (zvd, ei)"),
}
DEFAULTS: dict[str, float | int | str] = {
    "characteristic": DEFAULT_CHARACTERISTIC, "control": CONTACTOR, "shaper": 0,
    **{p.name: p.default for p in REAL_PARAMETERS}, "table": TRAVEL_TABLE,
}
PARAMETER_NAMES = tuple(DEFAULTS)
#: the real parameters each characteristic uses besides i and eta, in the order problems() checks them
USED_PARAMETERS = {LINEAR: ("M_start", "n_0"), KLOSS: ("M_k", "s_k", "n_s"),
                   KLOSS_NAMEPLATE: ("P_n", "n_n", "n_s", "lambda_k"), TABLE: ("n_s",)}


def problems(values: dict) -> list[str]:
    """Problems with the parameters the chosen characteristic uses, each naming variable and value.

    Parameters of the other characteristics are not used and not checked.
    """
    v = {**DEFAULTS, **values}
    unknown = sorted(set(values) - set(DEFAULTS))
    if unknown:
        return [f"unknown motor parameter(s) {', '.join(unknown)}"]
    out = []
    c = v["characteristic"]
    if not (isinstance(c, (int, np.integer)) or (isinstance(c, float) and c.is_integer())) \
            or int(c) not in CHARACTERISTICS:
        return [f"parameter characteristic = {c!r} must be one of {sorted(CHARACTERISTICS)}"]
    c = int(c)
    out += _real_problems(v, (*USED_PARAMETERS[c], "i", "eta"))
    if c == KLOSS_NAMEPLATE and not out and not float(v["n_n"]) < float(v["n_s"]):
        out.append(f"parameter n_n = {v['n_n']!r} rpm must be < n_s = {v['n_s']!r} rpm "
                   "(a motor runs below synchronous speed)")
    if c == TABLE:
        try:
            parse_table(v["table"])
        except ValueError as exc:
            out.append(f"parameter table = {v['table']!r}: {exc}")
    out += converter_problems(v)
    return out


def _real_problems(v: dict, names) -> list[str]:
    """Problems of the Real parameters ``names`` of v: not a number, or outside its range."""
    out = []
    for name in names:
        try:
            value = float(v[name])
        except (TypeError, ValueError):
            out.append(f"parameter {name} = {v[name]!r} is not a number")
            continue
        msg = REAL_BY_NAME[name].problem(value)
        if msg:
            out.append(msg)
    return out


def _integer(x) -> int | None:
    """x as an FMI Integer's int, or None."""
    if isinstance(x, bool):
        return None
    if isinstance(x, (int, np.integer)) or (isinstance(x, float) and x.is_integer()):
        return int(x)
    return None


def converter_problems(v: dict) -> list[str]:
    """Problems with control, and with the converter's parameters when control = 1 or 2 (messages
    as motor_c/setup.c writes them)."""
    ctl = _integer(v["control"])
    if ctl not in CONTROLS:
        return [f"parameter control = {v['control']!r} must be one of {sorted(CONTROLS)}"]
    if ctl == CONTACTOR:
        return []
    out = []
    if ctl == VF and _integer(v["characteristic"]) not in VF_CHARACTERISTICS:
        out.append(f"parameter control = 2 (open-loop V/f) needs Kloss data: characteristic = "
                   f"{_integer(v['characteristic'])} must be one of {list(VF_CHARACTERISTICS)}")
    out += _real_problems(v, VF_PARAMETERS if ctl == VF else CONVERTER_PARAMETERS)
    sh = _integer(v["shaper"])
    if sh not in SHAPER_NAMES:
        out.append(f"parameter shaper = {v['shaper']!r} must be one of {sorted(SHAPER_NAMES)} "
                   f"({', '.join(SHAPER_NAMES.values())})")
    if not out and not float(v["jerk_time"]) <= 0.5 * float(v["ramp_time"]):
        out.append(f"parameter jerk_time = {float(v['jerk_time'])!r} s must be <= ramp_time/2 = "
                   f"{0.5 * float(v['ramp_time'])!r} s (the S-curve rounds both ends of the ramp)")
    return out


def drive(values: dict | None = None) -> Drive:
    """The Drive the parameter values describe (missing ones: DEFAULTS); ValueError if bad."""
    values = dict(values or {})
    bad = problems(values)
    if bad:
        raise ValueError("; ".join(bad))
    v = {**DEFAULTS, **values}
    f = {k: float(x) for k, x in v.items() if k in REAL_BY_NAME}
    c = int(v["characteristic"])
    if c == LINEAR:
        ch = Linear(f["M_start"], f["n_0"])
    elif c == KLOSS:
        ch = Kloss(f["M_k"], f["s_k"], f["n_s"])
    elif c == KLOSS_NAMEPLATE:
        ch = Kloss.from_nameplate(f["P_n"], f["n_n"], f["n_s"], f["lambda_k"])
    else:
        ch = Table.parse(v["table"], n_ref=f["n_s"])
    return Drive(ch, f["i"], f["eta"])


def summary(d: Drive) -> str:
    """One line: the characteristic's key torques, motor side and at the driven shaft."""
    ch = d.characteristic
    red = d.i * d.eta
    M0 = float(ch.torque(0.0))
    text = f"starting torque {M0:.4g} N.m (shaft {red * M0:.4g} N.m)"
    if isinstance(ch, Kloss):
        text += (f", breakdown M_k = {ch.M_k:.4g} N.m at s_k = {ch.s_k:.4g} ({ch.n_k:.4g} rpm; "
                 f"shaft {red * ch.M_k:.4g} N.m)")
    return text


# ---- presets a scenario can select -----------------------------------------------------
def kloss_table(ch: Kloss, speeds) -> str:
    """Kloss's curve sampled at the speeds (rpm) as a table string (torques to 0.1 N.m)."""
    return ", ".join(f"{n:g}:{float(ch.torque(n)):.1f}" for n in speeds)


@dataclass(frozen=True)
class Preset:
    """A complete set of motor parameters with the reasoning behind each value."""

    name: str
    description: str
    values: dict
    why: dict

    def values_with(self, **overrides) -> dict:
        """The values with overrides; unknown names raise KeyError."""
        unknown = set(overrides) - set(self.values)
        if unknown:
            raise KeyError(f"unknown motor parameter(s) {sorted(unknown)}")
        return {**self.values, **overrides}


_TRAVEL_WHY = {**{p.name: p.why for p in REAL_PARAMETERS},
               **{k: why for k, (_, why) in NON_REAL.items()}}

_HOIST_VALUES = {
    "P_n": 15000.0, "n_n": 1420.0, "n_s": 1500.0, "lambda_k": 2.8,
    "M_k": round(_HOIST.M_k, 1), "s_k": round(_HOIST.s_k, 4),
    "M_start": round(_HOIST.M_n / _HOIST.s_n, 0), "n_0": 1500.0,
    "table": None, "i": 150.0, "eta": 0.92,
    "control": CONTACTOR, "shaper": 0, "ramp_time": 2.0, "jerk_time": 0.0, "K_p": 3.0, "T_i": 0.2,
    "M_max": 151.0, "shaper_omega": round(math.sqrt(9.81 / 6.0), 6),
}
_HOIST_VALUES["table"] = kloss_table(Kloss(_HOIST.M_k, _HOIST.s_k, 1500.0),
                                     (0, 300, 600, 900, 1067, 1200, 1350, 1420, 1500))
_HOIST_WHY = {
    "P_n": "lifting m2 g v = 98.1 kN x 0.1 m/s = 9.8 kW at the drum, 10.7 kW at the motor; "
           "15 kW for duty class and acceleration (the J4 of the cart parameters)",
    "n_n": "crane-duty (S3) cage motor with a high-resistance rotor, s_n = 5.3 %: by Kloss it starts "
           "with 1.5 M_n (2.1 x the static drum torque); a standard 1465 rpm motor would give 1.1 x",
    "n_s": "4 poles at 50 Hz",
    "lambda_k": "crane-motor catalogue range 2.5-3.2",
    "M_k": "lambda_k M_n = 2.8 x 100.9 N.m (Kloss data of the nameplate)",
    "s_k": "s_n (lambda_k + sqrt(lambda_k^2 - 1)) = 0.0533 x 5.42",
    "M_start": "linear preset: line through the synchronous and the rated point, M_n n_s/(n_s - n_n)",
    "n_0": "synchronous speed",
    "table": "Kloss's curve of this motor sampled (characteristic 4 then reproduces it between nodes)",
    "i": "hoist gear ratio 150: 1420 rpm gives 9.5 rpm at the drum, 0.1 m/s of hook speed with R = 0.1 m",
    "eta": "three-stage gearbox 0.98^3 = 0.94 times drum bearings and 2-fall reeving 0.98",
    "characteristic": "Kloss from the nameplate",
    "control": "a contactor", "shaper": "none: shaping acts on the travel motion, not on hoisting",
    "ramp_time": "the converter's usual 2 s to 0.1 m/s of hook speed (0.05 m/s2)",
    "jerk_time": "linear ramp",
    "K_p": "omega_c J = 20 rad/s x 0.156 kg.m2 (J4 + m2 R^2 = 3500 kg.m2 at the drum, / i^2)",
    "T_i": "4/omega_c, as the travel drive",
    "M_max": "1.5 M_n = 1.5 x 100.9 N.m: the converter's heavy-duty overload",
    "shaper_omega": "not used (shaper none)",
}

PRESETS: dict[str, Preset] = {
    "travel_kloss": Preset(
        "travel_kloss", "travel drive: 4-pole 3 kW cage motor by Kloss's formula from its nameplate, "
        "i = 75 to the slow-speed shaft (M1 from dq[1])", dict(DEFAULTS), _TRAVEL_WHY),
    "travel_linear": Preset(
        "travel_linear", "travel drive, linearized working section of the same motor "
        "(M_start = 429 N.m extrapolated: use for runs near the operating speed)",
        {**DEFAULTS, "characteristic": LINEAR},
        {**_TRAVEL_WHY, "characteristic": "linear: the working section through n_s and the rated point"}),
    "travel_table": Preset(
        "travel_table", "travel drive, catalogue-like torque-speed curve of the same motor "
        "(real starting torque 2.2 M_n, which Kloss's formula underestimates)",
        {**DEFAULTS, "characteristic": TABLE},
        {**_TRAVEL_WHY, "characteristic": "table: the starting branch as catalogues give it"}),
    "travel_linear_soft": Preset(
        "travel_linear_soft", "travel drive with the paper's linear law, soft: starting torque 1.8 W r "
        "at the slow-speed shaft (1395 N.m, motor side 19.79 N.m), zero at synchronous speed; "
        "the cart then peaks at about 2.5 W r in the coupling (the paper's Fig. 4)",
        {**DEFAULTS, "characteristic": LINEAR, "M_start": round(1.8 * 3100.0 * 0.25 / (75.0 * 0.94), 2),
         "n_0": 1500.0},
        {**_TRAVEL_WHY,
         "characteristic": "linear: the paper computes with linear motor characteristics",
         "M_start": "1.8 W r / (i eta) = 1.8 x 3100 N x 0.25 m / (75 x 0.94): a soft start "
                    "(slip-ring motor with rotor resistors, or a soft starter) with 1.8 times the "
                    "travel resistance at standstill",
         "n_0": "synchronous speed of the 4-pole motor: the torque falls to zero there"}),
    "hoist_kloss": Preset(
        "hoist_kloss", "hoist drive: 4-pole 15 kW crane motor by Kloss's formula from its nameplate, "
        "i = 150 to the drum (M2 from dq[5]); static drum torque m2 g R = 9810 N.m",
        {"characteristic": KLOSS_NAMEPLATE, **_HOIST_VALUES}, _HOIST_WHY),
    "travel_vfd": Preset(
        "travel_vfd", "travel drive: the same 3 kW motor on a frequency converter with speed control: "
        "the speed reference ramps to n_n in ramp_time, a PI speed controller limited to M_max = 1.5 M_n",
        {**DEFAULTS, "control": CONVERTER},
        {**_TRAVEL_WHY, "control": "a converter: the ramp and the speed loop make the start and the stop "
                                   "independent of the load and allow an input shaper"}),
    "travel_vf": Preset(
        "travel_vf", "travel drive: the same 3 kW motor on an open-loop V/f converter: the stator "
        "frequency ramps to 50 Hz (n_s) in ramp_time, the motor slips below it on its Kloss curve",
        {**DEFAULTS, "control": VF},
        {**_TRAVEL_WHY,
         "control": "open-loop V/f: the simplest converter, no speed feedback; the reference sets the "
                    "frequency and the load the slip, so the cart's motion is less prescribed than with "
                    "the speed loop (control 1)",
         "K_p": "not used (no speed controller in V/f)", "T_i": "not used (no speed controller in V/f)",
         "M_max": "not used: the torque limit of V/f is the breakdown torque M_k of the shifted curve"}),
    "hoist_vfd": Preset(
        "hoist_vfd", "hoist drive: the 15 kW crane motor on a frequency converter with speed control "
        "(M_max = 1.5 M_n = 151 N.m, 2.1 x the static drum torque at the motor)",
        {"characteristic": KLOSS_NAMEPLATE, **_HOIST_VALUES, "control": CONVERTER},
        {**_HOIST_WHY, "control": "a converter: a soft start and stop of the hoist, independent of "
                                  "the load"}),
    "hoist_linear": Preset(
        "hoist_linear", "hoist drive, linearized working section of the same motor",
        {"characteristic": LINEAR, **_HOIST_VALUES},
        {**_HOIST_WHY, "characteristic": "linear: the working section through n_s and the rated point"}),
}

for _p in PRESETS.values():  # every preset is complete and valid
    assert set(_p.values) == set(DEFAULTS) and not problems(_p.values), _p.name
