"""Build the project's FMUs with pythonfmu and complete what it leaves out.

For each model folder ``fmu_src/<Model>/``:
1. the model file and exactly the project modules it imports (``runtime_files``:
   ``railcart.runtime`` and the physics it uses, with their C sources) are copied
   into the FMU as the package ``railcart_<tag>`` (tag: hash of those files), so
   FMUs of different builds never share modules in one process (pythonfmu issue
   #228); the model becomes ``railcart_<tag>.models.<Model>``;
2. pythonfmu builds the FMU from a two-line entry script ``<Model>_<tag>.py``
   (``entry_script``; see ``railcart.runtime.loader`` for why it is thin);
3. the model description gets units, min/max, descriptions, a complete
   ModelStructure, a DefaultExperiment and the real capability flags;
4. documentation/index.html, resources/requirements.txt, resources/
   register_python.py and the native wrapper (``railcart.fmi.shim``) are added.
No path of the build machine goes into the FMU.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import io
import re
import shutil
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from .. import paths
from ..files import make_folder, write_bytes
from .units import DISPLAY_UNITS, UNITS

PACKAGE_DIR = paths.PACKAGE_DIR  # src/railcart of the checkout, or the installed package
#: the standalone FMUs (no Python; railcart.fmi.standalone) go to <build>/standalone/
STANDALONE_DIR = "standalone"
#: files a bundled module needs besides its own source (relative to PACKAGE_DIR)
DATA_FILES = {
    "physics/compiled.py": tuple(f"physics/cart_c/{n}" for n in (
        "cart.c", "stepper.c", "friction.c", "rodas4.c", "setup.c", "generated.c", "layout.h", "checks.h",
        "rc_math.h"))
    + ("physics/pyrepr.h",),
    "physics/motor_native.py": tuple(f"physics/motor_c/{n}" for n in (
        "motor.c", "setup.c", "vfd.c", "motor.h", "layout.h", "gear.h", "params.h", "pyunicode.h"))
    + ("physics/pyrepr.h",),
    "runtime/slave.py": ("runtime/plan.h",),
}
#: always bundled: how the FMU's code enters the host (railcart.runtime.loader)
ALWAYS = ("__init__.py", "runtime/__init__.py", "runtime/loader.py")
REGISTER_SCRIPT = PACKAGE_DIR / "runtime" / "register_python.py"


@dataclass(frozen=True)
class ModelSpec:
    name: str
    folder: Path
    default_experiment: dict

    @property
    def script(self) -> Path:
        return self.folder / f"{self.name}.py"


def repo_root() -> Path:
    """The checkout this package is imported from (``railcart.paths.checkout``);
    FileNotFoundError for an installed package."""
    root = paths.checkout()
    if root is None:
        raise FileNotFoundError(f"railcart is an installed package ({PACKAGE_DIR}), not a checkout")
    return root


def models(root: Path | None = None) -> list[ModelSpec]:
    """The models of ``<root>/fmu_src`` (default: ``railcart.paths.fmu_src()``, the checkout's
    or the installed package's)."""
    src = root / "fmu_src" if root is not None else paths.fmu_src()
    out = []
    for folder in sorted(src.iterdir()):
        script = folder / f"{folder.name}.py"
        if script.is_file():
            out.append(ModelSpec(folder.name, folder, {}))
    return out


# -- what a model carries -----------------------------------------------------------------------
def _module_file(name: str) -> str | None:
    """railcart.a.b -> 'a/b.py' or 'a/b/__init__.py' (relative to PACKAGE_DIR), None if absent."""
    parts = name.split(".")[1:]
    if not parts:
        return "__init__.py"
    base = PACKAGE_DIR.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return "/".join(parts) + ".py"
    if (base / "__init__.py").is_file():
        return "/".join(parts) + "/__init__.py"
    return None


def _imports(source: str, module: str, is_package: bool) -> set[str]:
    """Names of the railcart modules a source imports (also inside functions)."""
    out = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "railcart")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "railcart":
                continue
            out.add(target)
            out.update(f"{target}.{a.name}" for a in node.names)  # kept if it is a module
    return out


def runtime_files(spec: ModelSpec) -> list[str]:
    """The files of src/railcart a model's FMU carries: what its script imports, transitively."""
    files = set(ALWAYS)
    todo = list(_imports(spec.script.read_text(), "railcart.models." + spec.name, False))
    seen = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        rel = _module_file(name)
        if rel is None:
            continue
        parts = name.split(".")
        for i in range(1, len(parts)):  # parent packages
            if (init := _module_file(".".join(parts[:i]))) is not None:
                files.add(init)
        files.add(rel)
        files.update(DATA_FILES.get(rel, ()))
        todo.extend(_imports((PACKAGE_DIR / rel).read_text(), name, rel.endswith("__init__.py")))
    return sorted(f for f in files if (PACKAGE_DIR / f).is_file())


def runtime_hash(spec: ModelSpec) -> str:
    h = hashlib.sha1()
    for rel in runtime_files(spec):
        h.update(rel.encode())
        h.update((PACKAGE_DIR / rel).read_bytes())
    h.update(spec.script.read_bytes())
    return h.hexdigest()[:10]


_IMPORT_NAME = re.compile(r"\b(from|import)(\s+)railcart(?=[.\s])")


def _retag(text: str, tag: str) -> str:
    """Absolute imports of railcart become imports of railcart_<tag>."""
    return _IMPORT_NAME.sub(lambda m: f"{m.group(1)}{m.group(2)}railcart_{tag}", text)


def _vendor(spec: ModelSpec, staging: Path, tag: str) -> Path:
    pkg = staging / f"railcart_{tag}"
    for rel in runtime_files(spec):
        src = PACKAGE_DIR / rel
        dst = pkg / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if rel == "__init__.py":  # PYTHON: the build's minor, the names the native wrapper uses (loader)
            dst.write_text(f'"""Runtime copy of railcart bundled in the {spec.name} FMU."""\n'
                           f'PYTHON = "{sysconfig.get_python_version()}"\n')
        elif rel.endswith(".py"):
            dst.write_text(_retag(src.read_text(), tag))
        else:
            shutil.copyfile(src, dst)
    models = pkg / "models"
    models.mkdir(exist_ok=True)
    (models / "__init__.py").write_text('"""The model of this FMU (fmu_src/<Model>/<Model>.py)."""\n')
    (models / f"{spec.name}.py").write_text(_retag(spec.script.read_text(), tag))
    return pkg


def entry_script(model: str, tag: str) -> str:
    """The script pythonfmu imports (and runs again at each fmi2Instantiate)."""
    return (f'"""Entry of the {model} FMU for pythonfmu, generated by railcart build: the model is '
            f'railcart_{tag}/models/{model}.py;\nhow it is loaded: railcart_{tag}/runtime/loader.py."""\n'
            f"from railcart_{tag}.runtime.loader import model_class as _model_class\n\n"
            f"{model} = _model_class({model!r}, globals())\n")


def _script(spec: ModelSpec, staging: Path, tag: str) -> Path:
    target = staging / f"{spec.name}_{tag}.py"
    target.write_text(entry_script(spec.name, tag))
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
            if var.display_unit:
                if var.display_unit not in DISPLAY_UNITS.get(var.unit or "", {}):
                    raise ValueError(f"{cls.__name__}.{name}: display unit {var.display_unit!r} is not a "
                                     f"DisplayUnit of {var.unit!r} in units.DISPLAY_UNITS")
                typ.set("displayUnit", var.display_unit)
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
        for shown, f in DISPLAY_UNITS.get(u, {}).items():
            ET.SubElement(unit, "DisplayUnit", name=shown, factor=repr(f))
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
    index = {sv.get("name"): i for i, sv in enumerate(mv, start=1)}
    for i, sv in enumerate(mv, start=1):
        var = spec[sv.get("name")]
        if var.causality == "output":
            # the inputs whose value at the same communication point the output depends on
            # (direct feedthrough); "" says: none, it follows from the state alone
            for name in var.depends:
                if spec[name].causality != "input":
                    raise ValueError(f"{cls.__name__}.{var.name} depends on {name}, not an input")
            deps = " ".join(str(index[n]) for n in sorted(var.depends, key=index.get))
            ET.SubElement(outputs, "Unknown", index=str(i), dependencies=deps)
            if var.initial in ("calculated", "approx"):
                initial.append(i)
    if initial:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for i in initial:
            ET.SubElement(iu, "Unknown", index=str(i))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")


def _cc() -> str:
    """The C compiler the bundled libraries are compiled with (railcart.physics.native: $CC, else gcc)."""
    import os

    return os.environ.get("CC") or "gcc"


def _compile_native(pkg: Path, log, notes: list | None = None) -> None:
    """The compiled libraries of the bundled physics, beside their sources in the FMU. notes: when
    there is no C compiler, the model's libraries are recorded there as ("native", model) instead
    of a warning each (build_all says it once)."""
    if notes is not None and shutil.which(_cc()) is None:
        for name in ("compiled.py", "motor_native.py"):
            if (pkg / "physics" / name).is_file():
                notes.append(("native", name))
        return
    if (pkg / "physics" / "compiled.py").is_file():
        from ..physics import compiled

        compiled.LIBRARY.build_into(pkg / "physics" / "cart_c", log=log)
    if (pkg / "physics" / "motor_native.py").is_file():
        from ..physics import motor_native

        motor_native.LIBRARY.build_into(pkg / "physics" / "motor_c", log=log)


def build_model(spec: ModelSpec, dest: Path, doc_html: str | None = None, log=print,
                notes: list | None = None) -> Path:
    """Build one FMU into dest/<Model>.fmu. notes: what a missing C compiler cost is recorded there
    (("native", module), ("wrapper", model)) instead of logged (build_all says it once)."""
    from pythonfmu import FmuBuilder

    from . import docs, shim

    tag = runtime_hash(spec)
    make_folder(dest)  # OutputError naming a part of the path that is a file
    log(f"{spec.name}: bundling {len(runtime_files(spec))} runtime files as railcart_{tag}")
    with tempfile.TemporaryDirectory(prefix="railcart_build_") as tmp:
        staging = Path(tmp) / "staging"
        staging.mkdir()
        pkg = _vendor(spec, staging, tag)
        _compile_native(pkg, log, notes)
        script = _script(spec, staging, tag)

        def ours(m: str) -> bool:
            return m == script.stem or m.split(".")[0] == f"railcart_{tag}"

        # an FMU of this very build may be loaded in this process: its modules step aside
        stashed = {m: sys.modules.pop(m) for m in [m for m in sys.modules if ours(m)]}
        try:
            cls = _load_class(script, spec.name)
            log(f"{spec.name}: pythonfmu builds the FMU")
            raw = FmuBuilder.build_FMU(script, dest=Path(tmp) / "raw", project_files=[pkg])
        finally:
            # the staging folder is deleted: forget the modules imported from it
            for name in [m for m in sys.modules if ours(m)]:
                del sys.modules[name]
            sys.modules.update(stashed)
        fmu = dest / f"{spec.name}.fmu"
        with zipfile.ZipFile(raw) as zin:
            entries = {i.filename: zin.read(i.filename) for i in zin.infolist()}
        entries["modelDescription.xml"] = complete_model_description(
            entries["modelDescription.xml"], cls, getattr(cls, "DEFAULT_EXPERIMENT", {}))
        entries["resources/requirements.txt"] = docs.model_requirements(spec.name).encode()
        entries["resources/register_python.py"] = REGISTER_SCRIPT.read_bytes()
        entries["documentation/index.html"] = docs.model_html(spec, cls).encode()
        for name in [n for n in entries if n.startswith("binaries/win64/")]:
            del entries[name]  # the native wrapper is built for linux64 only
        if notes is not None and shutil.which("gcc") is None:
            notes.append(("wrapper", spec.name))  # pythonfmu's plain binary stays (shim.NO_WRAPPER)
        else:
            log(f"{spec.name}: compiling the native wrapper")
            shim.install(entries, spec.name, cls, Path(tmp), log=log)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
            for name, data in sorted(entries.items()):
                zout.writestr(name, data)
        write_bytes(fmu, buf.getvalue())  # whole or not at all: an FMU in use is replaced
    log(f"built {fmu}")
    return fmu


def build_all(dest: Path | None = None, log=print) -> list[Path]:
    """Every FMU of fmu_src/ and the SSP into dest (default ``railcart.paths.build_dir()``:
    build/ of the checkout, else of the current directory), and their standalone builds into
    dest/standalone/. Writes nothing else: the Python of native hosts is registered only on
    request (``railcart.runtime.register_python``)."""
    dest = Path(dest) if dest else paths.build_dir()
    from . import ssp  # the cart system as build/RailCartSystem.ssp (railcart.fmi.ssp)

    specs = models()
    notes: list[tuple[str, str]] = []
    fmus = ssp.add_to_build([build_model(spec, dest, log=log, notes=notes) for spec in specs], dest, log=log)
    if notes:  # no C compiler: every reason once, and the last line names the slow FMU
        from . import shim, standalone

        cc = standalone.BY_FOLDER["linux64"]
        lines = no_compiler_lines(notes, dest, cc.available(), shim.NO_WRAPPER)
        if cc.available():
            build_standalone(specs, fmus, dest / STANDALONE_DIR, log=log)
        for line in lines:
            log(line)
        return fmus
    build_standalone(specs, fmus, dest / STANDALONE_DIR, log=log)
    return fmus


#: how much slower a run is with the FMUs built without a C compiler (RailCart integrating with
#: scipy's Radau, the motors in Python, the master's stretches in Python, pythonfmu's plain binary):
#: (factor per communication step, s simulated, s of wall time of the stepping loop without, with gcc),
#: measured by benchmarks/bench_no_compiler.py (paper_start_lifting at 1 ms; benchmarks/RESULTS.md)
NO_COMPILER_SLOWDOWN = (900, 2.0, 21.0, 0.023)


def no_compiler_lines(notes: list[tuple[str, str]], dest: Path, standalone: bool, lost: str) -> list[str]:
    """What build_all says when the C compiler was missing: the reasons once, then, last, the degraded
    RailCart.fmu by name with the measured slowdown (NO_COMPILER_SLOWDOWN). notes: build_model's;
    standalone: whether the standalone FMUs can still be built; lost: what pythonfmu's plain binary
    lacks (shim.NO_WRAPPER)."""
    cc = _cc()
    wrapped = [m for k, m in notes if k == "wrapper"]
    parts = [f"no C compiler: {cc} is not on PATH (apt-get install gcc, then railcart build again)"]
    if not standalone:
        parts.append(f"no standalone FMUs in {Path(dest) / STANDALONE_DIR}")
    if wrapped:
        parts.append(f"{' and '.join(m + '.fmu' for m in sorted(wrapped))} keep pythonfmu's plain binary "
                     f"(lost: {lost})")
    if ("native", "motor_native.py") in notes:
        parts.append("MotorCharacteristic.fmu computes its characteristic in Python")
    lines = ["; ".join(parts)]
    if ("native", "compiled.py") in notes:
        factor, T, slow, fast = NO_COMPILER_SLOWDOWN
        lines.append(f"{Path(dest) / 'RailCart.fmu'}: no C compiler, the FMU integrates with scipy's Radau: "
                     f"about {factor:.0f} x slower per step than with gcc (measured on {T:g} s of simulated "
                     f"time: {slow:.0f} s vs {fast:.2g} s of stepping; benchmarks/RESULTS.md)")
    return lines


def build_standalone(specs: list[ModelSpec], fmus: list[Path], dest: Path, log=print) -> list[Path]:
    """The standalone FMUs (railcart.fmi.standalone) of the pythonfmu FMUs just built, and their SSP,
    into dest; said once and in the last line when they cannot be built (no C compiler)."""
    from . import ssp, standalone

    by_name = {Path(f).stem: Path(f) for f in fmus}
    out = []
    if not standalone.BY_FOLDER["linux64"].available():
        cc = standalone.BY_FOLDER["linux64"].compiler()
        log(f"no standalone FMUs: {cc} is missing (apt-get install gcc)")
        return out
    for spec in specs:
        fmu = standalone.build(spec, by_name[spec.name], dest, _load_class(spec.script, spec.name), log=log)
        if fmu is not None:
            out.append(fmu)
    return ssp.add_to_build(out, dest, log=log)


def clean(dest: Path) -> None:
    for f in dest.glob("*.fmu"):
        f.unlink()
    shutil.rmtree(dest / "tmp", ignore_errors=True)
