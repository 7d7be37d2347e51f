"""Summary figures of a run: peak coupling torque, swing, speeds, the stop and the brake.

``summarize`` gives what ``railcart simulate`` prints; ``Summary.figures()`` the same numbers as
the figures of a parameter study (``FIGURES``: name -> unit, meaning), one code for both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from railcart.cosim.results.result import Result


@dataclass
class Summary:
    """What `railcart demo` prints for one run (SI units; angles in degrees)."""

    scenario: str
    t_end: float  # s
    static: float  # W r (N·m)
    peak_coupling: float  # N·m
    t_peak: float  # s
    swing_amplitude: float  # max |swing| (deg)
    t_swing_max: float  # s
    swing_period: float  # s, from successive extrema (nan if fewer than 3)
    v_max: float  # m/s
    distance: float  # m, q4 at the end
    t_stop: float | None = None  # s, brake holding from then on
    stop_position: float | None = None  # m
    residual_swing: float | None = None  # max |swing| after the stop (deg)
    residual_swing_end: float | None = None  # max |swing| over the last swing period (deg)
    brake_moment: float | None = None  # M1st applied (N·m)
    brake_peak: float | None = None  # max |M_brake| after the stop (N·m)
    brake_held: bool | None = None  # brake_holding stayed 1 to the end
    creep: float | None = None  # largest travel back below the stop position (m)
    creep_bound: float | None = None  # 2 F_max/k: elastic deflection of the held driveline (m)
    rocking: float | None = None  # range of q4 after the stop: elastic rocking on the held brake (m)
    v_reverse: float | None = None  # largest backward speed after the brake was applied (m/s)
    v_end: float | None = None  # max |v_cart| over the last swing period, never before the stop (m/s)
    v_end_window: float | None = None  # s: the time v_end is taken over (shorter when the stop came later)
    t_brake: float | None = None  # s, when the brake was first applied (M1st > 0)
    brake_position: float | None = None  # m, q4 then
    energy_dissipated: float | None = None  # J, E_diss at the end (dampers, brakes, travel resistance)
    residual_amplitude: float | None = None  # deg, the free swing at the stop (residual_amplitude())
    t_travel: float | None = None  # s, from the start to the cart staying within SETTLED of its end position
    t_lost: float | None = None  # s, t_travel - distance / v_max: what the start and the stop cost

    @property
    def ratio(self) -> float:
        return self.peak_coupling / self.static if self.static else math.nan

    def figures(self) -> dict[str, float]:
        """The figures of a parameter study (FIGURES, in that order): nan where the run has
        none (no stop: t_stop, stop distance, residual swing and brake peak are nan)."""
        def num(x) -> float:
            return math.nan if x is None else float(x)

        stop_distance = (self.stop_position - self.brake_position
                         if self.stop_position is not None and self.brake_position is not None else None)
        values = {
            "peak_coupling": self.peak_coupling, "dynamic_factor": self.ratio,
            "swing_max": self.swing_amplitude, "residual_swing": self.residual_swing,
            "v_max": self.v_max, "t_stop": self.t_stop, "stop_distance": stop_distance,
            "stop_position": self.stop_position, "brake_peak": self.brake_peak,
            "energy_dissipated": self.energy_dissipated, "swing_period": self.swing_period,
            "residual_amplitude": self.residual_amplitude, "t_travel": self.t_travel, "t_lost": self.t_lost,
            "brake_held": None if self.brake_held is None else float(self.brake_held),
            "brake_use": (self.brake_peak / self.brake_moment if self.brake_peak is not None
                          and self.brake_moment else None),
        }
        return {name: num(values[name]) for name in FIGURES}

    def lines(self) -> list[str]:
        out = [
            f"peak coupling torque {self.peak_coupling:.0f} N.m at t = {self.t_peak:.3f} s = "
            f"{self.ratio:.2f} x the static value W r = {self.static:.0f} N.m",
            f"swing: amplitude {self.swing_amplitude:.2f} deg (at t = {self.t_swing_max:.2f} s), period "
            + (f"{self.swing_period:.2f} s" if math.isfinite(self.swing_period) else "n/a (too few swings)"),
            f"maximum cart speed {self.v_max:.3f} m/s; travelled {self.distance:.2f} m in {self.t_end:g} s",
        ]
        if self.t_stop is not None:
            out.append(f"stopped (brake holding from then on) at t = {self.t_stop:.2f} s, at "
                       f"{self.stop_position:.3f} m; residual swing after the stop "
                       f"{self.residual_swing:.2f} deg, {self.residual_swing_end:.2f} deg at the end")
            verdict = "holds to the end" if self.brake_held else "SLIPS: not holding at the end"
            use = self.brake_peak / self.brake_moment
            out.append(f"brake {verdict}: peak brake moment {self.brake_peak:.0f} N.m of M1st = "
                       f"{self.brake_moment:.0f} N.m ({use:.0%})")
            out.append(f"the held cart rocks elastically over "
                       f"{self.rocking * 1e3:.2f} mm, {self.creep * 1e3:.2f} mm back of the stop "
                       f"(elastic deflection bound {self.creep_bound * 1e3:.2f} mm), at most "
                       f"{self.v_reverse * 1e3:.1f} mm/s backwards; |v| <= {self.v_end * 1e3:.1f} mm/s "
                       + ("over the last swing period" if self.v_end_window is None
                          or self.t_end - self.t_stop > self.v_end_window + 1e-9
                          else f"since the stop ({self.v_end_window:.2f} s, less than a swing period)"))
        elif self.brake_moment:
            out.append(f"brake applied (M1st = {self.brake_moment:.0f} N.m) but not yet holding at the end")
        return out


#: figures of a run (Summary.figures()): name -> (unit, meaning)
FIGURES = {
    "peak_coupling": ("N.m", "peak coupling torque: M_coupling of the largest magnitude (sign kept)"),
    "dynamic_factor": ("1", "peak coupling torque over its static value W r"),
    "swing_max": ("deg", "maximum swing angle |q6|"),
    "residual_swing": ("deg", "maximum swing angle after the stop (brake holding)"),
    "v_max": ("m/s", "maximum cart speed"),
    "t_stop": ("s", "time from which the brake holds the cart"),
    "stop_distance": ("m", "travel from the brake's application to the stop"),
    "stop_position": ("m", "cart position q4 at the stop"),
    "brake_peak": ("N.m", "peak brake moment |M_brake| after the stop"),
    "energy_dissipated": ("J", "energy dissipated by dampers, brakes and travel resistance (E_diss at "
                               "the end)"),
    "swing_period": ("s", "swing period from successive extrema (nan with fewer than 3)"),
    "residual_amplitude": ("deg", "amplitude of the free swing at the stop (the brake holding; without a "
                                  "brake: from t_travel once |v_cart| <= 2 % of v_max), whatever its phase: "
                                  "the median envelope of q6 over the first swing period after it, referred "
                                  "back with the decay b6/(2 m2 l^2)"),
    "t_travel": ("s", "travel time: from the start until the cart stays within 0.01 m of its end "
                      "position (nan unless it stays there over the last 1 s)"),
    "t_lost": ("s", "time the start and the stop cost: t_travel - (q4 at the end - q4 at the start)/v_max; "
                    "a travel of D m takes D/v_max + t_lost"),
    "brake_held": ("1", "1 if the brake holds the cart to the end, 0 if it slips (nan: never applied)"),
    "brake_use": ("1", "peak brake moment after the stop over M1st (1: at the limit of holding)"),
}

#: the signals ``summarize`` reads (what a study's runs record; the first four are required)
SIGNALS = ("M_coupling", "swing_deg", "v_cart", "q[4]", "M1st", "brake_holding", "M_brake", "E_diss",
           "q[6]", "dq[6]", "rope_length")
#: the cart has arrived (t_travel) when it stays within SETTLED (m) of its end position ...
SETTLED = 0.01
#: ... and has stayed there over at least the last SETTLED_TIME (s) of the run
SETTLED_TIME = 1.0
#: without a brake stop, the residual swing counts from the arrival once |v_cart| <= AT_REST v_max
#: (the last ramp of a shaped stop still acts on the swing until then; the held cart rocks below it)
AT_REST = 0.02


def swing_amplitude(q6, dq6, rope_length, g: float, sigma=0.0):
    """Amplitude (rad) of the payload's swing on a held support at each moment, whatever its
    phase: sqrt(q6^2 + ((dq6 + sigma q6)/w_d)^2), w = sqrt(g/l) (rad/s), l the rope length (m),
    sigma its decay rate (1/s), w_d = sqrt(w^2 - sigma^2). For the free swing
    q6 = a exp(-sigma t) cos(w_d t + p) it is a exp(-sigma t) at every sample, where max |q6| over a
    window is that only if a turning point falls inside it."""
    w2 = g / np.asarray(rope_length, float)
    wd = np.sqrt(w2 - np.asarray(sigma, float) ** 2)
    q6 = np.asarray(q6, float)
    return np.hypot(q6, (np.asarray(dq6, float) + sigma * q6) / wd)


def residual_amplitude(t, q6, dq6, rope_length, g: float, b6: float, m2: float, t_stop: float) -> float:
    """Amplitude (rad) of the free swing at the stop t_stop (s), from the swing over the first swing
    period after it (to the end if shorter): the envelope ``swing_amplitude`` with the held
    pendulum's own decay rate sigma = b6/(2 m2 l^2) (1/s; b6 N.m.s/rad, m2 kg, l m), referred back
    to t_stop by exp(sigma (t - t_stop)), times w_d/w = sqrt(1 - zeta^2) (the turning points of a
    damped swing: its peak angle); the median over the window, so that neither the swing's
    phase nor a minority of samples still moving (the last ramp of a shaped stop, the brake's
    wind-up) count. A pendulum damped near or beyond critical (sigma >= 0.9 w) has no swing to
    speak of: then the largest plain envelope sqrt(q6^2 + (dq6/w)^2) in the window."""
    t, l = np.asarray(t, float), np.asarray(rope_length, float)
    w = math.sqrt(g / l[0])
    window = t <= t_stop + 2 * math.pi / w
    t, l = t[window], l[window]
    q, dq = np.asarray(q6, float)[window], np.asarray(dq6, float)[window]
    sigma = b6 / (2.0 * m2 * l**2)
    if np.any(sigma >= 0.9 * np.sqrt(g / l)):
        return float(np.max(swing_amplitude(q, dq, l, g)))
    # a turning point of the damped swing is sqrt(1 - zeta^2) = w_d/w of its envelope
    peak = swing_amplitude(q, dq, l, g, sigma) * np.sqrt(1.0 - sigma**2 * l / g)
    return float(np.median(peak * np.exp(sigma * (t - t_stop))))


def travel_time(t, q4) -> float | None:
    """Time (s) from which the cart stays within SETTLED (m) of its end position q4(t_end);
    None when it has not stayed there over the last SETTLED_TIME (s): still travelling."""
    t, q4 = np.asarray(t, float), np.asarray(q4, float)
    away = np.flatnonzero(np.abs(q4 - q4[-1]) > SETTLED)
    k = int(away[-1]) + 1 if away.size else 0
    if k >= len(t) or t[-1] - t[k] < SETTLED_TIME:
        return None
    return float(t[k])


def find_peaks(x: np.ndarray, prominence: float) -> np.ndarray:
    """Indices of the local maxima of x with a prominence >= ``prominence``.

    The same peaks as ``scipy.signal.find_peaks(x, prominence=prominence)[0]`` (a flat peak
    counts once, at its middle sample; none at the ends), in numpy: importing scipy.signal
    costs about 1 s, more than the rest of a short ``railcart simulate``.
    """
    x = np.asarray(x, float)
    if x.size < 3:
        return np.zeros(0, int)
    # runs of equal samples: a peak is a run higher than both neighbouring runs
    start = np.flatnonzero(np.r_[True, x[1:] != x[:-1]])
    end = np.r_[start[1:], x.size] - 1
    v = x[start]
    inner = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] > v[2:])) + 1
    peaks = (start[inner] + end[inner]) // 2
    if peaks.size == 0:
        return peaks
    h = x[peaks]
    # prominence: height above the higher of the lowest points on either side, up to the
    # nearest strictly higher peak (or the end); the lowest point between neighbouring peaks
    # and a stack of peaks of falling height give both sides in one pass each
    between = np.minimum.reduceat(x, np.r_[0, peaks])  # [0..p0), [p0..p1), ..., [p_last..end]
    left = _side_minima(h, np.minimum(between[:-1], h))
    right = _side_minima(h[::-1], np.minimum(between[1:], h)[::-1])[::-1]
    return peaks[h - np.maximum(left, right) >= prominence]


def _side_minima(h: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """For each peak k (heights h, in search order): the minimum of x from it back to the nearest
    strictly higher peak; gap[k] is the minimum between peak k-1 (or the end) and peak k."""
    out = np.empty(h.size)
    stack: list[tuple[float, float]] = []  # (height, minimum back to the next higher peak)
    for k in range(h.size):
        low = gap[k]
        while stack and stack[-1][0] <= h[k]:
            low = min(low, stack.pop()[1])
        out[k] = low
        stack.append((h[k], low))
    return out


def swing_period(t: np.ndarray, swing: np.ndarray) -> float:
    """Period (s) from successive maxima and minima of the swing angle (nan if < 3 extrema)."""
    span = float(np.ptp(swing)) if len(swing) else 0.0
    if span <= 0:
        return math.nan
    hi = find_peaks(swing, prominence=0.05 * span)
    lo = find_peaks(-swing, prominence=0.05 * span)
    ext = np.sort(np.concatenate([hi, lo]))
    if len(ext) < 3:
        return math.nan
    return float(2 * np.median(np.diff(t[ext])))


def summarize(res: Result, values: dict[str, float]) -> Summary:
    """Summary of a run with the cart parameters it used (``Scenario.cart_values()``)."""
    t = res.time
    Mc = res["M_coupling"]
    i_pk = int(np.argmax(np.abs(Mc)))
    sw = res["swing_deg"]
    i_sw = int(np.argmax(np.abs(sw)))
    s = Summary(res.scenario_name, res.t_end, values["W"] * values["r"], float(Mc[i_pk]), float(t[i_pk]),
                float(abs(sw[i_sw])), float(t[i_sw]), swing_period(t, sw), float(np.max(res["v_cart"])),
                float(res["q[4]"][-1]))
    if "E_diss" in res:
        s.energy_dissipated = float(res["E_diss"][-1])
    s.t_travel = travel_time(t, res["q[4]"])
    distance = float(res["q[4]"][-1] - res["q[4]"][0])
    if s.t_travel is not None and s.v_max > 0 and distance > 0:
        s.t_lost = s.t_travel - distance / s.v_max
    braking = res["M1st"] > 0 if "M1st" in res else np.zeros(len(t), bool)
    if np.any(braking):
        k0 = int(np.argmax(braking))
        s.brake_moment = float(res["M1st"][k0])
        s.t_brake, s.brake_position = float(t[k0]), float(res["q[4]"][k0])
        bh = res["brake_holding"]
        v = res["v_cart"]
        s.v_reverse = float(max(0.0, -np.min(v[k0:])))
        if bh[-1] == 1:
            # the stop: from where the brake holds to the end (it may slip once more while the
            # driveline's wind-up from the braking swings back, before it holds for good)
            slipping = np.flatnonzero(bh[k0:] != 1)
            k = k0 + (int(slipping[-1]) + 1 if slipping.size else 0)
            s.brake_held = True
        else:
            held = np.flatnonzero((bh == 1) & (np.arange(len(t)) >= k0))
            k = int(held[0]) if held.size else None
            s.brake_held = False
        if k is not None:
            s.t_stop, s.stop_position = float(t[k]), float(res["q[4]"][k])
            after = sw[k:]
            s.residual_swing = float(np.max(np.abs(after)))
            s.residual_amplitude = _residual_amplitude(res, k, values)
            T = s.swing_period if math.isfinite(s.swing_period) else 5.0
            s.residual_swing_end = float(np.max(np.abs(sw[t >= t[-1] - T]))) if t[-1] - t[k] > T else \
                s.residual_swing
            window = t >= max(t[-1] - T, t[k])  # the held cart only: never back before the stop
            s.v_end = float(np.max(np.abs(v[window])))
            s.v_end_window = float(min(T, t[-1] - t[k]))
            s.brake_peak = float(np.max(np.abs(res["M_brake"][k:])))
            s.creep = float(max(0.0, s.stop_position - np.min(res["q[4]"][k:])))
            s.rocking = float(np.ptp(res["q[4]"][k:]))
            kc = 1 / (1 / values["c1"] + 1 / values["c2"] + 1 / values["c3"]) / values["r"] ** 2  # N/m
            F_max = values["m2"] * values["g"] * math.sin(math.radians(s.residual_swing)) + values["W"]
            s.creep_bound = 2 * F_max / kc
    if s.t_stop is None and s.t_travel is not None and not np.any(braking):
        # no brake (a converter holds the cart): from the arrival, once the cart is at rest
        k = int(np.searchsorted(t, s.t_travel))
        slow = np.flatnonzero(np.abs(res["v_cart"][k:]) <= AT_REST * s.v_max)
        s.residual_amplitude = _residual_amplitude(res, k + (int(slow[0]) if slow.size else 0), values)
    return s


def _residual_amplitude(res: Result, k: int, values: dict) -> float | None:
    """residual_amplitude (deg) of a run stopped at row k (None without q6, dq6, l)."""
    if not all(c in res for c in ("q[6]", "dq[6]", "rope_length")):
        return None
    a = residual_amplitude(res.time[k:], res["q[6]"][k:], res["dq[6]"][k:], res["rope_length"][k:],
                           values["g"], values["b6"], values["m2"], float(res.time[k]))
    return math.degrees(a)
