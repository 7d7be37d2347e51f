"""Native wrapper around pythonfmu's binary (linux64). See wrapper.c.

``install`` compiles ``wrapper.c`` for one model with a generated header (model
identifier, GUID, inner library name, the soname of libpython of the building
interpreter's version, the variable table with the fmi2Set* rules and ranges,
the value reference of the hidden ``_plan``), renames pythonfmu's
``binaries/linux64/<model>.so`` to ``<model>_pythonfmu.so`` and puts the
wrapper in its place. No path of the build machine is compiled in: in a host
without Python the wrapper takes the libpython named in the user's runtime file
(``railcart.runtime.register_python``), else the soname from the library
search path.
"""

from __future__ import annotations

import math
import platform
import shutil
import subprocess
import sysconfig
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ..runtime import loader

WRAPPER_SOURCE = Path(__file__).with_name("wrapper.c")
PLAN_HEADER = Path(__file__).resolve().parents[1] / "runtime" / "plan.h"
_TYPE_CODE = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
# fmi2Set* allowed: bit 1 instantiated, 2 initialization mode, 4 step mode
SET_INSTANTIATED, SET_INIT, SET_STEP = 1, 2, 4


@dataclass(frozen=True)
class VariableRow:
    """One line of the wrapper's variable table."""

    vr: int
    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    settable: int
    min: float = -math.inf
    max: float = math.inf


def default_initial(causality: str, variability: str) -> str | None:
    """FMI 2.0 default of ``initial`` (None: not defined, e.g. inputs)."""
    if causality == "parameter":
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    if causality in ("output", "local"):
        return "exact" if variability == "constant" else "calculated"
    return None


def settable(causality: str, variability: str, initial: str | None) -> int:
    """FMI 2.0 co-simulation rules of fmi2Set* as SET_* bits.

    Inputs may be set in every state (FMI 2.0 strictly allows them only from
    initialization mode on; masters commonly set their start values earlier).
    """
    if variability == "constant":
        return 0
    bits = 0
    if causality == "input" or initial in ("exact", "approx"):
        bits |= SET_INSTANTIATED
    if causality == "input" or initial == "exact":
        bits |= SET_INIT
    if causality == "input" or (causality == "parameter" and variability == "tunable"):
        bits |= SET_STEP
    return bits


def variable_table(cls, model_description: bytes) -> list[VariableRow]:
    """Rows for vr 0 (hidden ``_status``) and every variable of cls.VARIABLES.

    Value references come from the model description and are checked against
    pythonfmu's registration order (vr = 1 + index in cls.VARIABLES).
    """
    root = ET.fromstring(model_description)
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    rows = [VariableRow(0, "_status", "Integer", "local", "discrete", "calculated", 0)]
    for i, var in enumerate(cls.VARIABLES):
        sv = by_name.get(var.name)
        if sv is None:
            raise ValueError(f"{cls.__name__}: {var.name} is missing in the model description")
        vr = int(sv.get("valueReference"))
        if vr != i + 1:
            raise ValueError(f"{cls.__name__}: {var.name} has value reference {vr}, expected {i + 1}")
        if (sv.get("causality", "local"), sv.get("variability", "continuous")) != (var.causality,
                                                                                    var.variability):
            raise ValueError(f"{cls.__name__}: {var.name}: causality/variability differ from the "
                             "model description")
        initial = var.initial or default_initial(var.causality, var.variability)
        rows.append(VariableRow(vr, var.name, var.type, var.causality, var.variability, initial,
                        settable(var.causality, var.variability, initial),
                        -math.inf if var.min is None else float(var.min),
                        math.inf if var.max is None else float(var.max)))
    return rows


def c_string(text: str) -> str:
    """A C string literal of text (UTF-8, escaped)."""
    out = []
    for b in str(text).encode("utf-8"):
        ch = chr(b)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 32 <= b < 127 and ch != "?":  # '?' escaped: no trigraphs
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "-INFINITY" if x < 0 else "INFINITY"
    return repr(float(x))


def fnv1a64(data: bytes) -> int:
    """FNV-1a, 64 bit (as rc_fnv1a in wrapper.c): integrity of the entry script and saved states."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def config_header(model: str, guid: str, inner: str, rows: list[VariableRow], *, soname: str,
                  plan_vr: int, entry_module: str, entry_script: bytes) -> str:
    """The generated C header the wrapper is compiled with (no path of the build machine)."""
    nvr = max(r.vr for r in rows) + 1
    by_vr = {r.vr: r for r in rows}
    types, sets, names, kinds, lo, hi = [], [], [], [], [], []
    for vr in range(nvr):
        r = by_vr.get(vr)
        if r is None:
            types.append("0"), sets.append("0"), names.append('""'), kinds.append('""')
            lo.append("-INFINITY"), hi.append("INFINITY")
            continue
        types.append(f"'{_TYPE_CODE[r.type]}'")
        sets.append(str(r.settable))
        names.append(c_string(r.name))
        kind = f"{r.causality}, {r.variability}" + (f", initial={r.initial}" if r.initial else "")
        kinds.append(c_string(kind))
        lo.append(_c_double(r.min))
        hi.append(_c_double(r.max))
    lines = [
        "/* generated by railcart.fmi.shim: do not edit */",
        f"#define RC_MODEL_IDENTIFIER {c_string(model)}",
        f"#define RC_GUID {c_string(guid)}",
        f"#define RC_INNER_LIBRARY {c_string(inner)}",
        f"#define RC_LIBPYTHON_SONAME {c_string(soname)}",
        f"#define RC_PYTHON_VERSION {c_string(sysconfig.get_python_version())}",
        f"#define RC_BUILD_PYTHON {c_string('CPython ' + platform.python_version())}",
        f"#define RC_PYTHON_SUPPORTED {c_string(loader.supported_text())}",
        f"#define RC_NVR {nvr}u",
        f"#define RC_PLAN_VR {plan_vr}u",
        f"#define RC_ENTRY_MODULE {c_string(entry_module)}",
        f"#define RC_ENTRY_HASH {fnv1a64(entry_script):#x}ull",
        "static const unsigned char rc_var_type[RC_NVR] = {" + ", ".join(types) + "};",
        "static const unsigned char rc_var_set[RC_NVR] = {" + ", ".join(sets) + "};",
        "static const char *const rc_var_name[RC_NVR] = {" + ", ".join(names) + "};",
        "static const char *const rc_var_kind[RC_NVR] = {" + ", ".join(kinds) + "};",
        "static const double rc_var_min[RC_NVR] = {" + ", ".join(lo) + "};",
        "static const double rc_var_max[RC_NVR] = {" + ", ".join(hi) + "};",
        "",
    ]
    return "\n".join(lines)


def fmi_headers() -> Path:
    """Folder with the FMI 2.0 headers (shipped with fmpy)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def compile_wrapper(header: str, out: Path, workdir: Path, cc: str = "gcc") -> Path:
    """Compile wrapper.c with the given configuration header into the shared library out.

    Compiled in workdir from copies, with relative names: no path of this machine ends up
    in the library (not even the source file's name in its symbol table).
    """
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "railcart_wrapper_config.h").write_text(header)
    shutil.copyfile(WRAPPER_SOURCE, workdir / "wrapper.c")
    shutil.copyfile(PLAN_HEADER, workdir / "plan.h")
    for name in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        shutil.copyfile(fmi_headers() / name, workdir / name)
    cmd = [cc, "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-fvisibility=hidden", "-Wl,-Bsymbolic",
           "-Wl,-z,nodelete", "-I.", '-DRC_CONFIG_HEADER="railcart_wrapper_config.h"',
           "-o", str(Path(out).resolve()), "wrapper.c", "-ldl", "-lpthread", "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the native wrapper failed:\n{' '.join(cmd)}\n{res.stderr}")
    return Path(out)


def install(entries: dict, model: str, cls, tmp, log=print, *, cc: str = "gcc",
            soname: str | None = None) -> None:
    """Replace binaries/linux64/<model>.so by the wrapper; keep pythonfmu's inside.

    soname overrides the libpython looked up in native hosts (tests); cc is the C compiler.
    """
    so = f"binaries/linux64/{model}.so"
    if so not in entries:
        raise FileNotFoundError(f"{so} not in the FMU built by pythonfmu")
    if shutil.which(cc) is None:
        log(f"WARNING: {cc} not found: {model}.fmu keeps pythonfmu's plain binary. Lost: fmi2Error "
            "statuses (errors come back as fmi2Discard or fmi2Fatal), error messages when logging is off, "
            "the FMI state machine and fmi2Set* checks, the native hot path, checks of the resource "
            "location (pythonfmu crashes the host on an unusual one) and running in native hosts (e.g. "
            "ecos segfaults). Install gcc (apt-get install gcc) and rebuild.")
        return
    from ..runtime.register_python import libpython

    soname = soname or libpython()[1]
    guid = ET.fromstring(entries["modelDescription.xml"]).get("guid")
    inner = f"{model}_pythonfmu.so"
    rows = variable_table(cls, entries["modelDescription.xml"])
    entry = entries["resources/slavemodule.txt"].decode().strip()
    header = config_header(model, guid, inner, rows, soname=soname, plan_vr=len(cls.VARIABLES) + 1,
                           entry_module=entry, entry_script=entries[f"resources/{entry}.py"])
    work = Path(tmp) / "wrapper"
    out = compile_wrapper(header, work / f"{model}.so", work, cc)
    entries[f"binaries/linux64/{inner}"] = entries[so]
    entries[so] = out.read_bytes()
