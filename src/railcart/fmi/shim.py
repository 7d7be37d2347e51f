"""Native wrapper around pythonfmu's binary (linux64). See wrapper.c.

``install`` compiles ``wrapper.c`` for one model with a generated header (model
identifier, GUID, inner library name, the building interpreter's libpython and
the variable table with the fmi2Set* rules), renames pythonfmu's
``binaries/linux64/<model>.so`` to ``<model>_pythonfmu.so`` and puts the
wrapper in its place. It also writes ``resources/build_env.json``: the build
environment's site-packages, which the model script (``script_preamble``)
appends to ``sys.path`` when numpy or scipy is not importable otherwise (hosts
that embed the base interpreter, e.g. ``ecos``).
"""

from __future__ import annotations

import json
import platform
import shutil
import site
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

WRAPPER_SOURCE = Path(__file__).with_name("wrapper.c")
ENV_RESOURCE = "build_env.json"
NEEDED_MODULES = ("numpy", "scipy")
_TYPE_CODE = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
# fmi2Set* allowed: bit 1 instantiated, 2 initialization mode, 4 step mode
SET_INSTANTIATED, SET_INIT, SET_STEP = 1, 2, 4


@dataclass(frozen=True)
class Row:
    """One line of the wrapper's variable table."""

    vr: int
    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    settable: int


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


def variable_table(cls, model_description: bytes) -> list[Row]:
    """Rows for vr 0 (hidden ``_status``) and every variable of cls.VARIABLES.

    Value references come from the model description and are checked against
    pythonfmu's registration order (vr = 1 + index in cls.VARIABLES).
    """
    root = ET.fromstring(model_description)
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    rows = [Row(0, "_status", "Integer", "local", "discrete", "calculated", 0)]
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
        rows.append(Row(vr, var.name, var.type, var.causality, var.variability, initial,
                        settable(var.causality, var.variability, initial)))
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


def libpython() -> tuple[str, str]:
    """(absolute path, soname) of the building interpreter's shared libpython."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    if not soname.endswith(".so") and ".so." not in soname:
        soname = f"libpython{sysconfig.get_python_version()}.so.1.0"
    return str(Path(libdir) / soname), soname


def python_home() -> str:
    """sys.base_prefix when it holds the standard library (the home of an embedded interpreter)."""
    stdlib = Path(sysconfig.get_path("stdlib"))
    base = Path(sys.base_prefix)
    return str(base) if (stdlib / "os.py").is_file() and base in stdlib.parents else ""


def build_env() -> dict:
    """Where the packages the FMU needs live in the environment that builds it."""
    paths = []
    for mod in NEEDED_MODULES:
        try:
            module = __import__(mod)
            paths.append(str(Path(module.__file__).resolve().parents[1]))
        except ImportError:
            pass
    paths += site.getsitepackages()
    if site.ENABLE_USER_SITE:
        paths.append(site.getusersitepackages())
    unique = [p for i, p in enumerate(paths) if p not in paths[:i] and Path(p).is_dir()]
    return {
        "python": sys.executable,
        "prefix": sys.prefix,
        "version": platform.python_version(),
        "version_info": list(sys.version_info[:2]),
        "site_packages": unique,
        "modules": list(NEEDED_MODULES),
        "libpython": libpython()[0],
    }


def script_preamble(model: str, runtime: str) -> str:
    """Code put at the top of the model script, before the model's imports.

    1. Drops modules of the bundled runtime package ``runtime`` (railcart_<tag>)
       whose files are gone (left by an FMU whose folder was deleted, e.g. by
       fmpy.simulate_fmu, or by a build), so they are imported from this FMU.
    2. Finds numpy/scipy: only when one is not importable otherwise, appends the
       build environment's site-packages (resources/build_env.json) to sys.path;
       raises an ImportError naming the module and the build environment when it
       stays missing.
    """
    return f'''
def _railcart_prepare():  # generated by railcart.fmi.shim
    import importlib
    import json
    import os
    import sys

    runtime = {runtime!r}
    stale = [name for name, module in list(sys.modules.items())
             if (name == runtime or name.startswith(runtime + "."))
             and getattr(module, "__file__", None) and not os.path.exists(module.__file__)]
    for name in stale:
        del sys.modules[name]
    if stale:
        importlib.invalidate_caches()

    def missing():
        out = []
        for name in {NEEDED_MODULES!r}:
            try:
                importlib.import_module(name)
            except ImportError as exc:
                lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
                out.append((name, lines[-1] if lines else repr(exc)))
        return out

    if not missing():
        return
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        with open(os.path.join(here, {ENV_RESOURCE!r}), encoding="utf-8") as f:
            env = json.load(f)
    except (OSError, ValueError, NameError):
        env = {{}}
    built = "%s (Python %s, site-packages %s)" % (
        env.get("prefix", "?"), env.get("version", "?"), os.pathsep.join(env.get("site_packages", [])) or "?")
    note = ""
    if list(env.get("version_info", [])) == list(sys.version_info[:2]):
        for path in env.get("site_packages", []):
            if os.path.isdir(path) and path not in sys.path:
                sys.path.append(path)
        importlib.invalidate_caches()
    elif env:
        note = "; its packages were not used because this interpreter is Python %d.%d" % sys.version_info[:2]
    still = missing()
    if still:
        names = ", ".join(name for name, _ in still)
        raise ImportError(
            "{model} FMU: Python module(s) %s not importable (%s) in the interpreter running the FMU "
            "(Python %s, prefix %s). The FMU was built from the environment %s%s. Install the packages of "
            "resources/requirements.txt into this interpreter, or recreate that environment."
            % (names, still[0][1], sys.version.split()[0], sys.prefix, built, note))


_railcart_prepare()
del _railcart_prepare
'''


def config_header(model: str, guid: str, inner: str, rows: list[Row], *, libpython_path: str,
                  soname: str, build_python: str, python_home: str = "") -> str:
    """The generated C header the wrapper is compiled with."""
    nvr = max(r.vr for r in rows) + 1
    by_vr = {r.vr: r for r in rows}
    types, sets, names, kinds = [], [], [], []
    for vr in range(nvr):
        r = by_vr.get(vr)
        if r is None:
            types.append("0"), sets.append("0"), names.append('""'), kinds.append('""')
            continue
        types.append(f"'{_TYPE_CODE[r.type]}'")
        sets.append(str(r.settable))
        names.append(c_string(r.name))
        kind = f"{r.causality}, {r.variability}" + (f", initial={r.initial}" if r.initial else "")
        kinds.append(c_string(kind))
    lines = [
        "/* generated by railcart.fmi.shim: do not edit */",
        f"#define RC_MODEL_IDENTIFIER {c_string(model)}",
        f"#define RC_GUID {c_string(guid)}",
        f"#define RC_INNER_LIBRARY {c_string(inner)}",
        f"#define RC_LIBPYTHON_PATH {c_string(libpython_path)}",
        f"#define RC_LIBPYTHON_SONAME {c_string(soname)}",
        f"#define RC_PYTHON_HOME {c_string(python_home)}",
        f"#define RC_PYTHON_VERSION {c_string(sysconfig.get_python_version())}",
        f"#define RC_BUILD_PYTHON {c_string(build_python)}",
        f"#define RC_NVR {nvr}u",
        "static const unsigned char rc_var_type[RC_NVR] = {" + ", ".join(types) + "};",
        "static const unsigned char rc_var_set[RC_NVR] = {" + ", ".join(sets) + "};",
        "static const char *const rc_var_name[RC_NVR] = {" + ", ".join(names) + "};",
        "static const char *const rc_var_kind[RC_NVR] = {" + ", ".join(kinds) + "};",
        "",
    ]
    return "\n".join(lines)


def fmi_headers() -> Path:
    """Folder with the FMI 2.0 headers (shipped with fmpy)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def compile_wrapper(header: str, out: Path, workdir: Path, cc: str = "gcc") -> Path:
    """Compile wrapper.c with the given configuration header into the shared library out."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    cfg = workdir / "railcart_wrapper_config.h"
    cfg.write_text(header)
    cmd = [cc, "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-fvisibility=hidden", "-Wl,-Bsymbolic",
           "-Wl,-z,nodelete",
           f"-I{fmi_headers()}", f'-DRC_CONFIG_HEADER="{cfg}"', "-o", str(out), str(WRAPPER_SOURCE),
           "-ldl", "-lpthread", "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the native wrapper failed:\n{' '.join(cmd)}\n{res.stderr}")
    return Path(out)


def install(entries: dict, model: str, cls, tmp, log=print, *, cc: str = "gcc",
            libpython_path: str | None = None, soname: str | None = None) -> None:
    """Replace binaries/linux64/<model>.so by the wrapper; keep pythonfmu's inside.

    libpython_path/soname override what is recorded (tests); cc is the C compiler.
    """
    env = build_env()
    entries[f"resources/{ENV_RESOURCE}"] = (json.dumps(env, indent=2) + "\n").encode()
    so = f"binaries/linux64/{model}.so"
    if so not in entries:
        raise FileNotFoundError(f"{so} not in the FMU built by pythonfmu")
    if shutil.which(cc) is None:
        log(f"WARNING: {cc} not found: {model}.fmu keeps pythonfmu's plain binary. Lost: fmi2Error "
            "statuses (errors come back as fmi2Discard or fmi2Fatal), error messages when logging is off, "
            "the FMI state machine and fmi2Set* checks, and running in native hosts (e.g. ecos segfaults). "
            "Install gcc (apt-get install gcc) and rebuild.")
        return
    default_path, default_soname = libpython()
    libpython_path = libpython_path or default_path
    soname = soname or default_soname
    if not Path(libpython_path).exists():
        log(f"WARNING: {libpython_path} (libpython of {sys.executable}) does not exist: {model}.fmu will run "
            f"in Python processes, in native hosts only if {soname} is on the library search path")
    guid = ET.fromstring(entries["modelDescription.xml"]).get("guid")
    inner = f"{model}_pythonfmu.so"
    rows = variable_table(cls, entries["modelDescription.xml"])
    header = config_header(model, guid, inner, rows, libpython_path=libpython_path, soname=soname,
                           python_home=python_home(),
                           build_python=f"{sys.executable} (Python {platform.python_version()}, "
                                        f"prefix {sys.prefix})")
    work = Path(tmp) / "wrapper"
    out = compile_wrapper(header, work / f"{model}.so", work, cc)
    entries[f"binaries/linux64/{inner}"] = entries[so]
    entries[so] = out.read_bytes()
