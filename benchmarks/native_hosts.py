"""RailCart.fmu from a C host against the compiled stepper alone from C (issue 9's first target).

Both programs (benchmarks/native/*.c) drive the same model with the same inputs and start state
and must end in the same state to the bit (the FMU's hot path is the same C code); the ratio of
their costs is what the FMI layer adds per call. ``railcart bench`` measures the same
(railcart.bench.hosts.CHosts) on the recorded inputs of the paper's case; this script runs it
alone, by default with the closed-loop inputs of the C programs (M1 from a linear motor
characteristic of dq[1], M2 lifting).

Usage: python benchmarks/native_hosts.py [--fmu build/RailCart.fmu] [--steps 20000] [--h 0.001]
       [--recorded] [--python-path]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path


def main(argv=None) -> None:
    from railcart.bench.harness import held_inputs, recorded_inputs
    from railcart.bench.hosts import CHosts
    from railcart.physics.parameters import DEFAULTS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default="build/RailCart.fmu")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--h", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--recorded", action="store_true", help="the recorded inputs of the paper's case")
    ap.add_argument("--python-path", action="store_true", help="the FMU with RAILCART_HOT_PATH=0")
    args = ap.parse_args(argv)
    inputs = None
    if args.recorded:
        cols, _ = recorded_inputs(fmu_dir=Path(args.fmu).parent)
        inputs = held_inputs(cols, args.h, args.steps)
    with tempfile.TemporaryDirectory(prefix="railcart_native_hosts_") as tmp:
        hosts = CHosts(Path(args.fmu), Path(tmp))
        if hosts.problem:
            raise SystemExit(hosts.problem)
        env = {"RAILCART_HOT_PATH": "0"} if args.python_path else None
        r = hosts.measure(dict(DEFAULTS), args.h, inputs, args.steps, args.repeats, env=env)
    fmu, st = r["fmu"], r["stepper"]
    print(f"C stepper alone:       {st['us']:.2f} us per step (CPU {st['cpu_us']:.2f})")
    print(f"RailCart.fmu, C host:  {fmu['us']:.2f} us per step (CPU {fmu['cpu_us']:.2f}; set 4, doStep, "
          "get 2)")
    print(f"ratio {fmu['us'] / st['us']:.2f}, CPU {fmu['cpu_us'] / st['cpu_us']:.2f} (target <= 1.5); "
          f"same final state: {r['identical']} {fmu['final']}")


if __name__ == "__main__":
    main()
