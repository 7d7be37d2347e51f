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
