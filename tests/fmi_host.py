"""The portable FMI 2.0 co-simulation host (tests/native/fmi_host.c) from the tests, on every platform.

    hosts = Hosts.for_session(tmp_path_factory)       # or the conftest fixture ``fmi_hosts``
    s = Script(read_model_description(fmu))            # the model description maps names to VRs
    s.instantiate(); s.setup(start=0.0); s.enter_init(); s.exit_init()
    s.set({"u": 2.0}); s.steps(10, 0.1, ["x", "n"]); s.terminate(); s.free()
    res = hosts.run_fmu("win64", fmu, s, tmp_path)      # linux64 | win64 (wine) | aarch64-linux (qemu)
    res.check()                                        # every call OK, no crash, the script ran to its end
    x = res.call(line).rows[-1].values[0]

``Hosts`` compiles the host for a platform once per test session (a cache folder shared by the
pytest-xdist workers, keyed by the source), makes one wine prefix per session and runs the host in
a clean environment: ``PATH=/usr/bin:/bin`` (+ HOME/WINEPREFIX/WINEDEBUG for wine) and what the
caller adds (e.g. conftest.CLEAN_ENV's XDG_CONFIG_HOME, the runtime file a pythonfmu FMU needs in a
native host). A missing toolchain skips the test, except in CI (the environment variable CI set),
where it fails with the apt-get command that installs it. The command language and the output
lines are described in docs/hosts.md ("The portable FMI host").
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import platform as _platform
import re
import shutil
import subprocess
import time
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import pytest

HERE = Path(__file__).resolve().parent
HOST_SOURCE = HERE / "native" / "fmi_host.c"
PLATFORMS = ("linux64", "win64", "aarch64-linux")
EXTENSION = {"linux64": ".so", "win64": ".dll", "aarch64-linux": ".so"}
#: the status codes of STATUS lines: 0..5 are fmi2Status, the negative ones the host's own
OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
MISSING, NOINSTANCE, USAGE, HOSTFAIL, NULL = -1, -2, -3, -4, -5
WINE_ENV = {"WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono/Gecko prompts
QEMU_SYSROOT = Path("/usr/aarch64-linux-gnu")
CRASH_EXIT = 70  # the host's exit code after a CRASH line


@dataclass(frozen=True)
class Toolchain:
    platform: str
    cc: str
    host_flags: tuple[str, ...]  # after the source when linking the host
    shared_flags: tuple[str, ...]  # for a shared library (an FMU binary)
    runner: tuple[str, ...]  # the command that runs the host ('' for native)
    apt: str  # Debian packages that bring the compiler and the runner

    def missing(self) -> list[str]:
        need = [self.cc, *self.runner[:1]]
        gone = [tool for tool in need if shutil.which(tool) is None]
        if self.platform == "aarch64-linux" and self.runner and not (QEMU_SYSROOT / "lib").is_dir():
            gone.append(str(QEMU_SYSROOT))
        return gone


def _toolchains() -> dict[str, Toolchain]:
    on_arm = _platform.machine().lower() in ("aarch64", "arm64")
    qemu = ("qemu-aarch64-static", "-L", str(QEMU_SYSROOT))
    arm_apt = "gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user-static"
    return {
        "linux64": Toolchain("linux64", "x86_64-linux-gnu-gcc" if on_arm else "gcc", ("-ldl", "-lm"),
                             ("-shared", "-fPIC"), ("qemu-x86_64-static",) if on_arm else (),
                             "gcc-x86-64-linux-gnu qemu-user-static" if on_arm else "gcc"),
        "win64": Toolchain("win64", "x86_64-w64-mingw32-gcc", ("-lpsapi", "-static"),
                           ("-shared", "-static-libgcc"), ("wine",), "gcc-mingw-w64-x86-64 wine64"),
        "aarch64-linux": Toolchain("aarch64-linux", "gcc" if on_arm else "aarch64-linux-gnu-gcc",
                                   ("-ldl", "-lm"), ("-shared", "-fPIC"), () if on_arm else qemu,
                                   "gcc" if on_arm else arm_apt),
    }


TOOLCHAINS = _toolchains()
#: flags for the host and the test FMUs: the same bits on every platform (no fused multiply-add)
COMMON_FLAGS = ("-O2", "-Wall", "-Wextra", "-ffp-contract=off")


def require(platform: str) -> Toolchain:
    """The platform's toolchain; a skip when a tool is missing, a failure in CI (CI set)."""
    if platform not in TOOLCHAINS:
        raise ValueError(f"unknown platform {platform!r} (one of {', '.join(PLATFORMS)})")
    tc = TOOLCHAINS[platform]
    gone = tc.missing()
    if gone:
        msg = f"{platform}: {', '.join(gone)} not found: apt-get install -y {tc.apt}"
        if os.environ.get("CI"):
            pytest.fail(msg + " (CI must install every toolchain)")
        pytest.skip(msg)
    return tc


def fmi_headers() -> Path:
    from railcart.fmi.shim import fmi_headers as headers  # fmpy's FMI 2.0 headers

    return headers()


def win_path(path: Path) -> str:
    """A Unix path as wine's programs see it (drive Z: is /)."""
    return "Z:" + str(Path(path).resolve()).replace("/", "\\")


def resource_uri(platform: str, resources: Path) -> str:
    """fmuResourceLocation for the host on that platform: file:///p (percent-encoded)."""
    resources = Path(resources).resolve()
    if platform == "win64":
        return "file:///Z:" + quote(str(resources))
    return resources.as_uri()


# ---- scripts ---------------------------------------------------------------------------------------
_WORD = re.compile(r"[A-Za-z0-9_:+.\-]+")


def _arg(value) -> str:
    """A script token: None is null, a str a bare word or a "JSON string" (the host reads both)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest round trip; 'nan', 'inf', '-inf' too
    text = str(value)
    if _WORD.fullmatch(text) and text != "null":
        return text  # a bare word
    return json.dumps(text, ensure_ascii=False)  # a quoted token (str, Path)


_TYPE_PREFIX = {"Real": "", "Integer": "i:", "Enumeration": "i:", "Boolean": "b:", "String": "s:"}


class Script:
    """A host script, line by line. ``add`` returns the line number the result is found under.

    With a model description (fmpy's), variables are given by name: ``set``, ``get``, ``steps``,
    ``inputs`` pick the typed command or the typed spec (``i:VR``, ``b:VR``, ``s:VR``).
    """

    def __init__(self, model_description=None):
        self.lines: list[str] = []
        self.md = model_description
        self._vars = {v.name: v for v in model_description.modelVariables} if model_description else {}

    def add(self, command: str, *args) -> int:
        flat = []
        for a in args:
            flat.extend(a if isinstance(a, list | tuple) else [a])
        self.lines.append(" ".join([command, *map(_arg, flat)]))
        return len(self.lines)

    def comment(self, text: str) -> None:
        self.lines.append("# " + text.replace("\n", " "))

    @property
    def text(self) -> str:
        return "\n".join(self.lines) + "\n"

    # names -> value references
    def vr(self, name) -> int:
        return name if isinstance(name, int) else self._vars[name].valueReference

    def spec(self, name) -> str:
        if isinstance(name, int) or ":" in str(name) and str(name).split(":", 1)[1].isdigit():
            return str(name)
        v = self._vars[name]
        return f"{_TYPE_PREFIX[v.type]}{v.valueReference}"

    def type_of(self, name) -> str:
        return "Real" if isinstance(name, int) else self._vars[name].type

    # commands
    def instantiate(self, name: str = "fmi_host", logging: bool = False, visible: bool = False) -> int:
        return self.add("instantiate", name, logging, visible)

    def setup(self, tolerance: float | None = None, start: float = 0.0, stop: float | None = None) -> int:
        return self.add("setup", "-" if tolerance is None else float(tolerance), float(start),
                        "-" if stop is None else float(stop))

    def enter_init(self) -> int:
        return self.add("enter_init")

    def exit_init(self) -> int:
        return self.add("exit_init")

    def step(self, t: float | None, h: float) -> int:
        return self.add("step", "-" if t is None else float(t), float(h))

    def steps(self, n: int, h: float, outputs=()) -> int:
        return self.add("steps", int(n), float(h), *[self.spec(o) for o in outputs])

    def inputs(self, csv: Path | None = None, columns=()) -> int:
        """The input table (first column time, then one column per variable, in order); the
        host applies it before every step as fmpy.simulate_fmu does."""
        if csv is None:
            return self.add("inputs")
        return self.add("inputs", str(Path(csv).resolve()), *[self.spec(c) for c in columns])

    def set(self, values: dict) -> list[int]:
        """One set_<type> line per type of the variables given by name (or Real VR)."""
        by_type: dict[str, list] = {}
        for name, value in values.items():
            by_type.setdefault(self.type_of(name), []).extend([self.vr(name), value])
        lines = []
        for typ, args in by_type.items():
            cmd = {"Real": "set_real", "Integer": "set_integer", "Enumeration": "set_integer",
                   "Boolean": "set_boolean", "String": "set_string"}[typ]
            if typ == "Real":
                args = [float(a) if i % 2 else a for i, a in enumerate(args)]
            lines.append(self.add(cmd, *args))
        return lines

    def get(self, names) -> list[int]:
        by_type: dict[str, list] = {}
        for name in names:
            by_type.setdefault(self.type_of(name), []).append(self.vr(name))
        cmd = {"Real": "get_real", "Integer": "get_integer", "Enumeration": "get_integer",
               "Boolean": "get_boolean", "String": "get_string"}
        return [self.add(cmd[typ], *vrs) for typ, vrs in by_type.items()]

    def initialize(self, tolerance: float | None = None, start: float = 0.0, stop: float | None = None,
                   start_values: dict | None = None, inputs: Path | None = None, columns=()) -> int:
        """Setup and initialization as fmpy.simulate_fmu does them (start values and the input
        table's values at the start time set in initialization mode); the line of exit_init.
        Then ``steps(n, h, outputs)`` with stop = start + n h gives simulate_fmu's rows."""
        self.setup(tolerance, start, stop)
        self.enter_init()
        if start_values:
            self.set(start_values)
        if inputs is not None:
            self.inputs(inputs, columns)
            self.add("apply_inputs")
        return self.exit_init()

    def outputs(self) -> list[str]:
        """The names of the model description's outputs, in its order."""
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def terminate(self) -> int:
        return self.add("terminate")

    def free(self) -> int:
        return self.add("free")


# ---- results ---------------------------------------------------------------------------------------
_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|\S+')


def _tokens(text: str) -> list:
    """Bare words as str, JSON strings decoded (as str), null as None."""
    out = []
    for t in _TOKEN.findall(text):
        out.append(json.loads(t) if t.startswith('"') else None if t == "null" else t)
    return out


@dataclass
class Log:
    status: int
    category: str | None
    instance: str | None
    message: str | None


@dataclass
class Row:
    """One step of ``steps``: the step's number k (from 1), the time it reached, the doStep status,
    the worst status of the gets, and the values in the order asked."""
    k: int
    t: float
    status: int
    get_status: int
    values: list


@dataclass
class Call:
    line: int
    text: str
    command: str
    code: int | None = None  # None: no STATUS line (the host crashed in this call)
    word: str | None = None
    detail: str | None = None
    logs: list[Log] = field(default_factory=list)
    values: dict[int, object] = field(default_factory=dict)  # REAL/INTEGER/BOOLEAN/STRING lines by VR
    rows: list[Row] = field(default_factory=list)
    info: dict[str, object] = field(default_factory=dict)
    serialized: tuple[int, int, str] | None = None  # slot, size, FNV-1a 64 hash (hex)
    other: list[str] = field(default_factory=list)  # lines the host did not write (the FMU's own prints)

    def column(self, j: int) -> list:
        return [r.values[j] for r in self.rows]


def _convert(spec: str, token):
    if spec.startswith(("i:", "b:")):
        return int(token)
    if spec.startswith("s:"):
        return token
    return float(token)


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str
    command: list[str]
    platform: str | None = None
    args: list | None = None
    loaded: bool = False
    load_text: str | None = None
    missing: list[str] = field(default_factory=list)
    version: tuple | None = None
    calls: list[Call] = field(default_factory=list)
    logs: list[Log] = field(default_factory=list)
    python: tuple[bool, str | None] | None = None  # the last PYTHON line (the one at the end)
    memory: tuple[int, int, int] | None = None  # peak resident kB, allocateMemory calls, freeMemory calls
    elapsed: float | None = None  # s, from the END line: the host's own run time
    crash: dict | None = None
    other: list[str] = field(default_factory=list)

    @property
    def ended(self) -> bool:
        return self.elapsed is not None

    def call(self, key) -> Call:
        """The call on script line key (int), or the first call of command key (str)."""
        for c in self.calls:
            if (c.line == key) if isinstance(key, int) else (c.command == key):
                return c
        raise KeyError(f"no call {key!r} in the host's output:\n{self.transcript()}")

    def calls_of(self, command: str) -> list[Call]:
        return [c for c in self.calls if c.command == command]

    def transcript(self, limit: int = 12000) -> str:
        text = f"$ {' '.join(self.command)}\n(exit {self.returncode})\n{self.stdout}"
        if self.stderr.strip():
            text += "\n--- stderr ---\n" + self.stderr
        return text if len(text) <= limit else text[:limit // 2] + "\n[...]\n" + text[-limit // 2:]

    def check(self, worst: int = OK) -> Result:
        """Assert: loaded, no crash, the END line, every call's code in 0..worst."""
        bad = [c for c in self.calls if c.code is None or c.code < 0 or c.code > worst]
        assert self.loaded and self.ended and self.crash is None and not bad, (
            f"host run failed ({[(c.line, c.command, c.word, c.detail) for c in bad]}):\n{self.transcript()}")
        return self


def parse(stdout: str, stderr: str = "", returncode: int = 0, command=()) -> Result:
    res = Result(returncode, stdout, stderr, list(command))
    call: Call | None = None
    for line in stdout.splitlines():
        key, _, rest = line.partition(" ")
        try:
            if key == "HOST":
                _, res.platform, _ = rest.split()
            elif key == "ARGS":
                res.args = _tokens(rest)
            elif key == "LOAD":
                ok, text = _tokens(rest)
                res.loaded, res.load_text = ok == "ok", text
            elif key == "MISSING":
                res.missing.append(rest.strip())
            elif key == "VERSION":
                res.version = tuple(_tokens(rest))
            elif key == "CMD":
                n, text = _tokens(rest)
                call = Call(int(n), text, (text.split() or [""])[0])
                res.calls.append(call)
            elif key == "LOG":
                st, cat, inst, msg = _tokens(rest)
                rec = Log(int(st), cat, inst, msg)
                res.logs.append(rec)
                if call is not None and call.code is None:
                    call.logs.append(rec)
            elif key == "STATUS":
                tok = rest.split(" ", 4)  # line command code word ["detail"]
                if call is None or call.line != int(tok[0]):
                    call = Call(int(tok[0]), "", tok[1])
                    res.calls.append(call)
                call.code, call.word = int(tok[2]), tok[3]
                call.detail = json.loads(tok[4]) if len(tok) > 4 else None
            elif key in ("REAL", "INTEGER", "BOOLEAN", "STRING"):
                vr, value = _tokens(rest)
                convert = {"REAL": float, "STRING": lambda v: v}.get(key, int)
                call.values[int(vr)] = convert(value)
            elif key == "ROW":
                tok = _tokens(rest)
                specs = call.text.split()[3:]  # bare words: the host took them
                vals = [_convert(str(s), v) for s, v in zip(specs, tok[4:])]
                call.rows.append(Row(int(tok[0]), float(tok[1]), int(tok[2]), int(tok[3]), vals))
            elif key == "INFO":
                kind, value = _tokens(rest)
                convert = {"pending": lambda v: v, "last_successful_time": float}.get(kind, int)
                call.info[kind] = convert(value)
            elif key == "SERIALIZED":
                slot, size, digest = rest.split()
                call.serialized = (int(slot), int(size), digest)
            elif key == "PYTHON":
                mapped, name = _tokens(rest)
                res.python = (mapped == "1", name)
            elif key == "MEMORY":
                peak, allocs, frees = rest.split()
                res.memory = (int(peak), int(allocs), int(frees))
            elif key == "END":
                res.elapsed = float(rest)
            elif key == "CRASH":
                what, n, cmd = _tokens(rest)
                res.crash = {"what": what, "line": int(n), "command": cmd}
            elif key in ("ECHO", "TIME"):
                (call.other if call else res.other).append(line)
            else:
                (call.other if call else res.other).append(line)
        except (ValueError, AttributeError, json.JSONDecodeError) as exc:
            raise AssertionError(f"cannot parse host line {line!r}: {exc}\n{res.transcript()}") from exc
    return res


# ---- building and running ------------------------------------------------------------------------
class Hosts:
    """Compiled hosts (and test FMU binaries) in one cache folder, one wine prefix, run helpers."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    @classmethod
    def for_session(cls, tmp_path_factory) -> Hosts:
        """The session's cache: pytest's base temporary folder, shared by the xdist workers."""
        base = tmp_path_factory.getbasetemp()
        if os.environ.get("PYTEST_XDIST_WORKER"):
            base = base.parent
        return cls(base / "fmi_host")

    @contextmanager
    def _lock(self):
        with open(self.root / ".lock", "w") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)

    def compile(self, platform: str, sources, out_name: str, *, shared: bool, flags=()) -> Path:
        """Compile sources for platform (cached by content and command); returns the file."""
        tc = require(platform)
        sources = [Path(s).resolve() for s in sources]
        cmd = [tc.cc, *COMMON_FLAGS, f"-I{fmi_headers()}", *flags]
        cmd += list(tc.shared_flags) if shared else []
        digest = hashlib.sha256(" ".join(cmd).encode())
        for s in sources:
            digest.update(s.read_bytes())
        folder = self.root / platform / digest.hexdigest()[:16]
        out = folder / out_name
        with self._lock():
            if not out.is_file():
                folder.mkdir(parents=True, exist_ok=True)
                full = cmd + ["-o", str(out) + ".tmp", *map(str, sources)]
                if shared:
                    full += ["-lm"] if platform != "win64" else []
                else:
                    full += list(tc.host_flags)
                res = subprocess.run(full, capture_output=True, text=True, cwd=folder)
                if res.returncode != 0:
                    raise AssertionError(f"compiling for {platform} failed:\n{' '.join(full)}\n{res.stderr}")
                os.replace(str(out) + ".tmp", out)
        return out

    def executable(self, platform: str) -> Path:
        """tests/native/fmi_host.c compiled for platform."""
        name = "fmi_host.exe" if platform == "win64" else "fmi_host"
        return self.compile(platform, [HOST_SOURCE], name, shared=False)

    def wine_prefix(self) -> Path:
        """The session's wine prefix (created once: about 5 s)."""
        home = self.root / "wine"
        prefix = home / "pfx"
        with self._lock():
            done = home / "prefix-made"
            if not done.is_file():
                home.mkdir(parents=True, exist_ok=True)
                env = {"PATH": "/usr/bin:/bin", "HOME": str(home), "WINEPREFIX": str(prefix), **WINE_ENV}
                # no pipes: the wineserver it starts lingers a few seconds holding what it inherits
                with open(home / "wineboot.log", "w") as log:
                    subprocess.run(["wine", "wineboot", "--init"], env=env, stdout=log, stderr=log,
                                   stdin=subprocess.DEVNULL, timeout=300)
                if not (prefix / "drive_c").is_dir():
                    raise AssertionError(f"wine could not create its prefix in {prefix}: "
                                         f"{(home / 'wineboot.log').read_text()[-2000:]}")
                done.touch()  # its wineserver writes the registry files when it stops
        return prefix

    def environment(self, platform: str, extra: dict | None = None) -> dict[str, str]:
        env = {"PATH": "/usr/bin:/bin"}
        if platform == "win64":
            prefix = self.wine_prefix()
            env.update({"HOME": str(prefix.parent), "WINEPREFIX": str(prefix), **WINE_ENV})
        env.update(extra or {})
        return env

    def command(self, platform: str, binary: Path, uri: str, guid: str, script: Path) -> list[str]:
        tc = require(platform)
        exe = self.executable(platform)
        lib = win_path(binary) if platform == "win64" else str(Path(binary).resolve())
        return [*tc.runner, str(exe), lib, uri, guid, str(script)]

    def run(self, platform: str, binary: Path, uri: str, guid: str, script, *, cwd: Path,
            env: dict | None = None, timeout: float = 600) -> Result:
        """Run the host on a binary with a Script (or its text); the parsed output."""
        cwd = Path(cwd)
        cwd.mkdir(parents=True, exist_ok=True)
        text = script.text if isinstance(script, Script) else str(script)
        digest = hashlib.sha256(text.encode()).hexdigest()[:12]
        path = cwd / f"script-{digest}.txt"
        path.write_text(text)
        cmd = self.command(platform, binary, uri, guid, path)
        # the script by its name in cwd: wine and qemu take a relative path as it is
        cmd[-1] = path.name
        # output to files, not pipes: wine's wineserver outlives the host by a few seconds and
        # would hold a pipe open that long
        out, err = path.with_suffix(".out"), path.with_suffix(".err")
        # wine, started while another wine process of the session shuts its wineserver down, now
        # and then runs nothing and prints nothing (seen once in a full parallel run): the host
        # always prints its HOST line first, so a run without it is wine's, and is tried again
        for attempt in range(3 if platform == "win64" else 1):
            with open(out, "wb") as fo, open(err, "wb") as fe:
                proc = subprocess.run(cmd, stdout=fo, stderr=fe, stdin=subprocess.DEVNULL, timeout=timeout,
                                      cwd=cwd, env=self.environment(platform, env))
            if out.read_bytes().startswith(b"HOST "):
                break
            time.sleep(1.0 + attempt)
        text_out = out.read_bytes().decode("utf-8", errors="replace")
        return parse(text_out, err.read_bytes().decode("utf-8", errors="replace"), proc.returncode, cmd)

    def run_fmu(self, platform: str, fmu: Path, script, where: Path, *, env: dict | None = None,
                timeout: float = 600) -> Result:
        """Extract fmu (an .fmu file; a folder is used as it is) into where, run its binary for
        platform (binaries/<platform>/<modelIdentifier>.so|.dll) with its resources' URI and GUID."""
        from fmpy import read_model_description

        fmu = Path(fmu)
        where = Path(where)
        if fmu.is_dir():
            unzipped = fmu
        else:
            unzipped = where / f"{fmu.stem}.{platform}"
            if unzipped.exists():
                shutil.rmtree(unzipped)
            with zipfile.ZipFile(fmu) as z:
                z.extractall(unzipped)
        md = read_model_description(str(unzipped / "modelDescription.xml"))
        binary = unzipped / "binaries" / platform / (md.coSimulation.modelIdentifier + EXTENSION[platform])
        return self.run(platform, binary, resource_uri(platform, unzipped / "resources"), md.guid, script,
                        cwd=where, env=env, timeout=timeout)
