"""Record this Python as the one railcart FMUs use in hosts without Python of their own.

A native host (ecos, a C++ simulator) has no interpreter; the FMU's wrapper then
loads a libpython, and the interpreter must find numpy. Nothing of the build
machine is stored in the FMU; instead each user names, once per machine, the
environment to use, in the runtime file ``railcart.runtime.loader.runtime_file()``
(``~/.config/railcart/python-3.11.conf``). Run with the Python of an environment
that has the packages of the FMU's ``resources/requirements.txt``::

    <env>/bin/python <extracted FMU>/resources/register_python.py

``railcart build`` does it for the environment that builds. Standard library only.
"""

from __future__ import annotations

import datetime
import importlib.util
import os
import site
import sys
import sysconfig
from pathlib import Path


def _loader():
    """railcart's loader: the installed package's, else the copy in the FMU beside this script."""
    try:
        from railcart.runtime import loader  # noqa: PLC0415

        return loader
    except ImportError:
        pass
    for path in sorted(Path(__file__).resolve().parent.glob("railcart_*/runtime/loader.py")):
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
    """Write the runtime file (folder 0o700, file 0o600); returns (path, a note on problems)."""
    loader = _loader()
    path = path or loader.runtime_file()
    folder = os.path.dirname(path)
    os.makedirs(folder, mode=0o700, exist_ok=True)
    tmp = f"{path}.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(contents())
    os.replace(tmp, path)
    notes = []
    lib, soname = libpython()
    if not Path(lib).is_file():
        notes.append(f"this Python has no shared {soname}: native hosts look for one on the library "
                     "search path")
    for p in [path, *site_folders()]:
        why = loader.trust_problem(p)
        if why:
            notes.append(f"not trusted, will be ignored: {why}")
    try:
        import numpy  # noqa: F401
    except ImportError:
        notes.append("numpy is not installed in this environment")
    return path, "".join(f"\n  note: {n}" for n in notes)


if __name__ == "__main__":
    where, note = register()
    print(f"registered {sys.executable} for railcart FMUs in hosts without Python: {where}{note}")
