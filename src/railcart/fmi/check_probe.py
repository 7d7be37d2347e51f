"""Probe run by the interpreter that would run an FMU (``railcart.fmi.check``); prints JSON.

Standard library only, and syntax any Python 3 reads (no ``from __future__ import annotations``): any
Python can run it, with railcart installed or not, and say at least what it is::

    <python> check_probe.py [-S-like options below]

--module NAME          import NAME (repeatable): ok and its version, or the error's last line
--resources DIR        an extracted FMU's resources folder: load each compiled library of its
                       bundled physics the way the FMU does (railcart_<tag>/physics/native.py,
                       beside its sources), and check its name and layout with the bundled
                       module's own LIBRARY (its configure) when numpy is importable
--binary FILE          dlopen FILE (repeatable; an FMU's binaries/<platform>/*.so)
--site DIR             append DIR to sys.path before the imports (repeatable)
--home DIR             add the site-packages of the installation DIR before the imports
                       (with -S: what an interpreter embedded with that home would see)
--run FMU              simulate FMU for two steps with fmpy, if fmpy is importable
"""

import argparse
import ctypes
import importlib
import importlib.util
import json
import os
import platform
import site
import sys
import sysconfig


def _error(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return f"{type(exc).__name__}: {lines[-1] if lines else exc!r}"


def interpreter() -> dict:
    return {"implementation": platform.python_implementation(), "version": platform.python_version(),
            "minor": sysconfig.get_python_version(), "executable": sys.executable, "prefix": sys.prefix,
            "base_prefix": sys.base_prefix, "shared": bool(sysconfig.get_config_var("Py_ENABLE_SHARED")),
            "libdir": sysconfig.get_config_var("LIBDIR") or "",
            "soname": sysconfig.get_config_var("INSTSONAME") or "", "machine": platform.machine(),
            "system": platform.system()}


def module(name: str) -> dict:
    try:
        mod = importlib.import_module(name)
    except Exception as exc:  # noqa: BLE001 - ImportError, or a broken package raising anything
        return {"ok": False, "error": _error(exc)}
    return {"ok": True, "version": str(getattr(mod, "__version__", "")),
            "file": str(getattr(mod, "__file__", ""))}


def _load_file(name: str, path: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # (dataclasses look their module up)
    spec.loader.exec_module(mod)
    return mod


def libraries(resources: str) -> list:
    """Each compiled library of the FMU's bundled physics: loaded under its trust rule."""
    out = []
    packages = sorted(d for d in os.listdir(resources) if d.startswith("railcart_")
                      and os.path.isfile(os.path.join(resources, d, "__init__.py")))
    for pkg in packages:
        physics = os.path.join(resources, pkg, "physics")
        native_py = os.path.join(physics, "native.py")
        if not os.path.isfile(native_py):
            continue
        found = sorted(os.path.join(root, f) for root, _, files in os.walk(physics)
                       for f in files if f.endswith(".so"))
        try:
            native = _load_file(f"_probe_{pkg}_native", native_py)
        except Exception as exc:  # noqa: BLE001
            out += [{"file": f, "ok": False, "error": f"native.py of the FMU: {_error(exc)}"} for f in found]
            continue
        # with numpy: the bundled modules that own a library say which file they load and check it
        owners = {}
        if module("numpy")["ok"]:
            sys.path.insert(0, resources)
            try:
                for name in sorted(os.listdir(physics)):
                    if not name.endswith(".py"):
                        continue
                    with open(os.path.join(physics, name), encoding="utf-8") as f:
                        if "\nLIBRARY = native.Library(" not in f.read():
                            continue
                    mod_name = f"{pkg}.physics.{name[:-3]}"
                    try:
                        mod = importlib.import_module(mod_name)
                        lib = mod.LIBRARY
                        owners[os.path.join(str(lib.source_dir), lib.name())] = (mod_name, mod)
                    except Exception as exc:  # noqa: BLE001
                        out.append({"file": os.path.join(physics, name), "ok": False,
                                    "error": f"{mod_name}: {_error(exc)}"})
            finally:
                sys.path.remove(resources)
        for path in found:
            owner = owners.pop(path, None)
            entry = {"file": path, "owner": owner[0] if owner else None, "layout_checked": bool(owner)}
            try:
                native.open_library(path, owner[1].LIBRARY.configure if owner else None,
                                    own_folder=True)
                entry["ok"] = True
            except Exception as exc:  # noqa: BLE001 - Untrusted, OSError, a layout mismatch
                entry.update(ok=False, error=_error(exc))
            out.append(entry)
        for path, (mod_name, _) in owners.items():  # a module whose library the FMU lacks
            out.append({"file": path, "owner": mod_name, "ok": False, "absent": True,
                        "error": "not in the FMU: it is compiled on first use (needs a C compiler) "
                                 "or the FMU falls back to Python"})
    return out


def binary(path: str) -> dict:
    try:
        ctypes.CDLL(path, mode=os.RTLD_LAZY | os.RTLD_LOCAL)
    except OSError as exc:
        return {"file": path, "ok": False, "error": _error(exc)}
    return {"file": path, "ok": True}


def run(fmu: str) -> dict:
    if not module("fmpy")["ok"]:
        return {"ok": None, "error": "fmpy is not importable here"}
    try:
        import fmpy

        res = fmpy.simulate_fmu(fmu, stop_time=0.002, output_interval=0.001)
        return {"ok": True, "rows": len(res)}
    except Exception as exc:  # noqa: BLE001
        return {"ok": False, "error": _error(exc)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--module", action="append", default=[])
    p.add_argument("--resources")
    p.add_argument("--binary", action="append", default=[])
    p.add_argument("--site", action="append", default=[])
    p.add_argument("--home")
    p.add_argument("--run")
    a = p.parse_args(argv)
    if a.home:
        for folder in site.getsitepackages([a.home]):
            if os.path.isdir(folder):
                site.addsitedir(folder)
    for folder in a.site:
        if folder not in sys.path:
            sys.path.append(folder)
    importlib.invalidate_caches()
    out = {"interpreter": interpreter(), "path": list(sys.path),
           "modules": {m: module(m) for m in a.module}}
    if a.resources:
        out["libraries"] = libraries(a.resources)
    out["binaries"] = [binary(b) for b in a.binary]
    if a.run:
        out["run"] = run(a.run)
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
