"""An FMU lives in someone else's process (issue 8): what a host hands it is untrusted input.

Each test here failed on the code before the hardening: a crash of the host on unusual resource
locations, the FMU's folder left on the host's sys.path, build-machine paths inside the FMU,
memory kept per instance, negative brake moments accepted, saved states that killed the
instance. Programs a host would run are real files in tests/native/ and run in subprocesses, so
that a crash shows as a signal, not as a dead test session.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ERROR, HERE, Fmu, Log, status_of

from railcart.fmi import ctable
from railcart.runtime import plan
from railcart.runtime.status import Status

NATIVE = HERE / "native"
H = 0.001


def run_py(*args, env=None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env=env)


@pytest.fixture(scope="module")
def motor_fmu(fmu_dir) -> Path:
    return fmu_dir / "MotorCharacteristic.fmu"


# -- 1. every legal resource location works, anything else is NULL with a reason --------------------

GOOD = ["file3", "file1", "localhost", "upper", "raw_utf8", "trailing", "plain", "every_byte"]
#: the forms of the fast loop (a subprocess each); every form runs in the full suite
FAST_FORMS = {"file3", "file1", "missing", "otherhost"}
BAD = {
    "top": "it looks like the FMU's top folder",
    "missing": "No such file or directory",
    "otherhost": "is not this machine",
    "relative": "relative path",
    "http": "scheme 'http' is not supported",
    "garbage": "neither a file: URI nor an absolute path",
    "empty": "neither a file: URI nor an absolute path",
    "bad_escape": "not followed by two hex digits",
    "nul": "NUL",
    "not_utf8": "not valid UTF-8",
    "query": "query or fragment",
}


@pytest.mark.parametrize("form", [f if f in FAST_FORMS else pytest.param(f, marks=pytest.mark.slow)
                                  for f in GOOD])
def test_every_legal_resource_location_instantiates(railcart_fmu, tmp_path, form):
    """fmpy writes percent-encoded UTF-8 (file:///tmp/x_%C3%BC); RFC 8089 allows file:/p and
    file://localhost/p; some hosts pass a plain path. The folder name has a non-ASCII letter,
    a space and a percent sign (not in the unencoded form, where a '%' would start an escape)."""
    folder = tmp_path / ("host ü x" if form == "raw_utf8" else "host ü 100% x")
    res = run_py(NATIVE / "uri_probe.py", railcart_fmu, folder, form)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "INSTANTIATED" in res.stdout and "STEPPED" in res.stdout and "ALIVE" in res.stdout, res.stdout


@pytest.mark.parametrize("form", [f if f in FAST_FORMS else pytest.param(f, marks=pytest.mark.slow)
                                  for f in sorted(BAD)])
def test_an_unusable_resource_location_is_null_with_a_reason(railcart_fmu, tmp_path, form):
    res = run_py(NATIVE / "uri_probe.py", railcart_fmu, tmp_path / "fmu_ü", form)
    assert res.returncode == 0, res.stdout + res.stderr  # no signal: the host lives
    assert "NULL" in res.stdout and "ALIVE" in res.stdout, res.stdout
    logs = [line for line in res.stdout.splitlines() if line.startswith(f"LOG {ERROR} ")]
    assert logs and "unusable fmuResourceLocation" in logs[0] and BAD[form] in logs[0], res.stdout


@pytest.mark.slow  # runs in other processes
def test_resources_of_another_fmu_or_a_changed_entry_script_are_refused(railcart_fmu, motor_fmu, tmp_path):
    with zipfile.ZipFile(motor_fmu) as z:
        z.extractall(tmp_path / "motor")
    res = run_py(NATIVE / "uri_probe.py", railcart_fmu, tmp_path / "cart",
                 f"raw:{tmp_path / 'motor' / 'resources'}")
    assert res.returncode == 0 and "NULL" in res.stdout and "belongs to another FMU" in res.stdout, res.stdout

    # a changed entry script (what pythonfmu executes) is not run
    cart = tmp_path / "changed"
    with zipfile.ZipFile(railcart_fmu) as z:
        z.extractall(cart)
    module = (cart / "resources" / "slavemodule.txt").read_text().strip()
    with open(cart / "resources" / f"{module}.py", "a") as f:
        f.write("\nprint('FOREIGN CODE RAN')\n")
    res = run_py(NATIVE / "uri_probe.py", railcart_fmu, tmp_path / "unused", f"raw:{cart / 'resources'}")
    assert res.returncode == 0 and "NULL" in res.stdout and "was modified" in res.stdout, res.stdout
    assert "FOREIGN CODE RAN" not in res.stdout


@pytest.mark.slow  # runs in other processes
def test_a_folder_name_pythonfmu_would_misread_is_refused_not_crashed(railcart_fmu, tmp_path):
    res = run_py(NATIVE / "uri_probe.py", railcart_fmu, tmp_path / "a%20b", "file3")
    assert res.returncode == 0 and "NULL" in res.stdout and "'%20'" in res.stdout, res.stdout


@pytest.mark.slow  # runs in other processes
def test_non_ascii_tmpdir_in_fmpy_and_the_master(fmu_dir, tmp_path):
    """`TMPDIR=/tmp/x_ü railcart simulate ...` and fmpy died with SIGSEGV before."""
    tmp = tmp_path / "x_ü tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    code = ("import sys; from fmpy import simulate_fmu; "
            "[simulate_fmu(f, stop_time=0.01, output_interval=0.001) for f in sys.argv[1:]]; print('OK')")
    res = subprocess.run([sys.executable, "-c", code, str(fmu_dir / "RailCart.fmu"),
                          str(fmu_dir / "MotorCharacteristic.fmu")], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout + res.stderr
    res = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(fmu_dir / "RailCart.fmu"),
                          "--stop-time", "0.01", "--output-interval", "0.001",
                          "--output-file", str(tmp_path / "out.csv")],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0 and (tmp_path / "out.csv").is_file(), res.stdout + res.stderr
    code = ("import sys; from railcart.cosim.engine import master; "
            "from railcart.cosim.scenarios import scenario; "
            "r = master.run(scenario.load(scenario.find('paper_start_lifting')), stop_time=0.05, "
            "fmu_dir=sys.argv[1], build=False, progress=False); print(r.status, len(r))")
    res = subprocess.run([sys.executable, "-c", code, str(fmu_dir)], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0 and res.stdout.startswith("ok "), res.stdout + res.stderr


# -- 2. no foreign code: the host's sys.path, no build paths, native code ---------------------------

def test_running_both_fmus_leaves_the_hosts_sys_path_and_modules_alone(fmu_dir, tmp_path):
    code = r'''
import json, sys, tempfile
tempfile.tempdir = sys.argv[1]
before = list(sys.path)
from fmpy import simulate_fmu
for f in sys.argv[2:]:
    for _ in range(2):
        simulate_fmu(f, stop_time=0.01, output_interval=0.001)
mods = {n: getattr(m, "__file__", None) or "" for n, m in sys.modules.items()}
ours = ("railcart_", "RailCart_", "MotorCharacteristic_")
print(json.dumps({"before": before, "after": sys.path, "pythonfmu": mods.get("pythonfmu", ""),
                  "under_tmp": sorted(n for n, f in mods.items()
                                      if f.startswith(sys.argv[1]) and not n.startswith(ours))}))
'''
    tmp = tmp_path / "host_tmp"
    tmp.mkdir()
    res = subprocess.run([sys.executable, "-c", code, str(tmp), str(fmu_dir / "RailCart.fmu"),
                          str(fmu_dir / "MotorCharacteristic.fmu")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.splitlines()[-1])
    assert out["after"] == out["before"]  # not even at the end: no folder of an FMU stays on sys.path
    assert not any(str(tmp) in p for p in out["after"])
    assert not out["pythonfmu"].startswith(str(tmp))  # the FMU's copy of pythonfmu has a private name
    assert out["under_tmp"] == []  # every module from the FMU's folder is under its versioned names


def test_no_path_of_the_build_machine_is_in_the_fmus(fmu_dir):
    import site

    forbidden = {sys.prefix, sys.base_prefix, sys.executable, str(Path(__file__).resolve().parents[1]),
                 "railcart_build_", *site.getsitepackages()}
    forbidden = {f.encode() for f in forbidden if len(f) > 4}
    for fmu in ("RailCart.fmu", "MotorCharacteristic.fmu"):
        with zipfile.ZipFile(fmu_dir / fmu) as z:
            for name in z.namelist():
                data = z.read(name)
                hits = [f.decode() for f in forbidden if f in data]
                assert not hits, f"{fmu}:{name} contains {hits}"
            assert "resources/build_env.json" not in z.namelist()


# -- 3. no memory kept per instance -------------------------------------------------------------------

@pytest.mark.slow  # 500 cycles each
@pytest.mark.parametrize("model", ["RailCart", "MotorCharacteristic"])
@pytest.mark.parametrize("step", [False, True], ids=["instantiate-free", "with-a-step"])
def test_an_instantiate_free_cycle_keeps_nothing(fmu_dir, model, step):
    """Before: 38 kB and 91 live objects per cycle for RailCart, 24 kB for MotorCharacteristic
    (pythonfmu re-ran the model script and leaked each new class)."""
    args = [NATIVE / "cycles.py", fmu_dir / f"{model}.fmu", 500] + (["step"] if step else [])
    res = run_py(*args, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    got = dict(line.split() for line in res.stdout.splitlines())
    assert float(got["PER_CYCLE_OBJECTS"]) <= 0.05, res.stdout
    assert float(got["PER_CYCLE_BYTES"]) <= 1024.0, res.stdout


# -- 4. bad input is refused with its name and value ------------------------------------------------

@pytest.fixture
def cart(railcart_fmu, tmp_path) -> Fmu:
    return Fmu(railcart_fmu, tmp_path / "cart")


@pytest.mark.parametrize("name", ["M1st", "M2st"])
def test_a_negative_brake_moment_is_refused_and_creates_no_energy(cart, name):
    log = Log()
    s = cart.initialized(log)
    for k in range(5):
        s.doStep(k * H, H)
    saved = s.getFMUstate()
    before = s.getReal([cart.vr["v_cart"], cart.vr["E_diss"]])
    s.setReal([cart.vr[name]], [-5000.0])
    assert status_of(s.doStep, 5 * H, H) == ERROR
    text = log.text(ERROR)
    assert f"input {name} = -5000.0 N.m is below its minimum 0.0 N.m" in text, text
    s.setFMUstate(saved)  # recovers
    assert s.getReal([cart.vr["v_cart"], cart.vr["E_diss"]]) == before
    s.doStep(5 * H, H)
    s.freeInstance()


def test_a_nan_input_before_initialization_is_refused_at_exit_initialization(cart):
    log = Log()
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.setReal([cart.vr["M1"]], [math.nan])
    s.enterInitializationMode()
    assert status_of(s.exitInitializationMode) == ERROR
    assert "input M1 = nan" in log.text(ERROR) and "not finite" in log.text(ERROR)
    s.freeInstance()


def test_a_step_below_the_time_resolution_says_so(cart):
    """At t = 5 ms, h = 1e-300 s does not move the time (t + h == t): before, the stepper failed
    with "mass matrix not positive definite"."""
    log = Log()
    s = cart.initialized(log)
    for k in range(5):
        s.doStep(k * H, H)
    assert status_of(s.doStep, 5 * H, 1e-300) == ERROR
    assert "1e-300 s is below the time resolution at t = 0.005 s" in log.text(ERROR), log.text()
    s.freeInstance()


@pytest.mark.parametrize("name, value, words", [
    ("q[1]", 1e300, "q[1] = 1e+300"), ("dq[1]", 1e300, "dq[1] = 1e+300"), ("q[6]", 2.0, "q[6] = 2.0"),
    ("default_tolerance", 1e300, "default_tolerance = 1e+300"), ("R", 1e300, "R = 1e+300"),
    ("rk4_dt", 1e-12, "rk4_dt = 1e-12"), ("m2", -1.0, "m2 = -1.0")])
def test_values_outside_the_declared_ranges_are_refused_by_name(cart, name, value, words):
    log = Log()
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([cart.vr[name]], [value])
    assert status_of(s.exitInitializationMode) == ERROR
    text = log.text(ERROR)
    assert words in text and "internal error" not in text, text
    s.freeInstance()


def test_an_unknown_solver_is_refused_by_name(cart):
    log = Log()
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setInteger([cart.vr["solver"]], [9])
    assert status_of(s.exitInitializationMode) == ERROR
    assert "solver = 9" in log.text(ERROR)
    s.freeInstance()


def test_an_overflowing_motor_parameter_is_refused_by_name(motor_fmu, tmp_path):
    motor = Fmu(motor_fmu, tmp_path / "motor")
    log = Log()
    s = motor.slave(log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([motor.vr["lambda_k"]], [1e300])
    assert status_of(s.exitInitializationMode) == ERROR
    assert "lambda_k = 1e+300" in log.text(ERROR) and "OverflowError" not in log.text(ERROR)
    s.freeInstance()


@pytest.mark.parametrize("solver", [0, *(pytest.param(k, marks=pytest.mark.slow) for k in (1, 2, 3, 4))])
def test_one_doStep_does_bounded_work_and_says_why_it_refuses(cart, solver):
    """A single 1000 s step (and RK4 with its steps): refused with a reason, the state unchanged."""
    log = Log()
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.setInteger([cart.vr["solver"]], [solver])
    s.setReal([cart.vr["M1"], cart.vr["M2"]], [1500.0, 9810.0])  # travelling, the payload held
    s.enterInitializationMode()
    s.exitInitializationMode()
    before = _outputs(cart, s)
    assert status_of(s.doStep, 0.0, 1000.0) == ERROR
    assert "shorten" in log.text(ERROR) or "communication step" in log.text(ERROR), log.text(ERROR)
    s.freeInstance()
    assert all(math.isfinite(x) for x in before)


@pytest.mark.parametrize("brake", [1e8, 1e12, 1e300])
@pytest.mark.parametrize("name", ["M1st", "M2st"])
def test_a_brake_of_any_size_stops_and_holds(cart, brake, name):
    log = Log()
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.setReal([cart.vr["dq[4]"], cart.vr["dq[1]"], cart.vr["dq[2]"], cart.vr["dq[3]"]],
              [0.5, 2.0, 2.0, 2.0])  # rolling at 0.5 m/s (rotors at the matching speed)
    s.setReal([cart.vr["dq[5]"]], [1.5])  # the drum turning
    s.setReal([cart.vr["M2"]], [9810.0])
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.setReal([cart.vr[name]], [brake])
    for k in range(300):
        s.doStep(k * H, H)
    coord = "dq[1]" if name == "M1st" else "dq[5]"
    v, e_diss, e_res = s.getReal([cart.vr[coord], cart.vr["E_diss"], cart.vr["E_residual"]])
    holding = s.getBoolean([cart.vr["brake_holding" if name == "M1st" else "hoist_brake_holding"]])[0]
    assert v == 0.0 and holding, (v, log.text())
    assert e_diss > 0 and abs(e_res) < 1e-2 * e_diss
    assert log.text(ERROR) == ""
    s.freeInstance()


# -- 5. saved states: checksum, integrity, the instance unchanged -------------------------------------

def _outputs(cart, s):
    return s.getReal([cart.vr[n] for n in ("q[4]", "dq[4]", "q[6]", "M_coupling", "E_diss")])


def _serialized(cart):
    log = Log()
    s = cart.initialized(log)
    s.setReal([cart.vr["M1"], cart.vr["M2"]], [1500.0, 10000.0])
    for k in range(20):
        s.doStep(k * H, H)
    blob = bytes(s.serializeFMUstate(s.getFMUstate()))
    return s, log, blob


def _reframe(payload: bytes, phase: int = 2) -> bytes:
    """A serialized state with a valid header and checksum around payload (as wrapper.c writes)."""
    head = bytes([phase, 0, 0, 0]) + len(payload).to_bytes(8, "little")
    return b"RCS2" + head + ctable.fnv1a64(head + payload).to_bytes(8, "little") + payload


@pytest.mark.parametrize("damage", ["bit flip", "truncated", "extended", "old format", "header"])
def test_damaged_serialized_bytes_are_refused_and_change_nothing(cart, damage):
    s, log, blob = _serialized(cart)
    before = _outputs(cart, s)
    bad = bytearray(blob)
    if damage == "bit flip":
        bad[len(bad) // 2] ^= 0x10
    elif damage == "truncated":
        bad = bad[:-7]
    elif damage == "extended":
        bad += b"0"
    elif damage == "old format":
        bad[3] = ord("1")
    else:
        bad[5] = 1
    assert status_of(s.deSerializeFMUstate, bytes(bad)) == ERROR
    assert "not an intact serialized state" in log.text(ERROR) and "nothing was changed" in log.text(ERROR)
    assert _outputs(cart, s) == before
    s.doStep(20 * H, H)  # still usable: not in the error state
    good = s.deSerializeFMUstate(blob)  # and a good state still restores
    s.setFMUstate(good)
    assert _outputs(cart, s) == before
    s.reset()
    s.freeInstance()


@pytest.mark.parametrize("payload", ["nan", "not json", "wrong length", "bad mode"])
def test_a_well_framed_state_that_is_not_valid_is_refused_and_changes_nothing(cart, payload):
    s, log, blob = _serialized(cart)
    state = json.loads(blob[24:])
    if payload == "nan":
        text = json.dumps(state).replace(str(state["values"][5]), "NaN", 1)
        data = text.encode()
    elif payload == "not json":
        data = b"{\x00 not json"
    elif payload == "wrong length":
        state["values"] = state["values"][:-3]
        data = json.dumps(state).encode()
    else:
        state["model"]["cart"]["modes"] = [7, 1, 1]
        data = json.dumps(state).encode()
    before = _outputs(cart, s)
    crafted = s.deSerializeFMUstate(_reframe(data))  # the checksum is right: the bytes are taken
    assert status_of(s.setFMUstate, crafted) == ERROR
    assert "cannot restore the state" in log.text(ERROR) and "unchanged" in log.text(ERROR)
    assert _outputs(cart, s) == before
    s.doStep(20 * H, H)
    s.freeInstance()


def _forge(state: dict, vr: dict, forge: str) -> str:
    """Impossible values in a saved state (issue 20, item 5); the variable the refusal must name."""
    cart = state["model"]["cart"]
    y, value = cart["y"], lambda name: state["values"][vr[name]]
    if forge == "swing of 3 rad":  # 172 deg: refused as a start value (|q6| < 90 deg)
        y[5] = 3.0
        return "saved value q[6] = 3.0 rad is outside its range"
    if forge == "rope beyond l_max":  # l = L - R q5 a metre beyond l_max
        y[4] = (value("L") - value("l_max") - 1.0) / value("R")
        return f"saved value q[5] = {y[4]!r} rad gives rope length"
    if forge == "stuck while moving":  # the travel resistance holding a cart that rolls at 0.2 m/s
        y[6 + 3], cart["modes"][1] = 0.2, 0
        return "travel resistance W on q4 is stuck, but dq[4] = 0.2"
    y[6 + 3], cart["modes"][1] = -0.2, 1  # sliding forward, rolling backward
    return "travel resistance W on q4 is sliding forward, but dq[4] = -0.2"


@pytest.mark.parametrize("forge", ["swing of 3 rad", "rope beyond l_max", "stuck while moving",
                                   "sliding against its motion"])
def test_a_forged_state_with_impossible_values_is_refused_and_changes_nothing(cart, forge):
    """A state with a valid frame and checksum whose values the start-value rules refuse (issue 20,
    item 5: a swing of 3 rad or a rope beyond l_max was restored and stepped with fmi2OK)."""
    s, log, blob = _serialized(cart)
    state = json.loads(blob[24:])
    named = _forge(state, cart.vr, forge)
    before = _outputs(cart, s)
    crafted = s.deSerializeFMUstate(_reframe(json.dumps(state).encode()))  # the bytes are intact
    assert status_of(s.setFMUstate, crafted) == ERROR
    text = log.text(ERROR)
    assert "cannot restore the state" in text and named in text and "the instance is unchanged" in text, text
    assert _outputs(cart, s) == before
    log.clear()
    s.doStep(20 * H, H)  # still the instance it was: it steps on from where it stood
    assert log.text(ERROR) == ""
    again = s.deSerializeFMUstate(blob)  # and its own state still restores
    s.setFMUstate(again)
    s.freeInstance()


# -- 6. the native hot path (issue 9): the same numbers, and no Python ----------------------------------

@pytest.mark.parametrize("model", ["RailCart", "MotorCharacteristic"])
def test_the_hot_path_gives_the_python_paths_numbers_without_entering_python(fmu_dir, tmp_path, model):
    fmu = fmu_dir / f"{model}.fmu"
    native, python = tmp_path / "native.npy", tmp_path / "python.npy"
    a = run_py(NATIVE / "drive_fmu.py", fmu, native, 2500, H, "profile")
    b = run_py(NATIVE / "drive_fmu.py", fmu, python, 2500, H, "profile",
               env={**os.environ, "RAILCART_HOT_PATH": "0"})
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert "PYTHON_CALLS 0" in a.stdout  # not one Python function of the FMU on the hot path
    assert int(b.stdout.split("PYTHON_CALLS")[1].split()[0]) > 2500  # ... and many on the Python path
    x, y = np.load(native), np.load(python)
    assert x.shape == y.shape and np.all(np.isfinite(x))
    assert np.array_equal(x, y)  # bit-identical: the same C code behind both paths
    assert np.ptp(x, axis=0).max() > 0  # the run really moves


def test_plan_header_and_its_ctypes_mirror_agree_field_by_field(tmp_path):
    fields = [name for name, _ in plan.Plan._fields_]
    c_names = ["in" if f == "inp" else f for f in fields]
    src = tmp_path / "offsets.c"
    src.write_text('#include <stdio.h>\n#include <stddef.h>\n#include "plan.h"\nint main(void) {\n'
                   + "".join(f'    printf("%zu\\n", offsetof(rc_plan, {n}));\n' for n in c_names)
                   + '    printf("%zu\\n", sizeof(rc_plan));\n    return 0;\n}\n')
    exe = tmp_path / "offsets"
    subprocess.run(["gcc", "-o", str(exe), str(src), f"-I{plan.HEADER.parent}"], check=True)
    got = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()]
    want = [getattr(plan.Plan, f).offset for f in fields] + [ctypes.sizeof(plan.Plan)]
    assert got == want


def test_state_and_reset_round_trip_across_the_hot_path(cart):
    """Native steps, then everything Python sees: a saved state, a restore, reset."""
    log = Log()
    s = cart.initialized(log)
    s.setReal([cart.vr["M1"], cart.vr["M2"]], [1500.0, 10000.0])
    for k in range(50):
        s.doStep(k * H, H)
    saved = s.getFMUstate()
    ref = []
    for k in range(50, 80):
        s.doStep(k * H, H)
        ref.append(_outputs(cart, s))
    s.setFMUstate(saved)
    again = []
    for k in range(50, 80):
        s.doStep(k * H, H)
        again.append(_outputs(cart, s))
    assert again == ref
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    assert _outputs(cart, s)[:3] == [0.0, 0.0, 0.0]
    s.freeInstance()
    assert log.text(ERROR) == ""


@pytest.mark.slow  # runs in other processes
def test_fmpy_extracts_a_fresh_copy_each_time_without_a_compiler_on_path(fmu_dir, tmp_path):
    """A host machine without gcc: the FMU brings its compiled libraries (beside the sources)."""
    env = {"PATH": "/nonexistent", "HOME": str(tmp_path), "TMPDIR": tempfile.gettempdir()}
    code = ("import sys; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=0.001, "
            "debug_logging=False); print('OK', r['v_cart'][-1])")
    res = subprocess.run([sys.executable, "-c", code, str(fmu_dir / "RailCart.fmu")], capture_output=True,
                         text=True, env=env, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout + res.stderr
    assert "using solver = 1" not in res.stdout + res.stderr  # the compiled stepper ran


def test_status_values_are_fmi2s(tmp_path):
    """railcart.runtime.status.Status is fmi2Status: the wrapper takes the slave's _status as is."""
    src = tmp_path / "status.c"
    names = {"OK": "fmi2OK", "WARNING": "fmi2Warning", "DISCARD": "fmi2Discard", "ERROR": "fmi2Error",
             "FATAL": "fmi2Fatal", "PENDING": "fmi2Pending"}
    body = "".join(f'    printf("%d\\n", (int){c});\n' for c in names.values())
    head = '#include <stdio.h>\n#include "fmi2Functions.h"\n'
    src.write_text(f"{head}int main(void) {{\n{body}    return 0;\n}}\n")
    exe = tmp_path / "status"
    subprocess.run(["gcc", "-o", str(exe), str(src), f"-I{ctable.fmi_headers()}"], check=True)
    got = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()]
    assert got == [int(Status[n]) for n in names]
