"""The motor characteristic in C (motor_native, motor_c/motor.c) against motor.py's formulas.

Truth: motor.Drive.evaluate_scalar (plain floats) and motor.Drive.evaluate (numpy arrays),
which tests/test_motor.py checks against independent formulas. Agreement within 1e-12
relative over the whole speed range of every preset with every characteristic, both
directions and off, and at random drives and speeds; invalid inputs refused with the
message and the outputs untouched; the cfg layout checked by order at load.
"""

from __future__ import annotations

import ctypes
import math
import random
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from railcart.physics import motor, native
from railcart.physics import motor_native as mn

pytestmark = pytest.mark.skipif(not mn.LIBRARY.available(),
                                reason=f"no native motor library: {mn.LIBRARY.unavailable_reason()}")

RTOL = 1e-12
ATOL = 1e-300  # floor where both are 0
NAN, INF = float("nan"), float("inf")


def _close(a, b) -> np.ndarray:
    """Element-wise: a equals b within RTOL relative (NaN where both are NaN)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return (np.abs(a - b) <= RTOL * np.abs(b) + ATOL) | (np.isnan(a) & np.isnan(b)) | (a == b)


def _drives():
    """Every preset with every characteristic (its own data for each; a V/f preset with its Kloss
    characteristics only, the others it refuses: tests/test_vfd.py)."""
    out = {}
    for name, preset in motor.PRESETS.items():
        for c in sorted(motor.CHARACTERISTICS):
            if preset.values["control"] == motor.VF and c not in motor.VF_CHARACTERISTICS:
                continue
            out[f"{name}-char{c}"] = motor.drive(preset.values_with(characteristic=c))
    return out


DRIVES = _drives()


def _speeds(d: motor.Drive) -> np.ndarray:
    """Shaft speeds (rad/s) over the whole range of drive d: -3..3 times the reference speed
    (reverse, plugging, generator above n_ref), and at and around every special motor speed
    (standstill, the efficiency band's edges and inside, n_ref, breakdown, table nodes and
    beyond the table, tiny and huge speeds)."""
    ch = d.characteristic
    w_ref = ch.n_ref * motor.RPM / d.i
    ws = list(np.linspace(-3.0, 3.0, 6001) * w_ref)
    N = motor.N_SMOOTH
    n_special = [0.0, 1e-300, 5e-324, 1e-9, 0.1, N / 3, N / 2, N * (1 - 1e-9), N, N * (1 + 1e-9), 2 * N,
                 ch.n_ref, ch.n_ref * (1 - 1e-12), ch.n_ref * (1 + 1e-12), 1e6, 1e9]
    if isinstance(ch, motor.Kloss):
        n_special += [ch.n_k, ch.n_s * (1 + ch.s_k)]
    if isinstance(ch, motor.Table):
        n_special += list(ch.n) + [ch.n[0] - 1e4, ch.n[-1] + 1e4, (ch.n[0] + ch.n[1]) / 2]
    for n in n_special:
        for sign in (1.0, -1.0):
            w0 = sign * n * motor.RPM / d.i
            ws.append(w0)
            lo = hi = w0
            for _ in range(3):  # neighbours, so that n hits the special value itself
                lo, hi = math.nextafter(lo, -INF), math.nextafter(hi, INF)
                ws += [lo, hi]
    ws += [0.0, -0.0]
    return np.array(ws)


def _regimes(d: motor.Drive, ws, direction) -> set[str]:
    """Which branches of the reduction the speeds exercise (by the Python formulas)."""
    seen = set()
    for w in ws:
        o = d.evaluate_scalar(float(w), direction)
        x = o.n_motor if o.M_motor > 0 else (-o.n_motor if o.M_motor < 0 else 0.0)
        if x > 0:
            seen.add("motoring")
        elif x == 0:
            seen.add("standstill or no torque")
        elif x > -motor.N_SMOOTH:
            seen.add("band")
        else:
            seen.add("driven")
        if o.n_motor * direction > d.characteristic.n_ref:
            seen.add("above n_ref")
    return seen


def _native_rows(nm: mn.NativeMotor, ws, direction) -> np.ndarray:
    return np.array([nm.evaluate(float(w), direction) for w in ws])


# ---- equality with the Python formulas ---------------------------------------------------
@pytest.mark.parametrize("name", sorted(DRIVES))
@pytest.mark.parametrize("direction", [1, *(pytest.param(d, marks=pytest.mark.slow) for d in (-1, 0))])
def test_equals_python_over_the_whole_speed_range(name, direction):
    d = DRIVES[name]
    nm = mn.NativeMotor(d)
    ws = _speeds(d)
    got = _native_rows(nm, ws, direction)
    scalar = np.array([d.evaluate_scalar(float(w), direction) for w in ws])
    arrays = np.column_stack(d.evaluate(ws, direction))
    for ref, label in ((scalar, "evaluate_scalar"), (arrays, "evaluate")):
        ok = _close(got, ref)
        if not ok.all():
            k, j = np.argwhere(~ok)[0]
            pytest.fail(f"{name} d={direction} {label}: {mn.OUTPUT_NAMES[j]} at w = {ws[k]!r}: "
                        f"C {got[k, j]!r}, Python {ref[k, j]!r}")
    if direction:  # the grid reaches every branch, so the comparison covers them
        assert {"motoring", "band", "driven", "above n_ref"} <= _regimes(d, ws, direction)
    else:
        assert np.all(got[:, 0] == 0.0) and np.all(got[:, 1] == 0.0)


def _random_drive(rng: random.Random) -> motor.Drive:
    i, eta = math.exp(rng.uniform(0.0, math.log(300.0))), rng.uniform(0.5, 1.0)
    kind = rng.choice(["linear", "kloss", "nameplate", "table"])
    if kind == "linear":
        ch = motor.Linear(math.exp(rng.uniform(0, math.log(1e4))), rng.uniform(300.0, 3600.0))
    elif kind == "kloss":
        ch = motor.Kloss(math.exp(rng.uniform(0, math.log(1e4))), rng.uniform(0.02, 0.9),
                         rng.choice([750.0, 1000.0, 1500.0, 3000.0]))
    elif kind == "nameplate":
        n_s = rng.choice([750.0, 1000.0, 1500.0, 3000.0])
        return motor.drive({"characteristic": motor.KLOSS_NAMEPLATE, "P_n": rng.uniform(100.0, 1e5),
                            "n_s": n_s, "n_n": n_s * rng.uniform(0.9, 0.995),
                            "lambda_k": rng.uniform(1.05, 3.5), "i": i, "eta": eta})
    else:
        k = rng.randint(2, 25)
        speeds = sorted({round(rng.uniform(-500.0, 3500.0), 3) for _ in range(k)} | {0.0})
        ch = motor.Table(tuple(speeds), tuple(rng.uniform(-100.0, 300.0) for _ in speeds),
                         rng.choice([1000.0, 1500.0]))
    return motor.Drive(ch, i, eta)


def test_equals_python_at_random_drives_and_speeds():
    rng = random.Random(20261216)
    for _ in range(200):
        d = _random_drive(rng)
        nm = mn.NativeMotor(d)
        w_ref = d.characteristic.n_ref * motor.RPM / d.i
        ws = [rng.uniform(-3.0, 3.0) * w_ref for _ in range(150)]
        ws += [rng.choice([-1, 1]) * 10.0 ** rng.uniform(-12, 4) for _ in range(50)]
        ws = np.array(ws)
        for direction in (-1, 0, 1):
            got = _native_rows(nm, ws, direction)
            scalar = np.array([d.evaluate_scalar(float(w), direction) for w in ws])
            arrays = np.column_stack(d.evaluate(ws, direction))
            assert _close(got, scalar).all(), (d, direction)
            assert _close(got, arrays).all(), (d, direction)


def test_instances_are_independent_and_the_raw_handle_works():
    """The lead's wrapper calls lib.rc_motor_update(handle) on the arrays inp / out."""
    a, b = mn.NativeMotor(DRIVES["travel_kloss-char3"]), mn.NativeMotor(DRIVES["hoist_kloss-char1"])
    for w in (-1.0, 0.3, 2.5):
        a.inp[:] = (w, 1.0)
        b.inp[:] = (w / 2, -1.0)
        assert a.lib.rc_motor_update(a.handle) == 0 and b.lib.rc_motor_update(b.handle) == 0
        assert tuple(a.out) == tuple(a.drive.evaluate_scalar(w, 1))
        assert tuple(b.out) == tuple(b.drive.evaluate_scalar(w / 2, -1))
    assert isinstance(a.handle, int) and a.inp.shape == (2,) and a.out.shape == (5,)
    assert mn.OUTPUT_NAMES == ("M", "M_motor", "n_motor", "slip", "P")


# ---- invalid inputs ------------------------------------------------------------------------
@pytest.mark.parametrize("w, direction, message", [
    (NAN, 1, "input w = nan rad/s is not finite"),
    (INF, 0, "input w = inf rad/s is not finite"),
    (-INF, -1, "input w = -inf rad/s is not finite"),
    (1.0, 2, "input direction = 2 must be -1, 0 or +1"),
    (1.0, -3, "input direction = -3 must be -1, 0 or +1"),
    (1.0, 0.5, "input direction = 0.5 must be -1, 0 or +1"),
    (1.0, NAN, "input direction = nan must be -1, 0 or +1"),
    (1.0, INF, "input direction = inf must be -1, 0 or +1"),
    (1.0, 1e300, "input direction = 1e+300 must be -1, 0 or +1"),
    # outside the declared range of w (motor.W_MAX), which keeps every output finite
    (1e308, 1, "input w = 1e+308 rad/s is above its maximum 10000000.0 rad/s"),
    (-1e308, -1, "input w = -1e+308 rad/s is below its minimum -10000000.0 rad/s"),
    (math.nextafter(1e7, INF), 0, "input w = 10000000.000000002 rad/s is above its maximum 10000000.0 rad/s"),
    (-1.7976931348623157e308, 1, "input w = -1.7976931348623157e+308 rad/s is below its minimum "
                                 "-10000000.0 rad/s"),
    (NAN, 2, "input w = nan rad/s is not finite"),  # w first, as MotorCharacteristic.input_problem
])
def test_invalid_inputs_are_refused_with_the_message_and_outputs_untouched(w, direction, message):
    d = DRIVES["travel_kloss-char3"]
    nm = mn.NativeMotor(d)
    nm.out[:] = (1.5, -2.5, 3.5, np.nan, 1e300)
    before = nm.out.tobytes()
    nm.inp[:] = (w, direction)
    assert nm.update() == mn.RC_ERROR and nm.message() == message
    assert nm.out.tobytes() == before
    assert nm.step(0.0, 0.01) == mn.RC_ERROR and nm.message() == message
    assert nm.out.tobytes() == before
    with pytest.raises(ValueError, match=message.replace("+", r"\+")):
        nm.evaluate(w, direction)
    assert nm.out.tobytes() == before
    # valid again: outputs and message follow
    assert nm.evaluate(0.5, 1) == d.evaluate_scalar(0.5, 1) and nm.message() == ""


@pytest.mark.parametrize("t, h, message", [
    (0.0, 0.0, "communication step size = 0.0 s must be positive"),
    (0.0, -1.0, "communication step size = -1.0 s must be positive"),
    (0.0, NAN, "communication step size = nan s must be positive"),
    (0.0, INF, "communication step size = inf s must be positive"),
    (NAN, 0.01, "current time = nan s is not finite"),
])
def test_step_refuses_bad_times(t, h, message):
    nm = mn.NativeMotor(DRIVES["travel_kloss-char3"])
    nm.inp[:] = (1.0, 1.0)
    nm.out[:] = 7.0
    assert nm.step(t, h) == mn.RC_ERROR and nm.message() == message
    assert np.all(nm.out == 7.0)
    assert nm.step(0.0, 0.01) == mn.RC_OK
    assert tuple(nm.out) == tuple(nm.drive.evaluate_scalar(1.0, 1))


def _cfg(**change) -> np.ndarray:
    cfg = mn.config_array(DRIVES["travel_table-char4"])
    for k, v in change.items():
        if k.startswith("node"):
            cfg[mn.CFG_HEADER + int(k[4:])] = v
        else:
            cfg[mn.CFG_LAYOUT.index(k)] = v
    return cfg


@pytest.mark.parametrize("change", [
    {"characteristic": 3.0}, {"characteristic": 0.0}, {"characteristic": 1.5}, {"eta": 0.0},
    {"i": NAN}, {"n_ref": 0.0}, {"n_nodes": 1.0}, {"n_nodes": 2.5}, {"node1": -5.0}, {"node2": NAN},
])
def test_new_refuses_unusable_configurations(change):
    lib = mn.LIBRARY.get()
    inp, out = np.zeros(2), np.zeros(5)
    good = _cfg()
    h = lib.rc_motor_new(good.ctypes.data, inp.ctypes.data, out.ctypes.data)
    assert h
    lib.rc_motor_free(h)
    bad = _cfg(**change)
    assert not lib.rc_motor_new(bad.ctypes.data, inp.ctypes.data, out.ctypes.data)


def test_drive_python_cannot_evaluate_is_refused_at_construction():
    with pytest.raises(ValueError, match="rc_motor_new refused"):
        mn.NativeMotor(motor.Drive(motor.Linear(10.0, 0.0), 75.0, 0.94))  # n/0 in Python


# ---- layout checked by order -----------------------------------------------------------
def test_library_layout_is_the_python_layout():
    assert mn.LIBRARY.get().rc_motor_layout().decode() == ",".join(mn.CFG_LAYOUT)


def test_layout_header_is_generated_from_motor_native():
    """motor_c/layout.h is what `python -m railcart.physics.motor_native` writes."""
    assert all(h.current() for h in mn.HEADERS)


def test_permuted_python_layout_is_refused_at_load(monkeypatch, tmp_path):
    swapped = list(mn.CFG_LAYOUT)
    k, j = swapped.index("M_k"), swapped.index("s_k")
    swapped[k], swapped[j] = swapped[j], swapped[k]
    monkeypatch.setattr(mn, "CFG_LAYOUT", tuple(swapped))
    with pytest.raises(RuntimeError, match=r"field 7 is 'M_k' in C, 's_k' in Python"):
        mn.LIBRARY.configure(mn.LIBRARY.get())
    monkeypatch.setattr(mn.LIBRARY, "_lib", None)
    monkeypatch.setattr(mn.LIBRARY, "_reason", None)
    monkeypatch.setenv("RAILCART_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    assert mn.LIBRARY.get(quiet=True) is None
    assert "does not match motor_native.CFG_LAYOUT" in mn.LIBRARY.unavailable_reason()
    with pytest.raises(RuntimeError, match="unavailable"):
        mn.NativeMotor(DRIVES["travel_kloss-char2"])


def test_permuted_c_layout_of_the_same_length_is_refused(tmp_path):
    folder = mn.copy_sources(tmp_path / "src")
    src = (folder / "layout.h").read_text()
    assert src.count("X(M_k)") == 1 and src.count("X(s_k)") == 1
    permuted = src.replace("X(M_k)", "X(@)").replace("X(s_k)", "X(M_k)").replace("X(@)", "X(s_k)")
    (folder / "layout.h").write_text(permuted)
    path = native.Library("railcart_motor", folder, mn.SOURCES, compile=mn.COMPILE).compile_into(tmp_path)
    raw = native.open_library(path)
    raw.rc_motor_layout.restype = ctypes.c_char_p
    names = raw.rc_motor_layout().decode().split(",")
    assert len(names) == len(mn.CFG_LAYOUT) and tuple(names) != mn.CFG_LAYOUT  # only the order
    with pytest.raises(RuntimeError, match=r"field 7 is 's_k' in C, 'M_k' in Python"):
        mn.LIBRARY.open(path)


# ---- the library ---------------------------------------------------------------------------
def test_library_imports_nothing_of_python():
    nm_tool = shutil.which("nm")
    if nm_tool is None:
        pytest.skip("binutils' nm not installed")
    out = subprocess.run([nm_tool, "-D", "--undefined-only", mn.LIBRARY.get().railcart_path],
                         capture_output=True, text=True, check=True).stdout
    used = {line.split()[-1].split("@")[0] for line in out.splitlines() if line.split()[0] == "U"}
    assert used and not {s for s in used if s.startswith(("Py", "_Py"))}
    # no printf or strtod (their locale would change a message); pow: Python's lambda_k**2; exp: the
    # damped shaper's K = exp(-zeta pi / sqrt(1 - zeta^2)) (vfd.c, as shaping.design)
    assert used <= {"malloc", "free", "memcpy", "memset", "strlen", "floor", "pow", "exp"}, used


HARNESS = Path(__file__).parent / "native" / "motor_alloc_harness.c"  # with count_alloc.h beside it


def test_no_allocation_per_call_not_even_for_refusals(tmp_path):
    """A C harness counting malloc/calloc/realloc/free (glibc lets a program replace them)."""
    exe = tmp_path / "harness"
    subprocess.run(["gcc", *native.CFLAGS[:3], "-I", str(mn.SOURCE_DIR), "-o", str(exe), str(HARNESS), "-lm"],
                   check=True, capture_output=True)
    cfg = mn.config_array(DRIVES["travel_table-char4"])
    res = subprocess.run([str(exe), *(repr(float(x)) for x in cfg)], capture_output=True, text=True,
                         check=True)
    at_new, calls, ok, refused = map(int, res.stdout.split())
    assert at_new == 1 and calls == 0
    assert 0 < ok < 100000 and 0 < refused < 100000  # both paths ran


def test_build_into_puts_the_named_library_in_the_folder(tmp_path):
    logged = []
    path = mn.LIBRARY.build_into(tmp_path / "motor_c", log=logged.append)
    assert path == tmp_path / "motor_c" / mn.LIBRARY.name() and path.is_file()
    assert logged == [f"compiled {path.name}"]
    lib = mn.LIBRARY.open(path)
    d = DRIVES["hoist_kloss-char3"]
    assert mn.NativeMotor(d, lib=lib).evaluate(0.9, 1) == d.evaluate_scalar(0.9, 1)


def test_the_ends_of_the_range_of_w_are_evaluated():
    for name in ("travel_kloss-char3", "hoist_linear-char1", "travel_table-char4"):
        d = DRIVES[name]
        nm = mn.NativeMotor(d)
        for w in (motor.W_MAX, -motor.W_MAX):
            for direction in (1, -1, 0):
                got = nm.evaluate(w, direction)
                assert got == d.evaluate_scalar(w, direction) and all(map(math.isfinite, got)), (name, w)
