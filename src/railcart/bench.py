"""Benchmarks (issue 5): what one doStep and one co-simulation cost, against the floor and the baseline.

Everything is measured in one process run, back to back, so that the ratios hold on a
shared machine (absolute times do not):

1. floor: a trivial pythonfmu FMU (benchmarks/floor/Floor.py: one state, one input,
   explicit update) stepped by fmpy's FMU2Slave: set one input, doStep, get two outputs;
   and doStep alone;
2. RailCart.fmu alone, fmpy FMU2Slave, fed by recorded inputs (M1, M2, M1st, M2st of the
   paper's scenario, held over each step) at 1 ms and 10 ms: set four inputs, doStep,
   get dq[1] and dq[5] (what the master reads); beside it the C stepper alone
   (railcart.physics.compiled, one ctypes call per step, no FMI) on the same inputs;
3. the full co-simulation (cart and both motors, paper_start_lifting) at 1 ms and 10 ms
   through railcart.cosim.master.run;
4. baseline: the project's right-hand side (railcart.physics.cart.Cart.rhs) with the motor
   characteristics inside, handed to scipy.integrate.solve_ivp (LSODA, rtol 1e-6, the
   FMU's absolute tolerances), friction and schedule switches as solve_ivp events;
   accuracy of the baseline and of the co-simulation against the same monolithic model
   at rtol 1e-9 (LSODA; it agrees with DOP853 at rtol 1e-9 to 2e-7 of each signal's peak);
5. memory: peak RSS of a co-simulation run in a fresh subprocess, 10 s against 300 s
   simulated (10 ms step), and 300 s recording every 1 s; cost per simulated second.

Usage: ``python benchmarks/bench.py [--quick]`` (or ``railcart bench``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from railcart.system import CART_INPUTS as INPUT_NAMES

SCENARIO = "paper_start_lifting"
RTOL = 1e-6  # the FMU's default tolerance and the baseline's
REF_RTOL = 1e-9  # the tight reference
REF_METHOD = "LSODA"  # Radau at 1e-9 takes minutes here; DOP853 1.5 x longer, agreeing to 2e-7
GRID = 0.01  # s: the grid on which results are compared
#: compared signals: name in the Result / the monolithic table
SIGNALS = ("q[4]", "v_cart", "dq[1]", "q[6]", "rope_length", "M_coupling")

# targets of issue 5 on the 2-core machine
TARGET_RAILCART_OVER_FLOOR = 3.0  # at most, at 1 ms
TARGET_RTF = {1e-3: 25.0, 1e-2: 200.0}  # at least, full co-simulation of 30 s
TARGET_COSIM_OVER_BASELINE = 2.0  # at most, at 10 ms
TARGET_FLAT = 1.2  # cost per simulated second, 300 s / 10 s: at most this (flat within 20 %)

@dataclass
class Config:
    quick: bool = False
    repeats: int = 3  # rounds of the short measurements (floor, RailCart alone, C stepper): best kept
    t_sim: float = 30.0  # s simulated: RailCart alone, co-simulation, baseline
    floor_steps: int = 30000  # as many as RailCart at 1 ms over t_sim
    mem_short: float = 10.0
    mem_long: float = 300.0
    mem_step: float = 1e-2

    @classmethod
    def make(cls, quick: bool) -> Config:
        if quick:
            return cls(quick=True, repeats=1, t_sim=0.5, floor_steps=1000, mem_short=0.5, mem_long=2.0)
        return cls()


@dataclass
class Row:
    """One line of the table."""

    name: str
    steps: int  # communication steps
    wall: float  # s
    cpu: float  # s of this process (or of the child) in that time
    sim: float | None = None  # simulated time (s)
    fmus: int = 1  # doSteps per communication step
    note: str = ""
    setup_wall: float = 0.0  # s of wall time before the first step (instantiation, initialization), in wall
    setup_cpu: float = 0.0  # the same in CPU time, in cpu

    @property
    def us_step(self) -> float:
        """µs of wall time per communication step, setup excluded."""
        return (self.wall - self.setup_wall) / self.steps * 1e6 if self.steps else math.nan

    @property
    def us_step_cpu(self) -> float:
        """µs of CPU time per communication step, setup excluded: less sensitive to other processes."""
        return (self.cpu - self.setup_cpu) / self.steps * 1e6 if self.steps else math.nan

    @property
    def us_dostep(self) -> float:
        return self.us_step / self.fmus

    @property
    def rtf(self) -> float:
        return self.sim / self.wall if self.sim else math.nan


@dataclass
class Report:
    rows: dict[str, Row] = field(default_factory=dict)
    errors: dict[str, dict[str, float]] = field(default_factory=dict)  # run -> signal -> error
    memory: dict[str, dict] = field(default_factory=dict)
    info: dict[str, str] = field(default_factory=dict)
    targets: list[tuple[str, str, str]] = field(default_factory=list)  # target, measured, verdict
    round_ratios: list[float] = field(default_factory=list)  # RailCart 1 ms / floor, per round (wall)

    def add(self, key: str, row: Row) -> Row:
        self.rows[key] = row
        return row


class Progress:
    """Numbered progress lines on stdout (flushed), with the time each part took."""

    def __init__(self, total: int, out=None):
        self.total, self.k, self.out = total, 0, out or sys.stdout
        self.t0 = time.perf_counter()

    def start(self, what: str) -> None:
        self.k += 1
        self._t = time.perf_counter()
        print(f"[{self.k}/{self.total}] {what} ...", file=self.out, flush=True)

    def done(self, text: str = "") -> None:
        dt = time.perf_counter() - self._t
        print(f"      done in {dt:.1f} s{': ' + text if text else ''}", file=self.out, flush=True)


def _timed(fn: Callable[[], object]) -> tuple[object, float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


# ---- FMUs -------------------------------------------------------------------------------
def repo_root() -> Path | None:
    try:
        from railcart.fmi.builder import repo_root as root

        return root()
    except FileNotFoundError:
        return None


def floor_script(dest: Path) -> Path:
    """benchmarks/floor/Floor.py of the checkout (the floor FMU's one source), copied into dest."""
    root = repo_root()
    src = root / "benchmarks" / "floor" / "Floor.py" if root else None
    if src is None or not src.is_file():
        raise FileNotFoundError("benchmarks/floor/Floor.py not found: run the benchmarks from the "
                                "railcart checkout")
    return Path(shutil.copy(src, dest / "Floor.py"))


def prepare_fmus(tmp: Path, fmu_dir: str | Path | None, log=print) -> dict[str, Path]:
    """Floor.fmu built into tmp; RailCart.fmu and MotorCharacteristic.fmu copied from fmu_dir
    (default build/ of the checkout) when they are fresh there, else built into tmp.

    Copies: a rebuild of build/ by someone else during the run cannot touch what is measured."""
    from pythonfmu import FmuBuilder

    from railcart.cosim.fmus import MODELS, default_dir, ensure, stale

    src = Path(fmu_dir) if fmu_dir else default_dir()
    fresh = all((src / f"{m}.fmu").is_file() and (fmu_dir or stale(src / f"{m}.fmu", m) is None)
                for m in MODELS)
    out: dict[str, Path] = {}
    if fresh:
        for m in MODELS:
            out[m] = Path(shutil.copy(src / f"{m}.fmu", tmp / f"{m}.fmu"))
        log(f"      RailCart.fmu, MotorCharacteristic.fmu from {src} (up to date)")
    else:
        out.update(ensure(tmp, log=lambda *a: None))
        log(f"      RailCart.fmu, MotorCharacteristic.fmu built into {tmp} ({src} missing or out of date)")
    floor_dir = tmp / "floor"
    floor_dir.mkdir(exist_ok=True)
    out["Floor"] = Path(FmuBuilder.build_FMU(floor_script(floor_dir), dest=tmp))
    return out


class RawSlave:
    """fmpy FMU2Slave, instantiated and initialized, no wrapping: what a minimal master calls."""

    def __init__(self, fmu: Path, values: dict | None = None, tolerance: float | None = RTOL):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        self.dir = extract(str(fmu))
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=self.dir,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        self.s.instantiate()
        self.s.setupExperiment(tolerance=tolerance, startTime=0.0)
        for name, value in (values or {}).items():
            if types[name] == "Real":
                self.s.setReal([self.vr[name]], [float(value)])
            elif types[name] == "Boolean":
                self.s.setBoolean([self.vr[name]], [bool(value)])
            else:
                self.s.setInteger([self.vr[name]], [int(value)])
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def close(self) -> None:
        try:
            self.s.terminate()
            self.s.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


# ---- 1. floor ------------------------------------------------------------------------------
def bench_floor(fmu: Path, n: int, h: float = 1e-3) -> tuple[Row, Row]:
    x = RawSlave(fmu, tolerance=None)
    s, u, outs = x.s, [x.vr["u"]], [x.vr["x"], x.vr["y"]]
    setReal, doStep, getReal = s.setReal, s.doStep, s.getReal

    def full():
        for i in range(n):
            setReal(u, [1.0])
            doStep(i * h, h)
            getReal(outs)

    def dostep_only():
        for i in range(n, 2 * n):
            doStep(i * h, h)

    try:
        _, w1, c1 = _timed(full)
        if abs(getReal([x.vr["x"]])[0] - n * h) > 1e-6:
            raise RuntimeError("the floor FMU did not integrate x' = u")
        _, w2, c2 = _timed(dostep_only)
    finally:
        x.close()
    return (Row("floor: set 1 input + doStep + get 2 outputs", n, w1, c1, n * h),
            Row("floor: doStep alone", n, w2, c2, n * h))


# ---- 2. RailCart.fmu alone -------------------------------------------------------------------
def recorded_inputs(log=print, fmu_dir: Path | None = None, t_end: float = 30.0) -> tuple[dict, str]:
    """Columns time, M1, M2, M1st, M2st: examples/inputs/paper_start_lifting.csv when it exists,
    else recorded from a master run at 10 ms into a temporary file; and where they came from."""
    from railcart.cosim import load, run
    from railcart.cosim.result import read_csv

    root = repo_root()
    csv = root / "examples" / "inputs" / f"{SCENARIO}.csv" if root else None
    if csv is not None and csv.is_file():
        cols = read_csv(csv)
        if all(k in cols for k in ("time", *INPUT_NAMES)):
            return cols, f"{csv.relative_to(root)} ({len(cols['time'])} rows to {cols['time'][-1]:g} s)"
        log(f"      {csv} lacks columns {INPUT_NAMES}: recording instead")
    res = run(load(SCENARIO), step=1e-2, stop_time=t_end, fmu_dir=fmu_dir, progress=False,
              build=False).raise_for_status()
    with tempfile.TemporaryDirectory(prefix="railcart_inputs_") as d:
        path = res.write_inputs_csv(Path(d) / "inputs.csv", interval=None)
        cols = read_csv(path)
    return cols, f"recorded from a master run at 10 ms to {t_end:g} s (temporary file)"


def held_inputs(cols: dict, h: float, n: int) -> list[list[float]]:
    """The inputs of step k (from t_k = k h), zero-order hold of the recorded rows; the last
    row holds beyond the end of the record."""
    t = np.asarray(cols["time"])
    grid = np.arange(n) * h
    idx = np.clip(np.searchsorted(t, grid + 1e-9, side="right") - 1, 0, len(t) - 1)
    table = np.column_stack([np.asarray(cols[k], float)[idx] for k in INPUT_NAMES])
    return table.tolist()


def bench_railcart(fmu: Path, cart_values: dict, inputs: list[list[float]], h: float) -> tuple[Row, list]:
    x = RawSlave(fmu, cart_values)
    s = x.s
    ins = [x.vr[k] for k in INPUT_NAMES]
    outs = [x.vr["dq[1]"], x.vr["dq[5]"]]
    setReal, doStep, getReal = s.setReal, s.doStep, s.getReal
    n = len(inputs)

    def loop():
        last = None
        for i in range(n):
            setReal(ins, inputs[i])
            doStep(i * h, h)
            last = getReal(outs)
        return last

    try:
        last, wall, cpu = _timed(loop)
    finally:
        x.close()
    return Row(f"RailCart.fmu alone, h = {h * 1e3:g} ms: set 4 + doStep + get 2", n, wall, cpu, n * h), last


def bench_c_stepper(cart_values: dict, inputs: list[list[float]], h: float) -> tuple[Row, dict]:
    """The C stepper on the same inputs, in-process: the FMU's hot path minus FMI and Python layers."""
    from railcart.physics import compiled
    from railcart.physics.cart import Cart, Inputs
    from railcart.physics.integrate import CartState

    cart = Cart(cart_values)
    fast = compiled.CompiledStepper(cart, rtol=RTOL)
    st = CartState(0.0, cart.state_of(np.zeros(6), np.zeros(6)), [1, 1, 1], 1e-4)
    st.modes, st.y = cart.resolve_modes(st.y, Inputs(*inputs[0]), st.modes)
    fast.load_state(st, sum(cart.energy(st.y)))
    u, step, handle = fast.u, fast.c_step, fast.handle
    n = len(inputs)

    def loop():
        for i in range(n):
            u[:] = inputs[i]
            rc = step(handle, i * h, h)
            if rc > compiled.RC_OK_EVENTS:
                raise RuntimeError(f"C stepper: {fast.message()}")

    _, wall, cpu = _timed(loop)
    stats = fast.stats()
    return (Row(f"C stepper alone (ctypes, no FMI), h = {h * 1e3:g} ms", n, wall, cpu, n * h),
            {"internal_steps": stats["steps"] / n, "rejected": stats["rejected"] / n,
             "jacobians": stats["jacobians"] / n})


# ---- 3. co-simulation ---------------------------------------------------------------------
class LoopClock:
    """An override hook of the master (returns nothing, changes nothing) that notes the wall and
    CPU time of the first and the last communication point: the stepping loop alone."""

    signals = ()  # it reads no signal: the master's tight loop (Master.stream) keeps running

    def __init__(self, rss_every: int = 0):
        self.first = self.last = None
        self.rss_every, self.calls = rss_every, 0
        self.rss_start = self.rss_last = self.rss_max = 0  # kB, sampled every rss_every calls

    def __call__(self, t, signals):
        now = (time.perf_counter(), time.process_time())
        if self.first is None:
            self.first = now
        self.last = now
        if self.rss_every and self.calls % self.rss_every == 0:
            rss = _rss_kb()
            self.rss_start = self.rss_start or rss
            self.rss_last, self.rss_max = rss, max(self.rss_max, rss)
        self.calls += 1

    def loop(self) -> tuple[float, float]:
        return self.last[0] - self.first[0], self.last[1] - self.first[1]


def bench_cosim(fmu_dir: Path, h: float, t_end: float):
    """The master's run() as a user calls it (setup included: check_step, instantiation,
    initialization, freeing); the stepping loop timed apart by a LoopClock."""
    from railcart.cosim import load, run

    sc = load(SCENARIO)
    clock = LoopClock()
    res, wall, cpu = _timed(lambda: run(sc, step=h, stop_time=t_end, fmu_dir=fmu_dir, progress=None,
                                        build=False, override=clock).raise_for_status())
    lw, lc = clock.loop()
    return Row(f"co-simulation (cart + 2 motors), h = {h * 1e3:g} ms", res.steps, wall, cpu, t_end, fmus=3,
               setup_wall=wall - lw, setup_cpu=cpu - lc,
               note=f"{len(res)} rows recorded; setup (check_step, instantiate .. free) {wall - lw:.2f} s "
                    "of the wall time, excluded from the µs per step"), res


def bench_lean(fmu_dir: Path, h: float, t_end: float) -> tuple[Row, dict] | None:
    """What the master costs: the same three FMUs, set up by the master's own Master.initialize,
    then stepped by a minimal Gauss-Seidel loop straight on fmpy's FMU2Slave (9 FMI calls per
    step: cart getReal, per motor setReal w + getReal M, cart setReal, 3 doSteps; a direction
    only when it changes; no per-step dicts; the compared signals kept in a preallocated array).
    None when the scenario has time entries after 0 (the loop does not shorten steps)."""
    from railcart.cosim import load
    from railcart.cosim.master import SHAFT, Master, fmu_paths

    sc = load(SCENARIO)
    if any(e.at is not None and e.at > 0 for e in sc.schedule):
        return None
    conds = sorted({e.when.signal for e in sc.schedule if e.when is not None})
    names = ["dq[1]", "dq[5]", *[n for n in (*SIGNALS, *conds) if n not in ("dq[1]", "dq[5]")]]
    n = int(round(t_end / h))
    rec = np.empty((n + 1, len(names)))

    def go():
        m = Master(sc, fmu_paths(fmu_dir, build=False), h, "gauss-seidel")
        try:
            m.initialize(t_end)
            cart = m.cart.fmu
            get_cart, cart_vrs = cart.getReal, [m.cart.vr[k] for k in names]
            set_cart, in_vrs = cart.setReal, [m.cart.vr[k] for k in INPUT_NAMES]
            motors = [(role, mo.fmu, [mo.vr["w"]], [mo.vr["direction"]], [mo.vr["M"]],
                       names.index(SHAFT[role][0])) for role, mo in m.motors.items()]
            steps = [f.doStep for f in (*[mo.fmu for mo in m.motors.values()], cart)]
            sched = m.schedule
            armed = [e for e in sc.schedule if e.when is not None]
            direction = dict.fromkeys(m.motors)
            torque = {"travel": 0.0, "hoist": 0.0}
            for k in range(n + 1):
                t = k * h
                out = get_cart(cart_vrs)
                rec[k] = out
                if armed and len(sched.fired) < len(sc.schedule):
                    sched.update(t, {"time": t, **dict(zip(names, out))})
                st = sched.settings
                for role, fmu, w_vr, d_vr, M_vr, idx in motors:
                    d = int(getattr(st, role))
                    if d != direction[role]:
                        fmu.setInteger(d_vr, [d])
                        direction[role] = d
                    fmu.setReal(w_vr, [out[idx]])
                    torque[role] = fmu.getReal(M_vr)[0]
                set_cart(in_vrs, [torque["travel"], torque["hoist"], float(st.travel_brake),
                                  float(st.hoist_brake)])
                if k == n:
                    break
                for do in steps:
                    do(t, h)
            return dict(sched.fired)
        finally:
            m.close()

    fired, wall, cpu = _timed(go)
    sig = {"time": np.arange(n + 1) * h, **{k: rec[:, j] for j, k in enumerate(names)}}
    return Row(f"lean loop on fmpy, same 3 FMUs, h = {h * 1e3:g} ms", n, wall, cpu, t_end, fmus=3,
               note=f"events {_fired(fired)}; setup included (no check_step)"), sig


def warm_up(fmu_dir: Path) -> None:
    """One short co-simulation in this process: extraction, imports inside the FMUs."""
    from railcart.cosim import load, run

    run(load(SCENARIO), step=1e-2, stop_time=0.02, fmu_dir=fmu_dir, progress=False, build=False)


# ---- 4. baseline: solve_ivp on the project's right-hand side ----------------------------------
def monolithic(t_end: float, rtol: float = RTOL, method: str = "LSODA", grid: float = GRID,
               scenario=None) -> tuple[dict[str, np.ndarray], dict]:
    """The scenario in one solve_ivp integration per smooth segment: Cart.rhs with the motor
    characteristics of the state, friction (stick-slip) and schedule conditions as terminal
    events, the FMU's absolute tolerances. Returns the compared signals on the grid and stats.
    """
    from scipy.integrate import solve_ivp

    from railcart.cosim import load
    from railcart.cosim.schedule import Schedule
    from railcart.physics.cart import FRICTION_COORDS, I_V, STUCK, Cart, Inputs, ModelError
    from railcart.physics.integrate import nominal_scales

    sc = scenario or load(SCENARIO)
    values = sc.cart_values()
    cart = Cart(values, small_angle=bool(sc.cart.get("small_angle", False)))
    atol = rtol * nominal_scales(values)
    drives = sc.drives()
    phys = {r: d.physics() for r, d in drives.items()}

    def torque(role: str, w: float, direction: int) -> float:
        if direction == 0 or role not in drives:
            return 0.0
        p = phys[role]
        return float(p.evaluate(w, direction).M) if p is not None else direction * float(drives[role].torque)

    sched = Schedule(sc.schedule)
    q0 = [sc.initial.get(f"q[{i}]", 0.0) for i in range(1, 7)]
    dq0 = [sc.initial.get(f"dq[{i}]", 0.0) for i in range(1, 7)]
    y = cart.state_of(q0, dq0)

    def inputs_at(s, yy) -> Inputs:
        return Inputs(torque("travel", yy[I_V], s.travel), torque("hoist", yy[I_V + 4], s.hoist),
                      float(s.travel_brake), float(s.hoist_brake))

    def signal(name: str, yy, s, modes) -> float:
        if name.startswith("q["):
            return float(cart.q_of(yy)[int(name[2:-1]) - 1])
        if name.startswith("dq["):
            return float(yy[I_V + int(name[3:-1]) - 1])
        if name == "rope_length":
            return float(cart.rope_length(yy))
        return float(cart.outputs(yy, inputs_at(s, yy), modes)[name])

    def values_at(yy, s, modes) -> dict:
        out = cart.outputs(yy, inputs_at(s, yy), modes)
        out["time"] = 0.0
        return out

    sched.update(0.0, None)
    modes = [1, 1, 1]
    modes, y = cart.resolve_modes(y, inputs_at(sched.settings, y), modes)
    sched.update(0.0, values_at(y, sched.settings, modes))
    modes, y = cart.resolve_modes(y, inputs_at(sched.settings, y), modes)

    n_grid = int(round(t_end / grid))
    grid_t = np.arange(n_grid + 1) * grid
    Y = np.full((n_grid + 1, 15), np.nan)
    Y[0] = y
    t = 0.0
    stats = {"nfev": 0, "njev": 0, "segments": 0, "events": 0}
    while t < t_end - 1e-12:
        s = sched.settings
        mds = list(modes)

        def fun(tt, yy, s=s, mds=mds):
            return cart.rhs(yy, inputs_at(s, yy), mds)

        cache: dict = {}

        def g_all(tt, yy, s=s, mds=mds, cache=cache):
            key = (tt, yy.tobytes())
            if cache.get("key") != key:
                cache["key"] = key
                cache["g"] = cart.events(yy, inputs_at(s, yy), mds)
            return cache["g"]

        events, kinds = [], []
        for k in range(6):
            def ev(tt, yy, k=k):
                return g_all(tt, yy)[k]
            ev.terminal, ev.direction = True, -1
            events.append(ev)
            kinds.append(("model", k))
        for e in sc.schedule:
            if e.when is not None and sched._armed(e):
                c = e.when
                sign = -1.0 if c.op in ("<", "<=") else 1.0  # positive while the condition does not hold

                def ev(tt, yy, c=c, sign=sign, s=s, mds=mds):
                    return sign * (c.value - signal(c.signal, yy, s, mds))
                ev.terminal, ev.direction = True, -1
                events.append(ev)
                kinds.append(("entry", e))
        t_stop = t_end
        nt = sched.next_time(t)
        if nt is not None and nt < t_stop:
            t_stop = nt
        k0 = int(math.floor(t / grid + 1e-9)) + 1
        k1 = int(math.floor(t_stop / grid + 1e-9))
        t_eval = grid_t[k0:k1 + 1]
        sol = solve_ivp(fun, (t, t_stop), y, method=method, rtol=rtol, atol=atol, t_eval=t_eval,
                        events=events)
        stats["segments"] += 1
        stats["nfev"] += sol.nfev
        stats["njev"] += sol.njev
        if sol.status < 0:
            raise ModelError(f"solve_ivp {method} failed at t = {t:g} s: {sol.message}")
        if len(sol.t):
            i0 = int(round(sol.t[0] / grid))
            Y[i0:i0 + len(sol.t)] = sol.y.T
        if sol.status == 1:  # a terminal event
            hits = [(te[0], j) for j, te in enumerate(sol.t_events) if len(te)]
            t_ev, j = min(hits)
            y = sol.y_events[j][0].copy()
            t = float(t_ev)
            stats["events"] += 1
            kind, what = kinds[j]
            must_slip = {}
            if kind == "model":
                if what >= 3:
                    raise ModelError(cart.event_message(what, t, y))
                if modes[what] == STUCK:
                    must_slip[what] = cart.breakaway_direction(y, inputs_at(s, y), modes, what)
            else:
                sched.fired[what.name] = t
                sched.settings.apply(what)
                sched.update(t, {**values_at(y, sched.settings, modes), "time": t})
            modes, y = cart.resolve_modes(y, inputs_at(sched.settings, y), modes, must_slip)
        else:
            t = t_stop
            y = sol.y[:, -1].copy() if len(sol.t) and abs(sol.t[-1] - t_stop) < 1e-12 else \
                _final_state(sol, fun, t_stop)
            if t < t_end - 1e-12:
                sched.update(t, {**values_at(y, sched.settings, modes), "time": t})
                modes, y = cart.resolve_modes(y, inputs_at(sched.settings, y), modes)
        for jj, c in enumerate(FRICTION_COORDS):  # held exactly, not to rounding
            if modes[jj] == STUCK:
                y[I_V + c] = 0.0
    stats["fired"] = {k: round(v, 6) for k, v in sched.fired.items()}
    return _signals(cart, values, grid_t, Y), stats


def _final_state(sol, fun, t_stop):
    raise RuntimeError(f"solve_ivp ended at t = {sol.t[-1] if len(sol.t) else '?'} without t_eval at "
                       f"{t_stop}")  # t_stop is always on t_eval or a time entry; keep it strict


def _signals(cart, values: dict, t: np.ndarray, Y: np.ndarray) -> dict[str, np.ndarray]:
    """The compared signals from states (rows of Y)."""
    from railcart.physics.cart import I_V

    th1, th2, th3, q4, q5, q6 = Y[:, :6].T
    v = Y[:, I_V:I_V + 6].T
    return {"time": t, "q[4]": q4, "v_cart": v[3], "dq[1]": v[0], "q[6]": q6,
            "rope_length": values["L"] - values["R"] * q5,
            "M_coupling": values["c1"] * th1 + values["b1"] * (v[0] - v[1])}


def errors(run: dict, ref: dict, grid: float = GRID) -> dict[str, float]:
    """Max |run - ref| on the grid points of ref, relative to the signal's peak |ref|."""
    t = np.asarray(run["time"])
    k = np.round(t / grid)
    on = np.abs(t - k * grid) < 1e-9
    idx = k[on].astype(int)
    keep = idx < len(ref["time"])
    rows = np.flatnonzero(on)[keep]
    idx = idx[keep]
    out = {}
    for name in SIGNALS:
        a = np.asarray(run[name])[rows]
        b = np.asarray(ref[name])[idx]
        scale = float(np.nanmax(np.abs(ref[name]))) or 1.0
        out[name] = float(np.nanmax(np.abs(a - b)) / scale)
    out["max"] = max(out.values())
    return out


# ---- 5. memory ---------------------------------------------------------------------------------
def _rss_kb(field: str = "VmRSS") -> int:
    """Resident set size (or VmHWM: its peak) of this process in kB, from /proc/self/status."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _peak_kb() -> int:
    """Peak RSS of this process image: VmHWM. getrusage's ru_maxrss is not used for it: Linux carries
    the parent's high-water mark over fork and exec, so a child of a 250 MB parent reports >= 250 MB."""
    return _rss_kb("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def memory_child(t_end: float, h: float, fmu_dir: str, interval: float | None) -> dict:
    """In a fresh process: one co-simulation run; peak RSS, RSS before it (after the imports),
    wall and CPU time of the run and of its stepping loop."""
    from railcart.cosim import load, run

    sc = load(SCENARIO)
    if interval:
        sc = sc.replace(output_interval=interval)
    before = _rss_kb()
    clock = LoopClock(rss_every=250)
    (res, wall, cpu) = _timed(lambda: run(sc, step=h, stop_time=t_end, fmu_dir=fmu_dir, progress=False,
                                          build=False, override=clock).raise_for_status())
    peak = _peak_kb()
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    lw, lc = clock.loop()
    return {"t_end": t_end, "h": h, "interval": interval, "rows": len(res), "columns": len(res.names),
            "table_bytes": int(res.table.nbytes), "steps": res.steps, "wall": wall, "cpu": cpu,
            "loop_wall": lw, "loop_cpu": lc, "rss_before_kb": before, "peak_kb": peak,
            "rss_loop_start_kb": clock.rss_start, "rss_loop_end_kb": clock.rss_last,
            "rss_loop_max_kb": clock.rss_max, "rss_after_kb": _rss_kb(), "ru_maxrss_kb": maxrss}


def bench_memory(fmu_dir: Path, t_end: float, h: float, interval: float | None = None) -> dict:
    cmd = [sys.executable, "-m", "railcart.bench", "--memory-child", f"{t_end!r},{h!r},{interval or 0!r}",
           "--fmu-dir", str(fmu_dir)]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"memory run failed: {out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---- the run ----------------------------------------------------------------------------------
def _load() -> str:
    return "load average {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def machine_info() -> dict[str, str]:
    info = {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "cores": str(os.cpu_count()),
            "load": _load(), "python": sys.version.split()[0]}
    root = repo_root()
    if root is not None:
        try:
            rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                 capture_output=True, text=True).stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True).stdout.strip()
            info["commit"] = rev + (" (with uncommitted changes)" if dirty else "")
        except OSError:
            pass
    try:
        import fmpy
        import pythonfmu
        import scipy

        info["versions"] = f"fmpy {fmpy.__version__}, pythonfmu {pythonfmu.__version__}, " \
                           f"scipy {scipy.__version__}, numpy {np.__version__}"
    except (ImportError, AttributeError):
        pass
    return info


LOOSE_RTOLS = (1e-4, 1e-3)  # the baseline also at these, for the comparison at equal accuracy


def _best(rows: list[Row]) -> Row:
    """The round with the least CPU time (the least disturbed by other processes)."""
    return min(rows, key=lambda r: r.cpu)


def measure(cfg: Config, fmu_dir: str | Path | None = None, out=None) -> Report:
    from railcart.cosim import load

    out = out or sys.stdout
    rep = Report(info=machine_info())
    pr = Progress(9, out)
    T = cfg.t_sim
    sc = load(SCENARIO)
    cart_values = sc.cart_values()
    with tempfile.TemporaryDirectory(prefix="railcart_bench_") as tmpname:
        tmp = Path(tmpname)
        pr.start("FMUs: Floor.fmu built; RailCart.fmu and MotorCharacteristic.fmu")
        fmus = prepare_fmus(tmp, fmu_dir, log=lambda m: print(m, file=out, flush=True))
        cosim_dir = tmp / "cosim"
        cosim_dir.mkdir()
        for m in ("RailCart", "MotorCharacteristic"):
            shutil.copy(fmus[m], cosim_dir / f"{m}.fmu")
        pr.done()

        pr.start("recorded inputs of the paper's scenario")
        cols, source = recorded_inputs(fmu_dir=cosim_dir, t_end=T)
        rep.info["inputs"] = source
        pr.done(source)

        pr.start(f"floor ({cfg.floor_steps} steps), RailCart.fmu alone and the C stepper alone ({T:g} s at "
                 f"1 ms and 10 ms), {cfg.repeats} interleaved round(s), the least disturbed kept")
        ins = {h: held_inputs(cols, h, int(round(T / h))) for h in (1e-3, 1e-2)}
        rounds: dict[str, list[Row]] = {}
        stats = {}
        for k in range(cfg.repeats):
            full, alone = bench_floor(fmus["Floor"], cfg.floor_steps)
            rounds.setdefault("floor", []).append(full)
            rounds.setdefault("floor_dostep", []).append(alone)
            for h in (1e-3, 1e-2):
                row, _ = bench_railcart(fmus["RailCart"], sc.cart, ins[h], h)
                rounds.setdefault(f"railcart_{h:g}", []).append(row)
                crow, stats[h] = bench_c_stepper(cart_values, ins[h], h)
                rounds.setdefault(f"c_{h:g}", []).append(crow)
            rep.round_ratios.append(rounds["railcart_0.001"][-1].us_step / full.us_step)
            print(f"      round {k + 1}: floor {full.us_step:.1f} µs, RailCart 1 ms "
                  f"{rounds['railcart_0.001'][-1].us_step:.1f} µs per step", file=out, flush=True)
        for key, rows in rounds.items():
            rep.add(key, _best(rows))
        for h, st in stats.items():
            rep.rows[f"c_{h:g}"].note = (f"{st['internal_steps']:.2f} internal steps, {st['rejected']:.3f} "
                                         f"rejected, {st['jacobians']:.2f} Jacobians per step")
        pr.done()

        warm_up(cosim_dir)
        cosim, lean_sig = {}, {}
        for h in (1e-3, 1e-2):
            pr.start(f"co-simulation, {T:g} s at {h * 1e3:g} ms ({int(round(T / h))} communication steps); "
                     "the same FMUs in a lean loop")
            row, res = bench_cosim(cosim_dir, h, T)
            rep.add(f"cosim_{h:g}", row)
            cosim[h] = res
            lean = bench_lean(cosim_dir, h, T)
            if lean is not None:
                rep.add(f"lean_{h:g}", lean[0])
                lean_sig[h] = lean[1]
            pr.done(f"{row.us_step:.0f} µs per communication step, real-time factor {row.rtf:.1f}"
                    + (f"; lean loop {lean[0].us_step:.0f} µs" if lean else ""))

        pr.start(f"baseline: solve_ivp LSODA on Cart.rhs + motors, {T:g} s, rtol {RTOL:g} "
                 f"(and {', '.join(f'{r:g}' for r in LOOSE_RTOLS)})")
        base = {}
        for rtol in (RTOL, *LOOSE_RTOLS):
            (sig, st), wall, cpu = _timed(lambda r=rtol: monolithic(T, r, "LSODA"))
            key = "baseline" if rtol == RTOL else f"baseline_{rtol:g}"
            rep.add(key, Row(f"baseline: solve_ivp LSODA rtol {rtol:g}, Cart.rhs + motors", 0, wall, cpu, T,
                             note=f"{st['nfev']} RHS calls, {st['njev']} Jacobians, "
                                  f"{st['segments']} segments"))
            base[rtol] = (sig, st)
        pr.done(f"rtol {RTOL:g}: {rep.rows['baseline'].wall:.1f} s")

        pr.start(f"tight reference: solve_ivp {REF_METHOD} rtol {REF_RTOL:g}, {T:g} s")
        (ref, rstats), rwall, rcpu = _timed(lambda: monolithic(T, REF_RTOL, REF_METHOD))
        rep.add("reference", Row(f"tight reference: solve_ivp {REF_METHOD} rtol {REF_RTOL:g}", 0,
                                 rwall, rcpu, T,
                                 note=f"{rstats['nfev']} RHS calls, {rstats['segments']} segments"))
        for rtol, (sig, _) in base.items():
            rep.errors[f"baseline LSODA rtol {rtol:g}"] = errors(sig, ref)
        for h, res in cosim.items():
            rep.errors[f"co-simulation {h * 1e3:g} ms"] = errors(res.to_dict(), ref)
        for h, sig in lean_sig.items():
            rep.errors[f"lean loop {h * 1e3:g} ms"] = errors(sig, ref)
        rep.info["events"] = ("reference " + _fired(rstats["fired"]) + "; baseline "
                              + _fired(base[RTOL][1]["fired"]) + "; co-simulation "
                              + "; ".join(f"{h * 1e3:g} ms {_fired(r.event_times())}"
                                          for h, r in cosim.items()))
        pr.done(f"{rwall:.1f} s")

        mem_runs = [("short", cfg.mem_short, None), ("long", cfg.mem_long, None),
                    ("long, recorded every 1 s", cfg.mem_long, 1.0)]
        pr.start(f"memory and cost per simulated second: co-simulation at {cfg.mem_step * 1e3:g} ms in fresh "
                 f"processes, {cfg.mem_short:g} s, {cfg.mem_long:g} s, {cfg.mem_long:g} s recorded every 1 s")
        for key, t_end, interval in mem_runs:
            rep.memory[key] = bench_memory(cosim_dir, t_end, cfg.mem_step, interval)
            print(f"      {key}: peak RSS {rep.memory[key]['peak_kb'] / 1024:.0f} MB, "
                  f"{rep.memory[key]['wall']:.1f} s", file=out, flush=True)
        pr.done()

        pr.start("verdicts")
        rep.info["load_after"] = _load()
        rep.targets = verdicts(rep)
        pr.done()
    return rep


def _fired(times: dict) -> str:
    return ", ".join(f"{k} at {v:.6g} s" for k, v in times.items())


def equal_accuracy_baseline(rep: Report, h: float = 1e-2) -> tuple[str, Row]:
    """The cheapest baseline whose max error is at most the co-simulation's at step h."""
    target = rep.errors[f"co-simulation {h * 1e3:g} ms"]["max"]
    cands = [(rep.rows["baseline" if r == RTOL else f"baseline_{r:g}"], r) for r in (RTOL, *LOOSE_RTOLS)
             if rep.errors[f"baseline LSODA rtol {r:g}"]["max"] <= target]
    if not cands:
        return f"{RTOL:g}", rep.rows["baseline"]
    row, r = min(cands, key=lambda c: c[0].wall)
    return f"{r:g}", row


def verdicts(rep: Report) -> list[tuple[str, str, str]]:
    r = rep.rows
    out = []

    def verdict(ok: bool, by: str) -> str:
        return "met" if ok else f"MISSED ({by})"

    best = r["railcart_0.001"].us_step / r["floor"].us_step
    ratio = float(np.median(rep.round_ratios)) if rep.round_ratios else best
    target = TARGET_RAILCART_OVER_FLOOR
    out.append((f"RailCart step (set 4, doStep, get 2) at 1 ms <= {target:g} x floor step",
                f"{ratio:.2f} x: median of the per-round ratios "
                f"({', '.join(f'{x:.2f}' for x in rep.round_ratios)}); best rounds {best:.2f} x",
                verdict(ratio <= target, f"{ratio / target:.2f} x over")))
    for h, target in TARGET_RTF.items():
        row = r[f"cosim_{h:g}"]
        rtf = row.rtf
        rtf_cpu = row.sim / row.cpu
        out.append((f"co-simulation of {row.sim:g} s at {h * 1e3:g} ms >= {target:g} x real time",
                    f"{rtf:.2f} x (per CPU second {rtf_cpu:.2f} x)",
                    verdict(rtf >= target, f"{target / rtf:.0f} x too slow")))
    cb = r["cosim_0.01"].wall / r["baseline"].wall
    cb_cpu = r["cosim_0.01"].cpu / r["baseline"].cpu
    eb = rep.errors[f"baseline LSODA rtol {RTOL:g}"]["max"]
    ec = rep.errors["co-simulation 10 ms"]["max"]
    out.append((f"co-simulation at 10 ms <= {TARGET_COSIM_OVER_BASELINE:g} x baseline (LSODA rtol {RTOL:g})",
                f"{cb:.2f} x (CPU {cb_cpu:.2f} x); max errors: co-simulation {ec:.1e}, baseline {eb:.1e}",
                verdict(cb <= TARGET_COSIM_OVER_BASELINE, f"{cb / TARGET_COSIM_OVER_BASELINE:.2f} x over")))
    rt, eq = equal_accuracy_baseline(rep)
    ce = r["cosim_0.01"].wall / eq.wall
    out.append((f"the same at equal accuracy (cheapest LSODA rtol in {RTOL:g}, "
                f"{', '.join(f'{x:g}' for x in LOOSE_RTOLS)} with error <= the co-simulation's)",
                f"rtol {rt}: {ce:.2f} x", verdict(ce <= TARGET_COSIM_OVER_BASELINE,
                                                  f"{ce / TARGET_COSIM_OVER_BASELINE:.2f} x over")))
    ms, ml = rep.memory["short"], rep.memory["long"]
    ls, ll = ms["loop_cpu"] / ms["t_end"], ml["loop_cpu"] / ml["t_end"]
    ws, wl = ms["wall"] / ms["t_end"], ml["wall"] / ml["t_end"]
    out.append((f"cost per simulated second flat from {ms['t_end']:g} s to {ml['t_end']:g} s "
                f"(at 10 ms; ratio <= {TARGET_FLAT:g})",
                f"stepping loop {ls * 1e3:.0f} -> {ll * 1e3:.0f} CPU ms per simulated s ({ll / ls:.2f} x); "
                f"whole run with its setup {ws * 1e3:.0f} -> {wl * 1e3:.0f} wall ms ({wl / ws:.2f} x)",
                verdict(ll / ls <= TARGET_FLAT, f"{ll / ls:.2f} x")))
    thin = rep.memory["long, recorded every 1 s"]

    def grow(m):  # MB from the first to the last communication point
        return (m["rss_loop_end_kb"] - m["rss_loop_start_kb"]) / 1024

    per_row = grow(ml) * 2**20 / ml["rows"]
    table_row = ml["table_bytes"] / ml["rows"]
    ok = grow(thin) <= 2.0  # MB: with the recording thinned out, no growth beyond noise
    out.append(("memory does not grow beyond the recorded results",
                f"RSS during the stepping loop grows {grow(ms):.1f} MB ({ms['t_end']:g} s), "
                f"{grow(ml):.1f} MB ({ml['t_end']:g} s, {ml['rows']} rows: {per_row:.0f} B per recorded row, "
                f"the final table keeps {table_row:.0f} B), {grow(thin):.1f} MB ({thin['t_end']:g} s "
                f"recorded every 1 s); peak RSS {ms['peak_kb'] / 1024:.0f} / {ml['peak_kb'] / 1024:.0f} / "
                f"{thin['peak_kb'] / 1024:.0f} MB",
                verdict(ok, f"{grow(thin):.1f} MB growth with the recording thinned out")
                + (f"; the growth is the recording: {per_row / table_row:.1f} x the final table while "
                   "the master collects rows as dicts" if ok and per_row > 1.5 * table_row else "")))
    return out


# ---- output ---------------------------------------------------------------------------------
def _f(x: float, fmt: str) -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


def table(rep: Report) -> str:
    """The results as Markdown tables and lists."""
    lines = ["| measurement | steps | wall s | CPU/wall | µs per comm. step | CPU µs per comm. step | "
             "µs per doStep | real-time factor |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rep.rows.values():
        lines.append(f"| {row.name} | {row.steps or '-'} | {row.wall:.3f} | {row.cpu / row.wall:.2f} | "
                     f"{_f(row.us_step, '.2f')} | {_f(row.us_step_cpu, '.2f')} | "
                     f"{_f(row.us_dostep, '.2f')} | {_f(row.rtf, '.2f')} |")
    r = rep.rows
    rt, eq = equal_accuracy_baseline(rep)
    rc1, fl = r["railcart_0.001"], r["floor"]
    lines += ["", "Ratios (same run; wall, CPU in brackets; the rows above are each the least disturbed "
                  "of the rounds):",
              f"- RailCart/floor (set, doStep, get) at 1 ms, per round: "
              f"{', '.join(f'{x:.2f}' for x in rep.round_ratios)}",
              f"- RailCart/floor (set, doStep, get) at 1 ms, best rounds: {rc1.us_step / fl.us_step:.2f} "
              f"({rc1.us_step_cpu / fl.us_step_cpu:.2f}); at 10 ms: "
              f"{r['railcart_0.01'].us_step / r['floor'].us_step:.2f} "
              f"({r['railcart_0.01'].us_step_cpu / r['floor'].us_step_cpu:.2f})",
              f"- C stepper share of the RailCart step: 1 ms "
              f"{r['c_0.001'].us_step_cpu / r['railcart_0.001'].us_step_cpu:.0%}, 10 ms "
              f"{r['c_0.01'].us_step_cpu / r['railcart_0.01'].us_step_cpu:.0%}",
              f"- co-simulation/baseline (LSODA rtol {RTOL:g}): 1 ms "
              f"{r['cosim_0.001'].wall / r['baseline'].wall:.2f} "
              f"({r['cosim_0.001'].cpu / r['baseline'].cpu:.2f}); "
              f"10 ms {r['cosim_0.01'].wall / r['baseline'].wall:.2f} "
              f"({r['cosim_0.01'].cpu / r['baseline'].cpu:.2f})",
              f"- co-simulation at 10 ms / baseline at equal accuracy (rtol {rt}): "
              f"{r['cosim_0.01'].wall / eq.wall:.2f} ({r['cosim_0.01'].cpu / eq.cpu:.2f})",
              f"- co-simulation communication step / (3 x floor step): 1 ms "
              f"{r['cosim_0.001'].us_step / (3 * r['floor'].us_step):.1f}; 10 ms "
              f"{r['cosim_0.01'].us_step / (3 * r['floor'].us_step):.1f}",
              f"- co-simulation communication step / RailCart.fmu alone step: 1 ms "
              f"{r['cosim_0.001'].us_step / r['railcart_0.001'].us_step:.1f}; 10 ms "
              f"{r['cosim_0.01'].us_step / r['railcart_0.01'].us_step:.1f}"]
    if "lean_0.001" in r:
        lines.append(f"- co-simulation step / lean loop step (the master's own share): 1 ms "
                     f"{r['cosim_0.001'].us_step / r['lean_0.001'].us_step:.2f}; 10 ms "
                     f"{r['cosim_0.01'].us_step / r['lean_0.01'].us_step:.2f}")
    notes = [f"- {row.name}: {row.note}" for row in rep.rows.values() if row.note]
    if notes:
        lines += ["", "Notes:", *notes]
    lines += ["", f"Accuracy: max |x - x_ref| / max |x_ref| on the {GRID * 1e3:g} ms grid against the tight "
                  "reference:", "",
              "| run | " + " | ".join(SIGNALS) + " | max |", "|---|" + "---:|" * (len(SIGNALS) + 1)]
    for name, err in rep.errors.items():
        lines.append(f"| {name} | " + " | ".join(f"{err[s]:.1e}" for s in (*SIGNALS, "max")) + " |")
    lines += ["", "Memory and cost per simulated second (co-simulation at 10 ms, each in a fresh process; "
                  "peak RSS: VmHWM of /proc/self/status):", "",
              "| run | simulated s | rows x columns | table MB | RSS before the run MB | RSS at the first / "
              "last communication point MB | peak RSS MB | wall s (whole run) | wall ms per simulated s | "
              "loop CPU ms per simulated s |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for key, m in rep.memory.items():
        lines.append(f"| {key} | {m['t_end']:g} | {m['rows']} x {m['columns']} | "
                     f"{m['table_bytes'] / 2**20:.1f} | {m['rss_before_kb'] / 1024:.0f} | "
                     f"{m['rss_loop_start_kb'] / 1024:.0f} / {m['rss_loop_end_kb'] / 1024:.0f} | "
                     f"{m['peak_kb'] / 1024:.0f} | {m['wall']:.1f} | "
                     f"{m['wall'] / m['t_end'] * 1e3:.0f} | {m['loop_cpu'] / m['t_end'] * 1e3:.0f} |")
    lines += ["", "Targets (issue 5):", "", "| target | measured | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rep.targets]
    return "\n".join(lines)


def header(rep: Report) -> str:
    i = rep.info
    return "\n".join(f"- {k}: {v}" for k, v in i.items())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="railcart bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="short runs (0.5 s simulated, memory 0.5 s against 2 s): a smoke test, "
                         "not the figures")
    ap.add_argument("--fmu-dir", help="RailCart.fmu and MotorCharacteristic.fmu to measure "
                                      "(default: build/ when up to date, else built into a temporary folder)")
    ap.add_argument("--json", help="also write the figures as JSON to this file")
    ap.add_argument("--memory-child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child:
        t_end, h, interval = (float(x) for x in args.memory_child.split(","))
        print(json.dumps(memory_child(t_end, h, args.fmu_dir, interval or None)))
        return 0
    cfg = Config.make(args.quick)
    print(f"railcart bench{' --quick' if cfg.quick else ''}: {os.cpu_count()} cores, "
          + _load(), flush=True)
    rep = measure(cfg, args.fmu_dir)
    print()
    print(header(rep))
    print()
    print(table(rep))
    if args.json:
        Path(args.json).write_text(json.dumps({"info": rep.info, "rows": {k: {**vars(r), "us_step": r.us_step,
                                               "rtf": r.rtf} for k, r in rep.rows.items()},
                                               "errors": rep.errors, "memory": rep.memory,
                                               "round_ratios": rep.round_ratios,
                                               "targets": rep.targets}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
