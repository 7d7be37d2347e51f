"""The standalone FMUs (issue 16): the same FMU in C, no Python, for every platform we ship.

Independent truth for each claim: the pythonfmu FMU of the same build, whose solver 0 runs the
same C core (cart_c/setup.c, stepper.c): same numbers to the bit for the same calls, same
statuses and messages for every refusal the Python slave gives. The messages of the C core are
checked against the Python functions they mirror (parameters.problems, start_problems, repr).
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import HERE, Fmu, Log, status_of
from fmpy import read_csv, simulate_fmu

from railcart.physics import compiled, layout
from railcart.physics import parameters as par

ROOT = HERE.parent
MODELS = ("RailCart", "MotorCharacteristic")


@pytest.fixture(scope="module")
def standalone(fmu_dir) -> Path:
    return fmu_dir / "standalone"


def both(fmu_dir, model):
    return fmu_dir / f"{model}.fmu", fmu_dir / "standalone" / f"{model}.fmu"


# ---- the C core's messages are the Python functions' ------------------------------------------------

def test_checks_header_is_generated_from_the_parameters():
    """cart_c/checks.h is what `python -m railcart.physics.layout` writes from parameters.py."""
    assert layout.CHECKS_HEADER.read_text() == layout.checks_header()
    assert layout.VALUES.names[:len(layout.PARAMS.names)] == layout.PARAMS.names


def _values(**changes):
    v = {p.name: p.default for p in par.ALL + par.NUMERICS}
    v.update(changes)
    return v


def _floats(rng, n):
    """Doubles of every magnitude and digit count, both signs, and the specials."""
    out = [0.0, -0.0, math.inf, -math.inf, math.nan, 1e16, 1e15, 9999999999999998.0, 0.0001, 0.00001,
           1e-4 * (1 - 1e-16), 5e-324, 1.7976931348623157e308, 0.1, 1 / 3, 2 / 3, 123456789.0, 1e22, 1e-7]
    out += [float(x) for x in rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)]
    out += [float(np.float64(rng.integers(1, 10 ** 6)) / 10 ** rng.integers(0, 8)) for _ in range(n)]
    return out + [-x for x in out]


def test_the_c_core_prints_values_as_pythons_repr():
    """Every parameter problem names the value as f"{x!r}" does (fixed and exponent forms, specials)."""
    rng = np.random.default_rng(1)
    for x in _floats(rng, 400):
        bad = -abs(x) - 1e-3 if math.isfinite(x) else x  # J1 must be >= 1e-06: always a problem
        assert compiled.problems(_values(J1=bad)) == par.problems(_values(J1=bad)), bad


@pytest.mark.parametrize("name", [p.name for p in par.ALL + par.NUMERICS])
def test_each_parameter_is_refused_as_the_python_slave_refuses_it(name):
    p = par.BY_NAME[name]
    trials = [math.nan, math.inf, -math.inf]
    if p.min is not None:
        trials += [p.min, np.nextafter(p.min, -math.inf), p.min - 1.0, -1e300]
    if p.max is not None:
        trials += [p.max, np.nextafter(p.max, math.inf), p.max * 10, 1e300]
    for x in trials:
        v = _values(**{name: float(x)})
        assert compiled.problems(v) == par.problems(v), (name, x)


def test_combinations_and_start_values_are_refused_as_in_python():
    rng = np.random.default_rng(2)
    cases = [_values(l_max=1.0), _values(l_max=0.5), _values(L=20.0), _values(L=0.5), _values(L=12.0)]
    for v in cases:
        assert compiled.problems(v) == par.problems(v)
    q0, dq0 = [0.0] * 6, [0.0] * 6
    starts = []
    for i, (lo, hi, _) in enumerate(par.START_BOUNDS.values()):
        for x in (lo, hi, np.nextafter(lo, -math.inf), np.nextafter(hi, math.inf), math.nan, math.inf,
                  rng.uniform(lo, hi)):
            q, dq = list(q0), list(dq0)
            (q if i < 6 else dq)[i % 6] = float(x)
            starts.append((q, dq))
    starts += [([0, 0, 0, 0, 60.0, 0], dq0), ([0, 0, 0, 0, -60.0, 0], dq0), ([0, 0, 0, 0, 50.0, 0], dq0),
               ([1e7, -1e7, 1e7, 1e5, 0, 1.5], [1e4, -1e4, 1e4, 100, 1e4, 100])]
    for q, dq in starts:
        for v in (_values(), _values(L=11.9), _values(J1=-1.0)):
            assert compiled.start_problems(v, q, dq) == par.start_problems(v, q, dq), (q, dq)


# ---- the FMU: archive, validation, what its binaries need ----------------------------------------------

@pytest.mark.parametrize("model", MODELS)
def test_the_standalone_fmu_mirrors_the_pythonfmu_fmus_description(fmu_dir, model):
    py, sa = both(fmu_dir, model)
    if not sa.is_file():
        pytest.fail(f"{sa} was not built")
    with zipfile.ZipFile(py) as a, zipfile.ZipFile(sa) as b:
        assert a.read("modelDescription.xml") == b.read("modelDescription.xml")
        names = set(b.namelist())
    assert {f"binaries/linux64/{model}.so", f"binaries/win64/{model}.dll",
            f"binaries/aarch64-linux/{model}.so", "documentation/index.html"} <= names
    assert not any(n.startswith("resources/") for n in names)
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(sa)) == []


@pytest.mark.parametrize("model", MODELS)
def test_the_binaries_need_nothing_but_the_c_runtime(fmu_dir, model, tmp_path):
    """No libpython, no numpy, no path of this machine: only libc and libm (win64: system DLLs)."""
    import subprocess

    _, sa = both(fmu_dir, model)
    with zipfile.ZipFile(sa) as z:
        z.extractall(tmp_path)
    linux = tmp_path / "binaries" / "linux64" / f"{model}.so"
    needed = subprocess.run(["objdump", "-p", str(linux)], capture_output=True, text=True).stdout
    libs = {line.split()[1] for line in needed.splitlines() if line.strip().startswith("NEEDED")}
    assert libs <= {"libm.so.6", "libc.so.6"}, libs
    dll = tmp_path / "binaries" / "win64" / f"{model}.dll"
    imports = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True,
                             text=True).stdout
    dlls = {line.split(":")[1].strip().lower() for line in imports.splitlines() if "DLL Name:" in line}
    assert dlls <= {"kernel32.dll", "msvcrt.dll", "api-ms-win-crt-runtime-l1-1-0.dll"} | {
        d for d in dlls if d.startswith("api-ms-win-crt")}, dlls
    for f in (linux, dll, tmp_path / "binaries" / "aarch64-linux" / f"{model}.so"):
        data = f.read_bytes()
        for word in (b"libpython", b"Py_Initialize", b"python3", str(ROOT).encode(), b"/work/", b"/tmp/"):
            assert word not in data, (f.name, word)


# ---- same numbers to the bit -------------------------------------------------------------------------

def _fmpy_run(fmu, **kw):
    return simulate_fmu(str(fmu), **kw)


def test_the_recorded_paper_case_gives_the_pythonfmu_fmus_numbers_to_the_bit(fmu_dir):
    py, sa = both(fmu_dir, "RailCart")
    inp = read_csv(str(ROOT / "examples" / "inputs" / "paper_start_lifting.csv"))
    a = _fmpy_run(py, input=inp, stop_time=20.0, output_interval=0.01)
    b = _fmpy_run(sa, input=inp, stop_time=20.0, output_interval=0.01)
    assert a.dtype.names == b.dtype.names and len(a) == 2001
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n
    assert np.ptp(b["v_cart"]) > 0.2 and np.ptp(b["swing_deg"]) > 0.5  # the cart moved


@pytest.mark.parametrize("model", MODELS)
def test_every_crosscheck_case_gives_the_pythonfmu_fmus_numbers_to_the_bit(fmu_dir, model):
    import json

    case = ROOT / "crosscheck" / model
    opt = (case / f"{model}_ref.opt").read_text()
    options = dict(line.split(",", 1) for line in opt.splitlines() if "," in line)
    inp = read_csv(str(case / f"{model}_in.csv")) if (case / f"{model}_in.csv").is_file() else None
    kw = dict(stop_time=float(options["StopTime"]), output_interval=float(options["StepSize"]),
              start_time=float(options.get("StartTime", 0.0)), input=inp)
    py, sa = both(fmu_dir, model)
    a, b = _fmpy_run(py, **kw), _fmpy_run(sa, **kw)
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), (n, json.dumps(options))


def test_saved_and_restored_states_give_the_same_numbers(fmu_dir):
    """get, serialize, step on, deserialize, set, step again: identical on both builds, and the
    restored run repeats its first run to the bit."""
    out = {}
    for build, path in zip(("pythonfmu", "standalone"), both(fmu_dir, "RailCart")):
        f, log = Fmu(path), Log()
        s = f.initialized(log, params={"M1": 600.0, "M2": 20000.0})
        vr = [f.vr[n] for n in ("q[4]", "dq[4]", "q[6]", "rope_length", "E_residual", "M_coupling")]
        for k in range(100):
            s.doStep(k * 0.01, 0.01)
        state = s.getFMUstate()
        data = s.serializeFMUstate(state)
        first = []
        for k in range(100, 200):
            s.doStep(k * 0.01, 0.01)
            first.append(s.getReal(vr))
        s.freeFMUstate(state)
        restored = s.deSerializeFMUstate(data)
        s.setFMUstate(restored)
        s.freeFMUstate(restored)
        again = []
        for k in range(100, 200):
            s.doStep(k * 0.01, 0.01)
            again.append(s.getReal(vr))
        assert again == first, build
        out[build] = first
        s.terminate()
        s.freeInstance()
    assert out["pythonfmu"] == out["standalone"]


# ---- same refusals: every status and message the Python slave gives --------------------------------------

class Calls:
    """A sequence of FMI calls on one FMU: every status and every message of warning or worse."""

    def __init__(self, path: Path, name: str = "inst"):
        self.fmu = Fmu(path)
        self.vr = self.fmu.vr
        self.types = {v.name: v.type for v in self.fmu.md.modelVariables}
        self.log = Log()
        self.s = self.fmu.slave(self.log, name)
        self.trace: list = []

    def call(self, what: str, *args):
        fn = getattr(self.s, what)
        self.trace.append((what, status_of(fn, *args)))
        return self

    def set(self, name: str, value):
        typ = self.types.get(name, "Real")
        vr = [self.vr[name]]
        what = {"Boolean": "setBoolean", "Integer": "setInteger", "String": "setString"}.get(typ, "setReal")
        return self.call(what, vr, [value])

    def init(self, tolerance=None, start=0.0, **values):
        self.call("setupExperiment", tolerance, start)
        self.call("enterInitializationMode")
        for k, v in values.items():
            self.set(k.replace("__", "[").replace("_i", "]") if "__" in k else k, v)
        return self.call("exitInitializationMode")

    def result(self):
        msgs = [m for s, _, m in self.log.records if s >= 1]
        return self.trace, msgs


def _trial(path, script):
    c = Calls(path)
    try:
        script(c)
        return c.result()
    finally:
        c.s.freeInstance()


def _q(i):
    return f"q[{i}]"


REFUSALS = {
    # parameters (each problem its own message), combinations, start values
    "parameters": lambda c: c.init(J1=-1.0, m2=math.nan, c3=2e11, default_tolerance=1.0),
    "rope limits": lambda c: c.init(l_max=0.5),
    "L outside": lambda c: c.init(L=13.0),
    "solver unknown": lambda c: c.init(solver=7),
    "start values": lambda c: (c.call("setupExperiment", None, 0.0), c.call("enterInitializationMode"),
                               c.set("q[6]", 1.6), c.set("dq[4]", 101.0), c.set("q[1]", math.inf),
                               c.call("exitInitializationMode")),
    "rope at start": lambda c: (c.call("setupExperiment", None, 0.0), c.call("enterInitializationMode"),
                                c.set("q[5]", -70.0), c.call("exitInitializationMode")),
    # fmi2SetupExperiment
    "tolerance outside (0, 1)": lambda c: c.call("setupExperiment", 2.0, 0.0),
    "tolerance above default_tolerance's range": lambda c: c.init(tolerance=0.5),
    "start time inf": lambda c: c.call("setupExperiment", None, math.inf),
    # inputs
    "nan input before init": lambda c: c.init(M1=math.nan),
    "negative brake before init": lambda c: c.init(M1st=-1.0, M2st=-2.0),
    "nan input in a step": lambda c: (c.init(), c.set("M1", math.nan), c.set("M2", -math.inf),
                                      c.call("doStep", 0.0, 0.01)),
    "negative brake in a step": lambda c: (c.init(), c.set("M2st", -5.0), c.call("doStep", 0.0, 0.01)),
    # steps
    "h = 0": lambda c: (c.init(), c.call("doStep", 0.0, 0.0)),
    "h < 0": lambda c: (c.init(), c.call("doStep", 0.0, -1.0)),
    "h nan": lambda c: (c.init(), c.call("doStep", 0.0, math.nan)),
    "t inf": lambda c: (c.init(), c.call("doStep", math.inf, 0.01)),
    "below resolution": lambda c: (c.init(), c.call("doStep", 0.0, 1e-300)),
    "time mismatch": lambda c: (c.init(), c.call("doStep", 0.0, 0.01), c.call("doStep", 5.0, 0.01)),
    "rope wound up": lambda c: (c.init(M2=80000.0, L=1.2),
                                *[c.call("doStep", k * 0.1, 0.1) for k in range(12)]),
    # call order
    "doStep before init": lambda c: c.call("doStep", 0.0, 0.01),
    "exit init twice": lambda c: (c.init(), c.call("exitInitializationMode")),
    "setup after init": lambda c: (c.init(), c.call("setupExperiment", None, 0.0)),
    "parameter after init": lambda c: (c.init(), c.set("J1", 10.0)),
    "output set": lambda c: c.set("v_cart", 1.0),
    "unknown reference": lambda c: c.call("getReal", [99999]),
    "wrong type": lambda c: c.call("getInteger", [c.vr["J1"]]),
    "step after terminate": lambda c: (c.init(), c.call("terminate"), c.call("doStep", 0.0, 0.01)),
    "after an error": lambda c: (c.init(J1=-1.0), c.call("doStep", 0.0, 0.01), c.call("reset"),
                                 c.init(), c.call("doStep", 0.0, 0.01)),
    "cancel": lambda c: (c.init(), c.call("cancelStep")),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_every_refusal_of_the_python_slave_is_the_standalone_fmus(fmu_dir, case):
    py, sa = both(fmu_dir, "RailCart")
    a, b = _trial(py, REFUSALS[case]), _trial(sa, REFUSALS[case])
    assert a == b
    assert any(status > 0 for _, status in a[0]), "the case refuses nothing"


def test_solvers_1_to_4_are_refused_naming_the_pythonfmu_fmu(fmu_dir):
    for solver in (1, 2, 3, 4):
        trace, msgs = _trial(both(fmu_dir, "RailCart")[1], lambda c, k=solver: c.init(solver=k))
        assert trace[-1] == ("exitInitializationMode", 3)
        assert msgs == [f"parameter solver = {solver}: this standalone RailCart.fmu has solver 0 (RODAS4 "
                        "in C) only; solvers 1-4 (scipy) are in the pythonfmu build of RailCart.fmu "
                        "(railcart build writes it to build/RailCart.fmu)"]


# ---- every platform: linux64 natively, win64 under wine, aarch64-linux under qemu --------------------

PLATFORM_PARAMS = ["linux64", pytest.param("win64", marks=pytest.mark.slow), "aarch64-linux"]


def _recorded_script(md, steps: int = 2000, state_at: int = 1000):
    from test_fmi_host import railcart_script

    s = __import__("fmi_host").Script(md)
    outputs = s.outputs()
    s, lines = railcart_script(md, steps, outputs, state_at=state_at)
    return s, lines, outputs


@pytest.mark.parametrize("platform", PLATFORM_PARAMS)
def test_the_recorded_run_on_every_platform_with_nothing_of_python(fmi_hosts, fmu_dir, platform, tmp_path):
    """2000 steps of the recorded paper case, a state got at step 1000, the second half again
    after set and after serialize/deserialize: in a host with an empty environment (PATH only), no
    Python mapped into the process; linux64 gives fmpy's numbers to the bit, win64 and ARM64 (other
    compilers and libm) within 1e-12 of each signal's range."""
    from fmpy import read_model_description
    from test_fmi_host import fmpy_reference

    _, sa = both(fmu_dir, "RailCart")
    md = read_model_description(str(sa))
    s, lines, outputs = _recorded_script(md)
    res = fmi_hosts.run_fmu(platform, sa, s, tmp_path).check()
    assert res.python == (False, None), res.python
    ref = fmpy_reference(sa, 2000, outputs)
    rows = res.call(lines["first"]).rows + res.call(lines["second"]).rows
    assert [r.t for r in rows] == list(ref["time"][1:])
    for j, name in enumerate(outputs):
        got = np.array([r.values[j] for r in rows], dtype=float)
        want = np.asarray(ref[name][1:], dtype=float)
        if platform == "linux64":
            assert np.array_equal(got, want), name
        else:
            scale = max(float(np.max(np.abs(want))), 1e-300)
            assert np.max(np.abs(got - want)) <= 1e-12 * scale, (name, np.max(np.abs(got - want)) / scale)
    second = [(r.t, r.values) for r in res.call(lines["second"]).rows]
    for again in ("again", "deserialized"):
        assert [(r.t, r.values) for r in res.call(lines[again]).rows] == second, again


def _refusal_script(md):
    """A few refusals of each kind, as one host script: parameters, an input, a step, call order."""
    s = __import__("fmi_host").Script(md)
    s.instantiate("refusals")
    s.setup(0.5, 0.0)
    s.enter_init()
    s.set({"J1": -1.0, "m2": float("nan"), "q[6]": 1.6, "l_max": 0.5})
    s.exit_init()
    s.add("reset")
    s.setup(None, 0.0)
    s.enter_init()
    s.set({"M1st": -1.0})
    s.exit_init()
    s.add("reset")
    s.initialize(None, 0.0)
    s.step(0.0, 1e-300)
    s.add("reset")
    s.initialize(None, 0.0)
    s.set({"M1": float("inf")})
    s.step(0.0, 0.01)
    s.step(0.0, 0.01)
    s.add("get_real", 99999)
    s.free()
    return s


@pytest.mark.parametrize("platform", [p for p in PLATFORM_PARAMS if p != "linux64"])
def test_refusals_read_the_same_on_every_platform(fmi_hosts, fmu_dir, platform, tmp_path):
    """The messages print values as Python does on every C runtime (mingw's printf and strtod
    included): the same statuses and messages as linux64, which test_every_refusal... compares
    with the Python slave."""
    from fmpy import read_model_description

    _, sa = both(fmu_dir, "RailCart")
    md = read_model_description(str(sa))
    runs = {p: fmi_hosts.run_fmu(p, sa, _refusal_script(md), tmp_path / p) for p in ("linux64", platform)}
    logs = {p: [(rec.status, rec.message) for rec in r.logs] for p, r in runs.items()}
    statuses = {p: [(c.command, c.code) for c in r.calls] for p, r in runs.items()}
    assert statuses["linux64"] == statuses[platform]
    assert logs["linux64"] == logs[platform]
    assert any("parameter J1 = -1.0 kg.m2" in m for _, m in logs[platform])


@pytest.mark.parametrize("platform", PLATFORM_PARAMS)
def test_sin_and_cos_of_the_core_are_the_same_doubles_on_every_platform(fmi_hosts, platform, tmp_path):
    """rc_math.h against Python's math.sin/math.cos (glibc): within 1 ulp; the other platforms'
    builds give linux64's bits (the step sequence of the error control depends on them)."""
    import random
    import subprocess

    from fmi_host import require

    rng = random.Random(16)
    xs = [0.0, -0.0, 1e-300, 5e-324, 2 ** -28, 0.3, 0.78125, math.pi / 4, math.pi / 2, math.pi,
          3 * math.pi / 4, 1e5, -1e5, 8e5]
    xs += [rng.uniform(-1.6, 1.6) for _ in range(3000)] + [rng.uniform(-1e4, 1e4) for _ in range(500)]
    xs += [k * math.pi / 2 + d for k in range(-20, 21) for d in (0.0, 1e-9, -1e-12)]
    src = tmp_path / "in.txt"
    src.write_text("".join(f"{x.hex()}\n" for x in xs))

    def run(plat):
        exe = fmi_hosts.compile(plat, [HERE / "native" / "rc_math_check.c"],
                                "rc_math_check.exe" if plat == "win64" else "rc_math_check", shared=False,
                                flags=(f"-I{compiled.SOURCE_DIR}", "-D__USE_MINGW_ANSI_STDIO=1"))
        with open(src) as fin:
            out = subprocess.run([*require(plat).runner, str(exe)], stdin=fin, capture_output=True, text=True,
                                 env=fmi_hosts.environment(plat), timeout=300)
        assert out.returncode == 0, out.stderr
        return [tuple(float.fromhex(v) for v in line.split()) for line in out.stdout.splitlines()]

    got = run(platform)
    assert [g[0] for g in got] == xs
    if platform != "linux64":
        assert got == run("linux64")
        return
    for x, s, c in got:
        for mine, ref in ((s, math.sin(x)), (c, math.cos(x))):
            assert abs(mine - ref) <= math.ulp(ref), (x, mine, ref)


# ---- the motor and the system ------------------------------------------------------------------------

def _motor_sweep(path: Path, values: dict) -> list:
    """Set the parameters, initialize, then w over many magnitudes and every direction, a step
    each: the outputs after every set and every step."""
    f, log = Fmu(path), Log()
    s = f.slave(log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for name, value in values.items():
        if name == "table":
            s.setString([f.vr[name]], [value])
        elif name in ("characteristic", "control", "shaper"):  # the Integers
            s.setInteger([f.vr[name]], [int(value)])
        else:
            s.setReal([f.vr[name]], [float(value)])
    s.exitInitializationMode()
    outs = [f.vr[n] for n in ("M", "M_motor", "n_motor", "slip", "P")]
    got, t = [], 0.0
    for d in (1, 0, -1):
        s.setInteger([f.vr["direction"]], [d])
        for w in (0.0, -0.0, 1e-9, 0.5, 2.0, 19.0, 20.94, 25.0, 300.0, 1e4, 9.9e6, -3.0, -21.0, -1e5):
            s.setReal([f.vr["w"]], [w])
            got.append(s.getReal(outs))
            s.doStep(t, 0.01)
            t += 0.01
            got.append(s.getReal(outs))
    s.terminate()
    s.freeInstance()
    return got


@pytest.mark.parametrize("preset", ["travel_kloss", "travel_linear", "travel_table", "travel_linear_soft",
                                    "hoist_kloss", "hoist_linear", "travel_vfd", "hoist_vfd",
                                    "travel_vf"])
def test_every_motor_preset_gives_the_pythonfmu_fmus_numbers_to_the_bit(fmu_dir, preset):
    from railcart.physics import motor

    values = motor.PRESETS[preset].values
    py, sa = both(fmu_dir, "MotorCharacteristic")
    a, b = _motor_sweep(py, values), _motor_sweep(sa, values)
    assert a == b
    assert any(abs(row[0]) > 1.0 for row in b)  # a torque came out


MOTOR_REFUSALS = {
    "parameters": lambda c: c.init(P_n=-1.0, eta=1.5, characteristic=3),
    "table": lambda c: (c.call("setupExperiment", None, 0.0), c.call("enterInitializationMode"),
                        c.set("characteristic", 4), c.set("table", "0:1, 10:x, 5:3"),
                        c.call("exitInitializationMode")),
    "characteristic unknown": lambda c: c.init(characteristic=9),
    "w out of range at start": lambda c: c.init(w=2e7),
    "w nan in step mode": lambda c: (c.init(), c.set("w", math.nan), c.call("doStep", 0.0, 0.01)),
    "w beyond its range in step mode": lambda c: (c.init(), c.set("w", -1e308), c.call("doStep", 0.0, 0.01)),
    "direction": lambda c: (c.init(), c.set("direction", 2), c.call("doStep", 0.0, 0.01)),
    "parameter after init": lambda c: (c.init(), c.set("eta", 0.5)),
    "call order": lambda c: (c.call("doStep", 0.0, 0.01), c.call("exitInitializationMode")),
}


@pytest.mark.parametrize("case", list(MOTOR_REFUSALS))
def test_every_refusal_of_the_motors_python_slave_is_the_standalone_fmus(fmu_dir, case):
    py, sa = both(fmu_dir, "MotorCharacteristic")
    a, b = _trial(py, MOTOR_REFUSALS[case]), _trial(sa, MOTOR_REFUSALS[case])
    assert a == b
    assert a[1], "the case refuses nothing"


@pytest.mark.parametrize("scenario", ["paper_start_lifting", "full_cycle", "start_lowering"])
def test_the_master_gives_the_same_rows_on_the_standalone_fmus(fmu_dir, scenario):
    """The whole system through railcart's master (the C stream), both builds: the same table."""
    from railcart.cosim import load, run

    sc = load(scenario)
    a = run(sc, fmu_dir=fmu_dir, stop_time=min(sc.stop_time, 8.0), check=True)
    b = run(sc, fmu_dir=fmu_dir, stop_time=min(sc.stop_time, 8.0), check=True, fmus="standalone")
    assert a.names == b.names and len(a) == len(b) > 100
    for name in a.names:
        assert np.array_equal(a[name], b[name]), name


def test_railcart_simulate_runs_on_the_standalone_fmus(fmu_dir, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run.csv"
    res = subprocess.run([sys.executable, "-m", "railcart", "simulate", "paper_start_lifting", "--stop-time",
                          "0.5", "--fmus", "standalone", "--fmu-dir", str(fmu_dir), "-o", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"FMUs from {fmu_dir / 'standalone'}" in res.stdout
    assert out.stat().st_size > 1000


# ---- other hosts: ecos (native, nothing of Python in its process), libcosim ---------------------------

def _host_case(host: str, model: str, fmu: Path, out: Path, env: dict) -> np.ndarray:
    import subprocess
    import sys

    from fmpy import read_csv as fmpy_read

    case = ROOT / "crosscheck" / model
    out.mkdir(parents=True, exist_ok=True)
    script = ROOT / "crosscheck" / ("run_ecos.py" if host == "ecos" else "run_libcosim.py")
    cmd = [sys.executable, str(script), "fmu", str(fmu), "--input", str(case / f"{model}_in.csv"),
           "--options", str(case / f"{model}_ref.opt"), "--output", str(out / "result.csv")]
    if host == "ecos":
        cmd += ["--work", str(out / "work")]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
    return fmpy_read(str(out / "result.csv"))


@pytest.mark.slow
@pytest.mark.parametrize("host", ["ecos", "libcosim"])
@pytest.mark.parametrize("model", MODELS)
def test_ecos_and_libcosim_give_the_pythonfmu_fmus_numbers(fmu_dir, host, model, tmp_path):
    """The cross-check case in ecos (a native C++ host) and libcosim: the standalone FMU with an
    environment of PATH and HOME only (no runtime file: the pythonfmu FMU would not find Python),
    the pythonfmu FMU with the session's registered Python; the same numbers. In ecos's process
    nothing of Python is loaded (the dynamic loader's own record, LD_DEBUG=libs)."""
    from conftest import CLEAN_ENV, ecos_binary, require_module

    if host == "ecos":
        ecos_binary()
    else:
        require_module("libcosimpy", "pip install libcosimpy")
    py, sa = both(fmu_dir, model)
    a = _host_case(host, model, py, tmp_path / "py", {**CLEAN_ENV, "HOME": str(tmp_path)})
    ld = tmp_path / "ld"
    ld.mkdir()
    bare = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "LD_DEBUG": "libs",
            "LD_DEBUG_OUTPUT": str(ld / "ld")}
    b = _host_case(host, model, sa, tmp_path / "sa", bare)
    assert a.dtype.names == b.dtype.names and len(a) > 10
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n
    if host == "ecos":
        logs = [f.read_text(errors="replace") for f in ld.iterdir()]
        native = [t for t in logs if "initialize program:" in t
                  and t.split("initialize program:", 1)[1].split("\n", 1)[0].strip().endswith("/ecos")]
        assert native, "no record of the ecos process"
        assert all(f"{model}.so" in t for t in native) and not any("libpython" in t for t in native)


@pytest.mark.slow
def test_the_standalone_ssp_runs_in_ecos_as_the_pythonfmu_one(fmu_dir, tmp_path):
    """build/standalone/RailCartSystem.ssp (the system on the standalone FMUs) in ecos, with the
    shipped scenario and CSV configuration: the rows of the pythonfmu SSP."""
    import subprocess
    import sys

    from conftest import CLEAN_ENV, ecos_binary
    from fmpy import read_csv as fmpy_read

    from railcart.fmi import ssp
    from railcart.system import DEFAULT_STEP

    ecos_binary()
    system = ROOT / "crosscheck" / "RailCartSystem"
    out = {}
    for build, archive, env in (("py", fmu_dir / ssp.ARCHIVE, {**CLEAN_ENV, "HOME": str(tmp_path)}),
                                ("sa", fmu_dir / "standalone" / ssp.ARCHIVE,
                                 {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})):
        csv = tmp_path / f"{build}.csv"
        cmd = [sys.executable, str(ROOT / "crosscheck" / "run_ecos.py"), "system", str(archive),
               "--parameter-set", ssp.PARAMETER_SET, "--scenario", str(system / "ecos_scenario.xml"),
               "--csv-config", str(system / "ecos_csv.xml"), "--stop-time", "5.0",
               "--step", repr(DEFAULT_STEP),
               "--work", str(tmp_path / f"work_{build}"), "--output", str(csv)]
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        assert res.returncode == 0, f"{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
        out[build] = fmpy_read(str(csv))
    a, b = out["py"], out["sa"]
    assert a.dtype.names == b.dtype.names and len(a) > 50
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n


# ---- restored states: the start values' rules in both builds ----------------------------------------

FORGES = ["swing of 3 rad", "rope beyond l_max", "stuck while moving", "sliding against its motion"]


def _standalone_forge(blob: bytes, vr: dict, forge: str) -> bytes:
    """The standalone FMU's serialized state (standalone_state.c's payload layout) with the same
    impossible values test_hardening._forge puts into the pythonfmu FMU's JSON; framed again."""
    import struct

    from railcart.fmi import ctable
    from railcart.physics import compiled

    head, payload = blob[:24], bytearray(blob[24:])
    fmt, nvr, msl = struct.unpack_from("<3I", payload, 0)
    assert fmt == 1 and msl == compiled.S_LEN
    values = lambda name: struct.unpack_from("<d", payload, 48 + 8 * vr[name])[0]  # noqa: E731
    model = 48 + 16 * nvr
    y = lambda k: model + 8 * (compiled.S_Y + k)  # noqa: E731
    modes = model + 8 * compiled.S_MODES
    put = lambda at, x: struct.pack_into("<d", payload, at, x)  # noqa: E731
    if forge == "swing of 3 rad":
        put(y(5), 3.0)
    elif forge == "rope beyond l_max":
        put(y(4), (values("L") - values("l_max") - 1.0) / values("R"))
    elif forge == "stuck while moving":
        put(y(6 + 3), 0.2), put(modes + 8, 0.0)
    else:
        put(y(6 + 3), -0.2), put(modes + 8, 1.0)
    checksum = ctable.fnv1a64(head[4:16] + bytes(payload)).to_bytes(8, "little")
    return head[:16] + checksum + bytes(payload)


@pytest.mark.parametrize("forge", FORGES)
def test_a_forged_state_is_refused_by_both_builds_with_the_same_message(fmu_dir, forge):
    """A state with a valid frame whose values the start-value rules refuse (issue 20, item 5): both
    builds refuse it with fmi2Error and the same message, and step on as they were."""
    import json

    from test_hardening import H, _forge, _reframe

    texts = {}
    for build, path in zip(("pythonfmu", "standalone"), both(fmu_dir, "RailCart")):
        f, log = Fmu(path), Log()
        s = f.initialized(log)
        s.setReal([f.vr["M1"], f.vr["M2"]], [1500.0, 10000.0])
        for k in range(20):
            s.doStep(k * H, H)
        blob = bytes(s.serializeFMUstate(s.getFMUstate()))
        if build == "pythonfmu":
            state = json.loads(blob[24:])
            _forge(state, f.vr, forge)
            forged = _reframe(json.dumps(state).encode())
        else:
            forged = _standalone_forge(blob, f.vr, forge)
        before = s.getReal([f.vr[n] for n in ("q[4]", "dq[4]", "q[6]")])
        crafted = s.deSerializeFMUstate(forged)
        assert status_of(s.setFMUstate, crafted) == 3, build
        texts[build] = log.text(3)
        assert s.getReal([f.vr[n] for n in ("q[4]", "dq[4]", "q[6]")]) == before
        s.doStep(20 * H, H)
        s.freeInstance()
    assert texts["pythonfmu"] == texts["standalone"]
    assert "the saved cart state is not one the cart can be in: saved " in texts["standalone"]


def test_the_c_cores_check_of_a_saved_state_is_cartstate_problems():
    """rc_cart_state_problems against integrate.CartState.problems on random and edge states."""
    from railcart.physics.cart import N_STATE, Inputs
    from railcart.physics.integrate import CartState

    assert layout.VALUES.names[:len(par.ALL)] == tuple(p.name for p in par.ALL)
    rng = np.random.default_rng(20)
    values = _values()
    for trial in range(600):
        y = np.zeros(N_STATE)
        y[:6] = rng.normal(0, [0.01, 0.01, 0.01, 10, 40, 1.2])
        y[6:12] = rng.normal(0, 1, 6) * (rng.random(6) < 0.6)
        if trial % 7 == 0:
            y[rng.integers(0, 12)] = rng.choice([math.inf, 1e7, -1e6, 3.0])
        modes = [int(m) for m in rng.integers(-1, 2, 3)]
        st = CartState(float(rng.uniform(0, 10)), y, modes, 1e-4)
        v = values if trial % 11 else _values(J1=-1.0)
        u = Inputs(0.0, 0.0, *(float(x) for x in rng.choice([0.0, 500.0], 2)))
        py = st.problems({p.name: v[p.name] for p in par.ALL}, u)
        assert compiled.state_problems(v, st, u) == py, (trial, py)


@pytest.mark.parametrize("platform", [p for p in PLATFORM_PARAMS if p != "linux64"])
def test_the_motor_on_every_platform(fmi_hosts, fmu_dir, platform, tmp_path):
    """Every characteristic (three presets) over a sweep of w and both directions, set by set, in
    the host on linux64 and on the other platform: within 1e-12 relative of linux64 (whose numbers
    the sweep in-process compares with the pythonfmu FMU's to the bit)."""
    from fmpy import read_model_description

    from railcart.physics import motor

    _, sa = both(fmu_dir, "MotorCharacteristic")
    md = read_model_description(str(sa))
    s = __import__("fmi_host").Script(md)
    outs = ["M", "M_motor", "n_motor", "slip", "P"]
    gets = []
    for preset in ("travel_kloss", "travel_table", "hoist_kloss", "travel_linear"):
        values = dict(motor.PRESETS[preset].values)
        s.instantiate(preset)
        s.setup(None, 0.0)
        s.enter_init()
        s.set({k: (int(v) if k in ("characteristic", "control", "shaper") else v) for k, v in values.items()})
        s.exit_init()
        t = 0.0
        for d in (1, -1):
            s.set({"direction": d})
            for w in (0.0, 0.3, 5.0, 19.5, 20.9, 21.5, 40.0, -7.0, 1e3):
                s.set({"w": w})
                gets += s.get(outs)
                s.step(t, 0.01)
                t += 0.01
        s.free()
    runs = {p: fmi_hosts.run_fmu(p, sa, s, tmp_path / p).check() for p in ("linux64", platform)}
    for line in gets:
        a, b = runs["linux64"].call(line).values, runs[platform].call(line).values
        assert a.keys() == b.keys()
        for vr in a:
            assert abs(a[vr] - b[vr]) <= 1e-12 * max(abs(a[vr]), 1e-300), (line, vr, a[vr], b[vr])
    assert runs[platform].python == (False, None)


def test_without_a_c_compiler_no_standalone_fmu_is_written_and_the_last_line_says_so(fmu_dir, tmp_path,
                                                                                     monkeypatch):
    from railcart.fmi import builder

    monkeypatch.setenv("RAILCART_CC_LINUX64", str(tmp_path / "no-such-gcc"))
    lines = []
    fmus = [fmu_dir / f"{m}.fmu" for m in MODELS]
    assert builder.build_standalone(builder.models(), fmus, tmp_path / "standalone", log=lines.append) == []
    assert lines == [f"no standalone FMUs: {tmp_path / 'no-such-gcc'} is missing (apt-get install gcc)"]
    assert not (tmp_path / "standalone").exists()


def test_a_missing_cross_compiler_leaves_its_folder_out_and_says_so(fmu_dir, tmp_path, monkeypatch):
    from railcart.fmi import builder

    monkeypatch.setenv("RAILCART_CC_WIN64", str(tmp_path / "no-such-mingw"))
    lines = []
    out = builder.build_standalone(builder.models(), [fmu_dir / f"{m}.fmu" for m in MODELS], tmp_path / "sa",
                                   log=lines.append)
    assert [p.name for p in out] == ["MotorCharacteristic.fmu", "RailCart.fmu"]
    with zipfile.ZipFile(tmp_path / "sa" / "RailCart.fmu") as z:
        names = z.namelist()
        page = z.read("documentation/index.html").decode()
    assert not any(n.startswith("binaries/win64/") for n in names)
    assert any("not built: win64" in line for line in lines)
    assert "win64 (apt-get install gcc-mingw-w64-x86-64)" in page


@pytest.mark.parametrize("model", MODELS)
def test_check_fmu_says_a_standalone_fmu_needs_no_python_and_is_ready(fmu_dir, model):
    import subprocess
    import sys

    _, sa = both(fmu_dir, model)
    res = subprocess.run([sys.executable, "-m", "railcart", "check-fmu", str(sa)], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "it needs no Python" in res.stdout and "binaries for aarch64-linux, linux64, win64" in res.stdout
    verdict = f"{model}.fmu: standalone, ready in any FMI 2.0 co-simulation host here"
    assert res.stdout.rstrip().endswith(verdict)
    assert "libpython" not in res.stdout and "MISSING" not in res.stdout


# ---- any call order, any value: random sequences of calls on both builds -------------------------------

_ODD_VALUES = [0.0, -1.0, 1.0, 1e300, -1e300, math.nan, math.inf, 5e-324, 0.5, 1000.0, 2e7]


def _random_calls(seed: int):
    """A random sequence of 14 FMI calls (set-up, modes, sets of any Real or Integer variable to
    odd values, steps good and bad, gets, a state got and set, reset, terminate)."""
    import random

    def run(c):
        rng = random.Random(seed)
        reals = [v.name for v in c.fmu.md.modelVariables if v.type == "Real"]
        ints = [v.name for v in c.fmu.md.modelVariables if v.type == "Integer"]
        t = 0.0
        for _ in range(14):
            op = rng.choice(["setup", "enter", "exit", "setr", "setr", "seti", "step", "step", "get", "state",
                             "reset", "term", "bad step"])
            if op == "setup":
                tol, start = rng.choice([None, 1e-6, 0.5, 2.0]), rng.choice([0.0, 1.0, math.inf])
                c.call("setupExperiment", tol, start)
            elif op == "enter":
                c.call("enterInitializationMode")
            elif op == "exit":
                c.call("exitInitializationMode")
            elif op == "setr":
                c.set(rng.choice(reals), rng.choice(_ODD_VALUES))
            elif op == "seti":
                c.set(rng.choice(ints), rng.choice([0, 1, 5, -3]))
            elif op == "step":
                c.call("doStep", t, 0.01)
                t += 0.01
            elif op == "bad step":
                at, h = rng.choice([t, t + 1, math.nan]), rng.choice([0.0, -1.0, 1e-300, math.inf, 0.01])
                c.call("doStep", at, h)
            elif op == "get":
                name = rng.choice(reals)
                try:
                    c.trace.append(("value", name, repr(c.s.getReal([c.vr[name]])[0])))
                except Exception as exc:  # noqa: BLE001 - the status is what is compared
                    c.trace.append(("value refused", name, type(exc).__name__))
            elif op == "state":
                try:
                    st = c.s.getFMUstate()
                    c.call("setFMUstate", st)
                    c.s.freeFMUstate(st)
                except Exception as exc:  # noqa: BLE001
                    c.trace.append(("state refused", type(exc).__name__))
            elif op == "reset":
                c.call("reset")
                t = 0.0
            else:
                c.call("terminate")
    return run


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("seeds", [range(0, 40), pytest.param(range(40, 400), marks=pytest.mark.slow)],
                         ids=["40", "360"])
def test_random_call_sequences_give_the_same_statuses_messages_and_values(fmu_dir, model, seeds):
    """Any call order and any value: both builds answer alike (statuses, messages of warning or
    worse, the values got), sequence by sequence."""
    py, sa = both(fmu_dir, model)
    for seed in seeds:
        assert _trial(py, _random_calls(seed)) == _trial(sa, _random_calls(seed)), seed
