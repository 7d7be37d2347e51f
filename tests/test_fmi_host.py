"""The portable FMI host (tests/native/fmi_host.c through tests/fmi_host.py) works on every platform.

- On the C test FMU tests/models/CCounter, built here for linux64, win64 (run under wine) and
  aarch64-linux (run under qemu): every command against the analytic result, the input table
  against fmpy's simulate_fmu on the same FMU (linux64, in this process) bit for bit, reals
  through the script and the output unchanged to the bit, and every failure reported, not crashed.
- On the pythonfmu RailCart.fmu (linux64, the registered Python of the session: conftest's
  CLEAN_ENV): a recorded run of examples/inputs against fmpy bit for bit, and the FMU state.
"""

from __future__ import annotations

import random
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import CLEAN_ENV
from fmi_host import (
    DISCARD,
    ERROR,
    HOST_SOURCE,
    MISSING,
    NOINSTANCE,
    NULL,
    OK,
    PLATFORMS,
    USAGE,
    Hosts,
    Script,
    parse,
)
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CCOUNTER = HERE / "models" / "CCounter"
RECORDED = ROOT / "examples" / "inputs" / "paper_start_lifting.csv"
#: wine's first run in a session makes the prefix (about 5 s): those tests are slow
BY_PLATFORM = [p if p != "win64" else pytest.param(p, marks=pytest.mark.slow) for p in PLATFORMS]
STATE_FUNCTIONS = ("GetFMUstate", "SetFMUstate", "FreeFMUstate", "SerializedFMUstateSize",
                   "SerializeFMUstate", "DeSerializeFMUstate")


def build_ccounter(hosts, dest: Path, flags=(), name: str = "CCounter.fmu") -> Path:
    """CCounter.fmu with a binary for each platform whose toolchain this machine has."""
    from fmi_host import EXTENSION, TOOLCHAINS

    dest.mkdir(parents=True, exist_ok=True)
    fmu = dest / name
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(CCOUNTER / "modelDescription.xml", "modelDescription.xml")
        z.writestr("resources/readme.txt", "CCounter has no resources\n")
        for platform in PLATFORMS:
            if TOOLCHAINS[platform].missing():
                continue
            lib = hosts.compile(platform, [CCOUNTER / "CCounter.c"], "CCounter" + EXTENSION[platform],
                                shared=True, flags=flags)
            z.write(lib, f"binaries/{platform}/CCounter{EXTENSION[platform]}")
    return fmu


@pytest.fixture(scope="module")
def ccounter(fmi_hosts, tmp_path_factory) -> Path:
    return build_ccounter(fmi_hosts, tmp_path_factory.mktemp("ccounter"))


@pytest.fixture(scope="module")
def md(ccounter):
    return read_model_description(str(ccounter))


def fnv1a64(data: bytes) -> str:
    h = 1469598103934665603
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


INPUT_CSV = """time,u,hold
0,0.7,0
0.3,1.5,0
0.3,-2.0,1
0.62,4.0,1
0.9,4.0,0
2,1.0,0
"""


@pytest.fixture(scope="module")
def table_reference(ccounter, tmp_path_factory):
    """fmpy's simulate_fmu on CCounter with INPUT_CSV (a time event at 0.3, interpolation between
    rows off the grid, a Boolean switching at 0.9): what the host's input table must reproduce."""
    csv = tmp_path_factory.mktemp("table") / "inputs.csv"
    csv.write_text(INPUT_CSV)
    res = simulate_fmu(str(ccounter), start_time=0.0, stop_time=1.2, output_interval=0.1,
                       input=read_csv(str(csv)), output=["x", "n", "hold", "u"], start_values={"k": 0.5})
    return csv, res


@pytest.mark.parametrize("platform", PLATFORMS)
def test_host_and_ccounter_compile_without_warnings(platform, tmp_path):
    """-Wall -Wextra -Werror with each compiler: the one C file is portable as it stands."""
    hosts = Hosts(tmp_path)  # no cache: compiled here
    hosts.compile(platform, [HOST_SOURCE], "host", shared=False, flags=("-Werror",))
    hosts.compile(platform, [CCOUNTER / "CCounter.c"], "lib", shared=True, flags=("-Werror",))


def test_ccounter_is_a_valid_fmu_with_every_binary(ccounter, md):
    """The test FMU itself: fmpy validates it, and fmpy on linux64 gets the analytic result."""
    from fmi_host import TOOLCHAINS

    assert validate_fmu(str(ccounter)) == []
    names = zipfile.ZipFile(ccounter).namelist()
    for platform in PLATFORMS:
        if not TOOLCHAINS[platform].missing():
            assert any(n.startswith(f"binaries/{platform}/CCounter.") for n in names), platform
    res = simulate_fmu(str(ccounter), stop_time=1.0, output_interval=0.25, start_values={"k": 2.0, "u": 3.0},
                       output=["x", "n"])
    x = 0.0
    for _ in range(4):
        x = x + 2.0 * 3.0 * 0.25
    assert list(res["x"]) == [0.0, 1.5, 3.0, 4.5, x] and list(res["n"]) == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("platform", BY_PLATFORM)
def test_host_drives_ccounter(platform, fmi_hosts, ccounter, md, table_reference, tmp_path):
    """Every command of the host on the C FMU; analytic values, fmpy's input rules, exact reals."""
    csv, ref = table_reference
    s = Script(md)
    # -- instance 0: the analytic part
    l_inst = s.instantiate("count ü", logging=True)
    s.setup(tolerance=1e-6, start=0.5, stop=2.0)
    s.enter_init()
    label = 'say "hi"\tü'
    s.set({"k": 0.3, "x": 1.0, "label": label})
    l_exit = s.exit_init()
    s.set({"u": 0.7})
    l_steps = s.steps(5, 0.1, ["x", "n", "hold", "label", "u"])
    l_get = s.get(["x", "k", "u"])[0]
    l_n, l_hold, l_label = s.get(["n"])[0], s.get(["hold"])[0], s.get(["label"])[0]
    s.add("get_fmu_state", 3)
    l_ser = s.add("serialize", 3, "state.bin")
    s.step(None, 0.25)
    l_x2 = s.get(["x"])[0]
    s.add("set_fmu_state", 3)
    l_x3 = s.get(["x"])[0]
    l_lst = s.add("get_status", "last_successful_time")
    s.add("deserialize", 4, "state.bin")
    s.add("set_fmu_state", 4)
    l_x4 = s.get(["x", "n"])
    s.set({"hold": True})
    l_held = s.steps(2, 0.1, ["x", "n", "hold"])
    l_bad = s.step(None, -1.0)
    for slot in (3, 4):
        s.add("free_fmu_state", slot)
    s.terminate()
    s.free()
    l_gone = s.get(["x"])[0]
    # -- instance 1: the input table, as fmpy.simulate_fmu applies it
    s.instantiate("table")
    l_debug = s.add("set_debug_logging", True, "logAll")
    l_exit_table = s.initialize(start=0.0, stop=1.2, start_values={"k": 0.5}, inputs=csv,
                                columns=["u", "hold"])
    l_table = s.steps(12, 0.1, ["x", "n", "hold", "u"])
    s.add("reset")
    l_reset = s.get(["x", "k"])[0]
    s.add("inputs")
    s.free()
    # -- instance 2: reals through the script and the output, to the bit
    rng = random.Random(7)
    reals = [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(600)]
    reals = [v for v in reals if np.isfinite(v)] + [5e-324, -0.0, 0.1, 1 / 3, 1.7976931348623157e308]
    s.instantiate("reals")
    s.enter_init()
    l_reals = [(s.add("set_real", 0, v), s.add("get_real", 0)) for v in reals]
    s.free()
    s.add("python")

    res = fmi_hosts.run_fmu(platform, ccounter, s, tmp_path)
    assert res.returncode == 0 and res.ended and res.crash is None, res.transcript()
    assert res.platform == platform and res.loaded and res.missing == [], res.transcript()
    assert res.version == ("2.0", "default")
    expected_fail = {l_bad: ERROR, l_gone: NOINSTANCE}
    for call in res.calls:
        assert call.code == expected_fail.get(call.line, OK), (call, res.transcript())

    assert res.call(l_inst).detail == "instance=0"
    (log,) = res.call(l_exit).logs
    assert (log.status, log.category, log.instance) == (OK, "logAll", "count ü")
    assert log.message == f"CCounter {label}: x = 1, k = 0.29999999999999999"  # the FMU's %.17g, formatted

    # analytic: t_k = t0 + k h, x += (k u) h, evaluated as the C code does
    x, rows = 1.0, res.call(l_steps).rows
    for k, row in enumerate(rows, start=1):
        x = x + 0.3 * 0.7 * 0.1
        assert (row.k, row.t, row.status, row.get_status) == (k, 0.5 + k * 0.1, OK, OK)
        assert row.values == [x, k, 0, label, 0.7]
    assert res.call(l_get).values == {1: x, 2: 0.3, 0: 0.7}
    assert res.call(l_n).values == {3: 5} and res.call(l_hold).values == {4: 0}
    assert res.call(l_label).values == {5: label}
    t, h = 0.5 + 4 * 0.1, (0.5 + 5 * 0.1) - (0.5 + 4 * 0.1)
    state = b"CCN1" + struct.pack("<4d4i64s", x, 0.7, 0.3, t + h, 5, 0, 0, 2, label.encode())
    assert res.call(l_ser).serialized == (3, len(state), fnv1a64(state))
    assert (tmp_path / "state.bin").read_bytes() == state
    assert res.call(l_x2).values == {1: x + 0.3 * 0.7 * 0.25}
    assert res.call(l_x3).values == {1: x}  # the state set back
    assert res.call(l_lst).info == {"last_successful_time": t + h}
    assert res.call(l_x4[0]).values == {1: x} and res.call(l_x4[1]).values == {3: 5}  # deserialized
    held = res.call(l_held).rows
    assert [r.values for r in held] == [[x, 6, 1], [x, 7, 1]]
    assert held[0].t == 0.5 + 6 * 0.1  # set_fmu_state put the host's clock back: steps go on on the grid
    (log,) = res.call(l_bad).logs
    assert log.status == ERROR and log.category == "logStatusError"
    assert log.message.startswith("doStep at t = %.17g: communicationStepSize -1 " % (0.5 + 7 * 0.1))

    # the input table: fmpy's result, bit for bit (interpolation, the event at 0.3, the Boolean)
    rows = res.call(l_table).rows
    assert [r.t for r in rows] == list(ref["time"][1:])
    for j, name in enumerate(["x", "n", "hold", "u"]):
        want = [type(r.values[j])(v) for r, v in zip(rows, ref[name][1:])]
        assert [r.values[j] for r in rows] == want, name
    assert {r.values[3] for r in rows} - {0.7, 1.5, -2.0, 4.0, 1.0}  # some inputs were interpolated
    assert res.call(l_reset).values == {1: 0.0, 2: 1.0}  # reset: the start values
    assert res.call(l_debug).code == OK
    assert [g.message for g in res.call(l_exit_table).logs] == ["CCounter counter: x = 0, k = 0.5"]

    for (_, lg), v in zip(l_reals, reals):
        got = res.call(lg).values[0]
        assert struct.pack("<d", got) == struct.pack("<d", v), (v, got)

    assert res.python == (False, None)
    peak, allocs, frees = res.memory
    assert peak > 0 and allocs == frees == 3 + 2  # three instances and two FMU states, all freed


@pytest.mark.parametrize("platform", BY_PLATFORM)
def test_host_reports_failures_instead_of_crashing(platform, fmi_hosts, ccounter, md, tmp_path):
    from fmi_host import EXTENSION

    hosts = fmi_hosts
    where = tmp_path / "fmu"
    with zipfile.ZipFile(ccounter) as z:
        z.extractall(where)
    lib = where / "binaries" / platform / f"CCounter{EXTENSION[platform]}"
    uri = "file:///nowhere"

    # a wrong GUID: NULL and the FMU's message; every call after it reported; bad script lines
    s = Script(md)
    l_null = s.instantiate()
    s.setup()
    l_no = s.steps(3, 0.1, ["x"])
    s.lines += ["bogus 1", 'set_string 5 "unterminated', "set_real 1", "get_real x", "steps 2", "select 9",
                '"a b" 1']
    res = hosts.run(platform, lib, uri, "{not-the-guid}", s, cwd=tmp_path)
    assert res.ended and res.crash is None and res.returncode == 0, res.transcript()
    null = res.call(l_null)
    assert null.code == NULL and null.word == "null"
    assert null.logs[0].status == ERROR and "wrong GUID {not-the-guid}" in null.logs[0].message
    assert res.call(l_no).code == NOINSTANCE and res.call(l_no).rows == []
    assert [c.code for c in res.calls[-7:]] == [USAGE] * 7, res.transcript()
    assert res.calls[-7].detail == res.calls[-1].detail == "unknown command"

    # errors of the FMU: reported with its message; a Discard stops steps after its row
    s = Script(md)
    s.instantiate("e", logging=False)
    s.setup()
    s.enter_init()
    l_vr = s.add("get_real", 1, 99)
    l_fixed_ok = s.set({"fault": 2})[0]
    s.exit_init()
    l_fixed = s.set({"k": 2.0})[0]
    l_discard = s.steps(3, 0.1, ["x", "n"])
    l_term = s.add("get_status", "terminated")
    l_cancel = s.add("cancel_step")
    l_echo = s.add("echo", "a b", "c")
    l_time, l_mem = s.add("time"), s.add("memory")
    res = hosts.run(platform, lib, uri, md.guid, s, cwd=tmp_path)
    assert res.ended, res.transcript()
    assert res.call(l_vr).code == ERROR and "value reference 99" in res.call(l_vr).logs[0].message
    assert res.call(l_fixed_ok).code == OK
    assert res.call(l_fixed).code == ERROR and "fixed parameter" in res.call(l_fixed).logs[0].message
    d = res.call(l_discard)
    assert d.code == DISCARD and d.detail == "done=1" and [r.status for r in d.rows] == [DISCARD]
    assert d.rows[0].values == [0.0, 0] and d.logs[0].status == DISCARD
    assert res.call(l_term).info == {"terminated": 1}
    assert res.call(l_cancel).code == ERROR and "fmi2Pending" in res.call(l_cancel).logs[0].message
    assert res.call(l_echo).other == ['ECHO "a b" "c"'] and res.call(l_time).other[0].startswith("TIME ")
    assert res.call(l_mem).code == OK and res.memory[0] > 0

    # a crash inside doStep: a CRASH line naming the script line, the lines before it complete
    s = Script(md)
    s.instantiate()
    s.setup()
    s.enter_init()
    s.set({"fault": 1})
    s.exit_init()
    l_crash = s.step(0.0, 0.1)
    s.get(["x"])
    res = hosts.run(platform, lib, uri, md.guid, s, cwd=tmp_path)
    assert res.returncode == 70 and not res.ended, res.transcript()
    assert res.crash["line"] == l_crash and res.crash["command"] == "step"
    assert res.crash["what"] == ("0xc0000005" if platform == "win64" else "signal-11")
    assert [c.code for c in res.calls[:-1]] == [OK] * 5 and res.call(l_crash).code is None

    # a binary that is not there
    res = hosts.run(platform, where / "nothing" / lib.name, uri, md.guid, "instantiate\n", cwd=tmp_path)
    assert res.returncode == 0 and res.ended and not res.loaded and res.calls == [], res.transcript()
    assert res.load_text

    # a binary without the FMU-state functions: MISSING at load, 'missing' for each call of one
    nostate = build_ccounter(hosts, tmp_path / "nostate", flags=("-DCCOUNTER_NO_STATE",))
    s = Script(md)
    s.instantiate()
    l_missing = s.add("get_fmu_state")
    s.free()
    res = hosts.run_fmu(platform, nostate, s, tmp_path / "x")
    assert res.missing == [f"fmi2{n}" for n in STATE_FUNCTIONS], res.transcript()
    assert res.call(l_missing).code == MISSING and res.call(l_missing).word == "missing"
    assert res.calls[-1].code == OK

    # Python seen in the process: a library whose name says libpython / python*.dll
    probe = tmp_path / "probe" / ("python3_probe.dll" if platform == "win64" else "libpython_probe.so")
    probe.parent.mkdir()
    shutil.copyfile(lib, probe)
    res = hosts.run(platform, probe, uri, md.guid, "python\n", cwd=tmp_path)
    assert res.python[0] is True and res.python[1].endswith(probe.name), res.transcript()


def test_parse_reads_every_line_kind():
    """The parser on a hand-written transcript (no host needed): strings, nulls, rows by type."""
    out = "\n".join([
        "HOST 1 linux64 64", 'ARGS "a" "b" "c" "d"', 'LOAD ok "a"', "MISSING fmi2Reset", 'VERSION "2.0" null',
        'CMD 1 "steps 2 0.5 1 i:2 b:3 s:4"', 'LOG 1 null "i" "a \\"b\\"\\n"',
        'ROW 1 0.5 0 0 1.5 2 1 "x y"', "ROW 2 1 0 3 nan 0 0 null", 'STATUS 1 steps 0 OK "done=2"',
        'CMD 2 "oops"', 'STATUS 2 oops -3 usage "unknown command"', "FMU's own print",
        'PYTHON 1 "/x/libpython3.11.so"', "MEMORY 100 2 2", "END 0.5"])
    res = parse(out)
    assert res.platform == "linux64" and res.loaded and res.missing == ["fmi2Reset"]
    assert res.version == ("2.0", None)
    c = res.call(1)
    assert c.logs[0].category is None and c.logs[0].message == 'a "b"\n'
    assert c.rows[0].values == [1.5, 2, 1, "x y"]
    assert c.rows[1].get_status == 3 and c.rows[1].values[3] is None
    assert res.call("oops").code == USAGE and res.call(2).other == ["FMU's own print"]
    assert res.python == (True, "/x/libpython3.11.so") and res.memory == (100, 2, 2) and res.elapsed == 0.5


# ---- the pythonfmu RailCart.fmu on linux64 -------------------------------------------------------
def railcart_script(md, steps: int, outputs, state_at: int | None = None) -> tuple[Script, dict]:
    """As fmpy.simulate_fmu runs it with the recorded inputs: setup (tolerance 1e-6, 0, stop),
    the inputs applied in initialization mode and before every step."""
    s = Script(md)
    lines = {"instantiate": s.instantiate("railcart")}
    s.initialize(tolerance=1e-6, start=0.0, stop=steps * 0.01, inputs=RECORDED,
                 columns=["M1", "M2", "M1st", "M2st"])
    if state_at is None:
        lines["steps"] = s.steps(steps, 0.01, outputs)
    else:
        lines["first"] = s.steps(state_at, 0.01, outputs)
        s.add("get_fmu_state", 1)
        lines["serialize"] = s.add("serialize", 1)
        lines["second"] = s.steps(steps - state_at, 0.01, outputs)
        s.add("set_fmu_state", 1)
        lines["again"] = s.steps(steps - state_at, 0.01, outputs)
        s.add("deserialize", 1)
        s.add("set_fmu_state", 1)
        lines["deserialized"] = s.steps(steps - state_at, 0.01, outputs)
        s.add("free_fmu_state", 1)
    lines["terminate"] = s.terminate()
    lines["free"] = s.free()
    return s, lines


def fmpy_reference(fmu: Path, steps: int, outputs):
    return simulate_fmu(str(fmu), start_time=0.0, stop_time=steps * 0.01, output_interval=0.01,
                        relative_tolerance=1e-6, input=read_csv(str(RECORDED)), output=outputs)


def assert_same_as_fmpy(rows, ref, outputs, first: int = 1):
    assert [r.t for r in rows] == list(ref["time"][first:first + len(rows)])
    for j, name in enumerate(outputs):
        got = np.array([r.values[j] for r in rows], dtype=float)
        want = np.asarray(ref[name][first:first + len(rows)], dtype=float)
        assert np.array_equal(got, want), (name, np.max(np.abs(got - want)))


def test_railcart_short_run_through_host_matches_fmpy_bit_for_bit(fmi_hosts, railcart_fmu, tmp_path):
    """100 steps of the recorded start with lifting, every output: the native host (no Python of
    its own: the FMU loads the session's registered Python) and fmpy give the same bits."""
    md = read_model_description(str(railcart_fmu))
    outputs = Script(md).outputs()
    s, lines = railcart_script(md, 100, outputs)
    res = fmi_hosts.run_fmu("linux64", railcart_fmu, s, tmp_path, env=CLEAN_ENV).check()
    assert_same_as_fmpy(res.call(lines["steps"]).rows, fmpy_reference(railcart_fmu, 100, outputs), outputs)
    assert res.python[0] and "libpython3" in res.python[1]  # the FMU brought Python into the process
    assert res.memory[0] > 0


def test_railcart_recorded_run_and_state_through_host(fmi_hosts, railcart_fmu, tmp_path):
    """The whole recorded run (2000 steps), bit for bit with fmpy; from a state got at step 1000 the
    second half again (set_fmu_state, and through serialize/deserialize) gives the same bits."""
    md = read_model_description(str(railcart_fmu))
    outputs = Script(md).outputs()
    ref = fmpy_reference(railcart_fmu, 2000, outputs)
    s, lines = railcart_script(md, 2000, outputs, state_at=1000)
    res = fmi_hosts.run_fmu("linux64", railcart_fmu, s, tmp_path, env=CLEAN_ENV).check()
    first, second = res.call(lines["first"]).rows, res.call(lines["second"]).rows
    assert_same_as_fmpy(first + second, ref, outputs)
    assert res.call(lines["serialize"]).serialized[1] > 0
    for again in ("again", "deserialized"):
        rows = res.call(lines[again]).rows
        assert [(r.t, r.values) for r in rows] == [(r.t, r.values) for r in second], again


def test_a_missing_toolchain_skips_here_and_fails_in_ci(monkeypatch):
    import fmi_host

    real = shutil.which
    monkeypatch.setattr(fmi_host.shutil, "which", lambda tool: None if tool == "wine" else real(tool))
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="wine not found: apt-get install -y gcc-mingw-w64"):
        fmi_host.require("win64")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI must install every toolchain"):
        fmi_host.require("win64")
