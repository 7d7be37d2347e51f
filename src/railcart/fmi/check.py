"""What an FMU needs where it runs, and what this machine has of it (``railcart check-fmu``).

``check(fmu, python=None, hosts=("python", "native"))`` returns a ``Report`` of findings in
three sections:

- **FMU**: ``fmpy validate``, the platform (this machine against the FMU's ``binaries/``), the
  CPython minor version and packages the FMU needs (its documentation's ``railcart:*`` meta
  tags, ``railcart.fmi.docs.target``; ``resources/requirements.txt``);
- **Python host** (fmpy, libcosimpy, a script: the host's interpreter runs the FMU): the
  interpreter ``python`` (default: the one running this check), its version, numpy/scipy
  imported for real, the FMU's compiled libraries loaded by the FMU's own code under
  ``railcart.physics.native``'s rule, its ``binaries`` loaded, a two-step run with fmpy;
- **native host** (ecos, C++ simulators: the wrapper loads a libpython): the user's runtime
  file (``railcart.runtime.loader.runtime_file``) and its trust, the libpython it names, its
  home and site folders, numpy importable there as the embedded interpreter would see it, and
  the libpython soname on the library search path.

Every check is done, not assumed: imports and library loads run in a child process of the
interpreter in question (``check_probe.py``, standard library only).
"""

from __future__ import annotations

import html.parser
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ..runtime import loader

PROBE = Path(__file__).with_name("check_probe.py")
OK, MISSING, WARNING, INFO = "ok", "missing", "warning", "info"
UNCHECKED = "unchecked"  # could not be found out here: the verdict is not "ready"
SECTIONS = ("FMU", "Python host", "native host", "any host")
#: modules every FMU imports before its own code (the loader's NEEDED_MODULES)
NEEDED = tuple(loader.NEEDED_MODULES)
PROBE_TIMEOUT = 120.0  # s, one child process (a two-step run of an FMU takes about 1 s)


@dataclass(frozen=True)
class Finding:
    """One fact: section (SECTIONS), status (ok, missing, warning, unchecked, info), text, a fix."""

    section: str
    status: str
    text: str
    fix: str = ""


@dataclass
class Report:
    fmu: Path
    model: str = ""
    target: dict = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    hosts: tuple[str, ...] = ("python", "native")
    standalone: bool = False  # a standalone FMU (no Python): one verdict for any host

    def add(self, section: str, status: str, text: str, fix: str = "") -> Finding:
        f = Finding(section, status, text, fix)
        self.findings.append(f)
        return f

    def missing(self, section: str | None = None) -> list[Finding]:
        return [f for f in self.findings if f.status == MISSING and section in (None, f.section)]

    def unchecked(self, section: str | None = None) -> list[Finding]:
        return [f for f in self.findings if f.status == UNCHECKED and section in (None, f.section)]

    def ready(self, section: str) -> bool:
        """Nothing missing or left unchecked in the FMU section and in section."""
        return not any(self.missing(s) or self.unchecked(s) for s in ("FMU", section))

    def verdict(self, section: str) -> str:
        if self.missing("FMU") or self.missing(section):
            return "NOT ready"
        return "ready" if self.ready(section) else "not known (see 'unchecked')"

    @property
    def ok(self) -> bool:
        """Nothing missing or unchecked for the hosts checked."""
        return not self.missing() and not self.unchecked()

    def text(self) -> str:
        lines = []
        for section in SECTIONS:
            found = [f for f in self.findings if f.section == section]
            if not found:
                continue
            lines.append(_HEADINGS[section](self))
            for f in found:
                lines.append(f"  {f.status.upper() if f.status == MISSING else f.status:<9} {f.text}")
                if f.fix and f.status in (MISSING, WARNING, UNCHECKED):
                    lines.append(f"  {'':<9} fix: {f.fix}")
        verdicts = []
        if self.standalone:
            verdicts.append(f"standalone, {self.verdict('any host')} in any FMI 2.0 co-simulation host here")
        if "python" in self.hosts:
            verdicts.append(f"Python host {self.verdict('Python host')}")
        if "native" in self.hosts:
            verdicts.append(f"native host {self.verdict('native host')}")
        lines.append(f"{self.fmu.name}: " + ", ".join(verdicts))
        return "\n".join(lines)


_HEADINGS = {
    "FMU": lambda r: f"FMU {r.fmu}" + (f" ({r.model})" if r.model else ""),
    "Python host": lambda r: "Python host (fmpy, libcosimpy, a Python script: the host's interpreter runs "
                             "the FMU)",
    "native host": lambda r: "native host (ecos, C++ simulators: the FMU loads a libpython)",
    "any host": lambda r: "any FMI 2.0 co-simulation host (fmpy, libcosim, ecos, a C or C++ simulator)",
}


# ---- what the FMU says it needs ---------------------------------------------------------
class _Meta(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.meta: dict[str, str] = {}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "meta" and (a.get("name") or "").startswith("railcart:"):
            self.meta[a["name"][len("railcart:"):]] = a.get("content") or ""


def target_of(entries: dict[str, bytes], model: str) -> dict[str, str]:
    """What the FMU needs (``railcart.fmi.docs.TARGET_KEYS``): from its documentation's meta
    tags; an FMU built before them: the Python version and soname its wrapper was compiled with."""
    out: dict[str, str] = {}
    doc = entries.get("documentation/index.html")
    if doc:
        p = _Meta()
        p.feed(doc.decode("utf-8", errors="replace"))
        out.update(p.meta)
    wrapper = entries.get(f"binaries/linux64/{model}.so", b"")
    if "python" not in out and (m := re.search(rb"built for Python (\d+\.\d+) \(([^)]*)\)", wrapper)):
        out["python"], out["build-python"] = m.group(1).decode(), m.group(2).decode()
    if "libpython" not in out and (m := re.search(rb"using (libpython[\w.]+) from the library search path",
                                                  wrapper)):
        out["libpython"] = m.group(1).decode()
    if "resources/requirements.txt" in entries:  # what the FMU carries (deploy installs it)
        out["requirements"] = entries["resources/requirements.txt"].decode("utf-8", errors="replace").strip()
    return out


def fmu_target(fmu: str | Path) -> dict[str, str]:
    """target_of an FMU file ({} if it is no co-simulation FMU that can be read)."""
    try:
        entries = _read(Path(fmu))
    except (OSError, zipfile.BadZipFile):
        return {}
    m = re.search(rb'<CoSimulation[^>]*modelIdentifier="([^"]+)"', entries.get("modelDescription.xml", b""))
    return target_of(entries, m.group(1).decode()) if m else {}


@dataclass(frozen=True)
class Requirement:
    name: str  # the distribution, also the module (numpy, scipy)
    spec: str  # e.g. ">=1.24"
    note: str  # the comment: when it is needed
    required: bool  # numpy always; a line whose comment begins with "only" is optional


def requirements(text: str) -> list[Requirement]:
    out = []
    for line in text.splitlines():
        body, _, note = line.partition("#")
        m = re.match(r"\s*([A-Za-z0-9_.\-]+)\s*(.*)", body)
        if not m or not m.group(1):
            continue
        name = m.group(1)
        note = note.strip()
        out.append(Requirement(name, m.group(2).strip(), note,
                               name in NEEDED or not note.lower().startswith("only")))
    for name in NEEDED:
        if name not in [r.name for r in out]:
            out.insert(0, Requirement(name, "", "", True))
    return out


def _version_tuple(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in re.findall(r"\d+", text)[:3])


def meets(version: str, spec: str) -> bool | None:
    """version against a simple spec (>=, >, ==, <=, <; comma separated); None if unreadable."""
    if not spec:
        return True
    v = _version_tuple(version)
    if not v:
        return None
    for part in spec.split(","):
        m = re.match(r"\s*(>=|<=|==|>|<)\s*([\d.]+)", part)
        if not m:
            return None
        op, ref = m.group(1), _version_tuple(m.group(2))
        n = max(len(v), len(ref))
        a, b = v + (0,) * (n - len(v)), ref + (0,) * (n - len(ref))
        if not {">=": a >= b, "<=": a <= b, "==": a == b, ">": a > b, "<": a < b}[op]:
            return False
    return True


# ---- child processes ----------------------------------------------------------------------
def probe(python: str, *args: str, isolated_site: bool = False, env: dict | None = None) -> dict:
    """Run check_probe.py with python; its JSON, or {"error": why} if it did not run."""
    cmd = [python, *(["-S"] if isolated_site else []), str(PROBE), *args]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=PROBE_TIMEOUT, env=env)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {"error": f"{python} did not run: {exc}"}
    try:
        return json.loads(res.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        tail = (res.stderr or res.stdout).strip().splitlines()[-3:]
        return {"error": f"{python} exited with {res.returncode}: {' | '.join(tail) or 'no output'}"}


def find_soname(soname: str) -> tuple[str | None, str]:
    """(path, where) of soname as the dynamic loader looks it up: LD_LIBRARY_PATH, its cache
    (ldconfig -p), the default folders; (None, where it looked) if absent. A host binary's own
    RUNPATH is not known here."""
    for folder in os.environ.get("LD_LIBRARY_PATH", "").split(":"):
        if folder and os.path.isfile(os.path.join(folder, soname)):
            return os.path.join(folder, soname), "LD_LIBRARY_PATH"
    ldconfig = shutil.which("ldconfig") or next((p for p in ("/sbin/ldconfig", "/usr/sbin/ldconfig")
                                                 if os.path.isfile(p)), None)
    if ldconfig:
        try:
            out = subprocess.run([ldconfig, "-p"], capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.TimeoutExpired):
            out = ""
        for line in out.splitlines():
            name, _, rest = line.strip().partition(" ")
            if name == soname and "=>" in rest and ("x86-64" in rest or "64" in rest):
                path = rest.split("=>", 1)[1].strip()
                if os.path.isfile(path):
                    return path, "the loader's cache (ldconfig -p)"
    for folder in ("/lib64", "/usr/lib64", "/lib", "/usr/lib"):
        if os.path.isfile(os.path.join(folder, soname)):
            return os.path.join(folder, soname), "a default folder"
    return None, "LD_LIBRARY_PATH, the loader's cache (ldconfig -p), /lib64, /usr/lib64, /lib, /usr/lib"


# ---- the checks --------------------------------------------------------------------------
def _read(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {i.filename: z.read(i.filename) for i in z.infolist() if not i.is_dir()}


def _fmu_section(r: Report, entries: dict[str, bytes]) -> str | None:
    """The FMU section; returns the platform folder of this machine, if the FMU has it."""
    from fmpy import platform as this_platform
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(r.fmu))
    if problems:
        for p in problems:
            r.add("FMU", MISSING, f"fmpy validate: {p}", "rebuild the FMU (railcart build)")
    else:
        r.add("FMU", OK, "fmpy validate: no problems")
    platforms = sorted({n.split("/")[1] for n in entries if n.startswith("binaries/") and n.count("/") == 2})
    where = f"{this_platform} ({os.uname().sysname} {os.uname().machine})"
    if f"binaries/{this_platform}/{r.model}.so" in entries:
        r.add("FMU", OK, f"platform: this machine is {where}; the FMU has "
              f"binaries/{this_platform}/{r.model}.so")
        found = this_platform
    else:
        r.add("FMU", MISSING, f"platform: this machine is {where}; the FMU has binaries for "
              f"{', '.join(platforms) or 'no platform'} only", "run the FMU on Linux x86-64")
        found = None
    t = r.target
    if "python" in t:
        built = f"built with {t.get('build-python', '?')}"
        built += f" on {t['build-libc']}" if "build-libc" in t else ""
        where = f"{t.get('platform', 'linux64')}; in native hosts it loads the libpython of the runtime " \
                f"file python-{t['python']}.conf, else {t.get('libpython', '?')}"
        if "python-min" in t:
            r.add("FMU", INFO, f"runs on CPython {t['python-min']} or newer, tested with {_tested(t)} "
                  f"({built}), {where}")
        else:  # built before railcart said more: only the build's minor is known to work
            r.add("FMU", INFO, f"needs CPython {t['python']} ({built}), {where}")
    else:
        r.add("FMU", UNCHECKED, "the FMU does not say which Python it needs (not built by railcart?): "
              "the Python version cannot be checked")
    reqs = ", ".join(f"{q.name}{q.spec}" + ("" if q.required else f" ({q.note})")
                     for q in requirements(t.get("requirements", "")))
    r.add("FMU", INFO, f"packages (resources/requirements.txt): {reqs}")
    return found


def is_standalone(entries: dict[str, bytes], model: str) -> bool:
    """A standalone FMU (railcart.fmi.standalone): binaries and no pythonfmu library, no resources."""
    names = list(entries)
    return (any(n.startswith("binaries/") for n in names)
            and not any(n.startswith("resources/") for n in names)
            and not any(n.endswith(f"/{model}_pythonfmu.so") for n in names))


#: the binaries folder of this machine in a standalone FMU (FMI 2.0.4: platform tuples beyond x86)
_MACHINE_FOLDER = {("Linux", "x86_64"): "linux64", ("Linux", "aarch64"): "aarch64-linux",
                   ("Windows", "AMD64"): "win64"}


def _standalone(r: Report, entries: dict[str, bytes]) -> Report:
    """A standalone FMU needs no Python: validation, its platforms, a two-step trial run here."""
    from fmpy.validation import validate_fmu

    r.standalone = True
    r.hosts = ("any",)
    problems = validate_fmu(str(r.fmu))
    for p in problems:
        r.add("FMU", MISSING, f"fmpy validate: {p}", "rebuild the FMU (railcart build)")
    if not problems:
        r.add("FMU", OK, "fmpy validate: no problems")
    platforms = sorted({n.split("/")[1] for n in entries if n.startswith("binaries/") and n.count("/") == 2})
    r.add("FMU", INFO, "standalone FMU: the model in C; it needs no Python, no numpy, no file outside the "
          f"FMU, only the C runtime and libm of its platform; binaries for {', '.join(platforms)}")
    here = _MACHINE_FOLDER.get((os.uname().sysname, os.uname().machine))
    if here is None or here not in platforms:
        machine = f"{os.uname().sysname} {os.uname().machine}"
        r.add("any host", MISSING, f"this machine ({machine}) has no binaries folder among "
              f"{', '.join(platforms)}", "run the FMU on one of these platforms")
        return r
    r.add("any host", OK, f"binaries/{here}/{r.model}{'.dll' if here == 'win64' else '.so'} is this "
          "machine's")
    code = ("import sys\nfrom fmpy import simulate_fmu\n"
            "simulate_fmu(sys.argv[1], stop_time=0.02, output_interval=0.01)\nprint('TRIAL_OK')\n")
    res = subprocess.run([sys.executable, "-c", code, str(r.fmu)], capture_output=True, text=True,
                         timeout=PROBE_TIMEOUT, env={k: v for k, v in os.environ.items()
                                                     if not k.startswith(("PYTHON", "LD_"))})
    if res.returncode == 0 and "TRIAL_OK" in res.stdout:
        r.add("any host", OK, "a two-step trial run (fmpy) on this machine")
    else:
        tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or [f"exit code {res.returncode}"]
        r.add("any host", MISSING, f"a two-step trial run failed: {tail[0][:300]}",
              "see the FMU's documentation/index.html")
    if here == "aarch64-linux":
        r.add("any host", WARNING, "fmpy 0.3.32 loads binaries/linux64 on ARM64 (not the FMI 2.0.4 folder "
              "binaries/aarch64-linux): copy the .so there in a copy of the FMU (docs/platforms.md)")
    return r


def python_fits(target: dict[str, str], implementation: str, minor: str) -> tuple[str, str]:
    """(status, why) of an interpreter for an FMU: what the FMU says of itself (its python-min and
    python-tested tags; an FMU without them: its build minor only)."""
    if implementation != "CPython":
        return MISSING, f"the FMU needs CPython, not {implementation}"
    v = _version_tuple(minor)[:2]
    if "python-min" in target:
        low = _version_tuple(target["python-min"])[:2]
        tested = [_version_tuple(x)[:2] for x in target.get("python-tested", "").split()]
        if v < low:
            return MISSING, f"too old: the FMU needs CPython {target['python-min']} or newer"
        if v in tested:
            return OK, f"CPython {minor}, one the FMU was tested with ({_tested(target)})"
        return WARNING, (f"CPython {minor} is newer than the minors the FMU was tested with "
                         f"({_tested(target)}): it runs with a warning")
    want = target.get("python")
    if minor == want:
        return OK, f"CPython {want} as the FMU needs"
    return MISSING, f"the FMU needs CPython {want}"


def _tested(target: dict[str, str]) -> str:
    return ", ".join(target.get("python-tested", "").split())


def _supported(target: dict[str, str]) -> str:
    """The CPythons the FMU says it runs on, in words."""
    if "python-min" in target:
        return f"CPython {target['python-min']} or newer (tested: {_tested(target)})"
    return f"CPython {target.get('python', '?')}"


def _registered(r: Report, entries: dict[str, list[str]], register: str) -> None:
    """The interpreter the runtime file names: still there, trusted? (The wrapper loads the libpython
    and the home it names, the loader its site folders; the interpreter is what was registered.)"""
    S = "native host"
    python = (entries.get("python") or [""])[0]
    version = (entries.get("version") or [""])[0]
    what = f"it names the interpreter {python}" + (f" (CPython {version})" if version else "")
    if not python:
        r.add(S, INFO, "it names no interpreter (written by hand?)")
    elif not os.path.lexists(python):
        r.add(S, WARNING, f"{what}, which does not exist any more: its environment was moved or deleted, "
              "the libpython and folders it named may be gone too", register)
    elif not os.path.exists(python):
        r.add(S, WARNING, f"{what}, a broken link: its base installation was moved or deleted", register)
    elif (why := loader.trust_problem(python)):
        r.add(S, WARNING, f"{what}: not trusted ({why})", register)
    else:
        r.add(S, OK, f"{what}: exists, trusted")


def _packages(r: Report, section: str, got: dict, where: str, fix_env: str) -> None:
    for q in requirements(r.target.get("requirements", "")):
        m = got.get(q.name, {})
        if m.get("ok"):
            fits = meets(m.get("version", ""), q.spec)
            status = OK if fits is not False else (MISSING if q.required else WARNING)
            text = f"{q.name} {m.get('version', '')} importable {where}"
            if fits is False:
                text = f"{q.name} {m.get('version', '')} {where} does not meet {q.name}{q.spec}"
            r.add(section, status, text, f"{fix_env} -m pip install '{q.name}{q.spec}'")
        else:
            status = MISSING if q.required else WARNING
            why = m.get("error", "not checked")
            note = "" if q.required else f"; needed {q.note}"
            r.add(section, status, f"{q.name} missing {where} ({why}){note}",
                  f"{fix_env} -m pip install '{q.name}{q.spec}' (or every requirement: {fix_env} -m pip "
                  f"install pythonfmu && {fix_env} -m pythonfmu deploy -f {r.fmu.name})")


def _python_section(r: Report, python: str, folder: Path, platform_dir: str | None) -> None:
    S = "Python host"
    want = r.target.get("python")
    bin_dir = folder / "binaries" / (platform_dir or "(none)")
    binaries = [str(bin_dir / f) for f in (f"{r.model}.so", f"{r.model}_pythonfmu.so")
                if (bin_dir / f).is_file()]
    mods = [q.name for q in requirements(r.target.get("requirements", ""))]
    got = probe(python, *[a for m in mods for a in ("--module", m)], "--resources", str(folder / "resources"),
                *[a for b in binaries for a in ("--binary", b)])
    if "error" in got:
        r.add(S, MISSING, f"interpreter {python}: {got['error']}", "give a working Python with --python")
        return
    it = got["interpreter"]
    exe = f"{it['implementation']} {it['version']} ({it['executable']})"
    if want is None:
        r.add(S, INFO, f"interpreter {exe}")
    else:
        status, why = python_fits(r.target, it["implementation"], it["minor"])
        r.add(S, status, f"interpreter {exe}: {why}",
              f"run the FMU in a host of {_supported(r.target)} (e.g. python{want} -m venv <env>; "
              "<env>/bin/pip install fmpy)")
    _packages(r, S, got["modules"], "in this interpreter", python)
    for lib in got.get("libraries", []):
        name = os.path.relpath(lib["file"], folder)
        if lib.get("ok"):
            how = f"; layout checked by {lib['owner']}" if lib.get("layout_checked") else \
                "; its layout not checked: the FMU's code needs numpy"
            r.add(S, OK, f"compiled library {name} loads from the FMU's folder{how}")
        elif lib.get("absent"):
            r.add(S, WARNING, f"compiled library {name}: {lib['error']}", "install gcc, or rebuild the FMU "
                  "with gcc (railcart build)")
        else:
            r.add(S, WARNING, f"compiled library {name} does not load: {lib['error']}; the FMU compiles it "
                  "on first use (with gcc) or falls back to Python",
                  "rebuild the FMU on a machine like this one (railcart build)")
    if any(not lib.get("ok") for lib in got.get("libraries", [])):
        # without its compiled code the FMU needs what its requirements name for that case (scipy)
        for q in requirements(r.target.get("requirements", "")):
            if not q.required and "compiler" in q.note and not got["modules"].get(q.name, {}).get("ok"):
                r.add(S, MISSING, f"{q.name} is needed: a compiled library of the FMU does not load and "
                      f"{q.name} is missing (needed {q.note})", f"{python} -m pip install '{q.name}{q.spec}'")
    for b in got.get("binaries", []):
        name = os.path.relpath(b["file"], folder)
        if b["ok"]:
            r.add(S, OK, f"{name} loads")
        else:
            r.add(S, MISSING, f"{name} does not load: {b['error']}",
                  "install what it links against (ldd shows it), e.g. libstdc++6")
    if r.missing(S) or r.missing("FMU"):
        return
    run = probe(python, "--run", str(r.fmu))
    res = run.get("run", {"ok": False, "error": run.get("error", "?")})
    if res["ok"]:
        r.add(S, OK, f"a two-step run with fmpy in this interpreter: {res['rows']} rows")
    elif res["ok"] is None:
        r.add(S, INFO, f"no trial run: {res['error']}")
    else:
        r.add(S, MISSING, f"a two-step run with fmpy failed: {res['error']}")


def _native_section(r: Report, folder: Path, platform_dir: str | None) -> None:
    S = "native host"
    want = r.target.get("python")
    if want is None:
        r.add(S, UNCHECKED, "not checked: the FMU does not say which Python it needs")
        return
    if platform_dir and not (folder / "binaries" / platform_dir / f"{r.model}_pythonfmu.so").is_file():
        r.add(S, MISSING, "the FMU has pythonfmu's plain binary, not railcart's wrapper (it was built "
              "without gcc): native hosts cannot run it",
              "rebuild the FMU with gcc installed (railcart build)")
        return
    register = f"railcart register-python --python <env>/bin/python, or <env>/bin/python <FMU folder>/" \
               f"resources/register_python.py (<env>: an environment of {_supported(r.target)} with a " \
               "shared libpython and the FMU's requirements)"
    major, minor = (int(x) for x in want.split(".")[:2])
    path = loader.runtime_file((major, minor))
    entries: dict[str, list[str]] = {}
    lib_ok = False
    if not os.path.isfile(path):
        r.add(S, WARNING, f"no runtime file {path}: the FMU takes {r.target.get('libpython', 'libpython')} "
              "from the library search path, with that interpreter's own packages", register)
    elif (why := loader.trust_problem(path)):
        r.add(S, MISSING, f"runtime file {path} is ignored: {why}", f"chmod go-w on it and its folders, or "
              f"write it anew: {register}")
    else:
        entries = loader.read_runtime_file(path)
        if not entries:
            r.add(S, MISSING, f"runtime file {path} is ignored: it does not start with "
                  f"'{loader.RUNTIME_FILE_FORMAT}'", register)
        else:
            r.add(S, OK, f"runtime file {path} (trusted)")
            _registered(r, entries, register)
    lib = (entries.get("libpython") or [None])[0]
    soname = r.target.get("libpython", "libpython")
    home = ""  # the home the wrapper gives the interpreter (PYTHONHOME wins: the wrapper leaves it)
    if entries and lib is None:
        r.add(S, WARNING, f"the runtime file names no libpython (its Python has no shared libpython): the "
              f"FMU takes {soname} from the library search path",
              f"register a Python built with --enable-shared (e.g. Debian's python{want} with "
              f"libpython{want})")
    elif lib is not None:
        why = loader.trust_problem(lib) if os.path.exists(lib) else f"{lib} does not exist"
        if not why:
            got = probe(sys.executable, "--binary", lib)
            b = (got.get("binaries") or [{"ok": False, "error": got.get("error", "?")}])[0]
            why = None if b["ok"] else f"it does not load: {b['error']}"
        if why:
            r.add(S, WARNING, f"the runtime file's libpython is not used: {why}; the FMU tries {soname} from "
                  "the library search path", register)
        else:
            lib_ok = True
            r.add(S, OK, f"its libpython {lib}: trusted, loads")
            entry = (entries.get("home") or [""])[0]
            why = (loader.trust_problem(entry) if os.path.isdir(entry) else f"{entry} does not exist") \
                if entry else None
            if why:
                r.add(S, WARNING, f"its home is not used: {why}", register)
            elif entry:
                home = entry
                r.add(S, OK, f"its home {home} (the standard library): trusted")
    if os.environ.get("PYTHONHOME"):
        home = os.environ["PYTHONHOME"]
        r.add(S, INFO, f"PYTHONHOME={home} is set: the interpreter's home in native hosts")
    # the Python the FMU runs in: the runtime file's (its version line), else the soname's (the build's)
    registered = (entries.get("version") or [want])[0]
    run_minor = registered if lib_ok else want
    if lib_ok and registered != want:
        status, why = python_fits(r.target, "CPython", registered)
        r.add(S, status, f"the registered Python: {why}", register)
        if status == MISSING:
            return
    sites = []
    if entries.get("site") and registered != run_minor:
        r.add(S, WARNING, f"site folders not used: they are Python {registered}'s and the FMU runs in "
              f"{soname}", register)
    for folder_ in entries.get("site", []) if registered == run_minor else []:
        why = loader.trust_problem(folder_) if os.path.isdir(folder_) else f"{folder_} does not exist"
        if why:
            r.add(S, WARNING, f"site folder not used: {why}", register)
        else:
            r.add(S, OK, f"site folder {folder_}: trusted")
            sites.append(folder_)
    so_ok = False
    found, where = find_soname(soname)
    if found:
        got = probe(sys.executable, "--binary", found)
        b = (got.get("binaries") or [{"ok": False, "error": got.get("error", "?")}])[0]
        so_ok = b["ok"]
        r.add(S, OK if so_ok else (INFO if lib_ok else MISSING),
              f"{soname} on the library search path: {found}, from {where}"
              + ("" if so_ok else f"; does not load: {b['error']}")
              + ("; used only when the runtime file names no usable libpython" if lib_ok else ""),
              f"install libpython{want} (Debian: apt-get install libpython{want}), or {register}")
    else:
        r.add(S, INFO if lib_ok else MISSING, f"{soname} not on the library search path (looked in {where})"
              + ("; not needed: the runtime file names a libpython" if lib_ok else ""),
              f"install libpython{want} (Debian: apt-get install libpython{want}), set LD_LIBRARY_PATH, "
              f"or {register}")
    if not (lib_ok or so_ok):
        return
    # The packages as the embedded interpreter sees them. It takes its executable from python3 on
    # PATH: a venv there (pyvenv.cfg beside it or one folder up) gives its site-packages; the home
    # (else that python3's prefix) gives the standard library and its site-packages; then the
    # runtime file's trusted site folders are appended (railcart.runtime.loader.ensure_packages).
    python3 = shutil.which("python3")
    venv = _venv_site(python3, run_minor) if python3 else None
    named = (entries.get("python") or [""])[0]  # the registered interpreter, if still there and trusted
    named = "" if not named or not os.path.isfile(named) or loader.trust_problem(named) else named
    if home:
        candidates = (named, sys.executable, os.path.join(home, "bin", f"python{run_minor}"),
                      shutil.which(f"python{run_minor}"))
        interp = next((p for p in candidates if p and os.path.isfile(p) and _minor(p) == run_minor), None)
        extra = [venv] if venv else []
        how = ", ".join([f"{home}'s site-packages", *(f"{venv} (python3 on PATH is in that venv)"
                                                       for _ in extra), f"{len(sites)} site folder(s) of the "
                         "runtime file"])
    else:
        interp = python3 if python3 and _minor(python3) == run_minor else None
        extra = []
        how = f"{interp}'s packages (python3 on PATH gives the prefix) and {len(sites)} site folder(s) of " \
              "the runtime file"
    if not interp:
        r.add(S, UNCHECKED, f"packages not checked: no CPython {run_minor} to ask (python3 on PATH: "
              f"{python3})", register)
        return
    args = [a for q in requirements(r.target.get("requirements", "")) for a in ("--module", q.name)]
    args += [a for s in [*extra, *sites] for a in ("--site", s)]
    got = probe(interp, *args, *(["--home", home] if home else []), isolated_site=bool(home))
    if "error" in got:
        r.add(S, UNCHECKED, f"packages not checked: {got['error']}", register)
        return
    _packages(r, S, got["modules"], f"for native hosts ({how})", named or interp)


def _venv_site(python: str, minor: str) -> str | None:
    """site-packages of the venv python lies in (pyvenv.cfg beside it or one folder up), or None."""
    exe = Path(python).absolute()  # not resolved: a venv's python is a symlink to the base's
    for root in (exe.parent, exe.parent.parent):
        if (root / "pyvenv.cfg").is_file():
            site = root / "lib" / f"python{minor}" / "site-packages"
            return str(site) if site.is_dir() else None
    return None


def _minor(python: str) -> str | None:
    try:
        out = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_python_version())"],
                             capture_output=True, text=True, timeout=60).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out or None


def check(fmu: str | Path, python: str | None = None,
          hosts: tuple[str, ...] = ("python", "native")) -> Report:
    """What fmu needs and what this machine has (module docstring). python: the interpreter of
    the Python host to check (default: the one running this); hosts: "python", "native"."""
    fmu = Path(fmu)
    r = Report(fmu, hosts=tuple(hosts))
    try:
        entries = _read(fmu)
    except (OSError, zipfile.BadZipFile) as exc:
        r.add("FMU", MISSING, f"{fmu} cannot be read as an FMU: {exc}")
        return r
    if "modelDescription.xml" not in entries:
        r.add("FMU", MISSING, f"{fmu} has no modelDescription.xml: not an FMU")
        return r
    m = re.search(rb'<CoSimulation[^>]*modelIdentifier="([^"]+)"', entries["modelDescription.xml"])
    if not m:
        r.add("FMU", MISSING, "the model description has no CoSimulation modelIdentifier: not a "
              "co-simulation FMU")
        return r
    r.model = m.group(1).decode()
    if is_standalone(entries, r.model):
        return _standalone(r, entries)
    r.target = target_of(entries, r.model)
    platform_dir = _fmu_section(r, entries)
    with tempfile.TemporaryDirectory(prefix="railcart_check_") as tmp:  # 0o700: ours alone
        folder = Path(tmp) / r.model
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        if "python" in hosts:
            _python_section(r, python or sys.executable, folder, platform_dir)
        if "native" in hosts:
            _native_section(r, folder, platform_dir)
    return r
