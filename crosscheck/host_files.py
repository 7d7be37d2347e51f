"""Files and events the other hosts need for the cross-check cases (host translation).

Next to the host scripts that use them (run_ecos.py, run_libcosim.py, run_omsimulator.py,
regenerate.py) and imported by tests/test_hosts.py: the scenario's schedule as time events, an
FMI cross-check input file as the events fmpy applies, ecos' CSV and scenario files, libcosim's
scenario, the parameter set of fmpy's SSP runner. The system itself (SSD, SSV, OSP XML) is
exported by railcart.fmi.ssp.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from railcart.cosim.scenarios.scenario import Scenario
from railcart.fmi.ssp import ECOS_SCENARIO_NS, PARAMETER_SET, SYSTEM_NAME, pretty_xml
from railcart.system import BRAKE, CART, OPERATING_STATE


# ---- fmpy's SSP runner ---------------------------------------------------------------------
def fmpy_parameter_set(ssp: str | Path):
    """The archive's parameter bindings as one ``fmpy.ssp.ssd.ParameterSet`` for
    ``fmpy.ssp.simulation.simulate_ssp(..., parameter_set=...)``.

    simulate_ssp does not apply the SSD's own bindings; it applies a parameter set whose
    names are ``<component>.<variable>``. Strings are left out (its set_value raises
    for them) and so are Booleans (it sets every literal, "false" included, as True):
    those keep the FMU's default. In the cart system that is ``small_angle`` of the cart
    (default false); its parameter sets hold no String (``unused_parameters``).
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    ssd = read_ssd(str(ssp))
    out = ParameterSet(name=PARAMETER_SET)
    for comp in find_components(ssd.system):
        for binding in comp.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    if p.type in ("Real", "Integer"):
                        out.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type,
                                                        value=p.value, unit=p.unit))
    return out


# ---- schedules for hosts with time events ---------------------------------------------------
#: scenario setting -> (component, variable, type)
SCHEDULE_TARGETS = {
    "travel": ("travel", "direction", "Integer"),
    "hoist": ("hoist", "direction", "Integer"),
    "travel_brake": (CART, BRAKE["travel"], "Real"),
    "hoist_brake": (CART, BRAKE["hoist"], "Real"),
}


@dataclass(frozen=True)
class TimeEvent:
    """Set component.variable to value at time t (s)."""

    time: float
    component: str
    variable: str
    type: str
    value: float | int


def schedule_actions(scenario: Scenario) -> tuple[dict[str, dict[str, float | int]], list[TimeEvent]]:
    """A master scenario's schedule as host actions.

    Returns (initial values by component: the entries at t = 0 on top of OPERATING_STATE,
    actions for t > 0). Only time entries (``at = ...``) translate: the hosts' schedules
    have no conditions.
    """
    initial = {k: dict(v) for k, v in OPERATING_STATE.items()}
    # before any entry the master has motors off and brakes released
    initial["travel"]["direction"] = 0
    initial["hoist"]["direction"] = 0
    actions = []
    for e in sorted(scenario.schedule, key=lambda e: (e.at is None, e.at or 0.0)):
        if e.at is None or e.after is not None:
            raise ValueError(f"schedule entry {e.name!r} ({e.trigger()}): only time entries without "
                             "'after' translate to a host schedule")
        for key, (comp, var, typ) in SCHEDULE_TARGETS.items():
            value = getattr(e.action, key)
            if value is None:
                continue
            value = int(value) if typ == "Integer" else float(value)
            if e.at == 0.0:
                initial[comp][var] = value
            else:
                actions.append(TimeEvent(float(e.at), comp, var, typ, value))
    return initial, actions


def input_actions(fmu: str | Path, input_csv: str | Path, start: float, stop: float, step: float,
                  component: str = "instance") -> tuple[dict[str, float | int], list[TimeEvent]]:
    """An FMI cross-check input file as fmpy's ``simulate_fmu`` applies it, for hosts that take
    time events instead of an input file.

    Returns (the values fmpy sets in initialization mode: interpolated at the start time,
    before a discontinuity there; actions at the communication points t_k = start + k step,
    k = 0 .. n-1: the values interpolated at t_k, after a discontinuity at t_k, each held
    over the step). An action is emitted only where a value changes.
    """
    import numpy as np
    from fmpy import read_model_description
    from fmpy.simulation import Input
    from fmpy.util import read_csv

    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    signals = read_csv(str(input_csv))
    t_in = signals[signals.dtype.names[0]]
    initial: dict[str, float | int] = {}
    actions: list[TimeEvent] = []
    n = int(round((stop - start) / step))
    for name in signals.dtype.names[1:]:
        var = by_name.get(name)
        if var is None or var.causality != "input":
            continue
        continuous = var.type == "Real" and var.variability == "continuous"
        table = np.asarray(signals[name], float).reshape(1, -1)

        def at(t: float, after: bool, var=var, continuous=continuous, table=table):
            x, _ = Input.interpolate(time=t, t=t_in, table=table, discrete=not continuous, after_event=after)
            x = float(np.asarray(x).ravel()[0])
            return int(round(x)) if var.type in ("Integer", "Enumeration") else x

        last = initial[name] = at(start, False)
        for k in range(n):
            t = start + k * step
            value = at(t, True)
            if value != last:
                actions.append(TimeEvent(t, component, name, "Integer" if isinstance(value, int) else "Real",
                                      value))
                last = value
    actions.sort(key=lambda a: a.time)
    return initial, actions


def ecos_csv_config(columns: Mapping[str, Iterable[str]], decimation: int = 1) -> bytes:
    """An ecos CSV configuration (``--csvConfig``): the variables to log per component, every
    ``decimation``-th step. Without it ecos logs every variable, Strings too, unquoted: a
    String with commas (the motors' ``table``) shifts the columns after it."""
    ns_uri = "http://github.com/Ecos-platform/libecos/resources/schema/CsvConfig"
    ET.register_namespace("ecos", ns_uri)
    q = f"{{{ns_uri}}}"
    root = ET.Element(q + "CsvConfig", {"decimationFactor": str(int(decimation))})
    comps = ET.SubElement(root, q + "components")
    for comp, names in columns.items():
        c = ET.SubElement(comps, q + "component", {"name": comp})
        for n in names:
            ET.SubElement(c, q + "variable", {"name": n})
    return pretty_xml(root)


def ecos_scenario(actions: Iterable[TimeEvent], name: str = SYSTEM_NAME) -> bytes:
    """An ecos scenario file (``ecos simulate --scenarioConfig``)."""
    ET.register_namespace("ecos", ECOS_SCENARIO_NS)
    q = f"{{{ECOS_SCENARIO_NS}}}"
    root = ET.Element(q + "Scenario", {"name": name})
    by_time: dict[float, list[TimeEvent]] = {}
    for a in actions:
        by_time.setdefault(a.time, []).append(a)
    for t in sorted(by_time):
        act = ET.SubElement(root, q + "action", {"t": repr(t)})
        for a in by_time[t]:
            var = ET.SubElement(act, q + "variable", {"id": f"{a.component}::{a.variable}"})
            lit = repr(float(a.value)) if a.type == "Real" else str(int(a.value))
            ET.SubElement(var, q + a.type.lower(), {"value": lit})
    return pretty_xml(root)


def libcosim_scenario(actions: Iterable[TimeEvent], end: float, description: str = "") -> str:
    """A libcosim scenario file (JSON, which its YAML reader reads), for
    ``CosimExecution.load_scenario``. ``end`` must lie beyond the run's stop time: when the
    scenario ends, libcosim removes its overrides and the inputs fall back."""
    events = [{"time": a.time, "model": a.component, "variable": a.variable, "action": "override",
               "value": a.value} for a in actions]
    doc = {"description": description, "events": events, "end": float(end)}
    return json.dumps(doc, indent=2) + "\n"
