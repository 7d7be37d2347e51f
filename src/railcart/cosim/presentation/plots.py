"""The figures: the paper's Figs. 4-6 (start with lifting), 8-9 (verification), a full cycle,
the co-simulation error against the step. PNG files; matplotlib without pyplot (no GUI backend)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from railcart import files
from railcart.cosim.judge.error import COMPARED, Sweep
from railcart.cosim.judge.verify import Verification
from railcart.cosim.results.report import Summary
from railcart.cosim.results.result import Result

DPI = 120
LABELS = {"M_coupling": "coupling torque", "v_cart": "cart velocity", "swing_deg": "swing angle",
          "rope_length": "rope length"}
EVENT_STYLE = dict(color="0.45", linestyle=":", linewidth=1.0)


def _figure(rows: int = 1, height: float = 4.2, width: float = 9.0, **kw):
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, squeeze=False, **kw)[:, 0]
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _save(fig, path: Path) -> Path:
    path = Path(path)
    with files.replacing(path) as tmp:  # whole or not at all (railcart.files)
        fig.savefig(tmp)
    return path


def _events(ax, res: Result, label: bool = True):
    """Dotted vertical lines at the schedule entries that fired after the start; the name is
    written left of the line near the right end of the run, so that it stays inside the axes."""
    for e in res.events:
        if e.time > 0:
            ax.axvline(e.time, **EVENT_STYLE)
            if label:
                right = e.time > 0.8 * res.t_end
                ax.annotate(e.name, (e.time, 1.0), xycoords=("data", "axes fraction"),
                            xytext=(-3 if right else 3, -3), textcoords="offset points", va="top",
                            ha="right" if right else "left", fontsize=8, color="0.35")


# ---- the paper's figures ------------------------------------------------------------------
def fig4_coupling_torque(res: Result, s: Summary, path: Path, zoom: float = 1.0) -> Path:
    """Torsional moment in the elastic coupling, whole run and the first ``zoom`` s."""
    fig, (a, b) = _figure(2, height=6.4)
    t = res.time
    for ax in (a, b):
        ax.plot(t, res["M_coupling"], color="C0", linewidth=0.9, label="coupling torque $M_c$")
        ax.plot(t, res["M1"], color="C1", linewidth=0.9, linestyle="--", label="motor torque $M_1$ (reduced)")
        ax.axhline(s.static, color="C3", linewidth=1.2, linestyle="-.",
                   label=f"static value $W r$ = {s.static:.0f} N·m")
        ax.set_ylabel("torque at the slow-speed shaft (N·m)")
    a.plot([s.t_peak], [s.peak_coupling], "v", color="C3", markersize=7,
           label=f"peak {s.peak_coupling:.0f} N·m = {s.ratio:.2f} $W r$")
    _events(a, res)
    a.set_xlim(0, res.t_end)
    a.set_xlabel("time (s)")
    a.set_title(f"Fig. 4 - Torsional moment in the elastic coupling ({res.scenario_name})")
    a.legend(loc="upper center", fontsize=8)
    b.plot([s.t_peak], [s.peak_coupling], "v", color="C3", markersize=7)
    b.set_xlim(0, min(zoom, res.t_end))
    b.set_xlabel("time (s)")
    b.set_title(f"first {min(zoom, res.t_end):g} s: the start excites the torsional vibration of the "
                "driveline (about 10 Hz: slow-speed shaft c3 between the rotors and the cart)", fontsize=9)
    b.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def fig5_cart_velocity(res: Result, s: Summary, path: Path) -> Path:
    fig, (ax,) = _figure(1)
    ax.plot(res.time, res["v_cart"], color="C0", label="cart velocity $\\dot q_4$")
    i = int(np.argmax(res["v_cart"]))
    ax.plot([res.time[i]], [s.v_max], "v", color="C3", label=f"maximum {s.v_max:.3f} m/s")
    _events(ax, res)
    ax.set_xlim(0, res.t_end)
    ax.set_ylim(bottom=min(0.0, float(np.min(res["v_cart"])) * 1.1))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cart velocity (m/s)")
    ax.set_title(f"Fig. 5 - Linear velocity of the cart ({res.scenario_name})")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def fig6_swing_angle(res: Result, s: Summary, path: Path) -> Path:
    fig, (ax,) = _figure(1)
    l1 = ax.plot(res.time, res["swing_deg"], color="C0", label="swing angle $q_6$")
    ax.axhline(0, color="0.3", linewidth=0.6)
    _events(ax, res)
    ax.set_xlim(0, res.t_end)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("swing angle (deg)")
    period = f", period {s.swing_period:.2f} s" if math.isfinite(s.swing_period) else ""
    ax.set_title(f"Fig. 6 - Swinging angle of the payload ({res.scenario_name})")
    r = ax.twinx()
    l2 = r.plot(res.time, res["rope_length"], color="C2", linestyle="--", linewidth=1.0,
                label="rope length (right axis)")
    r.set_ylabel("rope length (m)", color="C2")
    r.tick_params(axis="y", colors="C2")
    ax.legend(l1 + l2, [f"swing angle $q_6$ (max {s.swing_amplitude:.2f} deg{period})", l2[0].get_label()],
              loc="center right", fontsize=8)
    return _save(fig, path)


def full_cycle(res: Result, s: Summary, path: Path) -> Path:
    """Start, travel, brake to standstill: speed and travel, swing, torques, on one time axis."""
    fig, axes = _figure(3, height=8.0, sharex=True)
    t = res.time
    a, b, c = axes
    la = a.plot(t, res["v_cart"], color="C0", label="cart velocity (left)")
    a.set_ylabel("velocity (m/s)")
    a2 = a.twinx()
    lb = a2.plot(t, res["q[4]"], color="C1", linestyle="--", label="travel $q_4$ (right)")
    a2.set_ylabel("travel (m)", color="C1")
    a2.tick_params(axis="y", colors="C1")
    a.legend(la + lb, [x.get_label() for x in la + lb], loc="center right", fontsize=8)
    a.set_title(f"Full cycle: start, lift, brake to standstill ({res.scenario_name})")
    b.plot(t, res["swing_deg"], color="C0", label="swing angle $q_6$")
    b.axhline(0, color="0.3", linewidth=0.6)
    b.set_ylabel("swing angle (deg)")
    if s.t_stop is not None:
        b.axvspan(s.t_stop, t[-1], color="C2", alpha=0.08, label="brake holding")
        after = t >= s.t_stop
        k = int(np.argmax(np.abs(res["swing_deg"][after])))
        b.annotate(f"residual swing {s.residual_swing:.2f} deg", (t[after][k], res["swing_deg"][after][k]),
                   xytext=(10, -4), textcoords="offset points", fontsize=8, va="top")
    b.legend(loc="upper left", fontsize=8)
    c.plot(t, res["M_coupling"], color="C0", linewidth=0.8, label="coupling torque $M_c$")
    c.plot(t, res["M_brake"], color="C3", linewidth=0.9, label="brake moment on $q_1$")
    if s.brake_moment:
        c.axhline(-s.brake_moment, color="C3", linestyle="-.", linewidth=0.9,
                  label=f"brake limit $-M_{{1st}}$ = {-s.brake_moment:.0f} N·m")
    c.axhline(s.static, color="0.3", linestyle="--", linewidth=0.9, label=f"$W r$ = {s.static:.0f} N·m")
    c.set_ylabel("torque (N·m)")
    c.set_xlabel("time (s)")
    c.legend(loc="upper right", fontsize=8, ncol=2)
    for ax in axes:
        _events(ax, res, label=ax is a)
    a.set_xlim(0, res.t_end)
    return _save(fig, path)


def overview(res: Result, path: Path) -> Path:
    """Any run: coupling torque, cart velocity, swing angle and rope length."""
    fig, axes = _figure(4, height=8.5, sharex=True)
    for ax, (name, unit) in zip(axes, (("M_coupling", "N·m"), ("v_cart", "m/s"), ("swing_deg", "deg"),
                                       ("rope_length", "m"))):
        if name in res:
            ax.plot(res.time, res[name], linewidth=0.9, label=LABELS[name])
            ax.legend(loc="upper right", fontsize=8)
        ax.set_ylabel(f"{LABELS[name]} ({unit})")
        _events(ax, res, label=ax is axes[0])
    axes[0].set_title(res.describe(wall_clock=False)[:110], fontsize=9)  # the same run, the same image
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0, res.t_end)
    return _save(fig, path)


# ---- verification (Figs. 8 and 9) -----------------------------------------------------------
def _verification(ver: Verification, path: Path, what: str) -> Path:
    fig, (ax,) = _figure(1)
    key = "v" if what == "v" else "phi"
    scale = 1.0 if key == "v" else 180 / math.pi
    styles = {"negligible": dict(color="C1", linestyle="--", linewidth=1.6),
              "real": dict(color="C2", linewidth=1.2)}
    labels = {"negligible": "6-DOF, negligible inertias $J_1..J_4$ = 1e-3 kg·m²",
              "real": "6-DOF, real inertias"}
    any_run = next(iter(ver.runs.values()))
    t = any_run.time
    ax.plot(t, ver.closed[key][:len(t)] * scale, color="k", linewidth=2.6, alpha=0.35,
            label="classical 2-DOF model, Eq. 13 (closed form)")
    for k, res in ver.runs.items():
        y = res["v_cart"] if key == "v" else res["swing_deg"]
        extra = ""
        if k in ver.agreement:
            a = ver.agreement[k]
            dev = a.v_error if key == "v" else a.phi_error
            extra = f" (max. deviation from Eq. 13: {dev:.2%} of its peak)"
        ax.plot(res.time, y, label=labels[k] + extra, **styles[k])
    ax.set_xlim(0, t[-1])
    ax.set_xlabel("time (s)")
    if key == "v":
        ax.set_ylabel("cart velocity (m/s)")
        ax.set_title(f"Fig. 8 - Verification: linear velocity of the cart (F = {ver.F:g} N)")
        ax.legend(loc="upper left", fontsize=8)
    else:
        ax.set_ylabel("swing angle (deg)")
        ax.set_title(f"Fig. 9 - Verification: swinging angle of the payload (F = {ver.F:g} N)")
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo - 0.45 * (hi - lo), hi)  # room for the legend below the swings
        ax.legend(loc="lower center", fontsize=8, ncol=1)
    return _save(fig, path)


def fig8_verification_velocity(ver: Verification, path: Path) -> Path:
    return _verification(ver, path, "v")


def fig9_verification_swing(ver: Verification, path: Path) -> Path:
    return _verification(ver, path, "phi")


# ---- co-simulation error ------------------------------------------------------------------
def error_vs_step(sw: Sweep, path: Path, default_step: float | None = None) -> Path:
    """Coupling error of each signal against the communication step, both orders."""
    fig, axes = _figure(1, height=6.0)
    ax = axes[0]
    markers = {"gauss-seidel": "o", "jacobi": "s"}
    lines = {"gauss-seidel": "-", "jacobi": "--"}
    finite = []
    for alg in ("gauss-seidel", "jacobi"):
        for k, name in enumerate(COMPARED):
            h, e = sw.series(alg, name)
            if not len(h):
                continue
            ok = np.isfinite(e) & (e > 0)
            finite.extend(e[ok])
            ax.plot(h[ok] * 1e3, e[ok], marker=markers[alg], linestyle=lines[alg], color=f"C{k}",
                    label=f"{LABELS[name]}, {alg}")
            bad = ~np.isfinite(e)
            if bad.any():
                ax.plot(h[bad] * 1e3, np.full(bad.sum(), np.nan), "x", color=f"C{k}")
    top = max(finite) if finite else 1.0
    for alg in ("gauss-seidel", "jacobi"):
        hs, es = sw.series(alg, COMPARED[0])
        for h in hs[~np.isfinite(es)]:
            ax.annotate("unstable", (h * 1e3, top), ha="center", va="bottom", fontsize=8, color="C3")
            ax.plot([h * 1e3], [top], "x", color="C3", markersize=9)
    for alg, style in (("gauss-seidel", "-"), ("jacobi", "--")):
        lim = sw.limits.get(alg, math.inf)
        if math.isfinite(lim):
            ax.axvline(lim * 1e3, color="C3", linestyle=style, linewidth=1.0, alpha=0.7,
                       label=f"stability limit, {alg}: {lim * 1e3:.3g} ms")
    if default_step:
        ax.axvline(default_step * 1e3, color="0.3", linestyle=":",
                   label=f"default step {default_step * 1e3:g} ms")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("communication step (ms)")
    ax.set_ylabel("max |co-simulation - monolithic| / range of the signal")
    ax.set_title(f"Co-simulation error against the communication step ({sw.scenario}, "
                 f"first {sw.stop_time:g} s)")
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    return _save(fig, path)


# ---- input shaping --------------------------------------------------------------------------
def shaper_sensitivity(path: Path, rope: float = 6.0, error: float = 0.2) -> Path:
    """The shapers' residual swing ratio V (1) against the rope length over its design value
    l/l_design (the swing frequency ratio r = sqrt(l_design/l)) and against r, for a shaper
    designed for an undamped pendulum on ``rope`` (m); the band of +-``error`` rope length shaded.
    docs/input_shaping.md shows it (docs/img/shaper_sensitivity.png)."""
    from railcart.physics import shaping

    w0 = shaping.pendulum_omega(rope)
    T = 2 * math.pi / w0
    fig, (a, b) = _figure(2, height=7.2)
    x = np.linspace(0.4, 2.6, 1101)  # l / l_design
    r = np.linspace(0.5, 1.5, 1001)
    for kind, style in (("none", dict(color="0.4", ls=":")), ("zv", dict(color="tab:blue")),
                        ("zvd", dict(color="tab:green")), ("ei", dict(color="tab:red"))):
        s = shaping.design(kind, w0)
        label = "none (unshaped)" if kind == "none" else \
            f"{kind.upper()}: {len(s.A)} impulses, delay {s.duration / T:g} T = {s.duration:.2f} s"
        a.plot(x, shaping.residual(s, w0 / np.sqrt(x)), label=label, **style)  # sqrt(g/l) at l = x rope
        b.plot(r, shaping.residual(s, r * w0), label=label, **style)
    for ax in (a, b):
        ax.axhline(shaping.EI_TOLERANCE, color="0.3", lw=0.8, ls="--")
        ax.set_ylabel("residual swing ratio V")
        ax.set_ylim(0, 1.05)
    a.annotate(f"V = {shaping.EI_TOLERANCE:g}", (x[-1], shaping.EI_TOLERANCE), xytext=(-2, 3),
               textcoords="offset points", ha="right", fontsize=8)
    a.axvspan(1 - error, 1 + error, color="tab:orange", alpha=0.15, label=f"rope length +-{error:.0%}")
    a.set_xlabel(f"rope length / design rope length (design: l = {rope:g} m, T = {T:.2f} s)")
    a.set_title("Input shapers designed for the rope length: residual swing against a wrong rope length",
                fontsize=10)
    a.legend(fontsize=8, loc="center right")
    b.set_xlabel("frequency ratio r = omega / omega_design = sqrt(l_design / l)")
    b.set_title("the classical sensitivity curves: ZV |cos(pi r/2)|, ZVD cos^2(pi r/2), EI <= 5 % over "
                "the widest band", fontsize=10)
    return _save(fig, path)
