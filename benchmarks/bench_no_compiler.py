"""How much slower a run is when `railcart build` found no C compiler (the figure of its last line).

Builds the FMUs twice into a temporary folder, once as usual and once with a PATH that holds no C
compiler and an empty native cache ($RAILCART_CACHE_DIR): then RailCart.fmu integrates with scipy's
Radau, the motors compute in Python, the master's stretches run in Python and the FMUs keep
pythonfmu's plain binary. Runs paper_start_lifting through `railcart simulate` in each and compares
the wall time of the stepping loop (Result.loop; the setup excluded) per communication step.

Usage: python benchmarks/bench_no_compiler.py [--stop-time 2] [--quick]   (--quick: 0.2 s)
Record the result in benchmarks/RESULTS.md and, if it moved, in railcart.fmi.builder.NO_COMPILER_SLOWDOWN.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

COMPILERS = ("cc", "gcc", "c89", "c99", "tcc", "clang", "x86_64-w64-mingw32-gcc", "aarch64-linux-gnu-gcc")

RUN = Path(__file__).resolve().parent / "native" / "timed_run.py"  # the timed run, in each process


def no_compiler_path(folder: Path) -> str:
    """A PATH of one folder: links to every program on today's PATH except the C compilers."""
    folder.mkdir(parents=True, exist_ok=True)
    for d in os.environ.get("PATH", "").split(os.pathsep):
        if not os.path.isdir(d):
            continue
        for f in os.listdir(d):
            src = os.path.join(d, f)
            if (f in COMPILERS or "gcc" in f or f.startswith("clang")) or (folder / f).exists():
                continue
            if os.access(src, os.X_OK) and not os.path.isdir(src):
                (folder / f).symlink_to(src)
    return str(folder)


def measure(env: dict, fmu_dir: Path, stop_time: float) -> dict:
    subprocess.run([sys.executable, "-m", "railcart", "build", "--dest", str(fmu_dir)], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    out = subprocess.run([sys.executable, str(RUN), str(fmu_dir), str(stop_time)], env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=2.0, help="s simulated per run (default 2)")
    ap.add_argument("--quick", action="store_true", help="0.2 s simulated")
    args = ap.parse_args()
    T = 0.2 if args.quick else args.stop_time
    with tempfile.TemporaryDirectory(prefix="railcart_nocc_") as tmp:
        tmp = Path(tmp)
        base = dict(os.environ)
        with_cc = measure(base, tmp / "gcc", T)
        env = {**base, "PATH": no_compiler_path(tmp / "bin"), "RAILCART_CACHE_DIR": str(tmp / "cache")}
        if shutil.which("gcc", path=env["PATH"]):
            raise SystemExit("the PATH without compilers still has gcc")
        without = measure(env, tmp / "nocc", T)
    per = {k: r["loop"] / r["steps"] for k, r in (("gcc", with_cc), ("no compiler", without))}
    print(f"paper_start_lifting, {T:g} s simulated at 1 ms ({with_cc['steps']} steps), stepping loop only:")
    for k, r in (("gcc", with_cc), ("no compiler", without)):
        print(f"  {k:12s} {r['loop']:8.3f} s  ({per[k] * 1e6:9.0f} us per step; the whole run() "
              f"{r['elapsed']:.2f} s)")
    print(f"  slowdown: {per['no compiler'] / per['gcc']:.0f} x")


if __name__ == "__main__":
    main()
