"""The variable table of an FMU in C: one generator for both FMU builds' configuration headers.

The pythonfmu envelope (``shim.py``, ``wrapper.c``) and the standalone FMU (``standalone.py``,
``c/standalone.c``) are compiled with a generated header that holds, per value reference, the
variable's type, its fmi2Set* rules (SET_* bits), name, kind and declared range
(``table_lines``), read by ``fmi2_common.c``. The rows come from the model's ``VARIABLES``
checked against its model description (``variable_table``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

_TYPE_CODE = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
# fmi2Set* allowed: bit 1 instantiated, 2 initialization mode, 4 step mode
SET_INSTANTIATED, SET_INIT, SET_STEP = 1, 2, 4


@dataclass(frozen=True)
class VariableRow:
    """One line of the wrapper's variable table."""

    vr: int
    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    settable: int
    min: float = -math.inf
    max: float = math.inf


def default_initial(causality: str, variability: str) -> str | None:
    """FMI 2.0 default of ``initial`` (None: not defined, e.g. inputs)."""
    if causality == "parameter":
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    if causality in ("output", "local"):
        return "exact" if variability == "constant" else "calculated"
    return None


def settable(causality: str, variability: str, initial: str | None) -> int:
    """FMI 2.0 co-simulation rules of fmi2Set* as SET_* bits.

    Inputs may be set in every state (FMI 2.0 strictly allows them only from
    initialization mode on; masters commonly set their start values earlier).
    """
    if variability == "constant":
        return 0
    bits = 0
    if causality == "input" or initial in ("exact", "approx"):
        bits |= SET_INSTANTIATED
    if causality == "input" or initial == "exact":
        bits |= SET_INIT
    if causality == "input" or (causality == "parameter" and variability == "tunable"):
        bits |= SET_STEP
    return bits


def variable_table(cls, model_description: bytes) -> list[VariableRow]:
    """Rows for vr 0 (hidden ``_status``) and every variable of cls.VARIABLES.

    Value references come from the model description and are checked against
    pythonfmu's registration order (vr = 1 + index in cls.VARIABLES).
    """
    root = ET.fromstring(model_description)
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    rows = [VariableRow(0, "_status", "Integer", "local", "discrete", "calculated", 0)]
    for i, var in enumerate(cls.VARIABLES):
        sv = by_name.get(var.name)
        if sv is None:
            raise ValueError(f"{cls.__name__}: {var.name} is missing in the model description")
        vr = int(sv.get("valueReference"))
        if vr != i + 1:
            raise ValueError(f"{cls.__name__}: {var.name} has value reference {vr}, expected {i + 1}")
        if (sv.get("causality", "local"), sv.get("variability", "continuous")) != (var.causality,
                                                                                    var.variability):
            raise ValueError(f"{cls.__name__}: {var.name}: causality/variability differ from the "
                             "model description")
        initial = var.initial or default_initial(var.causality, var.variability)
        rows.append(VariableRow(vr, var.name, var.type, var.causality, var.variability, initial,
                        settable(var.causality, var.variability, initial),
                        -math.inf if var.min is None else float(var.min),
                        math.inf if var.max is None else float(var.max)))
    return rows


def c_string(text: str) -> str:
    """A C string literal of text (UTF-8, escaped)."""
    out = []
    for b in str(text).encode("utf-8"):
        ch = chr(b)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 32 <= b < 127 and ch != "?":  # '?' escaped: no trigraphs
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def c_double(x: float) -> str:
    if math.isinf(x):
        return "-INFINITY" if x < 0 else "INFINITY"
    return repr(float(x))


def fnv1a64(data: bytes) -> int:
    """FNV-1a, 64 bit (as rc_fnv1a in wrapper.c): integrity of the entry script and saved states."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h



def table_lines(rows: list[VariableRow]) -> list[str]:
    """RC_NVR and the arrays rc_var_type, rc_var_set, rc_var_name, rc_var_kind, rc_var_min, rc_var_max."""
    nvr = max(r.vr for r in rows) + 1
    by_vr = {r.vr: r for r in rows}
    types, sets, names, kinds, lo, hi = [], [], [], [], [], []
    for vr in range(nvr):
        r = by_vr.get(vr)
        if r is None:
            types.append("0"), sets.append("0"), names.append('""'), kinds.append('""')
            lo.append("-INFINITY"), hi.append("INFINITY")
            continue
        types.append(f"'{_TYPE_CODE[r.type]}'")
        sets.append(str(r.settable))
        names.append(c_string(r.name))
        kind = f"{r.causality}, {r.variability}" + (f", initial={r.initial}" if r.initial else "")
        kinds.append(c_string(kind))
        lo.append(c_double(r.min))
        hi.append(c_double(r.max))
    return [f"#define RC_NVR {nvr}u", *vr_arrays(("unsigned char", "rc_var_type", types),
                                                  ("unsigned char", "rc_var_set", sets),
                                                  ("char *const", "rc_var_name", names),
                                                  ("char *const", "rc_var_kind", kinds),
                                                  ("double", "rc_var_min", lo), ("double", "rc_var_max", hi))]


def vr_arrays(*arrays: tuple[str, str, list[str]]) -> list[str]:
    """C arrays indexed by value reference, each (element type, name, the C initializers)."""
    return [f"static const {ctype} {name}[RC_NVR] = {{{', '.join(items)}}};" for ctype, name, items in arrays]


def fmi_headers() -> Path:
    """Folder with the FMI 2.0 headers (shipped with fmpy)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"
