"""motor_c/setup.c (rc_motor_configure: a standalone FMU's fmi2ExitInitializationMode) against Python.

Truth: motor.problems (the messages, text for text) and motor_native.config_array(motor.drive(v))
(the cfg, bit for bit), for every preset with every characteristic, random parameter sets, every
problem motor.problems and the table parser can report, numbers in every syntax float() reads and
does not read (and the hard roundings: midpoints between doubles, 800+ digits), Python's str repr
of any table. Then the API's edges (short buffers, NULL), no allocation, the input check of
MotorCharacteristic.input_problem, the generated headers and the load check of params.h, and
warning-free builds with gcc, mingw and aarch64 gcc, as a library and as one translation unit.
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import random
import re
import shutil
import subprocess
import unicodedata
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from railcart.fmi import builder
from railcart.physics import motor, motor_layout, native
from railcart.physics import motor_native as mn

pytestmark = pytest.mark.skipif(not mn.LIBRARY.available(),
                                reason=f"no native motor library: {mn.LIBRARY.unavailable_reason()}")

ROOT = Path(__file__).resolve().parents[1]
NAN, INF = float("nan"), float("inf")
COMPILERS = ("gcc", "x86_64-w64-mingw32-gcc", "aarch64-linux-gnu-gcc")
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off")


def _c(values: dict) -> tuple[np.ndarray, list[str]]:
    params, table = mn.params_array(values), mn._table_bytes(values)
    assert params is not None and table is not None, values
    return mn.configure_c(mn.LIBRARY.get(), params, table)


def _python_view(values: dict) -> dict:
    """The values as Python gets them from an FMU: the characteristic an int when it is an
    integral value of the int32 range (an FMI Integer), else the float."""
    c = values.get("characteristic")
    if isinstance(c, float) and c.is_integer() and -2**31 <= c < 2**31:
        return {**values, "characteristic": int(c)}
    return values


def check(values: dict) -> list[str]:
    """C's messages are motor.problems's; without problems the cfg is Python's, bit for bit."""
    cfg, found = _c(values)
    py = _python_view(values)
    assert found == motor.problems(py), values
    if not found:
        ref = mn.config_array(motor.drive(py))
        assert cfg.tobytes() == ref.tobytes(), (values, cfg, ref)
    return found


# ---- what C takes from Python -------------------------------------------------------------------
def test_the_generated_headers_are_current():
    assert motor_layout.PARAMS_HEADER.read_text() == motor_layout.params_header(), \
        "python -m railcart.physics.motor_layout"
    text = motor_layout.UNICODE_HEADER.read_text()
    version = re.search(r'RC_PY_UNICODE_VERSION "([^"]+)"', text).group(1)
    if version != unicodedata.unidata_version:
        pytest.skip(f"pyunicode.h is of Unicode {version}, this Python has {unicodedata.unidata_version}")
    assert text == motor_layout.unicode_header(), "python -m railcart.physics.motor_layout"


def test_params_order_is_the_integers_then_the_real_parameters():
    integers = ("characteristic", "control", "shaper")
    assert motor_layout.PARAMS == (*integers, *(p.name for p in motor.REAL_PARAMETERS))
    assert mn.LIBRARY.get().rc_motor_params_signature().decode() == motor_layout.signature()


def test_a_library_of_other_parameters_is_refused_at_load(tmp_path):
    folder = mn.copy_sources(tmp_path / "src")
    header = (folder / "params.h").read_text()
    assert header.count("P_n=W(0.0 100000000.0]") == 1
    (folder / "params.h").write_text(header.replace("P_n=W(0.0 100000000.0]", "P_n=W(0.0 200000000.0]"))
    path = native.Library("railcart_motor", folder, mn.SOURCES, compile=mn.COMPILE).compile_into(tmp_path)
    with pytest.raises(RuntimeError, match=re.escape(
            "C has 'P_n=W(0.0 200000000.0]', Python 'P_n=W(0.0 100000000.0]'")):
        mn.LIBRARY.open(path)


def test_the_fmu_carries_every_source():
    expected = set()
    for name in mn.SOURCES:  # relative to physics/motor_c, as the FMU's package lays them out
        parts: list[str] = []
        for part in ["physics", "motor_c", *name.split("/")]:
            parts.pop() if part == ".." else parts.append(part)
        expected.add("/".join(parts))
    assert set(builder.DATA_FILES["physics/motor_native.py"]) == expected


# ---- configurations -----------------------------------------------------------------------------
@pytest.mark.parametrize("preset", sorted(motor.PRESETS))
@pytest.mark.parametrize("c", sorted(motor.CHARACTERISTICS))
def test_every_preset_with_every_characteristic(preset, c):
    want = []
    if motor.PRESETS[preset].values["control"] == motor.VF and c not in motor.VF_CHARACTERISTICS:
        want = [f"parameter control = 2 (open-loop V/f) needs Kloss data: characteristic = {c} must be "
                "one of [2, 3]"]
    assert check(motor.PRESETS[preset].values_with(characteristic=c)) == want


def _in_range(rng: random.Random, p) -> float:
    lo = p.min if p.min_inclusive else math.nextafter(p.min, INF)
    hi = p.max if p.max_inclusive else math.nextafter(p.max, -INF)
    pick = rng.random()
    if pick < 0.1:
        return lo
    if pick < 0.2:
        return hi
    if lo > 0:
        return math.exp(rng.uniform(math.log(lo), math.log(hi)))
    return rng.uniform(lo, hi)


def _number_text(rng: random.Random, x: float) -> str:
    """x in one of the ways a table may write it (all read back as the same float or near it)."""
    form = rng.randrange(6)
    if form == 0:
        return repr(x)
    if form == 1:
        return f"{x:.3f}"
    if form == 2:
        return f"{x:.6e}"
    if form == 3:
        return f"{x:g}".upper()
    if form == 4:
        return f"{x:+.17g}"
    return f"{x:_.2f}"


def _random_table(rng: random.Random) -> str:
    k = rng.randint(2, 12)
    speeds = sorted({round(rng.uniform(-2000.0, 4000.0), rng.randint(0, 4)) for _ in range(k)})
    seps = [", ", ";", "\n", " ,\t", "; \n"]
    return rng.choice(seps).join(f"{rng.choice(['', ' ', '  '])}{_number_text(rng, n)}"
                                 f"{rng.choice(['', ' '])}:{rng.choice(['', ' '])}"
                                 f"{_number_text(rng, rng.uniform(-500.0, 500.0))}" for n in speeds)


def test_random_parameter_sets():
    rng = random.Random(20260702)
    for _ in range(1500):
        v = {"characteristic": rng.choice(sorted(motor.CHARACTERISTICS))}
        for p in motor.REAL_PARAMETERS:
            v[p.name] = _in_range(rng, p)
        if rng.random() < 0.8:  # mostly a motor below synchronous speed
            v["n_n"], v["n_s"] = sorted((v["n_n"], v["n_s"]))
        v["table"] = _random_table(rng)
        check(v)


def test_nameplates_where_pow_is_not_the_square():
    """Python's lambda_k**2 calls the C library's pow, which is not always lambda_k * lambda_k:
    setup.c calls pow too (same doubles), and the test proves the cases exist."""
    rng = random.Random(7)
    found = []
    while len(found) < 25:
        x = rng.uniform(1.0, 100.0)
        if x**2 != x * x:
            found.append(x)
    for lam in found:
        v = {**motor.DEFAULTS, "lambda_k": lam}
        assert check(v) == []


# ---- every problem ----------------------------------------------------------------------------
def _bad_values(p) -> list[float]:
    out = [NAN, INF, -INF, -1e308, 1e308, -1.7976931348623157e308, math.nextafter(p.min, -INF),
           math.nextafter(p.max, INF), p.min - 1.0, p.max * 2.0, -0.0 if p.min >= 0 else p.min * 2]
    if not p.min_inclusive:
        out.append(p.min)
    if not p.max_inclusive:
        out.append(p.max)
    return out


@pytest.mark.parametrize("c", sorted(motor.CHARACTERISTICS))
def test_every_range_problem_of_every_used_parameter(c):
    names = (*motor.USED_PARAMETERS[c], "i", "eta")
    for name in names:
        for bad in _bad_values(motor.REAL_BY_NAME[name]):
            found = check({"characteristic": c, name: bad})
            assert len(found) == 1 and f"parameter {name} = " in found[0], (name, bad, found)
    everything = {"characteristic": c, **{n: NAN for n in names}}
    assert len(check(everything)) == len(names)
    unused = {"characteristic": c, **{p.name: NAN for p in motor.REAL_PARAMETERS if p.name not in names}}
    assert check({**unused, "table": "oops" if c != motor.TABLE else motor.TRAVEL_TABLE}) == []
    # at the inclusive ends and just inside: no problem
    for name in names:
        p = motor.REAL_BY_NAME[name]
        for good in (p.min if p.min_inclusive else math.nextafter(p.min, INF),
                     p.max if p.max_inclusive else math.nextafter(p.max, -INF)):
            v = {"characteristic": c, name: good}
            if c == motor.KLOSS_NAMEPLATE and name in ("n_n", "n_s"):
                v.update(n_n=1.0, n_s=1e5)
            assert check(v) == [], (name, good)


def test_the_nameplate_below_synchronous_speed():
    c = motor.KLOSS_NAMEPLATE
    for n_n, n_s in [(1500.0, 1500.0), (1600.0, 1500.0), (math.nextafter(1500.0, INF), 1500.0),
                     (1e5, 1.0), (2.5, 2.5)]:
        found = check({"characteristic": c, "n_n": n_n, "n_s": n_s})
        assert len(found) == 1 and "a motor runs below synchronous speed" in found[0]
    # only when every range is right
    found = check({"characteristic": c, "n_n": 1600.0, "n_s": 1500.0, "eta": 2.0})
    assert len(found) == 1 and "eta" in found[0]
    assert check({"characteristic": c, "n_n": math.nextafter(1500.0, 0.0), "n_s": 1500.0}) == []


@pytest.mark.parametrize("c", [0.0, 5.0, -1.0, 2.5, NAN, INF, -INF, 1e10, -2.0**31, 2.0**31 - 1, 1e300,
                               3.0 + 2**-50, 5e-324])
def test_a_bad_characteristic(c):
    found = check({"characteristic": c, "eta": 7.0, "table": "oops"})
    assert len(found) == 1 and found[0].startswith("parameter characteristic = ")


# ---- the table ----------------------------------------------------------------------------------
TABLES = [
    # entries that are not 'speed:torque'
    "0:60, 1000", "0:60, x:55", "1:2:3, 4:5", "1 2:3, 4:5", "0:1, 1:2 3", ":5, 1:2", "5:, 1:2", " : ",
    "0:1, 1e:2", "0:1, 1e+:2", "1.2.3:4, 5:6", "--1:2, 3:4", "+-1:2, 3:4", "1_:2, 3:4", "_1:2, 3:4",
    "1__0:2, 30:4", "1._5:2, 3:4", "1_.5:2, 3:4", "1e_5:2, 3:4", "1e5_:2, 3:4", "in:2, 3:4",
    "infinit:2, 3:4", "nan(1):2, 3:4", "0x10:2, 30:4", "½:2, 3:4", ".:1, 2:3", "e5:1, 2:3", "-:1, 2:3",
    "1e5.5:1, 2:3", "١٢:3, ٣٤:5", "１２:3, 99:5", "0:1\u20281:2", "0:\u200b1, 2:3", "'q':1, 2:3",
    '"q":1, 2:3', "a'b\"c:1, 2:3", "back\\slash:1, 2:3", "é:1, 2:3", "\U0001F600:1, 2:3",
    "\U000E0001:1, 2:3", "\x7f:1, 2:3", "\x01:1, 2:3", "\xad:1, 2:3", "\x80:1, 2:3", "\u0378:1, 2:3",
    "0:1, 1:2\r\n2:x", "0:1,\t1:2,\x0b2:x", "1 :2 :3", "\u3000\u30001:2\u3000:\u30003x",
    # values: not finite, outside the limits, not increasing; the order of the checks
    "0:nan, 1:2", "0:1, inf:2", "-inf:1, 0:2", "0:1e999, 1:2", "0:-1e999, 1:2", "0:1, 1:NaN",
    "0:Infinity, 1:2", "0:+iNfInItY, 1:2", "0:-nan, 1:2", "0:1e10, 1:2", "2e6:1, 3e6:2",
    "-1.0000000000000002e6:0, 0:0", "0:0, 1:1.0000000000000002e9", "0:60, 0:50", "0:60, 1000:55, 900:30",
    "0:1, -0.0:2", "5:1, 4:nan", "0:nan, x:1", "1e400:0, 1e401:1", "0:1, 1:2, 1:3, nan:4",
    # fewer than 2 nodes
    "", "   ", ",;\n", "0:60", " 5 : 6 ", "\u00a0\u2003", ",,,0:1,,,",
    # valid, in unusual ways
    "-1e6:-1e9, 1e6:1e9", "1_000:2, 2_000.5_5:3", "١٢:3, ٣٤:5, 99:1", "\u00a00:1\u00a0;\u20031 :\t2",
    "0:1\x1c,1:2\x85", "0e999:0, 1E-5:1, .5:2, 5.:3", "0:1, 1e-999:2", "00001:1, 0002.000:2",
    "0:0, 1:" + "1" * 1000, "0:0, 1:0." + "0" * 900 + "1", motor.TRAVEL_TABLE,
]


@pytest.mark.parametrize("table", TABLES)
def test_every_table_problem(table):
    check({"characteristic": motor.TABLE, "table": table})
    check({"characteristic": motor.TABLE, "table": table, "n_s": NAN, "eta": 0.0})  # with others


def test_every_message_of_the_table_parser_is_reached():
    details = [m.removeprefix(f"parameter table = {table!r}: ") for table in TABLES
               for m in check({"characteristic": motor.TABLE, "table": table})]
    for pattern in (r"entry \d+ .* is not 'speed_rpm:torque_Nm'", r"[01] node\(s\): at least 2",
                    r"node \d+ \(.*\) is not finite", r"node \d+ \(.*\) is outside \|n\| <= 1e\+06 rpm",
                    r"speeds must increase strictly: node \d+"):
        assert any(re.fullmatch(pattern + ".*", d, re.S) for d in details), pattern


def _tokens(rng: random.Random, n: int) -> list[str]:
    alphabet = list("0123456789") * 3 + list(".eE+-_") * 2 + list("infatyINF") + ["٣", "１", "x", "½"]
    out = []
    for _ in range(n):
        if rng.random() < 0.5:  # mostly numbers, then mutated
            t = rng.choice(["", "-", "+"]) + "".join(rng.choices("0123456789_", k=rng.randint(0, 5)))
            t += rng.choice(["", "."]) + "".join(rng.choices("0123456789", k=rng.randint(0, 4)))
            t += rng.choice(["", "e", "E-", "e+"]) + "".join(rng.choices("0123456789", k=rng.randint(0, 3)))
            if t and rng.random() < 0.3:
                k = rng.randrange(len(t))
                t = t[:k] + rng.choice(alphabet) + t[k + 1:]
        else:
            t = "".join(rng.choices(alphabet, k=rng.randint(1, 8)))
        out.append(t)
    return out


def test_numbers_are_read_as_float_reads_them():
    rng = random.Random(20260703)
    for t in _tokens(rng, 6000):
        check({"characteristic": motor.TABLE, "table": f"0:0, 1:{t}"})
        check({"characteristic": motor.TABLE, "table": f"{t}:1, 2e6:1"})


def _midpoint_texts(x: float) -> list[str]:
    """Exact decimal midpoints between x and its upper neighbour, and just off them."""
    y = math.nextafter(x, INF)
    # above the largest double: where the next one would be (its midpoint reads as inf)
    fy = Fraction(y) if math.isfinite(y) else 2 * Fraction(x) - Fraction(math.nextafter(x, 0.0))
    mid = (Fraction(x) + fy) / 2
    num, den = mid.numerator, mid.denominator  # den is a power of two: the decimal is finite
    k = 0
    while den % 2 == 0:
        den //= 2
        k += 1
    digits = str(abs(num) * 5**k)
    sign = "-" if num < 0 else ""
    exact = f"{sign}{digits}e-{k}"
    up = f"{sign}{int(digits) + 1}e-{k}"
    down = f"{sign}{int(digits) - 1}e-{k}"
    return [exact, up, down, exact.replace("e-", "0e-").replace(f"e-{k}", f"e-{k + 1}"),
            f"{sign}{digits}{'0' * 30}e-{k + 30}"]


def test_hard_roundings_midpoints_and_long_digits():
    rng = random.Random(11)
    xs = [5e-324, 1e-323, 2.2250738585072014e-308, 1e-310, 0.1, 1.0, 1e9, 999999999.9999999,
          math.nextafter(1e9, 0.0), 123.456, 4.35, 1e-300]
    xs += [rng.uniform(-1e9, 1e9) for _ in range(150)] + [rng.uniform(-1, 1) * 10.0 ** rng.randint(-320, 8)
                                                          for _ in range(150)]
    for x in xs:
        for text in _midpoint_texts(x):
            check({"characteristic": motor.TABLE, "table": f"0:0, 1:{text}"})
    for x in (1.7976931348623157e308, 1e308):  # overflow to inf just above the largest double
        for text in _midpoint_texts(x):
            check({"characteristic": motor.TABLE, "table": f"0:{text}, 1:1"})


def test_repr_of_any_table_string():
    rng = random.Random(5)
    pool = [chr(cp) for cp in range(0x20, 0x250)] + [chr(cp) for cp in (
        0, 1, 9, 10, 13, 0x1c, 0x7f, 0x85, 0xa0, 0xad, 0x378, 0x2028, 0x200b, 0x3000, 0xfeff, 0xfffd,
        0x1f600, 0xe0001, 0x10ffff, 0x100000, 0x2060) if cp] + ["'", '"', "\\"] * 5
    for _ in range(1500):
        junk = "".join(rng.choices(pool, k=rng.randint(1, 12)))
        for table in (f"0:1, {junk}", f"{junk}:1, 2:3", f"0:1; 1:2 {junk}"):
            check({"characteristic": motor.TABLE, "table": table})


# ---- the API's edges ----------------------------------------------------------------------------
def _raw(values: dict, cfg_len: int | None = None, msg_len: int | None = None):
    lib = mn.LIBRARY.get()
    params, table = mn.params_array(values), mn._table_bytes(values)
    cfg_len = lib.rc_motor_cfg_capacity(table) if cfg_len is None else cfg_len
    msg_len = lib.rc_motor_msg_capacity(table) if msg_len is None else msg_len
    cfg = np.full(max(cfg_len, 1), 7.0)
    used = ctypes.c_size_t(99)
    msg = ctypes.create_string_buffer(b"\xff" * (msg_len + 8))
    rc = lib.rc_motor_configure(params.ctypes.data, table, cfg.ctypes.data, cfg_len, ctypes.byref(used),
                                msg, msg_len)
    return rc, cfg, used.value, msg.raw


def test_short_message_buffers_are_cut_at_a_character_boundary():
    values = {"characteristic": motor.TABLE, "eta": 9.0, "table": "é\U0001F600:1, ä:2"}
    full = "\n".join(motor.problems(values)).encode()
    for n in range(0, len(full) + 3):
        rc, _, _, raw = _raw(values, msg_len=n)
        assert rc == 2
        if n == 0:
            assert raw[:1] == b"\xff"  # nothing written
            continue
        text = raw[:raw.index(b"\0")]
        assert len(text) <= n - 1 and full.startswith(text)
        text.decode("utf-8")  # whole characters only
        if n > len(full):
            assert text == full
        else:
            assert len(full[:n - 1].decode("utf-8", "ignore").encode()) == len(text)


def test_capacities_suffice_for_the_worst_tables():
    lib = mn.LIBRARY.get()
    for table in ["\x01" * 500 + ":1", "\U000E0001" * 300 + ":1, 2:3", "\x80" * 400, ",;" * 300 + "0:1, 2:3",
                  "'\"\\" * 200 + ":x", "0:1, " * 400]:
        check({"characteristic": motor.TABLE, "table": table, "n_s": NAN, "i": -INF, "eta": 1e300})
        v = {"characteristic": motor.TABLE, "table": table}
        found = check(v)
        assert len("\n".join(found).encode()) < lib.rc_motor_msg_capacity(table.encode())
    assert lib.rc_motor_cfg_capacity(b"0:1" + b",," * 50 + b"1:2") >= mn.CFG_HEADER + 4


def test_a_short_cfg_is_refused_with_the_length_needed():
    values = {"characteristic": motor.TABLE, "table": "0:1, 1:2, 2:3, 5:4"}
    need = mn.CFG_HEADER + 8
    for n in range(0, need):
        rc, cfg, used, raw = _raw(values, cfg_len=n)
        assert rc == mn.RC_CFG_SHORT and used == need and raw[0] == 0
    rc, cfg, used, _ = _raw(values, cfg_len=need)
    assert rc == 0 and used == need
    assert cfg[:need].tobytes() == mn.config_array(motor.drive(values)).tobytes()
    rc, _, used, _ = _raw({"characteristic": 1}, cfg_len=mn.CFG_HEADER)
    assert rc == 0 and used == mn.CFG_HEADER


def test_null_arguments_are_refused():
    lib = mn.LIBRARY.get()
    params = mn.params_array({})
    used = ctypes.c_size_t()
    msg = ctypes.create_string_buffer(200)
    assert lib.rc_motor_configure(None, b"", None, 0, ctypes.byref(used), msg, 200) == mn.RC_USAGE
    assert b"must not be NULL" in msg.value
    assert lib.rc_motor_configure(params.ctypes.data, None, None, 0, ctypes.byref(used), msg, 200) \
        == mn.RC_USAGE
    assert lib.rc_motor_configure(params.ctypes.data, b"", None, 0, None, msg, 200) == mn.RC_USAGE
    assert lib.rc_motor_configure(params.ctypes.data, b"", None, 5, ctypes.byref(used), None, 0) \
        == mn.RC_USAGE


def test_invalid_utf8_has_a_message_of_its_own():
    lib = mn.LIBRARY.get()
    params = mn.params_array({"characteristic": motor.TABLE})
    used = ctypes.c_size_t()
    msg = ctypes.create_string_buffer(200)
    for table in (b"0:1, \xff:2", b"\xc0\x80:1", b"\xed\xa0\x80:1", b"0:1\xe2\x82"):
        assert lib.rc_motor_configure(params.ctypes.data, table, None, 0, ctypes.byref(used), msg, 200) == 1
        assert msg.value == b"parameter table is not valid UTF-8"
    params = mn.params_array({"characteristic": motor.LINEAR})  # an unused table is not read
    cfg = np.zeros(mn.CFG_HEADER)
    assert lib.rc_motor_configure(params.ctypes.data, b"\xff", cfg.ctypes.data, mn.CFG_HEADER,
                                  ctypes.byref(used), msg, 200) == 0


def test_the_python_api():
    v = motor.PRESETS["hoist_kloss"].values
    assert mn.configure(v).tobytes() == mn.config_array(motor.drive(v)).tobytes()
    assert mn.problems({"eta": 3.0}) == motor.problems({"eta": 3.0})
    with pytest.raises(ValueError, match=re.escape(motor.problems({"eta": 3.0})[0])):
        mn.configure({"eta": 3.0})
    # what only a dict can hold goes to motor.problems
    for odd in ({"etta": 1.0}, {"eta": "x"}, {"characteristic": 2**40}, {"table": "a\0b"},
                {"table": "\ud800"}, {"characteristic": "3"}):
        assert mn.problems(odd) == motor.problems(odd)
        with pytest.raises(RuntimeError, match="no FMU holds"):
            mn.configure(odd)
    d = motor.drive(v)
    nm = mn.NativeMotor.from_values(v, d)
    assert nm.drive is d and nm.cfg.tobytes() == mn.config_array(d).tobytes()
    assert nm.evaluate(0.5, 1) == d.evaluate_scalar(0.5, 1)
    with pytest.raises(ValueError, match="eta"):
        mn.NativeMotor.from_values({"eta": 0.0})


HARNESS = Path(__file__).parent / "native" / "motor_setup_alloc_harness.c"  # with count_alloc.h beside it


def test_no_allocation(tmp_path):
    exe = tmp_path / "harness"
    subprocess.run(["gcc", "-O2", *WARNINGS, "-Wno-error", "-I", str(mn.SOURCE_DIR), "-o", str(exe),
                    str(HARNESS), "-lm"], check=True, capture_output=True)
    n_alloc, ok, bad = map(int, subprocess.run([str(exe)], capture_output=True, text=True,
                                               check=True).stdout.split())
    assert n_alloc == 0 and ok > 0 and bad > 0


@pytest.mark.parametrize("cc", COMPILERS)
def test_builds_without_warnings_as_files_and_as_one_translation_unit(cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    (tmp_path / "one.c").write_text('#include "motor.c"\n#include "setup.c"\n#include "vfd.c"\n')
    for src in (*(mn.SOURCE_DIR / n for n in ("motor.c", "setup.c", "vfd.c")), tmp_path / "one.c"):
        res = subprocess.run([cc, "-O2", *WARNINGS, "-Wpedantic", "-I", str(mn.SOURCE_DIR), "-c", "-o",
                              str(tmp_path / "x.o"), str(src)], capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", (src.name, res.stderr)


# ---- the input check ----------------------------------------------------------------------------
def _motor_class():
    path = ROOT / "fmu_src" / "MotorCharacteristic" / "MotorCharacteristic.py"
    spec = importlib.util.spec_from_file_location("_MotorCharacteristic_setup", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.MotorCharacteristic


def test_the_input_check_is_the_fmus():
    m = _motor_class()(instance_name="motor")
    W = motor.W_MAX
    ws = [0.0, -0.0, 1.0, -1.0, 5e-324, W, -W, math.nextafter(W, INF), math.nextafter(-W, -INF), 1.5e7,
          -1e8, 1e308, -1e308, 1.7976931348623157e308, INF, -INF, NAN, 123.456]
    seen = set()
    for w in ws:
        for d in (-1, 0, 1, 2, -2, 100, -2147483648):
            m["w"], m["direction"] = w, d
            want = m.input_problem()
            assert mn.input_problem(w, float(d)) == want, (w, d)
            seen.add(None if want is None else next(k for k in ("not finite", "below", "above", "must be")
                                                    if k in want))
    assert seen == {None, "not finite", "below", "above", "must be"}
