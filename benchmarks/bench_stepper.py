"""Time per communication step: the compiled stepper against the scipy reference.

Side by side in one process run (ratios hold on a noisy machine):
1. in-process, no FMI: integrate.Stepper (scipy Radau) and compiled.CompiledStepper
   (RODAS4 in C) on the paper's start with lifting, motor characteristic
   M1 = Ms (1 - dq1 / w0) sampled per step, at 1 ms and 10 ms steps;
2. through FMI (fmpy FMU2Slave on freshly built FMUs): a trivial pythonfmu FMU
   (the floor: set one input, doStep, get two outputs) and RailCart.fmu with
   solver = 0 (compiled) and solver = 1 (Radau): set M1 and M2, doStep, get
   dq[1], v_cart and M_coupling.

Usage: python benchmarks/bench_stepper.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from railcart.physics import compiled
from railcart.physics.cart import I_V, Cart, Inputs
from railcart.physics.integrate import CartState, Stepper
from railcart.physics.parameters import DEFAULTS as D

M_HOLD = D["m2"] * D["g"] * D["R"]
MS, W0 = 1.8 * D["W"] * D["r"], 2.094
RTOL = 1e-6


def lifting(y) -> Inputs:
    return Inputs(M1=MS * (1 - y[I_V] / W0), M2=1.02 * M_HOLD)


def start_state(cart: Cart) -> CartState:
    st = CartState(0.0, cart.state_of(np.zeros(6), np.zeros(6)), [1, 1, 1], 1e-4)
    st.modes, st.y = cart.resolve_modes(st.y, lifting(st.y), st.modes)
    return st


def bench_reference(h: float, t_end: float) -> float:
    """µs per step of integrate.Stepper (scipy Radau)."""
    cart = Cart(D)
    stepper, st = Stepper(cart, "radau", rtol=RTOL), start_state(cart)
    n = int(round(t_end / h))
    t0 = time.perf_counter()
    for i in range(n):
        res = stepper.step(st, (i + 1) * h - st.t, lifting(st.y))
        assert res.status == "ok", res.message
    return (time.perf_counter() - t0) / n * 1e6


def bench_compiled(h: float, t_end: float) -> tuple[float, dict]:
    """µs per step of the C step alone (the FMU's hot path minus the FMI layers)."""
    cart = Cart(D)
    fast = compiled.CompiledStepper(cart, rtol=RTOL)
    fast.load_state(start_state(cart), E0=0.0)
    state, u, step, handle = fast.state, fast.u, fast.c_step, fast.handle
    u[1] = 1.02 * M_HOLD
    n = int(round(t_end / h))
    t0 = time.perf_counter()
    for i in range(n):
        u[0] = MS * (1 - state[compiled.S_Y + I_V] / W0)
        rc = step(handle, i * h, h)
        assert rc <= compiled.RC_OK_EVENTS, fast.message()
    us = (time.perf_counter() - t0) / n * 1e6
    stats = fast.stats()
    return us, {"internal steps per step": stats["steps"] / n, "rejected per step": stats["rejected"] / n}


def build_fmus(dest: Path) -> dict[str, Path]:
    from pythonfmu import FmuBuilder

    from railcart.bench import floor_script
    from railcart.fmi import builder

    out = {"floor": Path(FmuBuilder.build_FMU(floor_script(dest), dest=dest))}
    spec = next(s for s in builder.models() if s.name == "RailCart")
    out["railcart"] = builder.build_model(spec, dest, log=lambda *a: None)
    return out


class SteppedFMU:
    def __init__(self, fmu: Path, start_int: dict | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.dir = extract(str(fmu))
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.dir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        self.slave.instantiate()
        self.slave.setupExperiment(tolerance=RTOL, startTime=0.0)
        self.slave.enterInitializationMode()
        for k, v in (start_int or {}).items():
            self.slave.setInteger([self.vr[k]], [v])
        self.slave.exitInitializationMode()

    def close(self):
        import shutil

        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def bench_floor(fmu: Path, n: int) -> float:
    x = SteppedFMU(fmu)
    s, u, outs = x.slave, [x.vr["u"]], [x.vr["x"], x.vr["y"]]
    t0 = time.perf_counter()
    for i in range(n):
        s.setReal(u, [1.0])
        s.doStep(i * 1e-3, 1e-3)
        s.getReal(outs)
    us = (time.perf_counter() - t0) / n * 1e6
    x.close()
    return us


def bench_railcart_fmu(fmu: Path, solver: int, h: float, t_end: float) -> float:
    x = SteppedFMU(fmu, {"solver": solver})
    s = x.slave
    ins = [x.vr["M1"], x.vr["M2"]]
    outs = [x.vr["dq[1]"], x.vr["v_cart"], x.vr["M_coupling"]]
    n = int(round(t_end / h))
    dq1 = 0.0
    M2 = 1.02 * M_HOLD
    t0 = time.perf_counter()
    for i in range(n):
        s.setReal(ins, [MS * (1 - dq1 / W0), M2])
        s.doStep(i * h, h)
        dq1 = s.getReal(outs)[0]
    us = (time.perf_counter() - t0) / n * 1e6
    x.close()
    return us


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args()
    q = 0.2 if args.quick else 1.0
    print(f"machine: {os.cpu_count()} cores; rtol {RTOL:g}; start with lifting, "
          f"M1 = Ms (1 - dq1/w0) sampled per step")
    if not compiled.LIBRARY.available():
        print(f"compiled stepper unavailable: {compiled.LIBRARY.unavailable_reason()}")
        return
    rows = []
    print("\n1. in-process, no FMI (µs per communication step)")
    for h, t_ref in ((1e-3, 1.0 * q), (1e-2, 3.0 * q)):
        ref = bench_reference(h, t_ref)
        fast, info = bench_compiled(h, 30.0 * q)
        rows.append((h, ref, fast))
        print(f"   h = {h * 1e3:4.0f} ms: reference Radau {ref:9.1f}   compiled {fast:7.2f}   "
              f"speed-up {ref / fast:6.0f}x   ({info['internal steps per step']:.2f} internal steps, "
              f"{info['rejected per step']:.2f} rejected per step)")
    print("\n2. through FMI: fmpy FMU2Slave (µs per communication step: set inputs, doStep, get outputs)")
    with tempfile.TemporaryDirectory(prefix="railcart_bench_") as tmp:
        fmus = build_fmus(Path(tmp))
        floor = bench_floor(fmus["floor"], int(30000 * q))
        print(f"   floor (trivial pythonfmu FMU, 1 input, 2 outputs):   {floor:8.2f}")
        for h in (1e-3, 1e-2):
            fast = bench_railcart_fmu(fmus["railcart"], 0, h, 30.0 * q)
            ref = bench_railcart_fmu(fmus["railcart"], 1, h, (1.0 if h < 5e-3 else 3.0) * q)
            print(f"   RailCart h = {h * 1e3:4.0f} ms: solver 0 (compiled) {fast:8.2f} "
                  f"({fast / floor:4.2f} x floor, real-time factor {h * 1e6 / fast:6.0f})   "
                  f"solver 1 (Radau) {ref:9.1f}   speed-up {ref / fast:5.0f}x")


if __name__ == "__main__":
    main()
