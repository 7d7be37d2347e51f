"""RailCart.fmu from a C host against the compiled stepper alone from C (issue 9's first target).

Both programs (benchmarks/native/*.c) drive the same model with the same inputs: M1 from a linear
motor characteristic of dq[1] (the paper's soft start), M2 lifting; per step the FMU host sets
M1, M2, M1st, M2st, calls fmi2DoStep and gets dq[1] and v_cart. They must end in the same state
to the bit (the FMU's hot path is the same C code); the ratio of their costs is what the FMI
layer adds per call.

Usage: python benchmarks/native_hosts.py [--fmu build/RailCart.fmu] [--steps 20000] [--h 0.001]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def compile_hosts(folder: Path) -> tuple[Path, Path]:
    from railcart.fmi.shim import fmi_headers

    out = []
    for name in ("fmu_host", "stepper_host"):
        exe = folder / name
        subprocess.run(["gcc", "-O2", "-o", str(exe), str(HERE / "native" / f"{name}.c"),
                        f"-I{fmi_headers()}", "-ldl"], check=True, capture_output=True)
        out.append(exe)
    return out[0], out[1]


def _parse(text: str) -> tuple[float, tuple[float, float]]:
    lines = dict(line.split(" ", 1) for line in text.splitlines() if " " in line)
    return float(lines["US_PER_STEP"]), tuple(float(x) for x in lines["FINAL"].split())


def measure(fmu: Path, steps: int = 20000, h: float = 1e-3, repeats: int = 3) -> dict:
    """µs per step of both hosts (best of repeats, alternating) and whether they agree."""
    from fmpy import read_model_description

    from railcart.physics import compiled
    from railcart.physics.cart import Cart, Inputs
    from railcart.physics.integrate import CartState
    from railcart.physics.parameters import DEFAULTS as D

    Ms, w0, M2 = 1.8 * D["W"] * D["r"], 2.094, 1.02 * D["m2"] * D["g"] * D["R"]
    with tempfile.TemporaryDirectory(prefix="railcart_native_hosts_") as tmp:
        tmp = Path(tmp)
        fmu_host, stepper_host = compile_hosts(tmp)
        with zipfile.ZipFile(fmu) as z:
            z.extractall(tmp / "fmu")
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        cart = Cart(D)
        st = CartState(0.0, cart.state_of(np.zeros(6), np.zeros(6)), [1, 1, 1], 1e-4)
        st.modes, st.y = cart.resolve_modes(st.y, Inputs(Ms, M2, 0.0, 0.0), st.modes)
        fast = compiled.CompiledStepper(cart, rtol=1e-6)
        fast.load_state(st, sum(cart.energy(st.y)))
        fast.cfg.tofile(tmp / "cfg.bin")
        fast.state.tofile(tmp / "state.bin")
        lib = Path(compiled.load().railcart_path)
        args = [str(steps), repr(h), repr(Ms), repr(w0), repr(M2)]
        fmu_cmd = [str(fmu_host), str(tmp / "fmu"), md.guid,
                   *(str(vr[n]) for n in ("M1", "M2", "M1st", "M2st", "dq[1]", "v_cart")), *args]
        stepper_cmd = [str(stepper_host), str(lib), str(tmp / "cfg.bin"), str(tmp / "state.bin"), *args]
        best = {"fmu": float("inf"), "stepper": float("inf")}
        final = {}
        for _ in range(repeats):
            for key, cmd in (("stepper", stepper_cmd), ("fmu", fmu_cmd)):
                res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                if res.returncode != 0:
                    raise RuntimeError(f"{cmd[0]} failed ({res.returncode}): {res.stdout}{res.stderr}")
                us, final[key] = _parse(res.stdout)
                best[key] = min(best[key], us)
    return {"fmu_us": best["fmu"], "stepper_us": best["stepper"], "ratio": best["fmu"] / best["stepper"],
            "identical": final["fmu"] == final["stepper"], "final": final}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default="build/RailCart.fmu")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--h", type=float, default=1e-3)
    args = ap.parse_args(argv)
    r = measure(Path(args.fmu), args.steps, args.h)
    print(f"C stepper alone:       {r['stepper_us']:.2f} us per step")
    print(f"RailCart.fmu, C host:  {r['fmu_us']:.2f} us per step (set 4, doStep, get 2)")
    print(f"ratio {r['ratio']:.2f} (target <= 1.5); same final state: {r['identical']} {r['final']['fmu']}")


if __name__ == "__main__":
    main()
