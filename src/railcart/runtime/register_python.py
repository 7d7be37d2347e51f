"""Record a Python as the one railcart FMUs use in hosts without Python of their own.

A native host (ecos, a C++ simulator) has no interpreter; the FMU's wrapper then
loads a libpython, and the interpreter must find numpy. Nothing of the build
machine is stored in the FMU; instead each user names, once per machine, the
environment to use, in the runtime file ``railcart.runtime.loader.runtime_file()``
(``~/.config/railcart/python-3.11.conf`` for FMUs built with CPython 3.11; the
environment may be any CPython the FMU runs on, ``loader.PYTHON_MIN`` on). Run
with the Python of an environment that has the packages of the FMU's
``resources/requirements.txt``::

    <env>/bin/python <extracted FMU>/resources/register_python.py   # the file that FMU reads
    railcart register-python [--python <env>/bin/python]          # the file of the FMUs railcart builds

Only on request: neither ``railcart build`` (unless ``--register``) nor ``railcart demo``
writes it. Standard library only (the registered Python need not have railcart).
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import os
import re
import site
import subprocess
import sys
import sysconfig
from pathlib import Path


def _loader():
    """railcart's loader: this package's when imported as railcart.runtime.register_python; run as a
    script, the copy of the FMU beside it (resources/railcart_<tag>/runtime/loader.py: its runtime
    file is that FMU's), else the loader.py beside it (railcart's own, the registered Python need
    not have railcart installed)."""
    if __package__:
        from . import loader  # noqa: PLC0415

        return loader
    here = Path(__file__).resolve().parent
    for path in [*sorted(here.glob("railcart_*/runtime/loader.py")), here / "loader.py"]:
        if path.is_file():
            spec = importlib.util.spec_from_file_location("_railcart_loader", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
    raise ImportError("railcart's runtime loader not found beside this script")


def libpython() -> tuple[str, str]:
    """(absolute path, soname) of this interpreter's shared libpython (the path may not exist)."""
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


def site_folders() -> list[str]:
    """Where this environment's packages are: numpy's and scipy's folders, then site-packages."""
    paths = []
    for mod in ("numpy", "scipy"):
        try:
            paths.append(str(Path(__import__(mod).__file__).resolve().parents[1]))
        except ImportError:
            pass
    paths += site.getsitepackages()
    if site.ENABLE_USER_SITE:
        paths.append(site.getusersitepackages())
    return [p for i, p in enumerate(paths) if p not in paths[:i] and Path(p).is_dir()]


def contents() -> str:
    loader = _loader()
    lib, _ = libpython()
    lines = [loader.RUNTIME_FILE_FORMAT,
             f"# Python for railcart FMUs in hosts without Python (register_python.py, "
             f"{datetime.datetime.now().isoformat(timespec='seconds')})",
             f"python={sys.executable}", f"version={sysconfig.get_python_version()}"]
    if Path(lib).is_file():
        lines.append(f"libpython={lib}")
    if python_home():
        lines.append(f"home={python_home()}")
    lines += [f"site={p}" for p in site_folders()]
    return "\n".join(lines) + "\n"


def register(path: str | None = None) -> tuple[str, str]:
    """Write the runtime file for this Python (folder 0o700, file 0o600); returns (path, a note on
    problems). path: default ``loader.runtime_file()``. ValueError if the FMUs cannot run on this
    Python (``loader.python_problem``): nothing is written then."""
    loader = _loader()
    why = loader.python_problem()
    if why:
        raise ValueError(f"{sys.executable} not registered: {why}")
    path = path or loader.runtime_file()
    folder = os.path.dirname(path)
    os.makedirs(folder, mode=0o700, exist_ok=True)
    tmp = f"{path}.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(contents())
    os.replace(tmp, path)
    notes = []
    untested = loader.untested_python()  # (no walrus: Pythons too old for the FMUs read this file)
    if untested is not None:
        notes.append(untested)
    lib, soname = libpython()
    if not Path(lib).is_file():
        notes.append(f"this Python has no shared {soname}: native hosts look for the FMU's libpython "
                     "soname on the library search path")
    for p in [path, *site_folders()]:
        why = loader.trust_problem(p)
        if why:
            notes.append(f"not trusted, will be ignored: {why}")
    try:
        import numpy  # noqa: F401
    except ImportError:
        notes.append("numpy is not installed in this environment")
    return path, "".join(f"\n  note: {n}" for n in notes)


def message(path: str, note: str) -> str:
    """What register() did, in words: which Python, which file, which FMUs read it."""
    m = re.search(r"python-(\d+\.\d+)\.conf$", path)
    readers = f"railcart FMUs built with CPython {m.group(1)}" if m else "railcart FMUs"
    return (f"registered {sys.executable} (CPython {sys.version.split()[0]}) in {path}: native hosts "
            f"running {readers} use it{note}")


def register_with(python: str, path: str | None = None) -> tuple[int, str]:
    """Register the interpreter `python` (its own process runs this file) in path (default: the
    runtime file of the FMUs this railcart builds, ``loader.runtime_file()``); (exit status, what
    it printed)."""
    path = path or _loader().runtime_file()
    try:
        res = subprocess.run([python, os.path.abspath(__file__), "--file", path], capture_output=True,
                             text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return 1, f"{python} did not run: {exc}"
    return res.returncode, (res.stdout + res.stderr).strip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="register this Python for railcart FMUs in hosts without "
                                            "Python (writes the runtime file)")
    p.add_argument("--file", help="the runtime file to write (default: the one of the FMU this script "
                                  "came with)")
    args = p.parse_args(argv)
    try:
        where, note = register(args.file)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 1
    print(message(where, note))
    return 0


if __name__ == "__main__":
    sys.exit(main())
