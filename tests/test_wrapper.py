"""The native wrapper around pythonfmu's binary (railcart.fmi.shim, wrapper.c).

Python hosts: fmpy's FMU2Slave on the session's RailCart.fmu. Native hosts: the
``ecos`` CLI of PyPI's ecospy and a small C host compiled here, both run with a
clean environment (no LD_PRELOAD, PYTHONPATH or PYTHONHOME).
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    CLEAN_ENV,
    ERROR,
    FATAL,
    HERE,
    OK,
    WARNING,
    FMICallException,
    Fmu,
    Log,
    ecos_binary,
    status_of,
)
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from railcart.fmi import builder, ctable, shim
from railcart.runtime import register_python

H = 0.01  # communication step, s


@pytest.fixture(scope="module")
def cart(railcart_fmu, tmp_path_factory) -> Fmu:
    return Fmu(railcart_fmu, tmp_path_factory.mktemp("cart"))


@pytest.fixture
def log() -> Log:
    return Log()


OUT = ("q[1]", "q[4]", "q[5]", "q[6]", "dq[5]", "E_pot")


def run(fmu: Fmu, s: FMU2Slave, t0: float, n: int) -> float:
    for i in range(n):
        s.doStep(t0 + i * H, H)
    return t0 + n * H


def values(fmu: Fmu, s: FMU2Slave, names=OUT) -> list[float]:
    return s.getReal([fmu.vr[n] for n in names])


# -- the FMU ----------------------------------------------------------------------------------------

def test_fmu_contains_wrapper_and_pythonfmu_binary(railcart_fmu):
    with zipfile.ZipFile(railcart_fmu) as z:
        names = set(z.namelist())
        wrapper = z.read("binaries/linux64/RailCart.so")
        inner = z.read("binaries/linux64/RailCart_pythonfmu.so")
    assert {"binaries/linux64/RailCart.so", "binaries/linux64/RailCart_pythonfmu.so",
            "resources/register_python.py", "resources/requirements.txt"} <= names
    assert "resources/build_env.json" not in names
    assert b"RailCart_pythonfmu.so" in wrapper and b"pythonfmu" in inner
    assert b"PyLogger" not in wrapper  # the wrapper is ours, not a copy of pythonfmu's binary


def test_set_rules_follow_fmi2():
    rule = ctable.settable
    I, N, S = ctable.SET_INSTANTIATED, ctable.SET_INIT, ctable.SET_STEP
    assert rule("parameter", "fixed", "exact") == I | N
    assert rule("parameter", "tunable", "exact") == I | N | S
    assert rule("input", "continuous", None) == I | N | S
    assert rule("output", "continuous", "exact") == I | N
    assert rule("output", "continuous", "approx") == I
    assert rule("output", "continuous", "calculated") == 0
    assert rule("local", "discrete", "calculated") == 0
    assert ctable.default_initial("parameter", "fixed") == "exact"
    assert ctable.default_initial("output", "continuous") == "calculated"
    assert ctable.default_initial("input", "continuous") is None


def test_without_gcc_pythonfmu_binary_is_kept_with_a_warning(tmp_path):
    entries = {"binaries/linux64/M.so": b"pythonfmu", "modelDescription.xml": b"<x/>"}
    messages = []
    shim.install(entries, "M", None, tmp_path, log=messages.append, cc="no-such-compiler-railcart")
    assert entries["binaries/linux64/M.so"] == b"pythonfmu"
    assert "binaries/linux64/M_pythonfmu.so" not in entries
    assert len(messages) == 1 and "WARNING" in messages[0] and "fmi2Error" in messages[0]
    assert "native hosts" in messages[0]


# -- fmpy (Python host) -------------------------------------------------------------------------

def test_parameter_out_of_range_is_error_at_exit_initialization(cart, log):
    s = cart.slave(log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([cart.vr["m2"]], [-1.0])
    with pytest.raises(FMICallException) as exc:
        s.exitInitializationMode()
    assert exc.value.status == ERROR
    errors = [m for st, _, m in log.records if st == ERROR]  # logging is off: errors still arrive
    assert any("m2" in m and "-1" in m for m in errors), log.records
    assert status_of(s.doStep, 0.0, H) == ERROR  # the instance is in the error state
    assert "not allowed in state 'error'" in log.text(ERROR)
    s.reset()  # fmi2Reset leaves the error state
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, H)
    s.terminate()
    s.freeInstance()


def test_nan_input_is_error_and_a_saved_state_recovers(cart, log):
    s = cart.initialized(log)
    t = run(cart, s, 0.0, 5)
    saved = s.getFMUstate()
    run(cart, s, t, 3)
    reference = values(cart, s)

    s.setFMUstate(saved)
    s.setReal([cart.vr["M1"]], [math.nan])
    assert status_of(s.doStep, t, H) == ERROR
    assert "M1" in log.text(ERROR) and "nan" in log.text(ERROR).lower()
    log.clear()
    assert status_of(s.doStep, t, H) == ERROR  # no further steps in the error state
    assert "not allowed in state 'error'" in log.text(ERROR)

    s.setFMUstate(saved)  # a state saved before the error
    run(cart, s, t, 3)
    assert values(cart, s) == reference
    run(cart, s, t + 3 * H, 2)
    assert all(math.isfinite(v) for v in values(cart, s))
    s.freeFMUstate(saved)
    s.terminate()
    s.freeInstance()


def test_fixed_parameter_after_initialization_is_error(cart, log):
    s = cart.initialized(log)
    assert status_of(s.setReal, [cart.vr["m2"]], [5000.0]) == ERROR
    msg = log.text(ERROR)
    assert "m2" in msg and "fixed" in msg and "after fmi2ExitInitializationMode" in msg
    assert s.getReal([cart.vr["m2"]]) == [10000.0]  # not forwarded
    s.freeInstance()


def test_set_rules_per_state(cart, log):
    s = cart.slave(log)
    q5, m2, m1, e_pot = cart.vr["q[5]"], cart.vr["m2"], cart.vr["M1"], cart.vr["E_pot"]
    s.setReal([m2, q5, m1], [9000.0, 0.1, 1.0])  # parameters, initial=exact outputs, inputs
    assert status_of(s.setReal, [e_pot], [1.0]) == ERROR  # calculated output: never
    assert "E_pot" in log.text(ERROR) and "never" in log.text(ERROR)
    s.reset()
    log.clear()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([m2, q5], [9000.0, 0.1])
    s.exitInitializationMode()
    s.setReal([m1], [100.0])  # inputs any time
    assert status_of(s.setReal, [q5], [0.0]) == ERROR  # initial=exact output after initialization
    assert "q[5]" in log.text(ERROR)
    s.freeInstance()


def test_value_reference_and_type_checks(cart, log):
    s = cart.initialized(log)
    assert status_of(s.getReal, [10_000]) == ERROR
    assert "unknown value reference 10000" in log.text(ERROR)
    s.reset()
    log.clear()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    assert status_of(s.getReal, [cart.vr["solver"]]) == ERROR
    assert "solver" in log.text(ERROR) and "Integer" in log.text(ERROR)
    s.freeInstance()


def test_illegal_calls_are_refused(cart, log):
    s = cart.slave(log)
    assert status_of(s.doStep, 0.0, H) == ERROR  # before initialization
    assert "fmi2DoStep" in log.text(ERROR) and "instantiated" in log.text(ERROR)
    s.reset()
    log.clear()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    assert status_of(s.exitInitializationMode) == ERROR
    s.freeInstance()


@pytest.mark.parametrize("h", [0.0, -0.01, math.nan, math.inf])
def test_non_positive_step_size_is_error(cart, log, h):
    s = cart.initialized(log)
    assert status_of(s.doStep, 0.0, h) == ERROR
    assert "communicationStepSize" in log.text(ERROR)
    s.freeInstance()


def test_two_instances_in_one_process_are_independent(cart, log):
    heavy = {"m2": 5000.0}
    a = cart.initialized(log, "a")
    b = cart.initialized(log, "b", heavy)
    b.setReal([cart.vr["M1"]], [2000.0])
    for i in range(20):
        a.doStep(i * H, H)
        b.doStep(i * H, H)
    va, vb = values(cart, a), values(cart, b)
    a.terminate(), b.terminate(), a.freeInstance(), b.freeInstance()

    alone_a = cart.initialized(log, "alone_a")
    run(cart, alone_a, 0.0, 20)
    alone_b = cart.initialized(log, "alone_b", heavy)
    alone_b.setReal([cart.vr["M1"]], [2000.0])
    run(cart, alone_b, 0.0, 20)
    assert va == values(cart, alone_a)
    assert vb == values(cart, alone_b)
    assert va != vb
    alone_a.freeInstance(), alone_b.freeInstance()
    assert log.text(WARNING) == ""


def test_serialized_state_round_trip(cart, log):
    s = cart.initialized(log)
    t = run(cart, s, 0.0, 4)
    state = s.getFMUstate()
    data = s.serializeFMUstate(state)
    assert bytes(data[:4]) == b"RCS2"
    run(cart, s, t, 3)
    reference = values(cart, s)
    s.freeFMUstate(state)
    again = s.deSerializeFMUstate(data)
    s.setFMUstate(again)
    run(cart, s, t, 3)
    assert values(cart, s) == reference
    assert status_of(s.deSerializeFMUstate, b"not a state") == ERROR
    s.freeFMUstate(again)
    s.freeInstance()


# -- a probe model (tests/models/Probe): messages with '%', logging categories, fmi2Fatal ------------

PERCENT = "load at 100% of 5%s %d%%"


def build_probe(dest: Path) -> Path:
    return builder.build_model(builder.ModelSpec("Probe", HERE / "models" / "Probe", {}), dest,
                               log=lambda *a: None)


@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory) -> Path:
    return build_probe(tmp_path_factory.mktemp("probe"))


@pytest.fixture(scope="module")
def probe(probe_fmu, tmp_path_factory) -> Fmu:
    return Fmu(probe_fmu, tmp_path_factory.mktemp("probe_x"))


def test_messages_with_percent_signs_read_verbatim(probe, log):
    s = probe.initialized(log)
    s.setReal([probe.vr["u"]], [1.0])
    assert status_of(s.doStep, 0.0, H) == ERROR
    assert PERCENT in log.text(ERROR)
    s.freeInstance()


def test_debug_messages_only_with_logging_on_and_category(probe, log):
    s = probe.initialized(log)
    u = probe.vr["u"]
    s.setReal([u], [3.0])
    s.doStep(0.0, H)
    assert log.records == []  # an OK message, logging off
    s.setDebugLogging(True, ["logStatusError"])
    s.doStep(H, H)
    assert log.records == []  # other category
    s.setDebugLogging(True, ["logEvents"])
    s.doStep(2 * H, H)
    assert [(st, cat) for st, cat, _ in log.records] == [(OK, "logEvents")]
    assert "event: 50% done" in log.text()
    log.clear()
    s.setDebugLogging(False, [])
    s.doStep(3 * H, H)
    assert log.records == []
    s.setReal([probe.vr["k"]], [2.0])  # tunable parameter: settable after initialization
    s.doStep(4 * H, H)
    assert s.getReal([probe.vr["y"]]) == [6.0]
    s.freeInstance()


def test_fatal_error_leaves_a_dead_instance_that_can_be_freed(probe_fmu, tmp_path):
    """In a subprocess: a use of pythonfmu's dangling pointer would crash the test session."""
    script = HERE / "native" / "fatal_probe.py"
    res = subprocess.run([sys.executable, str(script), str(probe_fmu), str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    lines = dict(line.split(" ", 1) for line in res.stdout.splitlines() if " " in line)
    assert lines["fatal"] == str(FATAL)
    for name in ("getReal", "setReal", "setFMUstate", "reset", "doStep"):
        assert lines[name] == str(ERROR), res.stdout
    assert "escaped exception" in res.stdout  # pythonfmu's message reaches the host with logging off
    assert "only fmi2FreeInstance is allowed" in res.stdout
    assert "ALIVE" in res.stdout


# -- native hosts -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def native_host(tmp_path_factory) -> Path:
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the native test host: apt-get install -y gcc")
    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run(["gcc", "-O2", "-Wall", "-o", str(exe), str(HERE / "native" / "host.c"),
                    f"-I{ctable.fmi_headers()}", "-ldl"], check=True, capture_output=True)
    return exe


def run_native(host: Path, fmu: Path, where: Path, steps: int, names=(), env=None):
    """Run the C host on a freshly extracted FMU; returns (completed process, {name: value})."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = where / "fmu"
    shutil.rmtree(d, ignore_errors=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    cmd = [str(host), str(d), md.coSimulation.modelIdentifier, md.guid, str(steps), str(H)]
    cmd += [str(vr[n]) for n in names]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env or CLEAN_ENV, cwd=where)
    by_vr = {}
    for line in res.stdout.splitlines():
        if line.startswith("VALUE "):
            _, v, x, st = line.split()
            by_vr[int(v)] = (float(x), int(st))
    return res, {n: by_vr[vr[n]] for n in names if vr[n] in by_vr}


def reference(fmu: Path, steps: int, names=OUT) -> dict[str, float]:
    res = simulate_fmu(str(fmu), stop_time=steps * H, output_interval=H, output=list(names))
    return {n: float(res[n][-1]) for n in names}


@pytest.mark.slow  # a native host in another process
def test_native_host_runs_railcart_without_environment(native_host, railcart_fmu, tmp_path):
    expected = reference(railcart_fmu, 20)
    for _ in range(2):  # fresh extraction each time (no __pycache__): once crashed at exit
        res, got = run_native(native_host, railcart_fmu, tmp_path, 20, OUT)
        assert res.returncode == 0, res.stdout + res.stderr
        assert "DONE" in res.stdout and "LOG" not in res.stdout, res.stdout
        assert "STATUS exit 0" in res.stdout and "STATUS terminate 0" in res.stdout
        for n in OUT:
            assert got[n] == (pytest.approx(expected[n], rel=1e-12, abs=1e-12), OK), n


def runtime_file(folder: Path, *, libpython: str | None = None, home: str | None = None,
                 site=(), mode: int = 0o600) -> dict[str, str]:
    """A runtime file (railcart.runtime.register_python) in folder/railcart; the env naming it."""
    d = folder / "railcart"
    d.mkdir(parents=True, exist_ok=True, mode=0o700)
    lines = ["railcart-runtime 1"] + ([f"libpython={libpython}"] if libpython else [])
    lines += ([f"home={home}"] if home else []) + [f"site={p}" for p in site]
    f = d / f"python-{sys.version_info[0]}.{sys.version_info[1]}.conf"
    f.write_text("\n".join(lines) + "\n")
    f.chmod(mode)
    return {**CLEAN_ENV, "XDG_CONFIG_HOME": str(folder)}


@pytest.mark.slow  # a native host in another process
def test_native_host_without_libpython_gets_a_message_not_a_crash(native_host, tmp_path, monkeypatch):
    """The runtime file names a libpython that is gone, and the soname is not on the machine either
    (this machine has Debian's libpython3.11, so the probe is built to look for another soname)."""
    missing = tmp_path / "gone" / "lib" / "libpython3.11.so.1.0"
    other = "libpython3.11-not-installed.so.1.0"
    monkeypatch.setattr(register_python, "libpython", lambda: (str(missing), other))
    fmu = build_probe(tmp_path / "build")
    env = runtime_file(tmp_path / "config", libpython=str(missing))
    res, _ = run_native(native_host, fmu, tmp_path, 1, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "INSTANTIATE_FAILED" in res.stdout
    msg = next(line for line in res.stdout.splitlines() if line.startswith("LOG"))
    assert msg.startswith(f"LOG {ERROR} ")
    for part in ("no Python runtime", str(missing), "libpython3.11-not-installed.so.1.0", "Python 3.11",
                 "register_python.py", "LD_LIBRARY_PATH"):
        assert part in msg, (part, msg)


@pytest.mark.slow  # a native host in another process
def test_native_host_without_numpy_names_module_and_runtime_file(native_host, railcart_fmu, tmp_path):
    """The registered Python's home has the standard library only (PYTHONHOME, which the wrapper
    respects) and the runtime file names no site folder: numpy is missing, and the message says
    what to do."""
    home = tmp_path / "home"
    stdlib = Path(os.__file__).parent
    lib = home / "lib" / stdlib.name
    lib.mkdir(parents=True)
    for entry in stdlib.iterdir():
        if entry.name != "site-packages":
            (lib / entry.name).symlink_to(entry)
    env = runtime_file(tmp_path / "config", libpython=register_python.libpython()[0])
    res, _ = run_native(native_host, railcart_fmu, tmp_path, 1, env={**env, "PYTHONHOME": str(home)})
    assert res.returncode == 0, res.stdout + res.stderr
    assert "INSTANTIATE_FAILED" in res.stdout
    text = res.stdout
    assert "numpy" in text and "not importable" in text and "No module named 'numpy'" in text
    assert "register_python.py" in text and "requirements.txt" in text and "lists 0 site folder" in text


@pytest.mark.slow  # a native host in another process
def test_native_host_takes_the_system_libpython_and_the_registered_site_folders(native_host, railcart_fmu,
                                                                               tmp_path):
    """A runtime file that names no libpython: the system's libpython3.11 (found by soname) runs
    the FMU, numpy and scipy come from the registered site folders, and the host hears why."""
    _, soname = register_python.libpython()
    probe = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True).stdout
    if soname not in probe:
        pytest.fail(f"no system {soname} on this machine: apt-get install -y libpython3.11")
    env = runtime_file(tmp_path / "config", site=register_python.site_folders())
    res, got = run_native(native_host, railcart_fmu, tmp_path, 10, OUT, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"names no libpython; using {soname} from the library search path" in res.stdout
    assert "DONE" in res.stdout and "STATUS exit 0" in res.stdout
    expected = reference(railcart_fmu, 10)
    for n in OUT:
        assert got[n][0] == pytest.approx(expected[n], rel=1e-12, abs=1e-12), n


@pytest.mark.slow  # a native host in another process
@pytest.mark.parametrize("what", ["file", "folder"])
def test_native_host_ignores_a_runtime_file_others_can_write(native_host, railcart_fmu, tmp_path, what):
    """A runtime file (or its folder) writable by others could name any library: it is not used."""
    env = runtime_file(tmp_path / "config", libpython=register_python.libpython()[0],
                       site=register_python.site_folders(), mode=0o666 if what == "file" else 0o600)
    if what == "folder":
        (tmp_path / "config" / "railcart").chmod(0o777)
    res, _ = run_native(native_host, railcart_fmu, tmp_path, 1, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "is not trusted" in res.stdout and "writable by group or others" in res.stdout, res.stdout


@pytest.mark.slow  # a native host in another process
def test_ecos_simulates_railcart_without_environment(railcart_fmu, tmp_path):
    """ecos (native C++ host) runs the FMU; no LD_PRELOAD/PYTHONPATH. Its CSV matches fmpy."""
    ecos = ecos_binary()
    fmu = tmp_path / "RailCart.fmu"
    shutil.copy(railcart_fmu, fmu)
    res = subprocess.run([str(ecos), "simulate", "--path", str(fmu), "--stopTime", "1", "--stepSize", str(H),
                          "--noParallel"], capture_output=True, text=True, timeout=600, cwd=tmp_path,
                         env={**CLEAN_ENV, "HOME": str(tmp_path)})
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / "RailCart.csv"
    assert out.is_file(), res.stdout + res.stderr
    with out.open() as f:
        rows = [r for r in csv.reader(f) if r]
    names = [h.strip().split("::")[-1].rsplit("[", 1)[0] for h in rows[0]]  # instance::q[5][REAL] -> q[5]
    data = np.array([[float(x) for x in r[: len(names)]] for r in rows[1:]])
    col = {n: data[:, i] for i, n in enumerate(names)}
    assert len(data) == 100 and col["time"][0] == 0.0 and col["time"][-1] == pytest.approx(0.99)
    assert np.all(np.isfinite(data))
    assert col["m2"][-1] == 10000.0 and col["J1"][-1] == 56.0  # parameters really come from the FMU
    ref = simulate_fmu(str(railcart_fmu), stop_time=1.0, output_interval=H, output=list(OUT))
    for n in OUT:  # ecos writes 6 decimals
        np.testing.assert_allclose(col[n], ref[n][:100], rtol=1e-6, atol=2e-6, err_msg=n)
    assert np.ptp(col["q[5]"]) > 1.0  # the payload really moves (the drum unwinds under gravity)
