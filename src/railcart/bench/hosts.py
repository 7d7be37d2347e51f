"""Measurements in other hosts, each in a process of its own: RailCart.fmu from a C program
against the compiled stepper alone from C (benchmarks/native/*.c), and the cart system in
libcosim (libcosimpy) under a choice of settings.

Nothing here is run in the benchmark's own process: a C host needs its own program, libcosim's
thread pool is sized when the process starts, and a failing FMU makes libcosim abort the process.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from railcart.system import CART_INPUTS, MODELS

from .harness import SCENARIO, benchmarks_dir, load_average

# ---- RailCart.fmu from C ------------------------------------------------------------------------


def compile_c_hosts(folder: Path) -> tuple[Path, Path] | str:
    """benchmarks/native/fmu_host.c and stepper_host.c compiled into folder, or why not."""
    from railcart.fmi.shim import fmi_headers

    src = benchmarks_dir()
    if src is None or not (src / "native" / "fmu_host.c").is_file():
        return "benchmarks/native/*.c not found (run from the railcart checkout)"
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return "no C compiler (gcc, cc) on PATH"
    cart_c = Path(__file__).resolve().parents[1] / "physics" / "cart_c"  # layout.h
    out = []
    for name in ("fmu_host", "stepper_host"):
        exe = folder / name
        res = subprocess.run([cc, "-O2", "-o", str(exe), str(src / "native" / f"{name}.c"),
                              f"-I{fmi_headers()}", f"-I{cart_c}", "-ldl"], capture_output=True, text=True)
        if res.returncode != 0:
            return f"{name}.c does not compile: {res.stderr.strip()[-500:]}"
        out.append(exe)
    return out[0], out[1]


def _parse(text: str) -> dict:
    lines = dict(line.split(" ", 1) for line in text.splitlines() if " " in line)
    out = {"us": float(lines["US_PER_STEP"]), "cpu_us": float(lines.get("CPU_US_PER_STEP", "nan")),
           "final": tuple(float(x) for x in lines["FINAL"].split())}
    for key in ("INIT_US", "INIT_US_NEXT", "KB_PER_INSTANCE"):
        if key in lines:
            out[key.lower()] = float(lines[key])
    return out


class CHosts:
    """RailCart.fmu from C (set 4 inputs, fmi2DoStep, get dq[1] and v_cart) and the compiled
    stepper from C on the same inputs and start state: both must end in the same state to the bit
    (the FMU's hot path is the same C code); the ratio of their costs is what the FMI layer adds.

    inputs: per step M1, M2, M1st, M2st (None: the characteristic in the C programs, the
    paper's soft start: M1 = Ms (1 - dq1 / w0), M2 lifting, as benchmarks/native_hosts.py)."""

    def __init__(self, fmu: Path, folder: Path):
        from fmpy import read_model_description

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        made = compile_c_hosts(self.folder)
        self.problem = made if isinstance(made, str) else None
        if self.problem:
            return
        self.fmu_host, self.stepper_host = made
        self.unzipped = self.folder / "fmu"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(self.unzipped)
        md = read_model_description(str(fmu))
        self.guid = md.guid
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        # the FMU host has no Python: it runs the FMU in the one running the bench, registered in a
        # runtime file of the bench's own (the user's registration is neither needed nor changed)
        from railcart.runtime import loader, register_python

        config = self.folder / "config"
        register_python.register(str(config / "railcart" / Path(loader.runtime_file()).name))
        self.env = {"XDG_CONFIG_HOME": str(config)}

    def commands(self, cart_values: dict, h: float, steps: int, inputs: list[list[float]] | None,
                 tag: str) -> tuple[list[str], list[str]]:
        """The command lines of both programs (writing their input files under tag)."""
        from railcart.physics import compiled
        from railcart.physics.cart import Cart, Inputs
        from railcart.physics.integrate import CartState
        from railcart.physics.parameters import DEFAULTS as D

        Ms, w0, M2 = 1.8 * D["W"] * D["r"], 2.094, 1.02 * D["m2"] * D["g"] * D["R"]
        first = Inputs(*inputs[0]) if inputs else Inputs(Ms, M2, 0.0, 0.0)
        cart = Cart(cart_values)
        st = CartState.start(cart, inputs=first)
        fast = compiled.CompiledStepper(cart, rtol=1e-6)
        fast.load_state(st, sum(cart.energy(st.y)))
        cfg, state = self.folder / f"cfg_{tag}.bin", self.folder / f"state_{tag}.bin"
        fast.cfg.tofile(cfg)
        fast.state.tofile(state)
        extra = []
        if inputs:
            path = self.folder / f"inputs_{tag}.bin"
            np.asarray(inputs[:steps], float).tofile(path)
            extra = [str(path)]
        lib = Path(compiled.LIBRARY.get().railcart_path)
        args = [str(steps), repr(h), repr(Ms), repr(w0), repr(M2)]
        fmu_cmd = [str(self.fmu_host), str(self.unzipped), self.guid,
                   *(str(self.vr[n]) for n in (*CART_INPUTS, "dq[1]", "v_cart")), *args, *extra]
        stepper_cmd = [str(self.stepper_host), str(lib), str(cfg), str(state), *args, *extra]
        return fmu_cmd, stepper_cmd

    def measure(self, cart_values: dict, h: float, inputs: list[list[float]] | None, steps: int,
                repeats: int = 3, env: dict | None = None, stepper: bool = True) -> dict:
        """Best of repeats (alternating) of both programs: {"fmu": run, "stepper": run, "identical"}
        with run = {"us", "cpu_us", "final", "load"}. env: the FMU host's environment on top of
        this one (RAILCART_HOT_PATH=0: the Python path); stepper: also run the stepper host."""
        tag = f"{h:g}_{steps}"
        fmu_cmd, stepper_cmd = self.commands(cart_values, h, steps, inputs, tag)
        best: dict[str, dict] = {}
        for _ in range(repeats):
            for key, cmd in (("stepper", stepper_cmd), ("fmu", fmu_cmd)):
                if key == "stepper" and not stepper:
                    continue
                load = load_average()
                res = subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                                     env={**os.environ, **self.env, **(env or {})} if key == "fmu" else None)
                if res.returncode != 0:
                    raise RuntimeError(f"{Path(cmd[0]).name} failed ({res.returncode}): "
                                       f"{res.stdout[-1000:]}{res.stderr[-1000:]}")
                run = {**_parse(res.stdout), "load": load}
                if key not in best or run["cpu_us"] < best[key]["cpu_us"]:
                    best[key] = run
        out = dict(best)
        if stepper:
            out["identical"] = best["fmu"]["final"] == best["stepper"]["final"]
        return out


# ---- libcosim -------------------------------------------------------------------------------------
#: what each setting changes (the libcosim child applies it before creating the execution)
LIBCOSIM_SETTINGS = {
    "default": "libcosimpy as shipped: OspSystemStructure.xml, fixed-step algorithm, no observer; "
               "its thread pool has hardware_concurrency() - 1 workers",
    "pinned": "the process pinned to one core (os.sched_setaffinity, as taskset -c 0): the pool "
              "keeps its worker, both threads share the core",
    "no worker": "diagnostic, not a setting: get_nprocs() = 1 through LD_PRELOAD, so "
                 "hardware_concurrency() = 1 and the pool has no worker thread (every slave is "
                 "stepped in the calling thread)",
    "series": "a time-series observer on 4 cart outputs (v_cart, rope_length, dq[1], q[6])",
    "last value": "a last-value observer (what crosscheck/run_libcosim.py records through): it "
                  "reads every variable of every slave after every step",
}


def libcosim_available() -> str | None:
    """None if libcosimpy imports, else why not."""
    try:
        import libcosimpy.CosimExecution  # noqa: F401
    except ImportError as exc:
        return f"libcosimpy is not installed ({exc})"
    return None


def nprocs_shim(folder: Path) -> Path | str:
    """A shared library whose get_nprocs() returns 1 (for the 'no worker' diagnostic), or why not."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return "no C compiler"
    src = folder / "nprocs1.c"
    src.write_text("int get_nprocs(void) { return 1; }\nint get_nprocs_conf(void) { return 1; }\n")
    lib = folder / "libnprocs1.so"
    res = subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)], capture_output=True,
                         text=True)
    return lib if res.returncode == 0 else f"shim does not compile: {res.stderr[-300:]}"


def paper_case_osp(fmu_dir: Path, dest: Path, h: float) -> Path:
    """The paper's case as an OspSystemStructure.xml: the cart system of railcart.fmi.ssp with the
    scenario's drives (linear characteristics) instead of the shipped presets, step h."""
    from railcart.cosim import load
    from railcart.fmi import ssp
    from railcart.physics import motor

    sc = load(SCENARIO)
    system = ssp.cart_system({m: Path(fmu_dir) / f"{m}.fmu" for m in MODELS})
    system.step = h
    drives = sc.drives()
    for c in system.components:
        if c.name in drives:
            by = {v.name: v for v in c.values}
            values = dict(drives[c.name].values)
            if int(values.get("characteristic", motor.DEFAULT_CHARACTERISTIC)) != motor.TABLE:
                values.pop("table", None)
            c.values = [ssp.Value(n, by[n].type, v, by[n].unit) for n, v in values.items()]
            c.values.append(by["direction"])
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / "OspSystemStructure.xml"
    path.write_bytes(system.osp({c.name: str(Path(c.fmu).resolve()) for c in system.components}))
    return path


def libcosim_child(spec: dict) -> dict:
    """In a fresh process: the paper's case in libcosim from t = 0 to spec["t_end"] at step
    spec["h"], the hoist stopped at spec["stop_at"] (the time the fmpy master fired it) through an
    override manipulator; setting spec["setting"]. Wall, CPU and context switches per step."""
    setting = spec["setting"]
    if setting == "pinned":
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    h, t_end = float(spec["h"]), float(spec["t_end"])
    osp = paper_case_osp(Path(spec["fmu_dir"]), Path(spec["dir"]), h)
    ex = CosimExecution.from_osp_config_file(str(osp))
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    vr = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in idx.items()}
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    observer = None
    if setting == "last value":
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
    elif setting == "series":
        observer = CosimObserver.create_time_series()
        ex.add_observer(observer)
        for n in ("v_cart", "rope_length", "dq[1]", "q[6]"):
            observer.start_time_series(idx["cart"], vr["cart"][n], CosimVariableType.REAL)
    threads = len(os.listdir("/proc/self/task"))
    ns = 1_000_000_000
    if not ex.step():  # libcosim initializes with the first step
        raise RuntimeError("libcosim: the first step failed")
    stop_at = spec.get("stop_at")
    steps = int(round(t_end / h)) - 1
    switches = _context_switches()
    c0, t0 = time.process_time(), time.perf_counter()
    ok = True
    if stop_at is not None and stop_at < t_end:
        ok = ex.simulate_until(int(round(stop_at * ns)))
        man.slave_integer_values(idx["hoist"], [vr["hoist"]["direction"]], [0])
        man.slave_real_values(idx["cart"], [vr["cart"]["M2st"]], [20000.0])
    ok = ok and ex.simulate_until(int(round(t_end * ns)))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    switches = _context_switches() - switches
    t_reached = ex.status().current_time / ns
    if not ok or abs(t_reached - t_end) > h / 2:
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(f"libcosim stopped at t = {t_reached:g} s: {get_last_error_message()}")
    out = {"setting": setting, "h": h, "t_end": t_end, "steps": steps, "wall": wall, "cpu": cpu,
           "switches_per_step": switches / steps, "threads": threads}
    if setting == "last value":
        out["v_cart"] = observer.last_real_values(idx["cart"], [vr["cart"]["v_cart"]])[0]
    return out


def _context_switches() -> int:
    """Voluntary and involuntary context switches of all threads of this process so far."""
    total = 0
    for t in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{t}/status") as f:
                total += sum(int(line.split()[1]) for line in f if "ctxt_switches" in line)
        except OSError:
            pass
    return total


def run_child(spec: dict, env: dict | None = None, timeout: float = 1800) -> dict:
    """``python -m railcart.bench --child JSON`` in a fresh process; its JSON answer."""
    cmd = [sys.executable, "-m", "railcart.bench", "--child", json.dumps(spec)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         env={**os.environ, **(env or {})})
    if res.returncode != 0:
        raise RuntimeError(f"child {spec.get('kind')} failed ({res.returncode}): "
                           f"{res.stderr.strip()[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])
