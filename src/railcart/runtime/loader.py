"""How an FMU's Python code enters the host's interpreter (ships inside each FMU).

The entry script pythonfmu imports (``resources/<Model>_<tag>.py``, written by
``railcart build``) is two lines: it imports ``model_class`` from here and binds
the model class. pythonfmu runs that script again at every fmi2Instantiate (its
``findClass``), so what is done here runs at every instantiation:

0. pythonfmu 0.7's findClass releases a reference it does not own: the entry
   module's globals (``Py_DECREF(pGlobals)`` after the borrowed
   ``PyModule_GetDict``), once per instantiation; after a few instantiations
   the module's namespace is freed and the next one fails ("module has no
   attribute ..."). Each run of the entry script inside an FMU takes one
   reference to balance it (``model_class``).
1. ``forget_resources``: pythonfmu put ``<extraction>/resources`` at the front
   of ``sys.path``; the entry is removed again, so a deleted (and possibly
   re-created) temp folder never stays in front of the host's own entries.
2. The first time in a process, inside an FMU, the runtime package
   ``railcart_<tag>`` and pythonfmu's Python files bundled with the FMU (under
   the private name ``railcart_<tag>._pythonfmu``, so the host's own
   ``pythonfmu``, if any, is not replaced) are imported completely, and their
   packages' ``__path__`` emptied: nothing is imported later from a folder the
   host may delete.
3. numpy must be importable. In hosts without Python of their own (the
   wrapper loaded a libpython), the interpreter may not see the environment
   that has numpy; then the site folders of the user's runtime file
   (``runtime_file()``: the one the FMU's wrapper reads) are appended to
   ``sys.path``, each only if it is trusted (``trust_problem``) and the file
   was written by a Python of the running minor version.

Python versions (``PYTHON_MIN``, ``PYTHON_TESTED``): the FMU's code runs on
every CPython from 3.10 on; railcart's tests run the FMUs under each minor of
``PYTHON_TESTED`` (``tests/test_python_versions.py``). An older interpreter is refused at
the first fmi2Instantiate with a message (``check_python``); a newer one than
tested gets a warning from the slave (``untested_python``). The FMU's build minor
matters only for the names the native wrapper uses: its runtime file
``python-<build minor>.conf`` and the soname ``libpython<build minor>.so.1.0``.

Standard library only: this runs before numpy is known to be importable.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import stat
import sys

NEEDED_MODULES = ("numpy",)
RUNTIME_FILE_FORMAT = "railcart-runtime 1"
#: the oldest CPython the FMU's code runs on (it uses ``X | None`` at run time)
PYTHON_MIN = (3, 10)
#: the CPython minors railcart's tests run the FMUs under, with the same results bit for bit
#: (tests/test_python_versions.py)
PYTHON_TESTED = ((3, 10), (3, 11), (3, 12), (3, 13))


# -- Python versions --------------------------------------------------------------------------
def minor_text(version) -> str:
    """(3, 11) -> '3.11'."""
    return ".".join(str(x) for x in tuple(version)[:2])


def tested_text() -> str:
    """'3.10, 3.11, 3.12, 3.13'."""
    return ", ".join(minor_text(v) for v in PYTHON_TESTED)


def supported_text() -> str:
    """'CPython 3.10 or newer (tested: 3.10, 3.11, 3.12, 3.13)'."""
    return f"CPython {minor_text(PYTHON_MIN)} or newer (tested: {tested_text()})"


def python_problem(version=None) -> str | None:
    """Why the FMU's code cannot run on CPython `version` (default: this one), or None."""
    version = tuple(version or sys.version_info[:2])[:2]
    if version < PYTHON_MIN:
        return f"Python {minor_text(version)} is too old: the FMU needs {supported_text()}"
    return None


def untested_python(version=None) -> str | None:
    """A note when CPython `version` (default: this one) is newer than every tested minor."""
    version = tuple(version or sys.version_info[:2])[:2]
    if python_problem(version) is None and version not in PYTHON_TESTED:
        return (f"Python {minor_text(version)} is newer than the minors this FMU was tested with "
                f"({tested_text()})")
    return None


def check_python(model: str) -> None:
    """ImportError when this interpreter cannot run the FMU's code."""
    why = python_problem()
    if why:
        raise ImportError(f"{model} FMU: {why}; this process runs Python {sys.version.split()[0]} "
                          f"({sys.executable or 'embedded'})")


_BUILD: list = []  # [the FMU's build minor, or None], once known


def fmu_python() -> tuple[int, int] | None:
    """The CPython minor the FMU was built with (the line ``PYTHON = "3.11"`` the builder writes into
    the FMU's ``railcart_<tag>/__init__.py``), None outside an FMU (the installed railcart)."""
    if not _BUILD:
        init = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "__init__.py")
        m = None
        try:
            with open(init, encoding="utf-8") as f:
                m = re.search(r'^PYTHON = "(\d+)\.(\d+)"', f.read(), re.M)
        except (OSError, UnicodeDecodeError):
            pass
        _BUILD.append((int(m.group(1)), int(m.group(2))) if m else None)
    return _BUILD[0]


# -- trust ------------------------------------------------------------------------------------
def trust_problem(path: str) -> str | None:
    """Why code loaded from path could have been put there by another user, or None.

    Trusted: the path and every folder above it exist, are owned by root or the
    current user and are not writable by group or others (a folder with the
    sticky bit, like /tmp, may be).
    """
    try:
        real = os.path.realpath(path)
        cur = real
        uid = os.geteuid()
        while True:
            st = os.stat(cur)
            if st.st_uid not in (0, uid):
                return f"{cur} is owned by another user (uid {st.st_uid})"
            if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not (
                    stat.S_ISDIR(st.st_mode) and st.st_mode & stat.S_ISVTX):
                return f"{cur} is writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
            parent = os.path.dirname(cur)
            if parent == cur:
                return None
            cur = parent
    except OSError as exc:
        return f"{path}: {exc.strerror or exc}"


# -- the user's runtime file ----------------------------------------------------------------
def config_dir() -> str:
    """$XDG_CONFIG_HOME/railcart, else <home of the user>/.config/railcart (not $HOME)."""
    xdg = os.environ.get("XDG_CONFIG_HOME", "")
    if os.path.isabs(xdg):
        return os.path.join(xdg, "railcart")
    import pwd

    return os.path.join(pwd.getpwuid(os.geteuid()).pw_dir, ".config", "railcart")


def runtime_file(version: tuple[int, int] | None = None) -> str:
    """Where the user records the Python a native host should use for railcart FMUs built with
    CPython `version`: default, inside an FMU, the FMU's build minor (the file its wrapper reads),
    else this interpreter's (the FMUs this railcart builds)."""
    major, minor = version or fmu_python() or sys.version_info[:2]
    return os.path.join(config_dir(), f"python-{major}.{minor}.conf")


def read_runtime_file(path: str | None = None) -> dict[str, list[str]]:
    """The entries of a runtime file (key -> values); {} if it is missing or not trusted."""
    path = path or runtime_file()
    if not os.path.isfile(path) or trust_problem(path):
        return {}
    out: dict[str, list[str]] = {}
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError):
        return {}
    if not lines or lines[0].strip() != RUNTIME_FILE_FORMAT:
        return {}
    for line in lines[1:]:
        key, sep, value = line.partition("=")
        if sep and not line.startswith("#"):
            out.setdefault(key.strip(), []).append(value.strip())
    return out


def _missing() -> list[tuple[str, str]]:
    out = []
    for name in NEEDED_MODULES:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
            out.append((name, lines[-1] if lines else repr(exc)))
    return out


def ensure_packages(model: str) -> None:
    """numpy importable, with the trusted site folders of the runtime file if need be (only when a
    Python of this minor version wrote the file: another minor's compiled packages do not load)."""
    if not _missing():
        return
    path = runtime_file()
    entries = read_runtime_file(path)
    sites = entries.get("site", [])
    here = minor_text(sys.version_info)
    written_by = (entries.get("version") or [here])[0]
    skipped = [] if written_by == here else [f"its site folders are Python {written_by}'s, this is {here}"]
    for folder in sites if not skipped else []:
        why = trust_problem(folder) if os.path.isdir(folder) else f"{folder} does not exist"
        if why:
            skipped.append(why)
        elif folder not in sys.path:
            sys.path.append(folder)  # after the host's own entries
    importlib.invalidate_caches()
    still = _missing()
    if still:
        names = ", ".join(name for name, _ in still)
        if entries:
            where = f"the runtime file {path} lists {len(sites)} site folder(s)"
            where += f"; not used: {'; '.join(skipped)}" if skipped else ""
        elif os.path.isfile(path):
            where = f"the runtime file {path} was ignored ({trust_problem(path) or 'unknown format'})"
        else:
            where = f"there is no runtime file {path}"
        raise ImportError(
            f"{model} FMU: Python module(s) {names} not importable ({still[0][1]}) in the interpreter "
            f"running the FMU (Python {sys.version.split()[0]}, prefix {sys.prefix}); {where}. Install "
            "the packages of the FMU's resources/requirements.txt into this interpreter, or register an "
            "environment that has them: <that environment>/bin/python <FMU folder>/resources/"
            f"register_python.py (writes {path})")


# -- the FMU's own modules ----------------------------------------------------------------------
def forget_resources(entry_module: str) -> None:
    """Remove every sys.path entry that is an FMU resources folder of entry_module."""
    keep = []
    for p in sys.path:
        try:
            with open(os.path.join(p, "slavemodule.txt"), encoding="utf-8") as f:
                ours = f.read().strip() == entry_module
        except (OSError, UnicodeDecodeError, TypeError, ValueError):
            ours = False
        if not ours:
            keep.append(p)
    if len(keep) != len(sys.path):
        sys.path[:] = keep


def _package_root() -> tuple[str, str]:
    """(name, folder) of the runtime package this module belongs to (railcart_<tag>)."""
    root = __name__.split(".")[0]
    return root, os.path.dirname(os.path.abspath(sys.modules[root].__file__))


def _import_tree(package: str, folder: str) -> None:
    """Import every module below folder as package.*, then empty the packages' __path__."""
    packages = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__"
                             and os.path.isfile(os.path.join(dirpath, d, "__init__.py")))
        rel = os.path.relpath(dirpath, folder)
        base = package if rel == "." else package + "." + rel.replace(os.sep, ".")
        packages.append(base)
        for name in sorted(filenames):
            if name.endswith(".py") and name != "__init__.py":
                importlib.import_module(f"{base}.{name[:-3]}")
    for name in packages:
        mod = sys.modules.get(name)
        if mod is not None and hasattr(mod, "__path__"):
            mod.__path__ = []


def _load_bundled_pythonfmu(alias: str, folder: str) -> None:
    """pythonfmu's Python files (bundled by its builder beside our package) as `alias`."""
    if alias in sys.modules:
        return
    spec = importlib.util.spec_from_loader(alias, loader=None, is_package=True)
    pkg = importlib.util.module_from_spec(spec)
    pkg.__path__ = [folder]
    sys.modules[alias] = pkg
    try:
        for name in ("_version", "enums", "logmsg", "default_experiment", "variables", "fmi2slave"):
            importlib.import_module(f"{alias}.{name}")
    except BaseException:
        for name in [m for m in sys.modules if m == alias or m.startswith(alias + ".")]:
            del sys.modules[name]
        raise
    pkg.__path__ = []


_in_fmu = False  # set once this package was loaded from an FMU's resources folder


def _inside_fmu(folder: str) -> bool:
    """Loaded by pythonfmu from an FMU (not by the builder): its folder may be deleted since."""
    global _in_fmu
    _in_fmu = _in_fmu or os.path.isfile(os.path.join(os.path.dirname(folder), "slavemodule.txt"))
    return _in_fmu


def model_class(name: str, entry_globals: dict):
    """The model class `name` of this FMU (see the module docstring); entry_globals: the entry
    script's globals()."""
    root, folder = _package_root()
    if _inside_fmu(folder):
        import ctypes

        ctypes.pythonapi.Py_IncRef(ctypes.py_object(entry_globals))  # balances findClass (item 0)
    forget_resources(entry_globals["__name__"])
    module = f"{root}.models.{name}"
    if module in sys.modules:
        return getattr(sys.modules[module], name)
    resources = os.path.dirname(folder)
    if _in_fmu:
        check_python(name)
        ensure_packages(name)
        _load_bundled_pythonfmu(f"{root}._pythonfmu", os.path.join(resources, "pythonfmu"))
        _import_tree(root, folder)
    return getattr(importlib.import_module(module), name)
