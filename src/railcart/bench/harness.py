"""What the measurements stand on: the FMUs to measure, two ways to call an FMU from Python
(fmpy's FMU2Slave wrappers, raw ctypes calls), the recorded inputs, timing and memory probes.

Nothing here integrates anything: the monolithic run is ``railcart.cosim.judge.reference``.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from railcart.system import CART_INPUTS as INPUT_NAMES
from railcart.system import MODELS

SCENARIO = "paper_start_lifting"
RTOL = 1e-6  # the FMU's default tolerance and the baseline's


@dataclass
class Measurement:
    """One measurement: a line of the table."""

    name: str
    steps: int  # communication steps (0: not a stepping measurement)
    wall: float  # s
    cpu: float  # s of the measuring process (or of the child) in that time
    sim: float | None = None  # simulated time (s)
    fmus: int = 1  # doSteps per communication step
    note: str = ""
    setup_wall: float = 0.0  # s of wall time before the first step (instantiation, initialization), in wall
    setup_cpu: float = 0.0  # the same in CPU time, in cpu
    load: str = ""  # os.getloadavg() just before the measurement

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
        """Real-time factor: simulated s per wall s of the whole measurement (setup included)."""
        return self.sim / self.wall if self.sim else math.nan

    @property
    def rtf_loop(self) -> float:
        """Real-time factor of the stepping alone (setup excluded)."""
        return self.sim / (self.wall - self.setup_wall) if self.sim else math.nan

    def to_json(self) -> dict:
        return {**vars(self), "us_step": self.us_step, "us_step_cpu": self.us_step_cpu, "rtf": self.rtf,
                "rtf_loop": self.rtf_loop}

    @classmethod
    def from_json(cls, d: dict) -> Measurement:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def timed(fn: Callable[[], object]) -> tuple[object, float, float]:
    """(fn(), wall s, CPU s of this process)."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def load_average() -> str:
    return "load average {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def best(rows: list[Measurement]) -> Measurement:
    """The round with the least CPU time (the least disturbed by other processes)."""
    return min(rows, key=lambda r: r.cpu)


def measurement(name: str, steps: int, wall: float, cpu: float, sim: float | None = None,
                **kw) -> Measurement:
    """A row: steps, wall and CPU s, s simulated; the load average now unless given (load=)."""
    return Measurement(name, steps, wall, cpu, sim, load=kw.pop("load", load_average()), **kw)


class Progress:
    """Numbered progress lines on stdout (flushed), with the time each part took."""

    def __init__(self, total: int, out=None):
        self.total, self.k, self.out = total, 0, out or sys.stdout
        self.t0 = time.perf_counter()

    def start(self, what: str) -> None:
        self.k += 1
        self._t = time.perf_counter()
        print(f"[{self.k}/{self.total}] {what} ...", file=self.out, flush=True)

    def log(self, text: str) -> None:
        print(f"      {text}", file=self.out, flush=True)

    def done(self, text: str = "") -> None:
        dt = time.perf_counter() - self._t
        print(f"      done in {dt:.1f} s{': ' + text if text else ''}", file=self.out, flush=True)


# ---- the FMUs -----------------------------------------------------------------------------
def repo_root() -> Path | None:
    """The checkout (railcart.paths.checkout), or None for an installed package."""
    from railcart import paths

    return paths.checkout()


def benchmarks_dir() -> Path | None:
    """benchmarks/ of the checkout (the floor FMU's source, the C hosts), or None."""
    root = repo_root()
    d = root / "benchmarks" if root else None
    return d if d is not None and d.is_dir() else None


def floor_script(dest: Path) -> Path:
    """benchmarks/floor/Floor.py of the checkout (the floor FMU's one source), copied into dest."""
    d = benchmarks_dir()
    src = d / "floor" / "Floor.py" if d else None
    if src is None or not src.is_file():
        raise FileNotFoundError("benchmarks/floor/Floor.py not found: run the benchmarks from the "
                                "railcart checkout")
    return Path(shutil.copy(src, dest / "Floor.py"))


def prepare_fmus(tmp: Path, fmu_dir: str | Path | None, log=print) -> dict[str, Path]:
    """Floor.fmu built into tmp; RailCart.fmu and MotorCharacteristic.fmu copied from fmu_dir
    (default build/ of the checkout) when they are fresh there, else built into tmp.

    Copies: a rebuild of build/ by someone else during the run cannot touch what is measured."""
    from pythonfmu import FmuBuilder

    from railcart.cosim.engine.fmus import default_dir, ensure, stale
    from railcart.fmi.builder import STANDALONE_DIR

    src = Path(fmu_dir) if fmu_dir else default_dir()
    fresh = all((src / f"{m}.fmu").is_file() and (fmu_dir or stale(src / f"{m}.fmu", m) is None)
                for m in MODELS)
    out: dict[str, Path] = {}
    fresh = fresh and all((src / STANDALONE_DIR / f"{m}.fmu").is_file() for m in MODELS)
    if fresh:
        (tmp / STANDALONE_DIR).mkdir(exist_ok=True)
        for m in MODELS:
            out[m] = Path(shutil.copy(src / f"{m}.fmu", tmp / f"{m}.fmu"))
            out[f"standalone {m}"] = Path(shutil.copy(src / STANDALONE_DIR / f"{m}.fmu",
                                                      tmp / STANDALONE_DIR / f"{m}.fmu"))
        log(f"      RailCart.fmu, MotorCharacteristic.fmu and their standalone builds from {src} "
            "(up to date)")
    else:
        out.update(ensure(tmp, log=lambda *a: None))
        built = ensure(tmp, log=lambda *a: None, build="standalone")
        out.update({f"standalone {m}": p for m, p in built.items()})
        log(f"      RailCart.fmu, MotorCharacteristic.fmu built into {tmp} ({src} missing or out of date)")
    floor_dir = tmp / "floor"
    floor_dir.mkdir(exist_ok=True)
    out["Floor"] = Path(FmuBuilder.build_FMU(floor_script(floor_dir), dest=tmp))
    return out


# ---- two ways to call an FMU from Python ----------------------------------------------------
_finalizers: set[str] = set()


def _finalize_at_exit(binary: Path) -> None:
    """A plain pythonfmu binary (the Floor FMU: no railcart wrapper) stays loaded for good (its
    STB_GNU_UNIQUE symbols keep glibc from unloading it) and at exit frees its static PyState in
    the exit handlers, then writes into the freed block from its library destructor
    (finalizePythonInterpreter): a heap corruption one exit in about twelve (issue 20, item 8).
    Calling finalizePythonInterpreter from an atexit handler first leaves the destructor nothing
    to do. railcart's own FMUs do the same in their wrapper (rc_at_exit)."""
    import atexit
    import ctypes

    try:
        lib = ctypes.CDLL(str(binary))  # the copy fmpy loaded (the same file)
        fn = lib.finalizePythonInterpreter
    except (OSError, AttributeError):
        return  # not a plain pythonfmu binary (railcart's wrapper handles its own exit)
    key = str(binary)
    if key not in _finalizers:
        _finalizers.add(key)
        fn.restype = None
        atexit.register(fn)


class RawSlave:
    """fmpy FMU2Slave, instantiated and initialized, no wrapping: what a minimal fmpy master calls
    (fmpy builds ctypes arrays from Python lists on every call)."""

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
        _finalize_at_exit(Path(self.dir) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so")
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


class CtypesSlave:
    """An FMU through ``railcart.cosim.engine.fmus.Instance``: the FMI functions as raw ctypes function
    pointers called with int addresses of prebuilt arrays (what the master's stream calls)."""

    def __init__(self, fmu: Path, values: dict | None = None, inputs: dict | None = None,
                 tolerance: float | None = RTOL):
        from railcart.cosim.engine.fmus import Instance

        self.log: list = []
        self.inst = inst = Instance(fmu, "bench", self.log)
        if values:
            inst.set(values)
        inst.call("fmi2SetupExperiment", lambda: inst.fmu.setupExperiment(tolerance=tolerance, startTime=0.0))
        inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
        if inputs:
            inst.set(inputs)
        inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode)
        inst.stepping = True  # close() terminates, then frees

    def close(self) -> None:
        self.inst.close()


# ---- the recorded inputs -----------------------------------------------------------------------
def recorded_inputs(log=print, fmu_dir: Path | None = None, t_end: float = 30.0) -> tuple[dict, str]:
    """Columns time, M1, M2, M1st, M2st: examples/inputs/paper_start_lifting.csv when it exists,
    else recorded from a master run at 10 ms into a temporary file; and where they came from."""
    from railcart import paths
    from railcart.cosim import load, run
    from railcart.cosim.results.result import read_csv

    folder = paths.inputs_folder()
    csv = folder / f"{SCENARIO}.csv"
    if csv.is_file():
        cols = read_csv(csv)
        if all(k in cols for k in ("time", *INPUT_NAMES)):
            shown = f"examples/inputs/{csv.name}"
            return cols, f"{shown} ({len(cols['time'])} rows to {cols['time'][-1]:g} s)"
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


# ---- memory ------------------------------------------------------------------------------------
def rss_kb(field: str = "VmRSS") -> int:
    """Resident set size (or VmHWM: its peak) of this process in kB, from /proc/self/status."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def peak_kb() -> int:
    """Peak RSS of this process image: VmHWM. getrusage's ru_maxrss is not used for it: Linux carries
    the parent's high-water mark over fork and exec, so a child of a 250 MB parent reports >= 250 MB."""
    return rss_kb("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


class LoopClock:
    """An override hook of the master (returns nothing, changes nothing) that samples RSS every
    rss_every communication points and notes the first and last (wall, CPU) time."""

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
            rss = rss_kb()
            self.rss_start = self.rss_start or rss
            self.rss_last, self.rss_max = rss, max(self.rss_max, rss)
        self.calls += 1

    def loop(self) -> tuple[float, float]:
        return self.last[0] - self.first[0], self.last[1] - self.first[1]
