"""A step's FMI calls alone: the three FMUs of the paper's case set up as the master sets them up
(``railcart.cosim.engine.fmus.Instance``), then the calls of each step in a bare loop of raw calls from
Python (``bench_fmi_calls``) and in a C loop (``bench_fmi_calls_c``, the bare C host): what a
master in Python, and one in C, cannot go below.
"""

from __future__ import annotations

from pathlib import Path

from . import keys as K
from .harness import SCENARIO, Measurement, load_average, measurement, timed


def _bare_system(fmu_dir: Path, t_end: float, log: list, opened: list):
    """The three FMUs of the paper's case set up as the master sets them up
    (railcart.cosim.engine.fmus.Instance,
    appended to opened), both motors on; returns a setup() giving (kept arrays, their addresses, the raw
    functions, the components) for a bare loop of a step's FMI calls."""
    from ctypes import addressof, c_double, c_int

    from railcart.cosim import load
    from railcart.cosim.engine.fmus import Instance, fmu_paths

    sc = load(SCENARIO)
    paths = fmu_paths(fmu_dir, build=False)

    def setup():
        cart = Instance(paths["RailCart"], "cart", log)
        opened.append(cart)
        motors = {}
        for role, d in sc.drives().items():
            motors[role] = m = Instance(paths["MotorCharacteristic"], role, log)
            opened.append(m)
            m.set(dict(d.values))
        cart.set({**sc.cart, **sc.initial})
        for inst in opened:
            inst.call("fmi2SetupExperiment", lambda i=inst: i.fmu.setupExperiment(
                tolerance=sc.tolerance, startTime=0.0, stopTime=t_end))
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
        tr, ho = motors["travel"], motors["hoist"]
        for m in (tr, ho):  # the schedule's start entry: both motors on
            m.set({"direction": 1, "w": 0.0})
        M = [tr.getter(["M"])()[0], ho.getter(["M"])()[0]]
        cart.set({"M1": M[0], "M2": M[1], "M1st": 0.0, "M2st": 0.0})
        for inst in opened:
            inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode)
            inst.stepping = True  # close() terminates, then frees
        keep = (cart.vr_array(["dq[1]", "dq[5]", "rope_length"]), (c_double * 3)(), tr.vr_array(["w"]),
                tr.vr_array(["M"]), cart.vr_array(["M1", "M2"]), (c_double * 2)(*M),
                ho.vr_array(["direction"]), (c_int * 1)(0), cart.vr_array(["M2st"]), (c_double * 1)(20000.0))
        a_vl, a_l, a_w, a_M, a_vc, a_c, a_vd, a_d, a_vb, a_b = map(addressof, keep)
        cg, cs, cd = cart.raw("fmi2GetReal"), cart.raw("fmi2SetReal"), cart.raw("fmi2DoStep")
        ts, tg, td = tr.raw("fmi2SetReal"), tr.raw("fmi2GetReal"), tr.raw("fmi2DoStep")
        hs, hg, hd = ho.raw("fmi2SetReal"), ho.raw("fmi2GetReal"), ho.raw("fmi2DoStep")
        hi = ho.raw("fmi2SetInteger")
        cc, tc, hc = cart.component, tr.component, ho.component
        addresses = (a_vl, a_l, a_w, a_M, a_vc, a_c, a_vd, a_d, a_vb, a_b)
        return keep, addresses, (cg, cs, cd, ts, tg, td, hs, hg, hd, hi), (cc, tc, hc), (cart, tr, ho)
    return setup


def _setup_and_go(setup, go, opened: list) -> tuple[int, float, float, float, float]:
    """setup() and go(its result), each timed; the instances in opened closed after. Returns
    go's step count, its wall and CPU time, and the setup's wall and CPU time (s)."""
    try:
        made, w0, c0 = timed(setup)
        n, wall, cpu = timed(lambda: go(made))
    finally:
        for inst in opened:
            inst.close()
    return n, wall, cpu, w0, c0


def _setup_note(wall: float) -> str:
    """The note of a row whose setup took wall s."""
    return f"setup (instantiate .. initialize) {wall:.2f} s of the wall time, excluded from the µs per step"


def bench_fmi_calls(fmu_dir: Path, h: float, t_end: float, path: str = K.HOT) -> Measurement:
    """A step's FMI calls alone, on the three FMUs of the paper's case set up as the master sets
    them up, in a bare loop of raw calls (int addresses, statuses checked): cart get dq[1], dq[5],
    rope_length; per motor set w, get M; cart set M1, M2; 3 doSteps; the hoist stop at
    rope_length <= 5 m by hand. What a Python master cannot go below (the master's own share is
    the co-simulation's step over this one). Built on railcart.cosim.engine.fmus.Instance."""
    load_ = load_average()
    log: list = []
    opened: list = []
    setup = _bare_system(fmu_dir, t_end, log, opened)

    def go(made):
        keep, (a_vl, a_l, a_w, a_M, a_vc, a_c, a_vd, a_d, a_vb, a_b), fns, (cc, tc, hc), _ = made
        cg, cs, cd, ts, tg, td, hs, hg, hd, hi = fns
        lean = keep[1]
        n = round(t_end / h)
        waiting = True
        for k in range(n):
            t = k * h
            if cg(cc, a_vl, 3, a_l) > 1:
                raise RuntimeError("FMI calls alone: fmi2GetReal failed")
            if waiting and lean[2] <= 5.0:
                waiting = False
                if hi(hc, a_vd, 1, a_d) > 1 or cs(cc, a_vb, 1, a_b) > 1:
                    raise RuntimeError("FMI calls alone: the hoist stop failed")
            if ts(tc, a_w, 1, a_l) > 1 or tg(tc, a_M, 1, a_c) > 1 or hs(hc, a_w, 1, a_l + 8) > 1 \
                    or hg(hc, a_M, 1, a_c + 8) > 1 or cs(cc, a_vc, 2, a_c) > 1:
                raise RuntimeError("FMI calls alone: an FMI call failed")
            if td(tc, t, h, 1) > 1 or hd(hc, t, h, 1) > 1 or cd(cc, t, h, 1) > 1:
                raise RuntimeError(f"FMI calls alone: fmi2DoStep failed at t = {t} s: "
                                   + "; ".join(str(r) for r in log[-3:]))
        return n

    n, wall, cpu, w0, c0 = _setup_and_go(setup, go, opened)
    label = f"FMI calls alone (the 9 of a step, raw ctypes, same 3 FMUs), h = {h * 1e3:g} ms" + \
        (", Python path" if path == K.PYTHON else "")
    return measurement(label, n, w0 + wall, c0 + cpu, t_end, fmus=3, setup_wall=w0, setup_cpu=c0, load=load_,
                       note=_setup_note(w0))


def bench_fmi_calls_c(fmu_dir: Path, h: float, t_end: float) -> Measurement | str:
    """The same FMI calls as bench_fmi_calls in a C loop (railcart.cosim.engine.cstream's library, one ctypes
    call for the whole run; the hoist stop at rope_length <= 5 m made from Python when the loop
    returns for it): what a master in C costs on these FMUs, the bare C host. A str: why not
    measured (no C stream library)."""
    from ctypes import c_double, c_int64

    from railcart.cosim.engine import cstream
    from railcart.cosim.engine import program as prog
    from railcart.cosim.results.recorder import Rows
    from railcart.cosim.scenarios.schedule import TIME_EPS

    lib = cstream.load()
    if lib is None:
        return cstream.unavailable_reason() or "no C stream library"
    load_ = load_average()
    log: list = []
    opened: list = []
    setup = _bare_system(fmu_dir, t_end, log, opened)
    count = (c_int64 * 1)()

    def program(made, waiting: bool):
        keep, (a_vl, a_l, a_w, a_M, a_vc, a_c, *_), fns, (cc, tc, hc), (cart, tr, ho) = made
        cg, cs, cd, ts, tg, td, hs, hg, hd, _ = fns
        p = prog.Program()
        p.call(cg, (cc, a_vl, 3, a_l), cart, "fmi2GetReal")
        if waiting:
            p.cond(keep[1], 2, "<=", 5.0)
        for f, comp, inst, args in ((ts, tc, tr, (a_w, 1, a_l)), (tg, tc, tr, (a_M, 1, a_c)),
                                    (hs, hc, ho, (a_w, 1, a_l + 8)), (hg, hc, ho, (a_M, 1, a_c + 8)),
                                    (cs, cc, cart, (a_vc, 2, a_c))):
            p.call(f, (comp, *args), inst, "fmi2GetReal" if f in (tg, hg) else "fmi2SetReal")
        for f, comp, inst in ((td, tc, tr), (hd, hc, ho), (cd, cc, cart)):
            p.step(f, comp, inst)
        return cstream.Runner(lib, p, p, h, t_end, float("inf"), TIME_EPS, [], 1 << 62, (c_double * 1)(),
                              count)

    def go(made):
        _, (*_, a_vd, a_d, a_vb, a_b), (_, cs, _, _, _, _, _, _, _, hi), (cc, _, hc), _ = made
        n = round(t_end / h)
        rows = Rows(1, 1)
        runner, k = program(made, True), 0
        while True:
            reason = runner.run(k, rows, n)
            k = runner.s.k
            if reason == prog.HIT:  # the hoist stop, then the loop without the condition
                if hi(hc, a_vd, 1, a_d) > 1 or cs(cc, a_vb, 1, a_b) > 1:
                    raise RuntimeError("bare C host: the hoist stop failed")
                runner = program(made, False)
                continue
            if reason != prog.STOP:
                raise RuntimeError(f"bare C host: the loop returned {prog.REASONS[reason]} at step {k}: "
                                   + "; ".join(str(r) for r in log[-3:]))
            return k

    n, wall, cpu, w0, c0 = _setup_and_go(setup, go, opened)
    return measurement(f"bare C host: the FMI calls alone in a C loop (cosim.cstream, same 3 FMUs), "
                       f"h = {h * 1e3:g} ms", n, w0 + wall, c0 + cpu, t_end, fmus=3, setup_wall=w0,
                       setup_cpu=c0, load=load_, note=_setup_note(w0))
