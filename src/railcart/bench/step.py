"""The step of RailCart.fmu alone: the floor (a trivial pythonfmu FMU), RailCart.fmu through fmpy
and through raw ctypes calls, the compiled stepper alone through ctypes, and the rows of the C
hosts' measurements (``railcart.bench.hosts.CHosts``), on the recorded inputs of the paper's case.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from railcart.system import CART_INPUTS as INPUT_NAMES

from . import keys as K
from .harness import RTOL, CtypesSlave, Measurement, RawSlave, load_average, measurement, timed


def bench_floor(fmu: Path, n: int, h: float = 1e-3) -> tuple[Measurement, Measurement]:
    """Floor.fmu through fmpy: set 1 input, doStep, get 2 outputs; and doStep alone."""
    load = load_average()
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
        _, w1, c1 = timed(full)
        if abs(getReal([x.vr["x"]])[0] - n * h) > 1e-6:
            raise RuntimeError("the floor FMU did not integrate x' = u")
        _, w2, c2 = timed(dostep_only)
    finally:
        x.close()
    return (measurement("floor: set 1 input + doStep + get 2 outputs (fmpy)", n, w1, c1, n * h, load=load),
            measurement("floor: doStep alone (fmpy)", n, w2, c2, n * h, load=load))


def bench_railcart(fmu: Path, cart_values: dict, inputs: list[list[float]],
                   h: float) -> tuple[Measurement, list]:
    """RailCart.fmu alone through fmpy's FMU2Slave: set 4 inputs, doStep, get dq[1] and dq[5]."""
    load = load_average()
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
        last, wall, cpu = timed(loop)
    finally:
        x.close()
    return measurement(f"RailCart.fmu alone, h = {h * 1e3:g} ms: set 4 + doStep + get 2 (fmpy)", n, wall, cpu,
                       n * h, load=load), last


def bench_railcart_ctypes(fmu: Path, cart_values: dict, inputs: list[list[float]], h: float
                          ) -> tuple[Measurement, list[float]]:
    """RailCart.fmu alone through raw ctypes calls from Python: per step fmi2SetReal (4),
    fmi2DoStep, fmi2GetReal (dq[1], v_cart), what Python cannot go below: the FMU's function
    pointers without argtypes (ctypes converts nothing), every argument a ctypes object made
    before the loop (the component, the value references, each step's row of one input table and
    its time). Returns the row and the last dq[1], v_cart."""
    from ctypes import CFUNCTYPE, c_double, c_int, c_size_t, c_void_p, cast

    load = load_average()
    n = len(inputs)
    x = CtypesSlave(fmu, cart_values, inputs=dict(zip(INPUT_NAMES, inputs[0])))
    inst = x.inst
    vr_in, vr_out = inst.vr_array(list(INPUT_NAMES)), inst.vr_array(["dq[1]", "v_cart"])
    table = (c_double * (4 * n))(*[v for row in inputs for v in row])
    y = (c_double * 2)()

    def untyped(function: str):
        fn = cast(inst.raw(function), CFUNCTYPE(c_int))
        fn.argtypes = None
        return fn

    set_real, do_step, get_real = (untyped(f) for f in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"))
    comp, four, two, yes, h_ = c_void_p(inst.component), c_size_t(4), c_size_t(2), c_int(1), c_double(h)
    a_in, a_out, a_y = (c_void_p(ctypes.addressof(a)) for a in (vr_in, vr_out, y))
    rows = [c_void_p(ctypes.addressof(table) + 32 * i) for i in range(n)]
    times = [c_double(i * h) for i in range(n)]

    def loop():
        for i in range(n):
            if set_real(comp, a_in, four, rows[i]) > 1 or do_step(comp, times[i], h_, yes) > 1 \
                    or get_real(comp, a_out, two, a_y) > 1:
                raise RuntimeError(f"RailCart.fmu (ctypes): an FMI call failed at step {i}: "
                                   + "; ".join(str(r) for r in x.log[-3:]))

    try:
        _, wall, cpu = timed(loop)
    finally:
        x.close()
    return measurement(f"RailCart.fmu alone, h = {h * 1e3:g} ms: set 4 + doStep + get 2 (ctypes from Python)",
                       n, wall, cpu, n * h, load=load), [y[0], y[1]]


def bench_c_stepper(cart_values: dict, inputs: list[list[float]], h: float) -> tuple[Measurement, dict]:
    """The C stepper on the same inputs, in-process: the FMU's hot path minus FMI and Python layers."""
    from railcart.physics import compiled
    from railcart.physics.cart import Cart, Inputs
    from railcart.physics.integrate import CartState

    load = load_average()
    cart = Cart(cart_values)
    fast = compiled.CompiledStepper(cart, rtol=RTOL)
    st = CartState.start(cart, inputs=Inputs(*inputs[0]))
    fast.load_state(st, sum(cart.energy(st.y)))
    u, step, handle = fast.u, fast.c_step, fast.handle
    n = len(inputs)

    def loop():
        for i in range(n):
            u[:] = inputs[i]
            rc = step(handle, i * h, h)
            if rc > compiled.RC_OK_EVENTS:
                raise RuntimeError(f"C stepper: {fast.message()}")

    _, wall, cpu = timed(loop)
    stats = fast.stats()
    return (measurement(f"C stepper alone (ctypes, no FMI), h = {h * 1e3:g} ms", n, wall, cpu, n * h,
                        load=load),
            {"internal_steps": stats["steps"] / n, "rejected": stats["rejected"] / n,
             "jacobians": stats["jacobians"] / n})


def c_host_rows(res: dict, h: float, steps: int, path: str = K.HOT, setting: str | None = None
                ) -> dict[str, Measurement]:
    """Rows of a CHosts.measure result."""
    out = {}
    for which, kind, name in (
            ("fmu", K.FMU_C, "RailCart.fmu alone, h = {} ms: set 4 + doStep + get 2 (C host)"),
            ("stepper", K.STEPPER_C, "C stepper alone (C program, no FMI), h = {} ms")):
        if which not in res:
            continue
        r = res[which]
        wall, cpu = r["us"] * steps * 1e-6, r["cpu_us"] * steps * 1e-6
        key = K.key(kind, h, path if which == "fmu" else None, setting)
        label = name.format(f"{h * 1e3:g}") + (", Python path" if which == "fmu" and path == K.PYTHON else "")
        if setting == "standalone":
            label = label.replace("RailCart.fmu alone", "standalone RailCart.fmu").replace(
                "C stepper alone", "C stepper alone (beside the standalone FMU)")
        out[key] = Measurement(label, steps, wall, cpu, steps * h, load=r["load"],
                               note=f"best of the rounds; final dq[1], v_cart {r['final'][0]:.9g}, "
                                    f"{r['final'][1]:.9g}")
    return out
