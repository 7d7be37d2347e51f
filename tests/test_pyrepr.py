"""src/railcart/physics/pyrepr.h: Python's repr of a float in C, against Python's repr itself.

Truth: repr(float). Every double class: zeros, subnormals, every power of two and its neighbours
(where the rounding interval is lopsided), the ends of the fixed notation (1e-4, 1e16), numbers
written with few digits (what people type), and random bit patterns; no printf, no strtod (the
locale cannot change a digit); warning-free with the three compilers of the standalone FMU.
"""

from __future__ import annotations

import ctypes
import math
import random
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

HEADER = Path(__file__).resolve().parents[1] / "src" / "railcart" / "physics" / "pyrepr.h"
SHIM = '#include "pyrepr.h"\nsize_t py_repr(double x, char *buf) { return rc_repr(x, buf); }\n'
COMPILERS = ("gcc", "x86_64-w64-mingw32-gcc", "aarch64-linux-gnu-gcc")
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")


@pytest.fixture(scope="module")
def c_repr(tmp_path_factory):
    d = tmp_path_factory.mktemp("pyrepr")
    (d / "shim.c").write_text(SHIM)
    lib = d / "pyrepr.so"
    subprocess.run(["gcc", "-O2", "-fPIC", "-shared", *WARNINGS, "-I", str(HEADER.parent), "-o", str(lib),
                    str(d / "shim.c")], check=True, capture_output=True)
    dll = ctypes.CDLL(str(lib))
    dll.py_repr.argtypes = [ctypes.c_double, ctypes.c_char_p]
    dll.py_repr.restype = ctypes.c_size_t
    buf = ctypes.create_string_buffer(32)

    def call(x: float) -> str:
        n = dll.py_repr(x, buf)
        assert n == len(buf.value)
        return buf.value.decode()

    call.lib = lib
    return call


def _doubles():
    out = [0.0, -0.0, 1.0, -1.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 1e16, -1e16, 1e-4, 1e-5, 9999999999999998.0,
           1234567890123456.0, 12345678901234567.0, 0.0001234, 5e-324, -5e-324, 2.2250738585072014e-308,
           2.225073858507201e-308, 1.7976931348623157e308, math.inf, -math.inf, math.nan, 1e23, 1e22,
           9007199254740993.0, 123456789012345678.0, 10000000.0, -10000000.0, 1e308, -1e308, 100.0,
           1.5e-05, 0.5, 2.5, 1e-7, 299792458.0]
    for k in range(-1074, 1024):
        x = math.ldexp(1.0, k)
        out += [x, -x, math.nextafter(x, math.inf), math.nextafter(x, 0.0)]
    for k in range(-330, 310):
        x = float(f"1e{k}")
        out += [x, math.nextafter(x, math.inf), math.nextafter(x, 0.0)]
    rng = random.Random(20260701)
    for _ in range(60000):
        out.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
        out.append(float(f"{rng.randint(1, 99999)}e{rng.randint(-330, 310)}"))
        out.append(round(rng.uniform(-1e6, 1e6), rng.randint(0, 8)))
        out.append(rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-20, 20))
    return out


def test_repr_is_pythons_repr(c_repr):
    bad = [(x, c_repr(x)) for x in _doubles() if c_repr(x) != repr(x)]
    assert not bad, bad[:10]


def test_repr_of_every_nan_is_nan(c_repr):
    for bits in (0x7FF8000000000000, 0xFFF8000000000000, 0x7FF0000000000001, 0x7FFFFFFFFFFFFFFF):
        assert c_repr(struct.unpack("<d", struct.pack("<Q", bits))[0]) == "nan"


def test_no_printf_no_strtod_no_allocation(c_repr):
    nm_tool = shutil.which("nm")
    if nm_tool is None:
        pytest.skip("binutils' nm not installed")
    out = subprocess.run([nm_tool, "-D", "--undefined-only", str(c_repr.lib)], capture_output=True,
                         text=True, check=True).stdout
    used = {line.split()[-1].split("@")[0] for line in out.splitlines() if line.split()[0] == "U"}
    assert used <= {"memcpy", "memset"}, used


@pytest.mark.parametrize("cc", COMPILERS)
def test_header_builds_without_warnings(cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    (tmp_path / "shim.c").write_text(SHIM)
    res = subprocess.run([cc, "-O2", *WARNINGS, "-I", str(HEADER.parent), "-c", "-o",
                          str(tmp_path / "shim.o"), str(tmp_path / "shim.c")], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
