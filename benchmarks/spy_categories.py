"""Group a py-spy raw profile (``py-spy record --native --format raw``) by where the time goes.

Each sample goes to the innermost Python frame's layer; native leaf frames under it are
split out ("native under <layer>"), so that ctypes/libffi, the pythonfmu C++ shim and the
interpreter's call overhead show apart from Python-level work. The C stepper (rc_step in
railcart_cart_*.so) is recognised anywhere below RailCart's step.

Usage: python benchmarks/spy_categories.py PROFILE.txt [--top N] [--frame TEXT]

Samples are counted when their stack holds the master's stepping loop (Master.exchange,
Master.do_step) or, with --frame, a frame containing TEXT (e.g. ``--frame bench_railcart``).
"""

from __future__ import annotations

import re
import sys
from collections import Counter

LAYERS = (  # (pattern in the frame's file, layer), first match wins
    ("railcart/cosim/engine/stability.py", "master: check_step (stability of the step)"),
    ("railcart/cosim/", "master (railcart.cosim: master, fmus, schedule)"),
    ("physics/motor.py", "our FMU code: motor characteristic (physics/motor.py)"),
    ("MotorCharacteristic", "our FMU code: MotorCharacteristic slave"),
    ("RailCart", "our FMU code: RailCart slave"),
    ("fmi/slave.py", "our FMU code: railcart.fmi.slave base"),
    ("physics/", "our FMU code: other physics"),
    ("pythonfmu/", "pythonfmu Python (Fmi2Slave)"),
    ("fmpy/", "fmpy Python (FMU2Slave, _call)"),
    ("numpy/", "numpy"),
    ("scipy/", "scipy"),
)
PY_FRAME = re.compile(r"^(?P<func>.*) \((?P<file>[^()]*\.py):\d+\)$")


def layer_of(file: str) -> str:
    for pat, name in LAYERS:
        if pat in file:
            return name
    return "other Python (imports, run_cosim)"


def classify(stack: list[str]) -> str:
    if any("rc_step" in f or "railcart_cart_" in f for f in stack):
        return "C stepper (rc_step, RODAS4)"
    for i in range(len(stack) - 1, -1, -1):
        m = PY_FRAME.match(stack[i])
        if m:
            layer = layer_of(m.group("file"))
            if i == len(stack) - 1:
                return layer
            leaf = stack[-1]
            lib = leaf[leaf.rfind("(") + 1:-1] if leaf.endswith(")") else leaf
            if "libffi" in lib or "_ctypes" in lib:
                lib = "ctypes/libffi"
            elif "libpython" in lib or lib.startswith("0x") or "python3" in lib:
                lib = "interpreter"
            elif lib.endswith(".so") and ("Motor" in lib or "RailCart" in lib or "Floor" in lib):
                lib = "FMU binary (pythonfmu shim / railcart wrapper)"
            return f"{layer} -> native: {lib}"
    return "native only (no Python frame)"


SETUP = ("Master.__init__", "Master.initialize", "check_step", "Master.close", "_bootstrap",
         "Instance.__init__", "fmu_paths", "load (railcart/cosim/scenarios/scenario.py")


def phase(stack: list[str], frame: str | None = None) -> str:
    if frame is not None:
        return "loop" if any(frame in f for f in stack) else "other"
    if any(any(s in f for s in SETUP) for f in stack):
        return "setup"
    if any("Master.exchange" in f or "Master.do_step" in f or "run (railcart/cosim/engine/master.py" in f
           for f in stack):
        return "loop"
    return "other"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    top = int(argv[argv.index("--top") + 1]) if "--top" in argv else 25
    frame = argv[argv.index("--frame") + 1] if "--frame" in argv else None
    detail: Counter = Counter()
    layers: Counter = Counter()
    phases: Counter = Counter()
    with open(argv[0]) as f:
        for line in f:
            stack_text, _, n = line.rstrip("\n").rpartition(" ")
            if not stack_text:
                continue
            stack, n = stack_text.split(";"), int(n)
            ph = phase(stack, frame)
            phases[ph] += n
            if ph != "loop":
                continue
            c = classify(stack)
            detail[c] += n
            layers[c.split(" -> ")[0]] += n
    total = sum(phases.values())
    print("phases: " + ", ".join(f"{k} {100 * v / total:.1f} %" for k, v in phases.most_common()))
    loop = phases["loop"] or 1
    print("\nstepping loop by layer (native time under a layer included):")
    for name, n in layers.most_common():
        print(f"{100 * n / loop:6.1f} %  {name}")
    print("\nstepping loop in detail:")
    for name, n in detail.most_common(top):
        print(f"{100 * n / loop:6.1f} %  {name}")
    print(f"{total} samples, {loop} in the loop")
    return 0


if __name__ == "__main__":
    sys.exit(main())
