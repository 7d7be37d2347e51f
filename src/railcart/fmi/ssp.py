"""The cart with both motors as a system for other hosts: SSP archive and OSP system structure.

``railcart build`` (``builder.build_all``) ends with ``add_to_build``, which writes
``build/RailCartSystem.ssp`` (System Structure and Parameterization 1.0):

    SystemStructure.ssd            components cart, travel, hoist; connectors with units;
                                   connections; DefaultExperiment with the OSP step annotation
    resources/RailCart.fmu         the FMUs of the same build
    resources/MotorCharacteristic.fmu
    resources/<component>.ssv      parameter set "defaults" per component

The system is the one the co-simulation master runs (``railcart.cosim.engine.master``):

    cart.dq[1] -> travel.w,  travel.M -> cart.M1      (travel drive)
    cart.dq[5] -> hoist.w,   hoist.M  -> cart.M2      (hoist drive)

Parameter set "defaults": every parameter of the cart at the FMU's default, the
motors at the presets ``travel_kloss`` and ``hoist_kloss`` (``railcart.physics.motor``),
and the start values of the inputs no connection drives (``OPERATING_STATE``): both
motors switched on (travel forward, hoist lifting), both brakes released. A schedule
that switches them (a scenario) is not part of SSP 1.0: hosts take it separately
(``ecos_scenario``, ``libcosim_scenario``; see docs/hosts.md).

Connectors: the connected inputs and every output (the hosts record connectors).
The unconnected inputs (M1st, M2st, direction) have no connector because fmpy's SSP
runner requires a connection for every input connector; SSP requires connectors
only for the variables that connections reference, and parameter bindings address
FMU variables by name.

Tool annotations (SSP 1.0 allows them; other tools skip them):

    System/Annotations              org.openmodelica: OMSimulator's system type and master
                                    (oms:FixedStepMaster "oms-ma", the step, the cart's tolerance);
                                    without it OMSimulator (3.0) finds no system type and fails
                                    ("[NewSystem] internal error")
    DefaultExperiment/Annotations   com.opensimulationplatform: the step for ecos and libcosim

String parameters: OMSimulator (3.0) reads only Real, Integer and Boolean values from an .ssv
(an ssv:String gives "Unknown ParameterBinding-type" and the FMU keeps its default). The
motors' ``table`` (String) is therefore written only for a part whose characteristic uses it
(``motor.TABLE``); the system's presets are Kloss's, so its parameter sets hold no String and
every host sets the same values.

Prefixes are fixed (ssd:, ssc:, ssv:, osp:, oms:): ecos, libcosim and OMSimulator (pugixml)
match element names literally.

``System.osp`` writes the same system as an ``OspSystemStructure.xml`` for libcosim (shipped as
crosscheck/RailCartSystem/OspSystemStructure.xml). What the other hosts need beyond the system
(schedules as time events, their scenario and CSV files) is host translation, in
crosscheck/host_files.py beside the host scripts.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from railcart.files import write_bytes
from railcart.system import CONNECTIONS, DEFAULT_STEP, MODELS, OPERATING_STATE, PARTS, Part

SYSTEM_NAME = "RailCartSystem"
ARCHIVE = f"{SYSTEM_NAME}.ssp"
PARAMETER_SET = "defaults"
STOP_TIME = 20.0  # s, DefaultExperiment

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OMS_ANNOTATION = "org.openmodelica"  # the annotation type OMSimulator reads (ssd/Tags.cpp)
OMS_MASTER = "oms-ma"  # OMSimulator's fixed-step master of a weakly coupled (co-simulation) system
OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
ECOS_SCENARIO_NS = "http://github.com/Ecos-platform/libecos/resources/schema/ScenarioConfig"


@dataclass(frozen=True)
class Value:
    """A start value of an FMU variable (a parameter binding, an OSP initial value)."""

    name: str
    type: str  # Real, Integer, Boolean, String
    value: float | int | bool | str
    unit: str | None = None

    def literal(self) -> str:
        if self.type == "Real":
            return repr(float(self.value))
        if self.type == "Integer":
            return str(int(self.value))
        if self.type == "Boolean":
            return "true" if _as_bool(self.value) else "false"
        return str(self.value)


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str  # input, output
    type: str
    unit: str | None = None


@dataclass
class Component:
    """One component of an SSD: its FMU (source inside the SSP), connectors and start values."""

    name: str
    source: str  # e.g. resources/RailCart.fmu
    fmu: Path
    connectors: list[Connector]
    values: list[Value]
    description: str = ""


@dataclass
class System:
    """What an SSP holds: components, connections, units, default experiment."""

    name: str
    components: list[Component]
    connections: list[tuple[tuple[str, str], tuple[str, str]]] = field(default_factory=list)
    description: str = ""
    start_time: float = 0.0
    stop_time: float = STOP_TIME
    step: float = DEFAULT_STEP  # s (railcart.system)
    parameter_set: str = PARAMETER_SET
    units: dict[str, tuple[dict[str, int], float]] = field(default_factory=dict)
    tolerance: float | None = None  # relative tolerance OMSimulator passes to fmi2SetupExperiment

    def component(self, name: str) -> Component:
        return next(c for c in self.components if c.name == name)

    # -- files ---------------------------------------------------------------------------
    def files(self) -> dict[str, bytes]:
        """Archive member name -> content."""
        out = {"SystemStructure.ssd": self.ssd()}
        for c in self.components:
            if c.values:
                out[self.ssv_name(c)] = self.ssv(c)
            out.setdefault(c.source, Path(c.fmu).read_bytes())
        return dict(sorted(out.items()))

    def write(self, path: str | Path) -> Path:
        """An SSP archive (``*.ssp``) or, for any other path, an unpacked SSP folder."""
        path = Path(path)
        files = self.files()
        if path.suffix == ".ssp":
            buf = io.BytesIO()
            with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
                for name, data in files.items():
                    z.writestr(name, data)
            write_bytes(path, buf.getvalue())  # whole or not at all (railcart.files)
        else:
            for name, data in files.items():
                write_bytes(path / name, data)
        return path

    @staticmethod
    def ssv_name(c: Component) -> str:
        return f"resources/{c.name}.ssv"

    # -- SystemStructure.ssd -------------------------------------------------------------------
    def ssd(self) -> bytes:
        _register()
        root = ET.Element(_q("ssd", "SystemStructureDescription"),
                          {"version": "1.0", "name": self.name, "generationTool": _tool()})
        system = ET.SubElement(root, _q("ssd", "System"), {"name": self.name})
        if self.description:
            system.set("description", self.description)
        elements = ET.SubElement(system, _q("ssd", "Elements"))
        used_units = set()
        for c in self.components:
            attrs = {"name": c.name, "type": "application/x-fmu-sharedlibrary", "source": c.source}
            if c.description:
                attrs["description"] = c.description
            comp = ET.SubElement(elements, _q("ssd", "Component"), attrs)
            if c.connectors:
                conns = ET.SubElement(comp, _q("ssd", "Connectors"))
                for k in c.connectors:
                    el = ET.SubElement(conns, _q("ssd", "Connector"), {"name": k.name, "kind": k.kind})
                    typ = ET.SubElement(el, _q("ssc", k.type))
                    if k.unit and k.type == "Real":
                        typ.set("unit", k.unit)
                        used_units.add(k.unit)
            if c.values:
                bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
                ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                              {"type": "application/x-ssp-parameter-set", "source": self.ssv_name(c)})
        if self.connections:
            connections = ET.SubElement(system, _q("ssd", "Connections"))
            for (se, sc), (ee, ec) in self.connections:
                ET.SubElement(connections, _q("ssd", "Connection"), {
                    "startElement": se, "startConnector": sc, "endElement": ee, "endConnector": ec})
        self._oms_annotation(system)
        if used_units:
            self._units(ET.SubElement(root, _q("ssd", "Units")), used_units)
        de = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                           {"startTime": repr(self.start_time), "stopTime": repr(self.stop_time)})
        ann = ET.SubElement(ET.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                            {"type": "com.opensimulationplatform"})
        alg = ET.SubElement(ann, _q("osp", "Algorithm"))
        ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(self.step)})
        return pretty_xml(root)

    def _oms_annotation(self, system: ET.Element) -> None:
        """OMSimulator's system annotation: a weakly coupled system (FMI co-simulation) with its
        fixed-step master. OMSimulator takes the system type from nothing else, and reads only the
        first ssc:Annotation of the System's Annotations (System.cpp, Model::getSystemType)."""
        ann = ET.SubElement(ET.SubElement(system, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                            {"type": OMS_ANNOTATION})
        info = ET.SubElement(ET.SubElement(ann, _q("oms", "Annotations")), _q("oms", "SimulationInformation"))
        master = {"description": OMS_MASTER, "stepSize": repr(self.step)}
        if self.tolerance is not None:
            master["relativeTolerance"] = repr(float(self.tolerance))
        ET.SubElement(info, _q("oms", "FixedStepMaster"), master)

    def ssv(self, c: Component) -> bytes:
        _register()
        root = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": self.parameter_set})
        params = ET.SubElement(root, _q("ssv", "Parameters"))
        used_units = set()
        for v in c.values:
            p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": v.name})
            attrs = {"value": v.literal()}
            if v.type == "Real" and v.unit:
                attrs["unit"] = v.unit
                used_units.add(v.unit)
            ET.SubElement(p, _q("ssv", v.type), attrs)
        if used_units:
            self._units(ET.SubElement(root, _q("ssv", "Units")), used_units)
        return pretty_xml(root)

    def _units(self, parent: ET.Element, names: Iterable[str]) -> None:
        for name in sorted(names):
            exps, factor = self.units.get(name, ({}, 1.0))
            unit = ET.SubElement(parent, _q("ssc", "Unit"), {"name": name})
            attrs = {k: str(v) for k, v in exps.items()}
            if factor != 1.0:
                attrs["factor"] = repr(float(factor))
            ET.SubElement(unit, _q("ssc", "BaseUnit"), attrs)

    # -- OspSystemStructure.xml -------------------------------------------------------------
    def osp(self, sources: Mapping[str, str] | None = None) -> bytes:
        """The same system for libcosim; sources: component -> FMU URI (default: component.source)."""
        root = ET.Element("OspSystemStructure", {"xmlns": OSP_NS, "version": "0.1"})
        ET.SubElement(root, "StartTime").text = repr(self.start_time)
        ET.SubElement(root, "BaseStepSize").text = repr(self.step)
        ET.SubElement(root, "Algorithm").text = "fixedStep"
        sims = ET.SubElement(root, "Simulators")
        for c in self.components:
            src = (sources or {}).get(c.name, c.source)
            sim = ET.SubElement(sims, "Simulator", {"name": c.name, "source": src})
            if c.values:
                ivs = ET.SubElement(sim, "InitialValues")
                for v in c.values:
                    iv = ET.SubElement(ivs, "InitialValue", {"variable": v.name})
                    ET.SubElement(iv, v.type, {"value": v.literal()})
        if self.connections:
            conns = ET.SubElement(root, "Connections")
            for (se, sc), (ee, ec) in self.connections:
                vc = ET.SubElement(conns, "VariableConnection")
                ET.SubElement(vc, "Variable", {"simulator": se, "name": sc})
                ET.SubElement(vc, "Variable", {"simulator": ee, "name": ec})
        return pretty_xml(root)


# ---- the cart system ---------------------------------------------------------------------
def _variables(fmu: Path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return md, {v.name: v for v in md.modelVariables}


def _start(var) -> float | int | bool | str:
    if var.type == "Real":
        return float(var.start)
    if var.type in ("Integer", "Enumeration"):
        return int(var.start)
    if var.type == "Boolean":
        return _as_bool(var.start)
    return "" if var.start is None else str(var.start)


def _as_bool(x) -> bool:
    if isinstance(x, str):
        return x.strip().lower() in ("true", "1")
    return bool(x)


def unused_parameters(part: Part, values: Mapping[str, object]) -> set[str]:
    """Parameters of a part its model does not read with these values: a motor's ``table``
    unless its characteristic is ``motor.TABLE`` (the only String parameter of the FMUs)."""
    from railcart.physics import motor

    if part.model == "MotorCharacteristic" and "table" in values:
        if int(values.get("characteristic", motor.DEFAULT_CHARACTERISTIC)) != motor.TABLE:
            return {"table"}
    return set()


def default_values(part: Part, fmu: Path) -> list[Value]:
    """Parameters (FMU defaults, or the part's motor preset) and the operating state of a part.

    Parameters the part does not use (``unused_parameters``) are left out: the FMU keeps its
    default, and the parameter set holds no String a host cannot read (OMSimulator)."""
    from railcart.physics import motor

    _, by_name = _variables(fmu)
    preset = motor.PRESETS[part.preset].values if part.preset else {}
    unknown = set(preset) - set(by_name)
    if unknown:
        raise ValueError(f"{part.name}: preset {part.preset!r} sets {sorted(unknown)}, which {fmu.name} "
                         "does not have")
    chosen = {name: (preset[name] if name in preset else _start(var)) for name, var in by_name.items()
              if var.causality == "parameter"}
    skip = unused_parameters(part, chosen)
    out = []
    for name, value in chosen.items():
        if name not in skip:
            var = by_name[name]
            out.append(Value(name, var.type, value, var.unit))
    for name, value in OPERATING_STATE.get(part.name, {}).items():
        var = by_name[name]
        if var.causality != "input":
            raise ValueError(f"{part.name}.{name} is not an input of {fmu.name}")
        out.append(Value(name, var.type, value, var.unit))
    return out


def connectors(part: Part, fmu: Path, connections=CONNECTIONS) -> list[Connector]:
    """Connected inputs and every output of a part."""
    _, by_name = _variables(fmu)
    driven = {ec for _, (ee, ec) in connections if ee == part.name}
    out = []
    for name, var in by_name.items():
        if (var.causality == "input" and name in driven) or var.causality == "output":
            out.append(Connector(name, var.causality, var.type, var.unit))
    missing = driven - {c.name for c in out}
    if missing:
        raise ValueError(f"{part.name}: {sorted(missing)} are not inputs of {fmu.name}")
    return out


def unit_table(fmus: Iterable[Path]) -> dict[str, tuple[dict[str, int], float]]:
    """Unit definitions of the FMUs (name -> (base unit exponents, factor))."""
    from fmpy import read_model_description

    units = {}
    for fmu in fmus:
        for u in read_model_description(str(fmu)).unitDefinitions:
            b = u.baseUnit
            exps = {k: getattr(b, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                    if b is not None and getattr(b, k)}
            units[u.name] = (exps, float(b.factor) if b is not None else 1.0)
    return units


def cart_system(fmus: Mapping[str, Path]) -> System:
    """The cart with both motors (PARTS, CONNECTIONS, defaults) from the FMUs model -> path."""
    missing = [m for m in MODELS if m not in fmus]
    if missing:
        raise FileNotFoundError(f"the cart system needs {', '.join(missing)}.fmu")
    comps = []
    for part in PARTS:
        fmu = Path(fmus[part.model])
        comps.append(Component(part.name, f"resources/{part.model}.fmu", fmu, connectors(part, fmu),
                               default_values(part, fmu), part.description))
    cart = next(c for c in comps if c.name == "cart")
    tolerance = next((float(v.value) for v in cart.values if v.name == "default_tolerance"), None)
    return System(SYSTEM_NAME, comps, list(CONNECTIONS),
                  description="RailCart with its travel and hoist drives (railcart.fmi.ssp)",
                  units=unit_table(fmus[m] for m in MODELS), tolerance=tolerance)


def single(fmu: str | Path, instance: str, values: Mapping[str, float | int | bool | str]) -> System:
    """One FMU with start values and no connections: a host without an input file or parameter
    option (``ecos simulate``) gets its parameters and initial inputs through the parameter set."""
    fmu = Path(fmu)
    _, by_name = _variables(fmu)
    vals = [Value(n, by_name[n].type, v, by_name[n].unit) for n, v in values.items()]
    outs = [Connector(n, "output", v.type, v.unit) for n, v in by_name.items() if v.causality == "output"]
    comp = Component(instance, f"resources/{fmu.name}", fmu, outs, vals)
    return System(fmu.stem, [comp], units=unit_table([fmu]))


def add_to_build(fmus: list[Path], dest: Path, log=print) -> list[Path]:
    """Called at the end of builder.build_all: writes dest/RailCartSystem.ssp; returns fmus."""
    by_model = {Path(f).stem: Path(f) for f in fmus}
    if not all(m in by_model for m in MODELS):
        log(f"{ARCHIVE} not written: it needs {' and '.join(m + '.fmu' for m in MODELS)}")
        return fmus
    path = cart_system(by_model).write(Path(dest) / ARCHIVE)
    log(f"built {path}")
    return fmus


# ---- XML helpers ---------------------------------------------------------------------------
def _register() -> None:
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _tool() -> str:
    try:
        from importlib.metadata import version

        return f"railcart {version('railcart')}"
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "railcart"


def pretty_xml(root: ET.Element) -> bytes:
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")
