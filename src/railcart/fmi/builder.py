"""Build the project's FMUs with pythonfmu and complete what it leaves out.

For each model folder ``fmu_src/<Model>/``:
1. the runtime package (``railcart.physics`` and ``railcart.fmi.slave``) is
   copied into the FMU as ``railcart_<hash>``, and the model script as
   ``<Model>_<hash>.py``, so that FMUs of different builds never share
   modules in one process (pythonfmu issue #228);
2. pythonfmu builds the FMU;
3. the model description gets units, min/max, descriptions, a complete
   ModelStructure, a DefaultExperiment and the real capability flags;
4. documentation/index.html, resources/requirements.txt and the native
   wrapper (``railcart.fmi.shim``) are added.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import re
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from .units import UNITS

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # src/railcart
RUNTIME_FILES = (
    "__init__.py",
    "fmi/__init__.py", "fmi/slave.py",
    "physics/__init__.py", "physics/generated.py", "physics/parameters.py",
    "physics/cart.py", "physics/integrate.py", "physics/motor.py",
    "physics/compiled.py", "physics/cart_c/stepper.c", "physics/cart_c/generated.c",
)
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"


@dataclass(frozen=True)
class ModelSpec:
    name: str
    folder: Path
    default_experiment: dict


def repo_root() -> Path:
    """The checkout that holds fmu_src/ (the package is installed editable)."""
    for cand in (PACKAGE_DIR.parents[1], Path.cwd()):
        if (cand / "fmu_src").is_dir():
            return cand
    raise FileNotFoundError("fmu_src/ not found: run from the railcart checkout")


def models(root: Path | None = None) -> list[ModelSpec]:
    root = root or repo_root()
    out = []
    for folder in sorted((root / "fmu_src").iterdir()):
        script = folder / f"{folder.name}.py"
        if script.is_file():
            out.append(ModelSpec(folder.name, folder, {}))
    return out


def runtime_hash() -> str:
    h = hashlib.sha1()
    for rel in RUNTIME_FILES:
        p = PACKAGE_DIR / rel
        if p.exists():
            h.update(rel.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:10]


def _vendor(staging: Path, tag: str) -> Path:
    pkg = staging / f"railcart_{tag}"
    for rel in RUNTIME_FILES:
        src = PACKAGE_DIR / rel
        if not src.exists():
            continue
        dst = pkg / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        text = src.read_text()
        if rel == "__init__.py":
            text = '"""Runtime copy of railcart bundled in an FMU."""\n'
        dst.write_text(text)
    return pkg


def _script(spec: ModelSpec, staging: Path, tag: str) -> Path:
    import ast

    from . import shim

    text = (spec.folder / f"{spec.name}.py").read_text()
    text = re.sub(r"\brailcart\.", f"railcart_{tag}.", text)
    # before the model's imports (after its docstring and __future__ imports): drops stale copies
    # of railcart_<tag> from sys.modules, finds numpy/scipy of the build environment in hosts
    # that embed the base interpreter (see shim.script_preamble)
    body = ast.parse(text).body
    first = next((node for i, node in enumerate(body)
                  if not (i == 0 and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                          and isinstance(node.value.value, str))
                  and not (isinstance(node, ast.ImportFrom) and node.module == "__future__")), None)
    lines = text.splitlines(keepends=True)
    if first is None:
        at = len(lines)
    else:
        at = min([first.lineno] + [d.lineno for d in getattr(first, "decorator_list", [])]) - 1
    preamble = shim.script_preamble(spec.name, f"railcart_{tag}")
    text = "".join(lines[:at]) + preamble + "\n" + "".join(lines[at:])
    target = staging / f"{spec.name}_{tag}.py"
    target.write_text(text)
    return target


def _load_class(script: Path, name: str):
    sys.path.insert(0, str(script.parent))
    try:
        mod_spec = importlib.util.spec_from_file_location(script.stem, script)
        module = importlib.util.module_from_spec(mod_spec)
        sys.modules[script.stem] = module
        mod_spec.loader.exec_module(module)
        return getattr(module, name)
    finally:
        sys.path.remove(str(script.parent))


def _fmt(x: float) -> str:
    return repr(float(x))


def complete_model_description(xml: bytes, cls, default_experiment: dict) -> bytes:
    """Units, ranges, structure and flags pythonfmu does not write."""
    root = ET.fromstring(xml)
    spec = {v.name: v for v in cls.VARIABLES}
    cs = root.find("CoSimulation")
    cs.attrib.update({
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "canNotUseMemoryManagementFunctions": "true",
    })
    mv = root.find("ModelVariables")
    used_units = set()
    for sv in list(mv):
        name = sv.get("name")
        if name not in spec:  # the hidden status variable
            mv.remove(sv)
            continue
        var = spec[name]
        if var.description:
            sv.set("description", var.description)
        typ = sv[0]
        if var.type == "Real":
            if var.unit:
                if var.unit not in UNITS:
                    raise ValueError(f"{cls.__name__}.{name}: unit {var.unit!r} not in units.UNITS")
                typ.set("unit", var.unit)
                used_units.add(var.unit)
        if var.type == "Real" and typ.get("start") is not None:
            typ.set("start", repr(float(var.start)))  # pythonfmu writes .16g: 0.94 -> 0.9399999999999999
        if var.type in ("Real", "Integer"):
            if var.min is not None:
                typ.set("min", _fmt(var.min) if var.type == "Real" else str(int(var.min)))
            if var.max is not None:
                typ.set("max", _fmt(var.max) if var.type == "Real" else str(int(var.max)))
    # UnitDefinitions right after CoSimulation (schema order)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for u in sorted(used_units):
        exps, factor = UNITS[u]
        unit = ET.SubElement(ud, "Unit", name=u)
        attrs = {k: str(v) for k, v in exps.items()}
        if factor != 1.0:
            attrs["factor"] = repr(factor)
        ET.SubElement(unit, "BaseUnit", attrs)
    if used_units:
        root.insert(list(root).index(cs) + 1, ud)
    # DefaultExperiment before ModelVariables
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    if default_experiment:
        de = ET.Element("DefaultExperiment", {k: repr(float(v)) for k, v in default_experiment.items()})
        root.insert(list(root).index(mv), de)
    # ModelStructure from scratch (indices are 1-based positions in ModelVariables)
    for old in root.findall("ModelStructure"):
        root.remove(old)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    initial = []
    for i, sv in enumerate(mv, start=1):
        var = spec[sv.get("name")]
        if var.causality == "output":
            ET.SubElement(outputs, "Unknown", index=str(i))
            if var.initial in ("calculated", "approx"):
                initial.append(i)
    if initial:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for i in initial:
            ET.SubElement(iu, "Unknown", index=str(i))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")


def build_model(spec: ModelSpec, dest: Path, doc_html: str | None = None, log=print) -> Path:
    """Build one FMU into dest/<Model>.fmu."""
    from pythonfmu import FmuBuilder

    from . import docs, shim

    tag = runtime_hash()
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="railcart_build_") as tmp:
        staging = Path(tmp) / "staging"
        staging.mkdir()
        pkg = _vendor(staging, tag)
        from ..physics import compiled  # the compiled stepper's library, beside its C sources

        compiled.build_into(pkg / "physics" / "cart_c", log=log)
        script = _script(spec, staging, tag)
        cls = _load_class(script, spec.name)
        raw = FmuBuilder.build_FMU(script, dest=Path(tmp) / "raw", project_files=[pkg])
        fmu = dest / f"{spec.name}.fmu"
        with zipfile.ZipFile(raw) as zin:
            entries = {i.filename: zin.read(i.filename) for i in zin.infolist()}
        entries["modelDescription.xml"] = complete_model_description(
            entries["modelDescription.xml"], cls, getattr(cls, "DEFAULT_EXPERIMENT", {}))
        entries["resources/requirements.txt"] = REQUIREMENTS.encode()
        entries["documentation/index.html"] = docs.model_html(spec, cls).encode()
        for name in [n for n in entries if n.startswith("binaries/win64/")]:
            del entries[name]  # the native wrapper is built for linux64 only
        shim.install(entries, spec.name, cls, Path(tmp), log=log)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
            for name, data in sorted(entries.items()):
                zout.writestr(name, data)
        fmu.write_bytes(buf.getvalue())
        # the staging folder is deleted: forget the modules imported from it
        for name in [m for m in sys.modules if m == script.stem or m.split(".")[0] == f"railcart_{tag}"]:
            del sys.modules[name]
    log(f"built {fmu}")
    return fmu


def build_all(dest: Path | None = None, log=print) -> list[Path]:
    root = repo_root()
    dest = dest or root / "build"
    from . import ssp  # the cart system as build/RailCartSystem.ssp (railcart.fmi.ssp)

    return ssp.add_to_build([build_model(spec, dest, log=log) for spec in models(root)], dest, log=log)


def clean(dest: Path) -> None:
    for f in dest.glob("*.fmu"):
        f.unlink()
    shutil.rmtree(dest / "tmp", ignore_errors=True)
