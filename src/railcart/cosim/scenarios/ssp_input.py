"""An SSP as the input of a run: ``railcart simulate build/RailCartSystem.ssp`` (and a study's base).

``read(path, folder)`` turns a System Structure and Parameterization (SSP 1.0) into what the master
runs: a ``Scenario`` and the FMU files, written into ``folder`` as ``RailCart.fmu`` and
``MotorCharacteristic.fmu`` (the SSP's own FMUs: the standalone SSP runs the standalone FMUs).
Read with the standard library (zipfile, xml.etree); accepted are

- an ``.ssp`` archive, an unpacked SSP folder (with ``SystemStructure.ssd``) or an ``.ssd`` file;
- components ``cart`` (model RailCart) and ``travel``, ``hoist`` (model MotorCharacteristic), the
  master's instance names (``railcart.system.PARTS``); the FMU of a component inside the archive,
  else a file relative to the SSP's folder; an FMU is known by its modelName, its variables the
  master uses are checked, and both drives must use the same MotorCharacteristic file;
- connections: those of ``railcart.system.CONNECTIONS``, both of each drive present;
- parameter bindings: ``.ssv`` files (in the archive or beside it) or inline parameter sets, of a
  component (names as the FMU's) or of the system (``cart.m2``, ``travel.lambda_k``), with
  ``ssv:Real/Integer/Boolean/String``; a Real with a ``unit`` other than the variable's is converted
  with the SSP's unit definitions (``ssc:Unit``, else the FMU's) when both have the same base units,
  else refused;
- ``DefaultExperiment``: startTime 0, stopTime; the step from the OSP or OMSimulator annotation.

The values become a scenario (the format of examples/scenarios/): cart parameters and settings to
``[cart]`` (W given as the FMU would keep it), start values ``q[i]``, ``dq[i]`` to ``[initial]``, the
motor parameters to ``[motors.<role>]`` (every one: the set's, else the FMU's start), and the
inputs no connection drives (the brakes M1st, M2st, the motors' direction) to a schedule entry
``ssp start`` at t = 0 s, each by its scenario name (``railcart.cosim.scenarios.address``, as ``--set`` and
study files name them). The result is validated as a scenario file is. Every refusal is one
``SSPError`` naming the file, the component and the value.
"""

from __future__ import annotations

import difflib
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree import ElementTree as ET

from railcart.cosim.scenarios.address import resolve
from railcart.cosim.scenarios.scenario import (
    CART_SETTINGS,
    CART_START,
    Scenario,
    ScenarioError,
    name_problem,
    parse,
)
from railcart.fmi import ssp as ssp_out
from railcart.physics import motor
from railcart.physics import parameters as par
from railcart.system import (
    BRAKE,
    CART,
    CART_INPUTS,
    CONNECTIONS,
    DRIVES,
    MODELS,
    MOTOR_INPUTS,
    MOTOR_OUTPUTS,
    PARTS,
    SHAFT,
)

NS = ssp_out.NS
SSD = "SystemStructure.ssd"
SUFFIXES = (".ssp", ".ssd", ".ssv")
ENTRY = "ssp start"  # the schedule entry of the start values of the unconnected inputs
_MODEL_OF = {p.name: p.model for p in PARTS}
_PRESET_OF = {p.name: p.preset for p in PARTS}
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SSPError(ScenarioError):
    """An SSP the master cannot run; the message names the file, the component and the value."""


def is_system(path: str | Path) -> bool:
    """Whether a simulate argument is an SSP (.ssp, .ssd, .ssv or a folder with SystemStructure.ssd)."""
    p = Path(path)
    return p.suffix.lower() in SUFFIXES or (p.is_dir() and (p / SSD).is_file())


@dataclass
class System:
    """An SSP read for the master: the scenario, its data (a scenario file's), the FMU files."""

    path: Path
    scenario: Scenario
    data: dict
    fmus: dict[str, Path]  # model -> FMU file (in the folder given to read)
    folder: Path


# ---- the files of an SSP ------------------------------------------------------------------------
class _Source:
    """The members of an archive or an unpacked folder; files beside it (relative paths)."""

    def __init__(self, path: Path):
        self.path = path
        self.zip: zipfile.ZipFile | None = None
        if path.is_dir():
            self.root = path
        elif path.suffix.lower() == ".ssd":
            self.root = path.parent
        else:
            try:
                self.zip = zipfile.ZipFile(path)
            except (OSError, zipfile.BadZipFile) as exc:
                raise SSPError(f"{path}: not an SSP archive (a zip file): {exc}") from None
            self.root = path.parent
        self.ssd_name = path.name if path.suffix.lower() == ".ssd" else SSD

    def read(self, name: str, what: str) -> tuple[bytes, str]:
        """(content, where it was found) of a member, else of a file relative to the SSP's folder."""
        rel = str(PurePosixPath(name.removeprefix("file:").lstrip("/") if name.startswith("file:")
                                else name))
        rel = rel.removeprefix("./")
        if self.zip is not None:
            try:
                return self.zip.read(rel), f"{self.path}:{rel}"
            except KeyError:
                pass
        absolute = Path(name.removeprefix("file://")) if name.startswith("file:") else None
        for cand in (self.root / rel, absolute):
            if cand is not None and cand.is_file():
                return cand.read_bytes(), str(cand)
        inside = f"neither in {self.path} nor at {self.root / rel}" if self.zip is not None else \
            f"not at {self.root / rel}"
        raise SSPError(f"{self.path}: {what} {name!r} is {inside}")


def _xml(data: bytes, where: str) -> ET.Element:
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise SSPError(f"{where}: not valid XML: {exc}") from None


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# ---- units -----------------------------------------------------------------------------------
def _units(el: ET.Element | None) -> dict[str, tuple[tuple[int, ...], float, float]]:
    """ssc:Unit definitions under el: name -> (base exponents, factor, offset)."""
    out = {}
    if el is None:
        return out
    for u in el.iter(_q("ssc", "Unit")):
        b = u.find(_q("ssc", "BaseUnit"))
        attrs = b.attrib if b is not None else {}
        exps = tuple(int(attrs.get(k, 0)) for k in _BASE)
        out[u.get("name")] = (exps, float(attrs.get("factor", 1.0)), float(attrs.get("offset", 0.0)))
    return out


def _fmu_units(md) -> dict[str, tuple[tuple[int, ...], float, float]]:
    out = {}
    for u in md.unitDefinitions:
        b = u.baseUnit
        exps = tuple(int(getattr(b, k) or 0) if b is not None else 0 for k in _BASE)
        out[u.name] = (exps, float(b.factor) if b is not None else 1.0,
                       float(b.offset) if b is not None else 0.0)
    return out


def convert(value: float, unit: str, target: str, units: dict, where: str) -> float:
    """value in unit as a value in target, by the definitions units (name -> (exponents, factor,
    offset)); SSPError when a unit is not defined or the base units differ."""
    if unit == target:
        return value
    for u in (unit, target):
        if u not in units:
            raise SSPError(f"{where}: unit {u!r} has no definition in the SSP (ssc:Unit) or the FMU; "
                           f"give the value in {target!r}")
    (ea, fa, oa), (eb, fb, ob) = units[unit], units[target]
    if ea != eb:
        raise SSPError(f"{where}: unit {unit!r} is not a unit of the variable's quantity ({target!r}); "
                       f"give the value in {target!r}")
    return (value * fa + oa - ob) / fb


# ---- reading ---------------------------------------------------------------------------------
def read(path: str | Path, folder: str | Path, base: str | Path | None = None) -> System:
    """The SSP at path as a scenario and FMU files written into folder.

    A ``.ssv`` alone is a parameter set of the system (names ``cart.m2``, ``travel.lambda_k``)
    applied on top of the SSP base (the build's RailCartSystem.ssp; required then)."""
    path = Path(path)
    if not path.exists():
        raise SSPError(f"{path}: no such SSP file")
    folder = Path(folder)
    extra = None
    if path.suffix.lower() == ".ssv":
        if base is None:
            from railcart import paths

            base = paths.build_dir() / ssp_out.ARCHIVE
        extra = path
        path = Path(base)
        if not path.exists():
            raise SSPError(f"{path}: no such SSP (the system for the parameter set {extra}); "
                           "run railcart build first")
    src = _Source(path)
    ssd_bytes, where = src.read(src.ssd_name, "the system structure")
    root = _xml(ssd_bytes, where)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise SSPError(f"{where}: not an SSP 1.0 system structure (root element {root.tag})")
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise SSPError(f"{where}: has no ssd:System")
    units = _units(root.find(_q("ssd", "Units")))

    # components and their FMUs
    comps: dict[str, ET.Element] = {}
    elements = system.find(_q("ssd", "Elements"))
    for el in list(elements) if elements is not None else []:
        name = el.get("name", "?")
        if el.tag != _q("ssd", "Component"):
            raise SSPError(f"{where}: element {name!r} ({el.tag.split('}')[-1]}): the master runs only "
                           "components (no nested systems or signal dictionaries)")
        if name not in _MODEL_OF:
            raise SSPError(f"{where}: component {name!r}: the master's components are "
                           f"{', '.join(_MODEL_OF)} (the cart and its drives)")
        typ = el.get("type", "application/x-fmu-sharedlibrary")
        if typ != "application/x-fmu-sharedlibrary":
            raise SSPError(f"{where}: component {name!r} is of type {typ!r}, not an FMU")
        implementation = el.get("implementation", "any")
        if implementation not in ("any", "CoSimulation"):
            raise SSPError(f"{where}: component {name!r} has implementation = {implementation!r}: the master "
                           "runs the FMUs as co-simulation (CoSimulation or any)")
        comps[name] = el
    if CART not in comps:
        raise SSPError(f"{where}: has no component {CART!r} (RailCart.fmu)")
    folder.mkdir(parents=True, exist_ok=True)
    fmus: dict[str, Path] = {}
    blobs: dict[str, tuple[bytes, str]] = {}
    mds: dict[str, Any] = {}
    for name, el in comps.items():
        source = el.get("source")
        if not source:
            raise SSPError(f"{where}: component {name!r} has no source (its FMU)")
        blob, found = src.read(source, f"component {name!r}: its FMU")
        model = _MODEL_OF[name]
        if model in blobs:
            if blobs[model][0] != blob:
                raise SSPError(f"{where}: components use different {model} FMUs ({blobs[model][1]} and "
                               f"{found}): the master runs one {model}.fmu for both drives")
            continue
        target = folder / f"{model}.fmu"
        target.write_bytes(blob)
        md = _model_description(target, found)
        if md.modelName != model:
            raise SSPError(f"{where}: component {name!r}: {found} is the FMU of model {md.modelName!r} "
                           f"(guid {md.guid}), not {model}: not an FMU of the railcart system "
                           f"({', '.join(MODELS)})")
        _check_interface(md, model, name, found)
        blobs[model], fmus[model], mds[model] = (blob, found), target, md

    # connections
    connections = set()
    conns = system.find(_q("ssd", "Connections"))
    for c in list(conns) if conns is not None else []:
        key = ((c.get("startElement"), c.get("startConnector")), (c.get("endElement"), c.get("endConnector")))
        shown = f"{key[0][0]}.{key[0][1]} -> {key[1][0]}.{key[1][1]}"
        if key not in CONNECTIONS:
            known = ", ".join(f"{a}.{b} -> {c_}.{d}" for (a, b), (c_, d) in CONNECTIONS)
            raise SSPError(f"{where}: connection {shown}: the master does not make it (it connects {known})")
        if any(child.tag.endswith("Transformation") for child in c):
            raise SSPError(f"{where}: connection {shown}: the master passes values unchanged (no "
                           "transformation)")
        connections.add(key)
    for role in DRIVES:
        mine = [k for k in CONNECTIONS if role in (k[0][0], k[1][0])]
        present = [k for k in mine if k in connections]
        if role in comps and len(present) != len(mine):
            missing = next(k for k in mine if k not in connections)
            raise SSPError(f"{where}: component {role!r} lacks the connection {missing[0][0]}."
                           f"{missing[0][1]} -> {missing[1][0]}.{missing[1][1]} (the master connects both of "
                           "a drive)")

    # parameter values: name -> (value, where) per component
    values: dict[str, dict[str, tuple[Any, str]]] = {name: {} for name in comps}
    for name, el in comps.items():
        for binding in el.iter(_q("ssd", "ParameterBinding")):
            _binding(binding, src, name, comps, mds, units, values, where)
    top = system.find(_q("ssd", "ParameterBindings"))
    for binding in list(top) if top is not None else []:
        _binding(binding, src, None, comps, mds, units, values, where)
    if extra is not None:
        _parameter_set(_xml(extra.read_bytes(), str(extra)), str(extra), "", None, comps, mds, units,
                       values)

    data = _scenario_data(system, root, comps, mds, values, where)
    try:
        sc = parse(data, Path(str(extra or path)))
    except ScenarioError as exc:
        raise SSPError(str(exc)) from None
    return System(Path(extra or path), sc, data, fmus, folder)


def _model_description(fmu: Path, found: str):
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # noqa: BLE001 - anything fmpy cannot read is not an FMU for us
        raise SSPError(f"{found}: not an FMU fmpy can read: {exc}") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise SSPError(f"{found}: the master runs FMI 2.0 co-simulation FMUs (this one: FMI {md.fmiVersion}"
                       f"{', co-simulation' if md.coSimulation else ', no co-simulation'})")
    return md


def _check_interface(md, model: str, component: str, found: str) -> None:
    """The variables the master sets and reads, with their causality."""
    by = {v.name: v.causality for v in md.modelVariables}
    need = {n: "input" for n in CART_INPUTS} if model == MODELS[0] else {n: "input" for n in MOTOR_INPUTS}
    if model == MODELS[0]:
        need.update({w: "output" for w, _ in SHAFT.values()})
    else:
        need.update({n: "output" for n in MOTOR_OUTPUTS})
    for n, causality in need.items():
        if by.get(n) != causality:
            raise SSPError(f"{found} (component {component!r}): has no {causality} {n!r}, which the master "
                           f"uses: not the {model} FMU of this railcart")


def _binding(binding, src: _Source, component, comps, mds, units, values, where) -> None:
    prefix = binding.get("prefix", "")
    source = binding.get("source")
    if source:
        data, found = src.read(source, f"parameter set of {component or 'the system'}")
        el = _xml(data, found)
    else:
        inline = binding.find(_q("ssd", "ParameterValues"))
        el = inline.find(_q("ssv", "ParameterSet")) if inline is not None else None
        if el is None:
            return
        found = f"{where} (parameter binding of {component or 'the system'})"
    _parameter_set(el, found, prefix, component, comps, mds, units, values)


def _parameter_set(el: ET.Element, found: str, prefix: str, component, comps, mds, units, values) -> None:
    if el.tag != _q("ssv", "ParameterSet"):
        raise SSPError(f"{found}: not an SSP parameter set (root element {el.tag})")
    known_units = {**units, **_units(el.find(_q("ssv", "Units")))}
    params = el.find(_q("ssv", "Parameters"))
    for p in list(params) if params is not None else []:
        name = p.get("name", "")
        if prefix and name.startswith(prefix):
            name = name[len(prefix):]
        comp = component
        if comp is None:
            head, dot, rest = name.partition(".")
            if not dot or head not in comps:
                raise SSPError(f"{found}: parameter {name!r}: a parameter set of the system names the "
                               f"component, e.g. cart.m2 or travel.lambda_k (components: {', '.join(comps)})")
            comp, name = head, rest
        md = mds[_MODEL_OF[comp]]
        var = next((v for v in md.modelVariables if v.name == name), None)
        label = f"{found}: {comp}.{name}"
        if var is None:
            close = difflib.get_close_matches(name, [v.name for v in md.modelVariables], n=3)
            hint = f"; did you mean {' or '.join(close)}?" if close else ""
            raise SSPError(f"{label}: {_MODEL_OF[comp]}.fmu has no variable {name!r}{hint}")
        typed = [c for c in p if c.tag.startswith("{" + NS["ssv"] + "}")]
        if len(typed) != 1:
            raise SSPError(f"{label}: give one value (ssv:Real, ssv:Integer, ssv:Boolean or ssv:String)")
        kind = typed[0].tag.split("}")[1]
        text = typed[0].get("value")
        want = "Integer" if var.type == "Enumeration" else var.type
        if kind != want:
            raise SSPError(f"{label}: is ssv:{kind}, but the FMU's variable is {var.type}")
        if text is None:
            raise SSPError(f"{label}: ssv:{kind} has no value")
        value = _value(kind, text, label)
        unit = typed[0].get("unit")
        if kind == "Real" and unit and var.unit and unit != var.unit:
            all_units = {**_fmu_units(md), **known_units}
            value = convert(value, unit, var.unit, all_units, f"{label} = {text} {unit}")
        elif kind == "Real" and unit and not var.unit and unit != "1":
            raise SSPError(f"{label} = {text} {unit}: the variable has no unit (a number of 1)")
        values[comp][name] = (value, f"{label}")


def _value(kind: str, text: str, label: str):
    try:
        if kind == "Real":
            x = float(text)
            if not math.isfinite(x):
                raise ValueError
            return x
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            low = text.strip().lower()
            if low not in ("true", "false", "1", "0"):
                raise ValueError
            return low in ("true", "1")
        return text
    except ValueError:
        raise SSPError(f"{label}: value {text!r} is not a finite {kind}") from None


def _scenario_data(system, root, comps, mds, values, where) -> dict:
    """The scenario file's data of the system."""
    name = system.get("name") or root.get("name") or "RailCartSystem"
    if name_problem(name):
        name = "RailCartSystem"
    sim: dict[str, Any] = {}
    de = root.find(_q("ssd", "DefaultExperiment"))
    if de is None or de.get("stopTime") is None:
        raise SSPError(f"{where}: has no DefaultExperiment stopTime (the end of the run, s)")
    start, stop = float(de.get("startTime", 0.0)), float(de.get("stopTime"))
    if start != 0.0:
        raise SSPError(f"{where}: DefaultExperiment startTime = {de.get('startTime')}: the master starts "
                       "at 0 s")
    sim["stop_time"] = stop
    step = None
    fixed = de.find(f".//{_q('osp', 'FixedStepAlgorithm')}")
    if fixed is not None and fixed.get("baseStepSize"):
        step = float(fixed.get("baseStepSize"))
    else:
        master = system.find(f".//{_q('oms', 'FixedStepMaster')}")
        if master is not None and master.get("stepSize"):
            step = float(master.get("stepSize"))
    if step is not None:
        sim["step"] = step

    data: dict[str, Any] = {"name": name, "description": system.get("description", ""), "simulation": sim,
                            "cart": {}, "initial": {}, "motors": {}, "schedule": [{"name": ENTRY, "at": 0.0}]}

    def change(address: str, value: Any) -> None:  # a value by its name (railcart.cosim.scenarios.address)
        resolve(address, data).set(data, value)

    cart_md = mds[MODELS[0]]
    cart_vars = {v.name: v for v in cart_md.modelVariables}
    driven = {(e, c) for _, (e, c) in CONNECTIONS if e in comps}
    brakes = {b: f"schedule.{ENTRY}.{role}_brake" for role, b in BRAKE.items()}
    for pname, (value, label) in values[CART].items():
        if pname in par.BY_NAME or pname in CART_SETTINGS:
            change(f"cart.{pname}", value)
        elif pname in CART_START:
            change(f"initial.{pname}", value)
        elif pname in brakes:
            change(brakes[pname], value)
        elif (CART, pname) in driven:
            raise SSPError(f"{label}: is an input driven by a connection; the master sets it")
        else:
            raise SSPError(f"{label}: is a {cart_vars[pname].causality} of RailCart.fmu, not a parameter or "
                           "start value the master sets")
    if "W" not in data["cart"]:  # the FMU keeps its W (the scenario would derive it from the masses)
        change("cart.W", float(cart_vars["W"].start))
    entry = data["schedule"][0]
    for role in DRIVES:
        if f"{role}_brake" not in entry:
            change(brakes[BRAKE[role]], float(cart_vars[BRAKE[role]].start or 0.0))
    for role in DRIVES:
        if role not in comps:
            continue
        md = mds[MODELS[1]]
        mvars = {v.name: v for v in md.modelVariables}
        change(f"motors.{role}.preset", _PRESET_OF[role] or next(iter(motor.PRESETS)))
        for pname in motor.PARAMETER_NAMES:
            var = mvars.get(pname)
            if var is not None and var.start is not None:
                change(f"motors.{role}.{pname}", _value("Integer" if var.type in ("Integer", "Enumeration")
                                                        else var.type, str(var.start), f"{role}.{pname}"))
        direction = int(mvars["direction"].start or 0)
        for pname, (value, label) in values[role].items():
            if pname in motor.PARAMETER_NAMES:
                change(f"motors.{role}.{pname}", value)
            elif pname == "direction":
                direction = int(value)
            elif (role, pname) in driven:
                raise SSPError(f"{label}: is an input driven by a connection; the master sets it")
            else:
                raise SSPError(f"{label}: is a {mvars[pname].causality} of MotorCharacteristic.fmu, not a "
                               "parameter or start value the master sets")
        table = data["motors"][role]
        if int(table.get("characteristic", motor.DEFAULT_CHARACTERISTIC)) != motor.TABLE:
            table.pop("table", None)  # unused (ssp.unused_parameters): the preset's text stays
        change(f"schedule.{ENTRY}.{role}", direction)
    return data


def describe(system: System) -> str:
    """One line: the components and where their FMUs come from."""
    sc = system.scenario
    drives = ", ".join(sc.drives())
    return (f"the system {sc.name} (cart with {drives or 'no drives'}), {sc.stop_time:g} s; its FMUs "
            f"{', '.join(f'{m}.fmu' for m in system.fmus)}, its parameter sets as scenario changes")


def scenario_data(path: str | Path) -> dict:
    """The scenario file's data of an SSP (``read`` without keeping its FMUs)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="railcart-ssp-") as folder:
        return read(path, folder).data


def own_fmus(path: str | Path | None) -> bool:
    """Whether a base scenario's path is an SSP that brings its FMUs (not an .ssv, not a file)."""
    return path is not None and is_system(path) and Path(path).suffix.lower() != ".ssv"
